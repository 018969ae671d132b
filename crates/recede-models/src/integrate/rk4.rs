//! Classical fixed-step Runge–Kutta of order 4, written over [`Scalar`].

use crate::dynamics::Dynamics;
use crate::scalar::Scalar;

/// Scratch length [`rk4_steps`] needs for a state of dimension `nx`.
pub const fn rk4_scratch_len(nx: usize) -> usize {
    5 * nx
}

/// Advances `x` in place by `steps` RK4 steps of length `h` from time `t`
/// under the constant input `u`. `scratch` must hold
/// [`rk4_scratch_len`]`(nx)` entries; nothing is allocated.
///
/// ```
/// use recede_models::{integrate::{rk4_scratch_len, rk4_steps}, CarLike};
/// let car = CarLike::unit();
/// let mut x = [0.0, 0.0, 0.0];
/// let mut scratch = [0.0; rk4_scratch_len(3)];
/// rk4_steps(&car, 0.0, 0.1, 10, &mut x, &[1.0, 0.0], &mut scratch);
/// assert!((x[0] - 1.0).abs() < 1e-12);
/// ```
pub fn rk4_steps<S: Scalar, D: Dynamics>(
    model: &D,
    t: f64,
    h: f64,
    steps: usize,
    x: &mut [S],
    u: &[S],
    scratch: &mut [S],
) {
    rk4_integrate(
        |t, x, dx| model.rhs(S::cst(t), x, u, dx),
        t,
        h,
        steps,
        x,
        scratch,
    );
}

/// RK4 for any right-hand side `rhs(t, x, dx)` (for instance a model
/// augmented with its running cost). Same contract as [`rk4_steps`].
pub fn rk4_integrate<S: Scalar>(
    rhs: impl Fn(f64, &[S], &mut [S]),
    t: f64,
    h: f64,
    steps: usize,
    x: &mut [S],
    scratch: &mut [S],
) {
    let nx = x.len();
    let (k1, rest) = scratch.split_at_mut(nx);
    let (k2, rest) = rest.split_at_mut(nx);
    let (k3, rest) = rest.split_at_mut(nx);
    let (k4, rest) = rest.split_at_mut(nx);
    let tmp = &mut rest[..nx];
    let half = 0.5 * h;
    for step in 0..steps {
        let t0 = t + h * step as f64;
        rhs(t0, x, k1);
        for ((y, &xi), &k) in tmp.iter_mut().zip(x.iter()).zip(k1.iter()) {
            *y = xi + k * half;
        }
        rhs(t0 + half, tmp, k2);
        for ((y, &xi), &k) in tmp.iter_mut().zip(x.iter()).zip(k2.iter()) {
            *y = xi + k * half;
        }
        rhs(t0 + half, tmp, k3);
        for ((y, &xi), &k) in tmp.iter_mut().zip(x.iter()).zip(k3.iter()) {
            *y = xi + k * h;
        }
        rhs(t0 + h, tmp, k4);
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * (h / 6.0);
        }
    }
}
