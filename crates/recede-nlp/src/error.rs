use thiserror::Error;

/// An evaluation callback could not produce a finite value, or was called
/// with buffers of the wrong length.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EvalError {
    /// A result is NaN or infinite.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// Which callback: `"objective"`, `"gradient"`, `"constraints"`, ...
        what: &'static str,
        /// The first bad entry.
        index: usize,
        /// Its value (NaN or ±inf; NaN when the callback gave no value).
        value: f64,
    },
    /// An argument or output buffer has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    Length {
        /// Which argument.
        what: &'static str,
        /// Its length by the problem's dimensions.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

impl EvalError {
    /// `Err` naming the first non-finite entry of `v`, else `Ok`.
    pub fn check(what: &'static str, v: &[f64]) -> Result<(), EvalError> {
        match v.iter().position(|a| !a.is_finite()) {
            Some(index) => Err(EvalError::NonFinite {
                what,
                index,
                value: v[index],
            }),
            None => Ok(()),
        }
    }

    /// `Err` unless `got == expected`.
    pub fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), EvalError> {
        if got == expected {
            Ok(())
        } else {
            Err(EvalError::Length {
                what,
                expected,
                got,
            })
        }
    }
}

/// A malformed problem: the call cannot proceed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum NlpError {
    /// A buffer or vector has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// Which one.
        what: &'static str,
        /// Needed length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A bound is NaN, or a lower bound exceeds its upper bound.
    #[error("{what}[{index}]: bounds [{lower}, {upper}] are empty or NaN")]
    InvalidBounds {
        /// Variable or constraint bounds.
        what: &'static str,
        /// The entry.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// A sparsity entry is out of range or, for the Hessian, above the diagonal.
    #[error("{what} entry {index} = ({row}, {col}) is outside the matrix or its lower triangle")]
    InvalidStructure {
        /// Jacobian or Hessian.
        what: &'static str,
        /// Position in the triplet list.
        index: usize,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
    },
    /// A stage description that does not fit its NLP, or none where one is
    /// needed.
    #[error(transparent)]
    Stages(#[from] crate::stages::StageError),
    /// A value that must be finite is not.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// Which vector.
        what: &'static str,
        /// The entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// An evaluation failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// Why a solve could not be carried out (as opposed to a solve that ran and
/// did not converge, which is a [`crate::Status`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    /// The problem is malformed.
    #[error("invalid problem: {0}")]
    InvalidProblem(#[from] NlpError),
    /// A setting is out of range or unknown.
    #[error("invalid setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// Setting name.
        name: String,
        /// The value given.
        value: String,
        /// What it must satisfy.
        reason: String,
    },
    /// A callback (the NLP's code) panicked; the solve was stopped and the
    /// panic did not cross into the backend.
    #[error("{backend}: an NLP callback panicked: {message}")]
    CallbackPanicked {
        /// Backend name.
        backend: &'static str,
        /// The panic message.
        message: String,
    },
    /// The backend does not do what was asked of it.
    #[error("{backend} does not support {what}")]
    Unsupported {
        /// Backend name.
        backend: &'static str,
        /// What was asked.
        what: &'static str,
    },
    /// [`crate::Solver::feedback`] without a matching preparation.
    #[error("{backend}: feedback without a preparation of this NLP")]
    NotPrepared {
        /// Backend name.
        backend: &'static str,
    },
    /// The backend failed to start or crashed (e.g. a missing library).
    #[error("{backend}: {message}")]
    Backend {
        /// Backend name.
        backend: &'static str,
        /// What happened.
        message: String,
    },
}

impl SolveError {
    /// `InvalidSetting` for `name = value`, which must satisfy `reason`.
    pub fn invalid_setting(name: &str, value: impl std::fmt::Display, reason: &str) -> Self {
        SolveError::InvalidSetting {
            name: name.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }

    /// `Ok` if every value is finite and positive, else the first bad one
    /// as `InvalidSetting`.
    pub fn require_positive(values: &[(&str, f64)]) -> Result<(), SolveError> {
        match values.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            Some((name, v)) => Err(Self::invalid_setting(name, v, "must be finite and > 0")),
            None => Ok(()),
        }
    }
}
