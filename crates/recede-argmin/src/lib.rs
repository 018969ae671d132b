//! `recede-argmin`: an augmented-Lagrangian solver for recede's NLPs whose
//! bound-constrained subproblems an L-BFGS on [argmin](https://argmin-rs.org)
//! solves.
//!
//! - Constraints `gl ≤ g(z) ≤ gu` enter a safeguarded
//!   Powell–Hestenes–Rockafellar augmented Lagrangian (ALGENCAN's scheme:
//!   first-order multiplier updates clipped to a bound, the penalty grown
//!   ×10 when the infeasibility-complementarity measure does not halve).
//! - Bounds `zl ≤ z ≤ zu` are kept **exactly**, by an active-set L-BFGS
//!   (binding variables fixed, two-loop recursion on the free ones, line
//!   search capped at the first bound): iterates never leave the box.
//! - Steps come from argmin's Moré–Thuente (default) or Hager–Zhang line
//!   search; argmin's executor runs both loops.
//! - `Solved` only when the original problem's KKT residuals, scaled as
//!   Ipopt scales them, meet the tolerances — never on a subproblem's
//!   convergence alone.
//!
//! It needs first derivatives only (no Hessian is evaluated).
//!
//! ```
//! use recede_argmin::{AugLagSettings, AugLagSolver, LineSearchMethod};
//! use recede_nlp::{examples::Hs071, Solver, Status};
//! let settings = AugLagSettings::default().line_search(LineSearchMethod::MoreThuente);
//! let sol = AugLagSolver::new(settings).unwrap().solve(&mut Hs071::new(), None).unwrap();
//! assert_eq!(sol.status, Status::Solved);
//! assert!(sol.max_violation <= 1e-8);
//! ```

mod box_lbfgs;
mod dot;
mod memory;
mod merit;
mod precondition;
mod settings;
mod solver;

pub use settings::{AugLagSettings, LineSearchMethod};
pub use solver::{AugLagSolver, InnerOutcome, OuterIteration};

/// The backend's name in the facade.
pub const NAME: &str = "argmin-lbfgs";

#[cfg(test)]
#[global_allocator]
static ALLOCATOR: recede_testkit::alloc::CountingAllocator =
    recede_testkit::alloc::CountingAllocator;
