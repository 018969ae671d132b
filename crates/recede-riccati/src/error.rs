//! Errors: bad input that stops a call. Not converging is a
//! [`crate::QpStatus`], not an error.

/// Why a QP could not be set up or solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// A stage list or vector of the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// What was measured.
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        got: usize,
    },
    /// The horizon has no stage, or a stage has no variable.
    #[error("invalid dimensions: {0}")]
    InvalidDimensions(String),
    /// A NaN or infinite value where a finite one is needed.
    #[error("{what} of stage {stage}, entry {index} = {value}: must be finite")]
    NonFinite {
        /// Which data.
        what: &'static str,
        /// The stage.
        stage: usize,
        /// The entry within the stage's block.
        index: usize,
        /// The value found.
        value: f64,
    },
    /// A lower bound above its upper bound, or a NaN bound.
    #[error("{what} of stage {stage}, entry {index} = [{lower}, {upper}] is empty")]
    EmptyBounds {
        /// Box or general constraint bounds.
        what: &'static str,
        /// The stage.
        stage: usize,
        /// The entry.
        index: usize,
        /// The lower bound.
        lower: f64,
        /// The upper bound.
        upper: f64,
    },
    /// A soft row's penalty that is NaN or not positive.
    #[error("penalty of stage {stage}, row {index} = {value}: must be > 0 (+inf for a hard row)")]
    InvalidPenalty {
        /// The stage.
        stage: usize,
        /// The row of `C`.
        index: usize,
        /// The value found.
        value: f64,
    },
    /// A setting out of its range.
    #[error("setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A QP of other dimensions than the solver's workspace.
    #[error("the QP's dimensions differ from the solver's ({0})")]
    WrongDimensions(String),
}
