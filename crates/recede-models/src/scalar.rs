//! The scalar type every model, cost and constraint is written over.
//!
//! Code written once over [`Scalar`] runs on `f64` for values, on
//! [`Dual64`] for exact first derivatives and on [`HyperDual64`] for exact
//! second derivatives (forward-mode automatic differentiation, `num-dual`).

pub use num_dual::{Dual64, DualNum, DualNumCopy, HyperDual64};

/// A real number or a forward-mode dual number over `f64`.
///
/// Blanket-implemented for every `num-dual` type whose primitive is `f64`.
pub trait Scalar: DualNumCopy + DualNum<Primitive = f64> + PartialOrd<f64> {
    /// The real (value) part.
    fn value(&self) -> f64 {
        self.re()
    }
    /// A constant (all derivative parts zero).
    fn cst(v: f64) -> Self {
        Self::from(v)
    }
}

impl<T> Scalar for T where T: DualNumCopy + DualNum<Primitive = f64> + PartialOrd<f64> {}

/// `atan2(y, x)` with derivatives that stay finite wherever `(x, y) != 0`.
///
/// `num-dual`'s own `atan2` differentiates `atan(y / x)`, which is infinite on
/// `x = 0` (for instance a vehicle exactly above the origin). This uses the
/// exact local identity `atan2(y, x) = θ0 + atan((x0 y − y0 x) / (x0 x + y0 y))`
/// around the real point `(x0, y0)`, correct to every derivative order.
pub fn atan2<S: Scalar>(y: S, x: S) -> S {
    let (y0, x0) = (y.value(), x.value());
    let theta0 = y0.atan2(x0);
    if S::NDERIV == 0 {
        return S::cst(theta0);
    }
    let num = y * x0 - x * y0;
    let den = x * x0 + y * y0;
    S::cst(theta0) + (num / den).atan()
}

/// Wraps an angle to `(-π, π]`: the value is [`wrap`] of the real part
/// (a shift by the nearest multiple of 2π, none inside the interval), the
/// derivatives are `a`'s own (derivative 1 and curvature 0 almost
/// everywhere). No trigonometry: `atan2(sin a, cos a)`, the same angle
/// to a few ulps, costs a `sin_cos` and an `atan2` per evaluation, 17 %
/// of the unicycle's single-shooting gradient and 24 % of the car's.
pub fn wrap_angle<S: Scalar>(a: S) -> S {
    let a0 = a.value();
    // cst(w) + (a − cst(a0)): real part w + 0 = w exactly, dual parts a's.
    S::cst(wrap(a0)) + (a - S::cst(a0))
}

/// Wraps an `f64` angle to `(-π, π]`: unchanged when it is there already,
/// else shifted by the nearest multiple of 2π.
pub fn wrap(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let r = a - TAU * (a / TAU).round();
    if r <= -PI {
        r + TAU
    } else if r > PI {
        r - TAU
    } else {
        r
    }
}

/// `sqrt(a² + ε²) − ε`: a smooth absolute value (exact when `eps == 0`).
pub fn smooth_abs<S: Scalar>(a: S, eps: f64) -> S {
    if eps == 0.0 {
        a.abs()
    } else {
        (a * a + eps * eps).sqrt() - eps
    }
}

/// `sqrt(x² + y² + ε²) − ε`: a smooth Euclidean norm of a planar vector.
pub fn smooth_norm2<S: Scalar>(x: S, y: S, eps: f64) -> S {
    let r2 = x * x + y * y;
    if eps == 0.0 {
        r2.sqrt()
    } else {
        (r2 + eps * eps).sqrt() - eps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_derivative_is_finite_on_the_y_axis() {
        // d/dx atan2(y, x) = -y / (x² + y²); at (0, 2): -1/2.
        let x = Dual64::new(0.0, 1.0);
        let y = Dual64::cst(2.0);
        let a = atan2(y, x);
        assert!((a.re - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((a.eps + 0.5).abs() < 1e-15, "got {}", a.eps);
    }

    #[test]
    fn atan2_second_derivative_matches_closed_form() {
        // ∂²/∂x∂y atan2(y, x) = (y² − x²) / (x² + y²)².
        let (x0, y0) = (-0.7, 1.3);
        let x = HyperDual64::new(x0, 1.0, 0.0, 0.0);
        let y = HyperDual64::new(y0, 0.0, 1.0, 0.0);
        let a = atan2(y, x);
        let r2: f64 = x0 * x0 + y0 * y0;
        assert!((a.eps1eps2 - (y0 * y0 - x0 * x0) / (r2 * r2)).abs() < 1e-14);
        assert!((a.re - y0.atan2(x0)).abs() < 1e-15);
    }

    /// The wrap through the duals' own trigonometry, for comparison.
    fn wrap_by_dual_trigonometry<S: Scalar>(a: S) -> S {
        let (s, c) = a.sin_cos();
        atan2(s, c)
    }

    #[test]
    fn wrap_angle_has_the_shifted_value_and_the_shift_derivatives() {
        for i in -700..=700 {
            let a0 = 0.01 * f64::from(i) + 1e-3;
            let w = wrap_angle(Dual64::new(a0, 2.5));
            // The value the shift's, in (−π, π], and atan2(sin, cos)'s to
            // a few ulps.
            assert_eq!(w.re, wrap(a0), "{a0}");
            assert!(w.re > -std::f64::consts::PI && w.re <= std::f64::consts::PI);
            assert!(
                (w.re - a0.sin().atan2(a0.cos())).abs() <= 4.0 * f64::EPSILON * a0.abs().max(1.0),
                "{a0}"
            );
            // The derivative carried through unchanged; the dual
            // trigonometry gives the same to rounding.
            assert_eq!(w.eps, 2.5);
            let t = wrap_by_dual_trigonometry(Dual64::new(a0, 2.5));
            assert!(
                (t.re - w.re).abs() <= 4.0 * f64::EPSILON * a0.abs().max(1.0),
                "{a0}"
            );
            assert!((t.eps - w.eps).abs() < 1e-14, "{a0}: {}", t.eps);
            // No curvature: the second derivative of a shift is 0.
            let h = wrap_angle(HyperDual64::new(a0, 1.0, 1.0, 0.0));
            assert_eq!((h.eps1, h.eps2, h.eps1eps2), (1.0, 1.0, 0.0));
            let th = wrap_by_dual_trigonometry(HyperDual64::new(a0, 1.0, 1.0, 0.0));
            assert!(th.eps1eps2.abs() < 1e-14, "{a0}: {}", th.eps1eps2);
        }
        // Plain f64: only the value.
        assert_eq!(wrap_angle(4.0_f64), wrap(4.0));
    }

    #[test]
    fn wrap_maps_into_half_open_interval() {
        for k in -5..=5 {
            let a = 0.3 + 2.0 * std::f64::consts::PI * f64::from(k);
            assert!((wrap(a) - 0.3).abs() < 1e-12);
        }
        assert!((wrap(std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-15);
        assert_eq!(wrap(-std::f64::consts::PI), std::f64::consts::PI);
        for i in -5000..=5000 {
            let a = 0.01 * f64::from(i) + 1e-3;
            let w = wrap(a);
            assert!(
                w > -std::f64::consts::PI && w <= std::f64::consts::PI,
                "{a} -> {w}"
            );
            assert!((w - a.sin().atan2(a.cos())).abs() < 1e-12, "{a} -> {w}");
        }
        assert!(wrap(f64::NAN).is_nan() && wrap(f64::INFINITY).is_nan());
    }
}
