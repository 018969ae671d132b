//! Optimal-control problems and their transcriptions into NLPs.
//!
//! An [`Ocp`] is the problem `P(t, x_t, T)` of Fontes' MPC framework: a
//! [`Design`](recede_models::design::Design) (model, running cost `L`,
//! terminal cost `W`, terminal set `S` as smooth branches), a horizon `T`,
//! `N` intervals with piecewise-constant controls, and optional obstacles.
//! [`OcpNlp`] transcribes one terminal branch into a
//! [`recede_nlp::Nlp`] by single shooting, multiple shooting or
//! Legendre–Gauss–Radau collocation ([`Transcription`]), with the exact
//! sparse Jacobian and Lagrangian Hessian assembled from element functions
//! differentiated by forward-mode AD. [`solve_ocp`] solves every branch and
//! keeps the best feasible one.
//!
//! ```
//! use recede_nlp::Nlp;
//! use recede_ocp::{paper, OcpNlp, Transcription};
//! let ocp = paper::car(20).unwrap();
//! for t in Transcription::ALL {
//!     let nlp = OcpNlp::new(&ocp, t, 0, 0.0, &[0.0, 2.0, std::f64::consts::PI]).unwrap();
//!     assert!(nlp.dims().n >= 40);
//! }
//! ```

mod adjoint;
mod elements;
mod error;
mod nlp;
mod ocp;
pub mod paper;
mod radau;
mod solve;
mod transcription;

pub use error::{BranchOutcome, OcpError};
pub use nlp::{Feedback, GuessWorkspace, OcpNlp, Trajectory};
pub use ocp::{Obstacle, Ocp};
pub use radau::Radau;
pub use solve::{OcpSolution, solve_ocp};
pub use transcription::Transcription;
