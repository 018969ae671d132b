//! The Ipopt backend: [`IpoptSolver`] implements [`recede_nlp::Solver`] over
//! the system Ipopt (Debian's `coinor-libipopt-dev`, 3.11 with MUMPS), or
//! another build named at compile time (`RECEDE_IPOPT_LIB_DIR` and
//! `RECEDE_IPOPT_VERSION`, see `recede-ipopt-sys`); [`IPOPT_VERSION`] says
//! which.
//!
//! - exact Hessian or Ipopt's limited-memory quasi-Newton ([`HessianMode`]);
//! - typed settings for the options users change, and a pass-through for any
//!   other option ([`OptionValue`]) with Ipopt's own rejection reported as
//!   [`recede_nlp::SolveError::InvalidSetting`];
//! - primal-dual warm starts (`warm_start_init_point`);
//! - a wall-clock time limit and cancellation through the intermediate
//!   callback;
//! - no panic crosses the FFI boundary: callbacks catch panics and
//!   evaluation errors and make Ipopt stop; a solver keeps the Ipopt
//!   problems of its last few NLPs for their next solves and frees them
//!   when dropped (a problem, after an error); `./ipopt.opt` is never read
//!   (`option_file_name` is set to empty); output is silent by default.

mod settings;
mod solver;

pub use settings::{HessianMode, IpoptSettings, MuStrategy, OptionValue};
pub use solver::{IpoptSolver, live_problems};

/// The version of the Ipopt library this build links (e.g. `3.11.9`).
///
/// ```
/// assert!(recede_ipopt::IPOPT_VERSION.starts_with("3."));
/// ```
pub const IPOPT_VERSION: &str = recede_ipopt_sys::IPOPT_VERSION;
