use crate::bounds::BoxBounds;
use crate::dynamics::Dynamics;
use crate::error::{ModelError, check_positive};
use crate::scalar::Scalar;

/// Kinematic bicycle about the rear axle with a steering-angle input:
/// `ẋ = v cos θ`, `ẏ = v sin θ`, `θ̇ = v tan(δ) / wheelbase`, with
/// `v ∈ [-vmax_reverse, vmax]` and `δ ∈ [-δmax, δmax]`, `δmax < π/2`.
/// Unlike [`crate::CarLike`] it may reverse (set `vmax_reverse = 0` to forbid).
///
/// ```
/// use recede_models::KinematicBicycle;
/// let b = KinematicBicycle::new(2.5, 5.0, 1.0, 0.6).unwrap();
/// assert!((b.r_min() - 2.5 / 0.6f64.tan()).abs() < 1e-12);
/// assert!(KinematicBicycle::new(2.5, 5.0, 1.0, 1.6).is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicBicycle {
    wheelbase: f64,
    max_steer: f64,
    bounds: BoxBounds,
}

impl KinematicBicycle {
    /// A bicycle with `wheelbase > 0`, forward speed limit `vmax > 0`, reverse
    /// speed limit `vmax_reverse >= 0` and steering limit `0 < max_steer < π/2`.
    pub fn new(
        wheelbase: f64,
        vmax: f64,
        vmax_reverse: f64,
        max_steer: f64,
    ) -> Result<Self, ModelError> {
        let wheelbase = check_positive("wheelbase", wheelbase)?;
        let vmax = check_positive("vmax", vmax)?;
        if !(vmax_reverse.is_finite() && vmax_reverse >= 0.0) {
            return Err(ModelError::InvalidParameter {
                name: "vmax_reverse",
                value: vmax_reverse,
                reason: "must be finite and >= 0",
            });
        }
        if !(max_steer.is_finite() && max_steer > 0.0 && max_steer < std::f64::consts::FRAC_PI_2) {
            return Err(ModelError::InvalidParameter {
                name: "max_steer",
                value: max_steer,
                reason: "must lie in (0, pi/2)",
            });
        }
        Ok(Self {
            wheelbase,
            max_steer,
            bounds: BoxBounds::new(vec![-vmax_reverse, -max_steer], vec![vmax, max_steer])?,
        })
    }

    /// Distance between the axles.
    pub fn wheelbase(&self) -> f64 {
        self.wheelbase
    }

    /// Minimum turning radius of the rear axle, `wheelbase / tan(δmax)`.
    pub fn r_min(&self) -> f64 {
        self.wheelbase / self.max_steer.tan()
    }
}

impl Dynamics for KinematicBicycle {
    fn name(&self) -> &'static str {
        "bicycle"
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
        &["v", "steer"]
    }
    fn angle_states(&self) -> &'static [usize] {
        &[2]
    }
    fn input_bounds(&self) -> &BoxBounds {
        &self.bounds
    }
    fn rhs<S: Scalar>(&self, _t: S, x: &[S], u: &[S], dx: &mut [S]) {
        let (s, c) = x[2].sin_cos();
        dx[0] = u[0] * c;
        dx[1] = u[0] * s;
        dx[2] = u[0] * u[1].tan() / self.wheelbase;
    }
}
