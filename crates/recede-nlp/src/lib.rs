//! The nonlinear program every transcription produces and every backend
//! consumes:
//!
//! ```text
//! minimise f(z)  subject to  gl <= g(z) <= gu,  zl <= z <= zu,
//! ```
//!
//! with the sparsity of the constraint Jacobian and of the lower triangle of
//! the Hessian of the Lagrangian `σ ∇²f + Σ λ_i ∇²g_i` fixed at construction
//! and values written into caller-owned buffers (no allocation per
//! evaluation). [`Solver`] is the one trait every backend implements;
//! [`check_derivatives`] compares any [`Nlp`]'s derivatives with finite
//! differences.
//!
//! ```
//! use recede_nlp::{check_derivatives, examples::Hs071, CheckOptions, Nlp};
//! let mut nlp = Hs071::new();
//! let z = [1.0, 5.0, 5.0, 1.0];
//! let report = check_derivatives(&mut nlp, &z, &[0.3, -0.7], &CheckOptions::default()).unwrap();
//! assert!(report.passed(), "{report}");
//! ```

mod check;
mod error;
pub mod examples;
pub mod guard;
pub mod kkt;
mod problem;
mod solver;
mod stages;

pub use check::{CheckOptions, DerivativeReport, EntryError, check_derivatives};
pub use error::{EvalError, NlpError, SolveError};
pub use problem::{Nlp, NlpDims, NlpProblemData, ProblemDataCache, validate};
pub use solver::{
    CommonSettings, Counted, EvalCounts, Solution, SolveLimits, Solver, SolverStats, Status,
    WarmStart,
};
pub use stages::{Stage, StageError, StageStructure};
