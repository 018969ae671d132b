//! Integrators: fixed-step RK4 (generic over the scalar, so its derivatives
//! are exact) for transcriptions, and adaptive Dormand–Prince 5(4) for
//! simulating the plant.

pub mod dopri;
pub mod rk4;

pub use dopri::{DormandPrince, DormandPrinceSettings, IntegrationStats};
pub use rk4::{rk4_integrate, rk4_scratch_len, rk4_steps};
