use crate::bounds::BoxBounds;
use crate::dynamics::Dynamics;
use crate::error::{ModelError, check_positive};
use crate::scalar::Scalar;

/// The paper's differential-drive unicycle, state `(x, y, θ)`, inputs the
/// wheel speeds `(u1, u2) ∈ [-umax, umax]²`:
/// `ẋ = (u1 + u2) cos θ`, `ẏ = (u1 + u2) sin θ`, `θ̇ = u1 − u2`.
///
/// ```
/// use recede_models::{Dynamics, Unicycle};
/// let m = Unicycle::paper();
/// assert_eq!((m.nx(), m.nu(), m.umax()), (3, 2, 1.0));
/// assert!(Unicycle::new(-1.0).is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Unicycle {
    umax: f64,
    bounds: BoxBounds,
}

impl Unicycle {
    /// A unicycle with wheel-speed limit `umax > 0`.
    pub fn new(umax: f64) -> Result<Self, ModelError> {
        let umax = check_positive("umax", umax)?;
        Ok(Self {
            umax,
            bounds: BoxBounds::symmetric(2, umax)?,
        })
    }

    /// The paper's parameters: `umax = 1`.
    pub fn paper() -> Self {
        Self::new(1.0).expect("umax = 1 is a valid constant")
    }

    /// Wheel-speed limit.
    pub fn umax(&self) -> f64 {
        self.umax
    }
}

impl Dynamics for Unicycle {
    fn name(&self) -> &'static str {
        "unicycle"
    }
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["x", "y", "theta"]
    }
    fn input_names(&self) -> &'static [&'static str] {
        &["u1", "u2"]
    }
    fn angle_states(&self) -> &'static [usize] {
        &[2]
    }
    fn input_bounds(&self) -> &BoxBounds {
        &self.bounds
    }
    fn rhs<S: Scalar>(&self, _t: S, x: &[S], u: &[S], dx: &mut [S]) {
        let (s, c) = x[2].sin_cos();
        let v = u[0] + u[1];
        dx[0] = v * c;
        dx[1] = v * s;
        dx[2] = u[0] - u[1];
    }
}
