use crate::bounds::BoxBounds;
use crate::dynamics::Dynamics;
use crate::error::{ModelError, check_positive};
use crate::scalar::Scalar;

/// Brockett's nonholonomic integrator, the canonical system that no
/// continuous time-invariant feedback stabilises:
/// `ẋ1 = u1`, `ẋ2 = u2`, `ẋ3 = x1 u2 − x2 u1`, `u ∈ [-umax, umax]²`.
///
/// ```
/// use recede_models::{BrockettIntegrator, Dynamics};
/// let m = BrockettIntegrator::new(1.0).unwrap();
/// let mut dx = [0.0; 3];
/// m.evaluate(0.0, &[1.0, 0.0, 0.0], &[0.0, 1.0], &mut dx).unwrap();
/// assert_eq!(dx, [0.0, 1.0, 1.0]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct BrockettIntegrator {
    umax: f64,
    bounds: BoxBounds,
}

impl BrockettIntegrator {
    /// An integrator with input limit `umax > 0`.
    pub fn new(umax: f64) -> Result<Self, ModelError> {
        let umax = check_positive("umax", umax)?;
        Ok(Self {
            umax,
            bounds: BoxBounds::symmetric(2, umax)?,
        })
    }

    /// Input limit.
    pub fn umax(&self) -> f64 {
        self.umax
    }
}

impl Dynamics for BrockettIntegrator {
    fn name(&self) -> &'static str {
        "brockett"
    }
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["x1", "x2", "x3"]
    }
    fn input_names(&self) -> &'static [&'static str] {
        &["u1", "u2"]
    }
    fn input_bounds(&self) -> &BoxBounds {
        &self.bounds
    }
    fn rhs<S: Scalar>(&self, _t: S, x: &[S], u: &[S], dx: &mut [S]) {
        dx[0] = u[0];
        dx[1] = u[1];
        dx[2] = x[0] * u[1] - x[1] * u[0];
    }
}
