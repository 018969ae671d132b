use crate::bounds::BoxBounds;
use crate::dynamics::Dynamics;
use crate::error::{ModelError, check_positive};
use crate::scalar::Scalar;

/// The paper's car-like vehicle, state `(x, y, θ)`, inputs speed
/// `v ∈ [0, vmax]` (forward only) and path curvature `c ∈ [-cmax, cmax]`:
/// `ẋ = v cos θ`, `ẏ = v sin θ`, `θ̇ = v c`. Minimum turning radius
/// `Rmin = 1 / cmax`.
///
/// ```
/// use recede_models::CarLike;
/// let car = CarLike::new(2.0, 0.5).unwrap();
/// assert_eq!(car.r_min(), 2.0);
/// assert!(CarLike::new(1.0, 0.0).is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CarLike {
    vmax: f64,
    cmax: f64,
    bounds: BoxBounds,
}

impl CarLike {
    /// A car with speed limit `vmax > 0` and curvature limit `cmax > 0`.
    pub fn new(vmax: f64, cmax: f64) -> Result<Self, ModelError> {
        let vmax = check_positive("vmax", vmax)?;
        let cmax = check_positive("cmax", cmax)?;
        Ok(Self {
            vmax,
            cmax,
            bounds: BoxBounds::new(vec![0.0, -cmax], vec![vmax, cmax])?,
        })
    }

    /// Unit parameters, `vmax = 1`, `cmax = 1` (`Rmin = 1`); the paper
    /// leaves them symbolic.
    pub fn unit() -> Self {
        Self::new(1.0, 1.0).expect("unit parameters are valid constants")
    }

    /// Speed limit.
    pub fn vmax(&self) -> f64 {
        self.vmax
    }

    /// Curvature limit.
    pub fn cmax(&self) -> f64 {
        self.cmax
    }

    /// Minimum turning radius `1 / cmax`.
    pub fn r_min(&self) -> f64 {
        1.0 / self.cmax
    }
}

impl Dynamics for CarLike {
    fn name(&self) -> &'static str {
        "car"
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
        &["v", "c"]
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
        dx[2] = u[0] * u[1];
    }
}
