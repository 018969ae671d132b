//! Nonholonomic systems: the paper's unicycle and car, plus Brockett's
//! integrator and a kinematic bicycle.

mod bicycle;
mod brockett;
mod car;
mod unicycle;

pub use bicycle::KinematicBicycle;
pub use brockett::BrockettIntegrator;
pub use car::CarLike;
pub use unicycle::Unicycle;
