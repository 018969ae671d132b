//! Fontes' MPC framework (Section 3 of the paper) as a controller and as a
//! closed-loop simulation: at each sampling instant `t_i` measure the
//! state, solve `P(t_i, x(t_i), T)`, apply the optimal control on
//! `[t_i, t_i + δ)`, repeat.
//!
//! [`Controller`] is the controller for any plant: one call per sampling
//! instant with the measured state. Each step solves one NLP per terminal
//! branch (built once, re-targeted to the measured state), warm-started
//! from the previous plan shifted by δ and completed with the auxiliary
//! feedback — the feasible candidate of the stability proof. A new plan is
//! accepted only when its value is no worse than that candidate's; when
//! every solve fails (or runs out of its time budget) a fallback chain
//! applies the shifted plan while its solved part lasts, the rest control
//! near the origin, or the auxiliary strategy, and records it. [`Mpc`]
//! drives a controller with a plant simulated by the adaptive
//! Dormand–Prince integrator (with model mismatch, disturbances and fault
//! injection). Every step is recorded ([`StepRecord`]), including the
//! value `V(t_i)` and whether it decreased by at least the integral of `L`
//! over the step (the Lyapunov decrease of the proof).
//!
//! ```
//! use recede_clarabel::SqpSolver;
//! use recede_mpc::{Mpc, MpcSettings};
//! use recede_ocp::paper;
//! let ocp = paper::unicycle(20).unwrap();
//! let settings = MpcSettings { duration: 1.0, budget_fraction: None, ..MpcSettings::default() };
//! let mut mpc = Mpc::new(&ocp, Box::new(SqpSolver::default()), settings).unwrap();
//! let run = mpc.run(&[1.0, 1.0, 0.0]).unwrap();
//! assert_eq!(run.steps.len(), 10);
//! assert!(run.final_norm() < 1.0);
//! ```

mod controller;
mod error;
pub mod faults;
mod mpc;
mod pool;
mod record;
mod settings;

pub use controller::{ControlStep, Controller};
pub use error::MpcError;
pub use faults::{Fault, FaultInjector};
pub use mpc::{Disturbance, Mpc};
pub use record::{MpcRun, PlanSource, StepRecord};
pub use settings::MpcSettings;
