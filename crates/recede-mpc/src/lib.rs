//! The closed loop of Fontes' MPC framework (Section 3 of the paper): at
//! each sampling instant `t_i = i δ` measure the state, solve
//! `P(t_i, x(t_i), T)`, apply the optimal control on `[t_i, t_i + δ)` to a
//! plant simulated by the adaptive Dormand–Prince integrator, repeat.
//!
//! Each step solves one NLP per terminal branch (built once, re-targeted to
//! the measured state), warm-started from the previous plan shifted by δ and
//! completed with the auxiliary feedback — the feasible candidate of the
//! stability proof. A new plan is accepted only when its value is no worse
//! than that candidate's; when every solve fails (or runs out of its time
//! budget) the loop applies the candidate, or the auxiliary strategy, and
//! records the fallback. Every step is recorded ([`StepRecord`]), including
//! the value `V(t_i)` and whether it decreased by at least the integral of
//! `L` over the step (the Lyapunov decrease of the proof).
//!
//! ```
//! use recede_ipopt::IpoptSolver;
//! use recede_mpc::{Mpc, MpcSettings};
//! use recede_ocp::paper;
//! let ocp = paper::unicycle(20).unwrap();
//! let settings = MpcSettings { duration: 1.0, budget_fraction: None, ..MpcSettings::default() };
//! let mut mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings).unwrap();
//! let run = mpc.run(&[1.0, 1.0, 0.0]).unwrap();
//! assert_eq!(run.steps.len(), 10);
//! assert!(run.final_norm() < 1.0);
//! ```

mod controller;
mod error;
pub mod faults;
mod mpc;
mod record;
mod settings;

pub use controller::{ControlStep, Controller};
pub use error::MpcError;
pub use faults::{Fault, FaultInjector};
pub use mpc::{Disturbance, Mpc};
pub use record::{MpcRun, PlanSource, StepRecord};
pub use settings::MpcSettings;
