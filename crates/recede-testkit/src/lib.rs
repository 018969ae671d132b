//! Test support shared by the workspace's crates (a dev-dependency only):
//!
//! - [`backend`]: checks every backend's tests make — the Hock–Schittkowski
//!   solution check, an independent stationarity measure, an infeasible
//!   problem, HS071 behind an evaluation hook;
//! - [`lq`]: the discrete LQ/Riccati reference of the linear-quadratic OCP;
//! - `paper` (with the feature `ipopt`): a backend against Ipopt on the paper's OCPs,
//!   and `ipopt`, the Ipopt backend itself, for the crates that compare with it;
//! - [`named`]: test problems by name, for the backends' `trace` examples;
//! - [`alloc`]: a counting global allocator, to show a hot path allocates
//!   nothing.
//!
//! ```
//! use recede_testkit::lq;
//! assert_eq!(lq::NX, 2);
//! ```

#![allow(clippy::unwrap_used, missing_docs)] // test support fails by panicking

pub mod alloc;
pub mod backend;
pub mod lq;
pub mod named;
#[cfg(feature = "ipopt")]
pub mod paper;

/// The Ipopt backend, for the tests that compare with it.
#[cfg(feature = "ipopt")]
pub use recede_ipopt as ipopt;
