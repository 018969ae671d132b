//! Why a controller or a closed loop cannot start or go on.

use recede_models::ModelError;
use recede_ocp::OcpError;
use thiserror::Error;

use crate::record::MpcRun;

/// Why the loop cannot start or go on (a failed solve is not one of them).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MpcError {
    /// A setting out of range.
    #[error("invalid setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// Setting name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// From the OCP layer (e.g. a wrong initial-state dimension).
    #[error(transparent)]
    Ocp(#[from] OcpError),
    /// From the models (e.g. the plant integration failed).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A malformed problem (not a failed solve).
    #[error(transparent)]
    Nlp(#[from] recede_nlp::NlpError),
    /// The plant's model panicked while the plant was simulated.
    #[error("the plant model panicked: {0}")]
    PlantPanicked(String),
    /// The loop started but could not go on (the plant integration failed,
    /// a disturbance made the state non-finite, ...): `run` holds every
    /// step recorded before, with the state and time where it stopped.
    #[error("the closed loop stopped at step {step}: {cause}")]
    Aborted {
        /// The step that failed.
        step: usize,
        /// Why.
        cause: Box<MpcError>,
        /// The records up to the failure.
        run: Box<MpcRun>,
    },
}

impl MpcError {
    /// The steps recorded before the loop stopped, when it had started.
    pub fn partial_run(&self) -> Option<&MpcRun> {
        match self {
            Self::Aborted { run, .. } => Some(run),
            _ => None,
        }
    }
}

/// `x` has `nx` entries, all finite; `what` names it in the error.
pub(crate) fn check_state(what: &'static str, x: &[f64], nx: usize) -> Result<(), MpcError> {
    if x.len() != nx {
        return Err(OcpError::DimensionMismatch {
            what,
            expected: nx,
            got: x.len(),
        }
        .into());
    }
    if let Some(index) = x.iter().position(|v| !v.is_finite()) {
        return Err(OcpError::NonFinite {
            what,
            index,
            value: x[index],
        }
        .into());
    }
    Ok(())
}
