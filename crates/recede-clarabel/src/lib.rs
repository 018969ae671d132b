//! `recede-clarabel`: a sequential-quadratic-programming solver for
//! recede's NLPs whose QP subproblems [Clarabel](https://clarabel.org)
//! solves.
//!
//! Each iteration builds the QP from `∇f`, the constraint Jacobian and a
//! Hessian model (the exact Lagrangian Hessian made positive definite block
//! by block, or damped BFGS), with the sparsity set up once and values
//! updated in place (`update_P/q/A/b`; presolve off so the pattern holds).
//! Steps are accepted by a backtracking line search on the l1 merit
//! function with a second-order correction; when the linearised
//! constraints are inconsistent an elastic (l1-penalty) QP is solved
//! instead, and a penalty that grows to its limit without reducing the
//! violation ends the solve as `Infeasible`. Convergence is tested on the
//! KKT residuals, scaled as Ipopt scales them.
//!
//! ```
//! use recede_clarabel::{SqpSettings, SqpSolver, HessianModel};
//! use recede_nlp::{examples::Hs071, Solver, Status};
//! let mut sqp = SqpSolver::new(SqpSettings::default().hessian(HessianModel::DampedBfgs)).unwrap();
//! let sol = sqp.solve(&mut Hs071::new(), None).unwrap();
//! assert_eq!(sol.status, Status::Solved);
//! assert!((sol.objective - Hs071::OPTIMAL_VALUE).abs() < 1e-6);
//! println!("{} iterations", sqp.history().len() - 1);
//! ```

mod blocks;
mod filter;
mod observer;
mod qp;
mod qp_hessian;
mod settings;
mod solver;
mod staged;

pub use observer::{IterationStats, SqpObserver};
pub use settings::{Globalisation, HessianModel, QpSolverChoice, SqpSettings};
pub use solver::SqpSolver;

/// The backend's name in the facade.
pub const NAME: &str = "sqp";
