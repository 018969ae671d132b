//! Nonholonomic systems: the paper's unicycle and car, plus Brockett's
//! integrator and a kinematic bicycle; and the linear double integrator
//! for tests with known (Riccati) answers.

mod bicycle;
mod brockett;
mod car;
mod double_integrator;
mod unicycle;

pub use bicycle::KinematicBicycle;
pub use brockett::BrockettIntegrator;
pub use car::CarLike;
pub use double_integrator::DoubleIntegrator;
pub use unicycle::Unicycle;
