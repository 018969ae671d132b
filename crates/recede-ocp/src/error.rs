use recede_models::ModelError;
use recede_nlp::{NlpError, SolveError, Status};
use thiserror::Error;

/// Why an OCP, a transcription or an OCP solve cannot proceed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OcpError {
    /// A parameter out of range (N = 0, T <= 0, ...).
    #[error("parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// A vector of the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Needed length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A NaN or infinite entry.
    #[error("{what}[{index}] is not finite ({value})")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Position.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A name that matches nothing known.
    #[error("unknown {what} `{name}` (expected one of: {expected})")]
    UnknownName {
        /// What kind of name.
        what: &'static str,
        /// The name given.
        name: String,
        /// The accepted names.
        expected: &'static str,
    },
    /// A terminal branch index that does not exist.
    #[error("terminal branch {branch} does not exist (the set has {count})")]
    UnknownBranch {
        /// Requested index.
        branch: usize,
        /// Number of branches.
        count: usize,
    },
    /// No branch NLP was solved to a feasible point.
    #[error("no terminal branch was solved feasibly: {}", describe(.outcomes))]
    NoFeasibleBranch {
        /// What happened on each branch.
        outcomes: Vec<BranchOutcome>,
    },
    /// From the models crate.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// From the NLP interface.
    #[error(transparent)]
    Nlp(#[from] NlpError),
    /// From a solver backend.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// The result of the solve of one terminal branch.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchOutcome {
    /// Branch index.
    pub branch: usize,
    /// Branch name.
    pub name: &'static str,
    /// Solver status (`None` when ruled out before solving).
    pub status: Option<Status>,
    /// Objective at the returned point.
    pub objective: f64,
    /// Largest constraint violation at the returned point.
    pub max_violation: f64,
    /// Wall time of the solve.
    pub solve_time: std::time::Duration,
}

fn describe(outcomes: &[BranchOutcome]) -> String {
    outcomes
        .iter()
        .map(|o| match o.status {
            Some(s) => format!("{}: {s:?}, violation {:.1e}", o.name, o.max_violation),
            None => format!("{}: ruled out", o.name),
        })
        .collect::<Vec<_>>()
        .join("; ")
}

pub(crate) fn check_vector(what: &'static str, v: &[f64], len: usize) -> Result<(), OcpError> {
    if v.len() != len {
        return Err(OcpError::DimensionMismatch {
            what,
            expected: len,
            got: v.len(),
        });
    }
    match v.iter().position(|a| !a.is_finite()) {
        Some(index) => Err(OcpError::NonFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}
