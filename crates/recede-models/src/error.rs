//! Typed errors of this crate: bad input stops the call with a message that
//! names the offending field and value.

use thiserror::Error;

/// Why a model, a design or an integrator call cannot proceed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// A slice has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// The length the model needs.
        expected: usize,
        /// The length passed.
        got: usize,
    },
    /// A NaN or infinite number in an input (or produced by a model).
    #[error("{what}[{index}] is not finite ({value})")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Position of the bad entry.
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// A parameter outside its admissible range.
    #[error("parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name, as in the constructor.
        name: &'static str,
        /// The value passed.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// A box whose lower end exceeds its upper end (or that is empty at an
    /// infinite end).
    #[error(
        "bounds[{index}] = [{lower}, {upper}] is empty: the lower bound must not exceed the upper"
    )]
    EmptyBounds {
        /// The entry.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// A state outside the domain of a function (e.g. an auxiliary control
    /// defined only on the terminal set).
    #[error("state {state:?} is outside the domain of {what}: {reason}")]
    OutOfDomain {
        /// The function.
        what: &'static str,
        /// The state.
        state: Vec<f64>,
        /// Why.
        reason: String,
    },
    /// An operation that does not apply to this design.
    #[error("{what} is not supported: {reason}")]
    Unsupported {
        /// The operation.
        what: &'static str,
        /// Why, and what to do instead.
        reason: String,
    },
    /// The adaptive integrator could not meet its tolerance.
    #[error("integration failed at t = {t}: {reason}")]
    Integration {
        /// Time reached.
        t: f64,
        /// What went wrong.
        reason: &'static str,
    },
}

/// Checks that `v` has length `expected` and only finite entries.
pub fn check_vector(what: &'static str, v: &[f64], expected: usize) -> Result<(), ModelError> {
    if v.len() != expected {
        return Err(ModelError::DimensionMismatch {
            what,
            expected,
            got: v.len(),
        });
    }
    check_finite(what, v)
}

/// Checks that every entry of `v` is finite.
pub fn check_finite(what: &'static str, v: &[f64]) -> Result<(), ModelError> {
    match v.iter().position(|a| !a.is_finite()) {
        Some(index) => Err(ModelError::NonFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// Checks that a parameter is finite and strictly positive.
pub fn check_positive(name: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}
