//! The `Dynamics` trait: `ẋ = f(t, x, u)`, written once over [`Scalar`].

use crate::bounds::BoxBounds;
use crate::error::{ModelError, check_finite, check_vector};
use crate::scalar::Scalar;

/// A continuous-time control system `ẋ = f(t, x, u)`, `u ∈ U` (a box).
///
/// `rhs` is generic over the scalar so that one implementation gives values
/// (`f64`) and exact first and second derivatives (dual numbers, see
/// [`crate::ad`]). `rhs` must not allocate and may assume the slice lengths
/// are `nx`/`nu`; the checked entry point is [`Dynamics::evaluate`].
///
/// ```
/// use recede_models::{Dynamics, Unicycle};
/// let m = Unicycle::new(1.0).unwrap();
/// let mut dx = [0.0; 3];
/// m.evaluate(0.0, &[0.0, 0.0, 0.0], &[1.0, 1.0], &mut dx).unwrap();
/// assert_eq!(dx, [2.0, 0.0, 0.0]);
/// assert!(m.evaluate(0.0, &[f64::NAN, 0.0, 0.0], &[1.0, 1.0], &mut dx).is_err());
/// ```
pub trait Dynamics: Send + Sync {
    /// A short name, e.g. `"unicycle"`.
    fn name(&self) -> &'static str;
    /// State dimension.
    fn nx(&self) -> usize;
    /// Input dimension.
    fn nu(&self) -> usize;
    /// Names of the state components, in order.
    fn state_names(&self) -> &'static [&'static str];
    /// Names of the input components, in order.
    fn input_names(&self) -> &'static [&'static str];
    /// Indices of state components that are angles (compare them modulo 2π).
    fn angle_states(&self) -> &'static [usize] {
        &[]
    }
    /// The input set `U`.
    fn input_bounds(&self) -> &BoxBounds;
    /// Writes `f(t, x, u)` into `dx`. Unchecked hot path.
    fn rhs<S: Scalar>(&self, t: S, x: &[S], u: &[S], dx: &mut [S]);

    /// Checked evaluation: dimensions and finiteness of `t`, `x`, `u` and of
    /// the result. Inputs outside `U` are allowed (solvers may probe there);
    /// use [`BoxBounds::check`] to reject them.
    fn evaluate(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) -> Result<(), ModelError> {
        check_finite("t", &[t])?;
        check_vector("state", x, self.nx())?;
        check_vector("input", u, self.nu())?;
        if dx.len() != self.nx() {
            return Err(ModelError::DimensionMismatch {
                what: "state derivative buffer",
                expected: self.nx(),
                got: dx.len(),
            });
        }
        self.rhs(t, x, u, dx);
        check_finite("model output", dx)
    }
}
