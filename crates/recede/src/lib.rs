//! `recede`: nonlinear model predictive control for nonholonomic systems,
//! after Fontes' continuous-time MPC framework with sampling feedback.
//!
//! This facade re-exports the workspace's crates and picks a solver backend
//! by name:
//!
//! | module | crate | what |
//! |---|---|---|
//! | [`models`] | `recede-models` | dynamics, integrators, design parameters, Theorem 1 checker |
//! | [`nlp`] | `recede-nlp` | the NLP interface and the `Solver` trait |
//! | [`ocp`] | `recede-ocp` | optimal-control problems and their transcriptions |
//! | [`mpc`] | `recede-mpc` | the closed loop |
//! | [`ipopt`] | `recede-ipopt` | the Ipopt backend (feature `ipopt`, on by default) |
//! | [`clarabel`] | `recede-clarabel` | the SQP backend on Clarabel and the Riccati QP solver (feature `clarabel`, on by default) |
//! | [`argmin`] | `recede-argmin` | the augmented-Lagrangian L-BFGS backend on argmin (feature `argmin`, on by default) |
//!
//! ```
//! use recede::ocp::{paper, solve_ocp, Transcription};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let ocp = paper::unicycle(20)?;
//! # #[cfg(feature = "ipopt")] {
//! let mut solver = recede::solver("ipopt")?;
//! let sol = solve_ocp(&ocp, Transcription::MultipleShooting, 0.0, &[1.0, 1.0, 0.0], solver.as_mut())?;
//! assert!(sol.solution.status.is_success());
//! # }
//! # Ok(()) }
//! ```

pub use recede_models as models;
pub use recede_mpc as mpc;
pub use recede_nlp as nlp;
pub use recede_ocp as ocp;

#[cfg(feature = "ipopt")]
pub use recede_ipopt as ipopt;

#[cfg(feature = "clarabel")]
pub use recede_clarabel as clarabel;

#[cfg(feature = "argmin")]
pub use recede_argmin as argmin;

#[cfg(feature = "cli")]
pub mod scenario;

use recede_nlp::Solver;

/// A solver name that no compiled-in backend has.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown solver `{name}` (available: {})", available.join(", "))]
pub struct UnknownSolver {
    /// The name asked for.
    pub name: String,
    /// The names this build knows.
    pub available: Vec<&'static str>,
}

/// The backends compiled into this build, by name.
pub fn solver_names() -> Vec<&'static str> {
    let mut names = Vec::new();
    if cfg!(feature = "ipopt") {
        names.push("ipopt");
    }
    if cfg!(feature = "clarabel") {
        names.extend(["sqp", "sqp-clarabel", "sqp-riccati"]);
    }
    if cfg!(feature = "argmin") {
        names.push("argmin-lbfgs");
    }
    names
}

/// A backend with default settings, by name (`"ipopt"`, `"sqp"` — its QPs
/// by the Riccati interior point when the NLP has stages, else Clarabel —,
/// `"sqp-clarabel"`, `"sqp-riccati"`, `"argmin-lbfgs"`).
pub fn solver(name: &str) -> Result<Box<dyn Solver>, UnknownSolver> {
    match name {
        #[cfg(feature = "ipopt")]
        "ipopt" => Ok(Box::new(recede_ipopt::IpoptSolver::default())),
        #[cfg(feature = "clarabel")]
        "sqp" => Ok(Box::new(recede_clarabel::SqpSolver::default())),
        #[cfg(feature = "clarabel")]
        "sqp-clarabel" | "sqp-riccati" => {
            use recede_clarabel::{QpSolverChoice, SqpSettings, SqpSolver};
            let choice = if name == "sqp-clarabel" {
                QpSolverChoice::Clarabel
            } else {
                QpSolverChoice::Riccati
            };
            match SqpSolver::new(SqpSettings::default().qp_solver(choice)) {
                Ok(s) => Ok(Box::new(s)),
                Err(_) => Err(UnknownSolver {
                    name: name.to_string(),
                    available: solver_names(),
                }),
            }
        }
        #[cfg(feature = "argmin")]
        "argmin-lbfgs" => Ok(Box::new(recede_argmin::AugLagSolver::default())),
        _ => Err(UnknownSolver {
            name: name.to_string(),
            available: solver_names(),
        }),
    }
}

/// The README's examples, compiled and run as doctests.
#[doc = include_str!("../../../README.md")]
#[cfg(all(doctest, feature = "ipopt"))]
pub struct ReadmeDoctests;

#[cfg(test)]
mod tests {
    #[test]
    fn unknown_names_list_the_available_ones() {
        let e = super::solver("snopt").err().expect("no such backend");
        assert_eq!(e.name, "snopt");
        assert_eq!(e.available, super::solver_names());
        assert!(e.to_string().contains("unknown solver `snopt`"));
    }

    #[cfg(feature = "clarabel")]
    #[test]
    fn sqp_by_name() {
        for name in ["sqp", "sqp-clarabel", "sqp-riccati"] {
            assert_eq!(super::solver(name).map(|s| s.name()).ok(), Some(name));
        }
    }

    #[cfg(feature = "argmin")]
    #[test]
    fn argmin_by_name() {
        assert_eq!(
            super::solver("argmin-lbfgs").map(|s| s.name()).ok(),
            Some("argmin-lbfgs")
        );
    }

    #[cfg(feature = "ipopt")]
    #[test]
    fn ipopt_by_name() {
        assert_eq!(super::solver("ipopt").map(|s| s.name()).ok(), Some("ipopt"));
    }
}
