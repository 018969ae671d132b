//! `recede-riccati`: a primal-dual interior-point solver for convex (and
//! reduced-convex) QPs with the stage structure of an optimal-control
//! problem,
//!
//! ```text
//! minimise   Σ_k ½ v_kᵀ H_k v_k + g_kᵀ v_k,      v_k = (u_k, x_k), k = 0..N
//! subject to x_{k+1} = A_k x_k + B_k u_k + b_k,
//!            lb_k ≤ v_k ≤ ub_k,   lg_k ≤ C_k v_k ≤ ug_k,
//! ```
//!
//! with any row of `C_k` optionally soft (an l1 penalty on its violation,
//! [`StageData::penalty`]), so that a QP whose linearised constraints
//! are inconsistent still has a solution — what an SQP's elastic mode needs.
//!
//! whose Newton systems are solved by a Riccati recursion over the stages
//! (the algorithm family of HPIPM, Frison & Diehl 2020): Mehrotra's
//! predictor–corrector, one factorisation and two solves per iteration, cost
//! linear in `N` and cubic only in the stage sizes. Problem data
//! ([`OcpQp`]), dimensions ([`OcpQpDims`]), settings ([`RiccatiSettings`])
//! and the solver with its memory ([`RiccatiSolver`], sized once, no
//! allocation per solve) are kept apart.
//!
//! The recursion needs each stage's reduced Hessian `R̃_k = R_k + B_kᵀ P_{k+1} B_k`
//! positive definite, not `H_k`: an indefinite Lagrangian Hessian that is
//! positive definite on the null space of the dynamics keeps its exact
//! Newton step. Only a Newton system in which the recursion finds a `R̃_k`
//! not positive definite is shifted (see [`QpInfo::regularisation`]). Infeasibility is reported
//! only with a Farkas certificate checked on the iterate.
//!
//! ```
//! use recede_riccati::{OcpQp, OcpQpDims, QpStatus, RiccatiSettings, RiccatiSolver};
//! // A double integrator over 20 steps from x_0 = (1, 0): b_0 = A x_0.
//! let (n, h) = (20, 0.1);
//! let dims = OcpQpDims::uniform(n, 2, 1, 0).unwrap();
//! let mut qp = OcpQp::new(dims.clone());
//! for k in 0..=n {
//!     let s = qp.stage_mut(k);
//!     if k < n {
//!         s.b.copy_from_slice(&[0.5 * h * h, h]);
//!         s.lb[0] = -1.0; // |u| <= 1
//!         s.ub[0] = 1.0;
//!     }
//!     if k == 0 {
//!         s.c.copy_from_slice(&[1.0, 0.0]);
//!         s.h[0] = 0.1;
//!     } else if k < n {
//!         s.a.copy_from_slice(&[1.0, h, 0.0, 1.0]);
//!         s.h.copy_from_slice(&[0.1, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]); // (u, x1, x2)
//!     } else {
//!         s.h.copy_from_slice(&[10.0, 0.0, 0.0, 10.0]);
//!     }
//! }
//! let mut solver = RiccatiSolver::new(&dims, RiccatiSettings::default()).unwrap();
//! assert_eq!(solver.solve(&qp).unwrap(), QpStatus::Solved);
//! let u0 = solver.solution(0).v[0];
//! assert!((-1.0 - 1e-9..=1.0 + 1e-9).contains(&u0));
//! ```

// Index loops over several parallel arrays read as the formulas they
// implement; iterator chains over four slices would not.
#![allow(clippy::needless_range_loop)]

mod block;
mod dense;
mod dims;
mod error;
mod ipm;
mod qp;
mod settings;
mod shape;
mod solution;
mod stage;

pub use dims::OcpQpDims;
pub use error::QpError;
pub use ipm::RiccatiSolver;
pub use qp::{OcpQp, StageData, StageMut};
pub use settings::{ColdStart, FractionRule, RiccatiSettings, WarmStartSettings};
pub use solution::{QpInfo, QpStatus, StageSolution};
