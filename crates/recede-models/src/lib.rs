//! Dynamics, integrators and stabilising design parameters for model
//! predictive control of nonholonomic systems.
//!
//! A [`Dynamics`] model `ẋ = f(t, x, u)`, `u ∈ U` (a box), is written once
//! over a generic [`Scalar`]; values come from `f64` and exact first and
//! second derivatives from forward-mode dual numbers ([`ad`]). The
//! [`design`] module holds the design parameters of Fontes' MPC framework —
//! horizon `T`, running cost `L`, terminal cost `W`, terminal set `S` and an
//! auxiliary strategy — for the paper's unicycle and car, and [`check`]
//! verifies Theorem 1's conditions SC1, SC2, SC3, SC5a and SC5b numerically.
//!
//! ```
//! use recede_models::check::{check_design, CheckSettings};
//! use recede_models::design::CarDesign;
//! use recede_models::CarLike;
//! let report = check_design(&CarDesign::new(CarLike::unit()), &CheckSettings::default()).unwrap();
//! assert!(report.all_passed(), "{report}");
//! ```

pub mod ad;
pub mod bounds;
pub mod check;
pub mod design;
pub mod dynamics;
pub mod error;
pub mod integrate;
pub mod models;
pub mod scalar;
mod util;

pub use bounds::BoxBounds;
pub use dynamics::Dynamics;
pub use error::ModelError;
pub use models::{BrockettIntegrator, CarLike, DoubleIntegrator, KinematicBicycle, Unicycle};
pub use scalar::Scalar;
