use crate::bounds::BoxBounds;
use crate::dynamics::Dynamics;
use crate::error::ModelError;
use crate::scalar::Scalar;

/// The double integrator `ẋ1 = x2`, `ẋ2 = u`, `|u| <= umax` (`umax` may be
/// infinite): a linear system whose linear-quadratic OCPs have a Riccati
/// solution to test transcriptions and solvers against.
///
/// ```
/// use recede_models::{DoubleIntegrator, Dynamics};
/// let m = DoubleIntegrator::new(f64::INFINITY).unwrap();
/// let mut dx = [0.0; 2];
/// m.evaluate(0.0, &[1.0, 2.0], &[3.0], &mut dx).unwrap();
/// assert_eq!(dx, [2.0, 3.0]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct DoubleIntegrator {
    bounds: BoxBounds,
}

impl DoubleIntegrator {
    /// A double integrator with input limit `umax > 0` (infinite allowed).
    pub fn new(umax: f64) -> Result<Self, ModelError> {
        if umax.is_nan() || umax <= 0.0 {
            return Err(ModelError::InvalidParameter {
                name: "umax",
                value: umax,
                reason: "must be > 0 (infinity allowed)",
            });
        }
        Ok(Self {
            bounds: BoxBounds::symmetric(1, umax)?,
        })
    }
}

impl Dynamics for DoubleIntegrator {
    fn name(&self) -> &'static str {
        "double-integrator"
    }
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        1
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["position", "velocity"]
    }
    fn input_names(&self) -> &'static [&'static str] {
        &["acceleration"]
    }
    fn input_bounds(&self) -> &BoxBounds {
        &self.bounds
    }
    fn rhs<S: Scalar>(&self, _t: S, x: &[S], u: &[S], dx: &mut [S]) {
        dx[0] = x[1];
        dx[1] = u[0];
    }
}
