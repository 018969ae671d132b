//! The shape of a stage — its control, state and next-state sizes — as
//! types, chosen once per stage, so that the stage's whole pass (residuals,
//! factorisation, direction) is compiled for its sizes.
//!
//! The shapes of the vehicles and integrators this workspace models
//! (three states and two controls, two states and one control, four
//! states and two controls; the first stage without states, the terminal
//! one without a successor and with up to two parameters) have constant
//! sizes; every other shape runs the same code with run-time sizes. Each
//! shape listed is one more copy of every pass in the binary (and in its
//! build time), so the list stays short.

use crate::dense::{Dim, Dynamic, Fixed};

/// The sizes of one stage: controls `u`, states `x`, next stage's states
/// `x1`, and `v = u + x`.
pub trait Shape: Copy {
    /// Controls.
    type U: Dim;
    /// States.
    type X: Dim;
    /// The next stage's states.
    type X1: Dim;
    /// Variables, `u + x`.
    type V: Dim;
    /// Controls.
    fn u(self) -> Self::U;
    /// States.
    fn x(self) -> Self::X;
    /// The next stage's states.
    fn x1(self) -> Self::X1;
    /// Variables.
    fn v(self) -> Self::V;
}

/// A shape with constant sizes (`V = U + X`, checked by [`with_shape`]).
#[derive(Debug, Clone, Copy)]
pub struct FixedShape<const U: usize, const X: usize, const X1: usize, const V: usize>;

impl<const U: usize, const X: usize, const X1: usize, const V: usize> Shape
    for FixedShape<U, X, X1, V>
{
    type U = Fixed<U>;
    type X = Fixed<X>;
    type X1 = Fixed<X1>;
    type V = Fixed<V>;
    #[inline(always)]
    fn u(self) -> Fixed<U> {
        Fixed
    }
    #[inline(always)]
    fn x(self) -> Fixed<X> {
        Fixed
    }
    #[inline(always)]
    fn x1(self) -> Fixed<X1> {
        Fixed
    }
    #[inline(always)]
    fn v(self) -> Fixed<V> {
        Fixed
    }
}

/// A shape with run-time sizes.
#[derive(Debug, Clone, Copy)]
pub struct DynamicShape {
    pub u: usize,
    pub x: usize,
    pub x1: usize,
}

impl Shape for DynamicShape {
    type U = Dynamic;
    type X = Dynamic;
    type X1 = Dynamic;
    type V = Dynamic;
    #[inline(always)]
    fn u(self) -> Dynamic {
        Dynamic(self.u)
    }
    #[inline(always)]
    fn x(self) -> Dynamic {
        Dynamic(self.x)
    }
    #[inline(always)]
    fn x1(self) -> Dynamic {
        Dynamic(self.x1)
    }
    #[inline(always)]
    fn v(self) -> Dynamic {
        Dynamic(self.u + self.x)
    }
}

/// `with_shape!(sh = (nu, nx, nx1) => body)` evaluates `body` with `sh`
/// bound to the stage's shape: a [`FixedShape`] when the sizes are among
/// the compiled ones, else a [`DynamicShape`].
macro_rules! with_shape {
    ($sh:ident = ($u:expr, $x:expr, $x1:expr) => $body:expr) => {
        with_shape!(@arms $sh, ($u, $x, $x1), $body, [
            // Interior stages.
            (2, 3, 3, 5), (1, 2, 2, 3), (1, 3, 3, 4), (2, 4, 4, 6),
            // The first stage, x_0 eliminated.
            (2, 0, 3, 2), (1, 0, 2, 1), (1, 0, 3, 1), (2, 0, 4, 2),
            // The terminal stage, with up to two parameters.
            (0, 3, 0, 3), (1, 3, 0, 4), (2, 3, 0, 5),
            (0, 2, 0, 2), (0, 4, 0, 4), (2, 4, 0, 6),
        ])
    };
    (@arms $sh:ident, ($u:expr, $x:expr, $x1:expr), $body:expr,
     [$(($a:literal, $b:literal, $c:literal, $d:literal)),* $(,)?]) => {
        match ($u, $x, $x1) {
            $(
                ($a, $b, $c) => {
                    const _: () = assert!($a + $b == $d);
                    let $sh = $crate::shape::FixedShape::<$a, $b, $c, $d>;
                    $body
                }
            )*
            (u, x, x1) => {
                let $sh = $crate::shape::DynamicShape { u, x, x1 };
                $body
            }
        }
    };
}

pub(crate) use with_shape;
