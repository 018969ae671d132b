//! A set of Hock–Schittkowski test problems with known optima, their
//! derivatives exact by hyper-dual numbers.
//!
//! Each problem is one function computing `[f, g_1, …, g_m]` over
//! [`HyperDual64`]; the gradient and Jacobian come from one forward sweep
//! per variable, the Hessian of the Lagrangian from one sweep per pair.
//! Dense structure; at most [`MAX_VARIABLES`] variables and
//! [`MAX_CONSTRAINTS`] constraints, so evaluations need no allocation.

use num_dual::{DualNum, HyperDual64};

use crate::error::EvalError;
use crate::problem::{Nlp, NlpDims};

/// Largest number of variables of a problem in the set.
pub const MAX_VARIABLES: usize = 4;
/// Largest number of constraints of a problem in the set.
pub const MAX_CONSTRAINTS: usize = 5;

type H = HyperDual64;
/// `x ↦ [f(x), g(x)]`.
type Functions = fn(&[H], &mut [H]);

/// One problem of the set.
#[derive(Debug, Clone)]
pub struct HsProblem {
    /// `"hs006"`, ….
    pub name: &'static str,
    functions: Functions,
    n: usize,
    m: usize,
    zl: [f64; MAX_VARIABLES],
    zu: [f64; MAX_VARIABLES],
    gl: [f64; MAX_CONSTRAINTS],
    gu: [f64; MAX_CONSTRAINTS],
    x0: [f64; MAX_VARIABLES],
    /// The known optimal value.
    pub optimal_value: f64,
    /// The known (global) minimiser, first `n` entries.
    pub minimiser: [f64; MAX_VARIABLES],
    /// A second, local minimiser and its value, where the standard start
    /// leads some methods to it.
    pub local_minimum: Option<(f64, [f64; MAX_VARIABLES])>,
}

const FREE: f64 = f64::INFINITY;

fn c(v: f64) -> H {
    H::from(v)
}

fn hs006(x: &[H], out: &mut [H]) {
    out[0] = (c(1.0) - x[0]) * (c(1.0) - x[0]);
    out[1] = (x[1] - x[0] * x[0]) * 10.0;
}

fn hs007(x: &[H], out: &mut [H]) {
    let a = c(1.0) + x[0] * x[0];
    out[0] = a.ln() - x[1];
    out[1] = a * a + x[1] * x[1] - 4.0;
}

fn hs010(x: &[H], out: &mut [H]) {
    out[0] = x[0] - x[1];
    out[1] = x[0] * x[0] * -3.0 + x[0] * x[1] * 2.0 - x[1] * x[1] + 1.0;
}

fn hs014(x: &[H], out: &mut [H]) {
    out[0] = (x[0] - 2.0) * (x[0] - 2.0) + (x[1] - 1.0) * (x[1] - 1.0);
    out[1] = x[0] - x[1] * 2.0 + 1.0;
    out[2] = c(1.0) - x[0] * x[0] * 0.25 - x[1] * x[1];
}

fn hs035(x: &[H], out: &mut [H]) {
    let (a, b, d) = (x[0], x[1], x[2]);
    out[0] = c(9.0) - a * 8.0 - b * 6.0 - d * 4.0
        + a * a * 2.0
        + b * b * 2.0
        + d * d
        + a * b * 2.0
        + a * d * 2.0;
    out[1] = c(3.0) - a - b - d * 2.0;
}

fn hs039(x: &[H], out: &mut [H]) {
    out[0] = -x[0];
    out[1] = x[1] - x[0] * x[0] * x[0] - x[2] * x[2];
    out[2] = x[0] * x[0] - x[1] - x[3] * x[3];
}

fn hs040(x: &[H], out: &mut [H]) {
    out[0] = -(x[0] * x[1] * x[2] * x[3]);
    out[1] = x[0] * x[0] * x[0] + x[1] * x[1] - 1.0;
    out[2] = x[0] * x[0] * x[3] - x[2];
    out[3] = x[3] * x[3] - x[1];
}

fn hs043(x: &[H], out: &mut [H]) {
    let (a, b, d, e) = (x[0], x[1], x[2], x[3]);
    out[0] = a * a + b * b + d * d * 2.0 + e * e - a * 5.0 - b * 5.0 - d * 21.0 + e * 7.0;
    out[1] = c(8.0) - a * a - b * b - d * d - e * e - a + b - d + e;
    out[2] = c(10.0) - a * a - b * b * 2.0 - d * d - e * e * 2.0 + a + e;
    out[3] = c(5.0) - a * a * 2.0 - b * b - d * d - a * 2.0 + b + e;
}

fn hs076(x: &[H], out: &mut [H]) {
    let (a, b, d, e) = (x[0], x[1], x[2], x[3]);
    out[0] = a * a + b * b * 0.5 + d * d + e * e * 0.5 - a * d + d * e - a - b * 3.0 + d - e;
    out[1] = c(5.0) - a - b * 2.0 - d - e;
    out[2] = c(4.0) - a * 3.0 - b - d * 2.0 + e;
    out[3] = b + d * 4.0 - 1.5;
}

fn rosenbrock(x: &[H]) -> H {
    let (a, b) = (x[1] - x[0] * x[0], c(1.0) - x[0]);
    a * a * 100.0 + b * b
}

fn hs001(x: &[H], out: &mut [H]) {
    out[0] = rosenbrock(x);
}

fn hs004(x: &[H], out: &mut [H]) {
    let a = x[0] + 1.0;
    out[0] = a * a * a / 3.0 + x[1];
}

fn hs005(x: &[H], out: &mut [H]) {
    let d = x[0] - x[1];
    out[0] = (x[0] + x[1]).sin() + d * d - x[0] * 1.5 + x[1] * 2.5 + 1.0;
}

fn hs012(x: &[H], out: &mut [H]) {
    let (a, b) = (x[0], x[1]);
    out[0] = a * a * 0.5 + b * b - a * b - a * 7.0 - b * 7.0;
    out[1] = c(25.0) - a * a * 4.0 - b * b;
}

fn hs016(x: &[H], out: &mut [H]) {
    out[0] = rosenbrock(x);
    out[1] = x[0] + x[1] * x[1];
    out[2] = x[0] * x[0] + x[1];
}

fn hs018(x: &[H], out: &mut [H]) {
    let (a, b) = (x[0], x[1]);
    out[0] = a * a * 0.01 + b * b;
    out[1] = a * b - 25.0;
    out[2] = a * a + b * b - 25.0;
}

fn hs021(x: &[H], out: &mut [H]) {
    let (a, b) = (x[0], x[1]);
    out[0] = a * a * 0.01 + b * b - 100.0;
    out[1] = a * 10.0 - b - 10.0;
}

fn hs023(x: &[H], out: &mut [H]) {
    let (a, b) = (x[0], x[1]);
    out[0] = a * a + b * b;
    out[1] = a + b - 1.0;
    out[2] = a * a + b * b - 1.0;
    out[3] = a * a * 9.0 + b * b - 9.0;
    out[4] = a * a - b;
    out[5] = b * b - a;
}

fn hs028(x: &[H], out: &mut [H]) {
    let (p, q) = (x[0] + x[1], x[1] + x[2]);
    out[0] = p * p + q * q;
    out[1] = x[0] + x[1] * 2.0 + x[2] * 3.0 - 1.0;
}

fn hs038(x: &[H], out: &mut [H]) {
    let (a, b, d, e) = (x[0], x[1], x[2], x[3]);
    let (r1, r2) = (b - a * a, e - d * d);
    let (s1, s2, s3) = (c(1.0) - a, c(1.0) - d, (b - 1.0, e - 1.0));
    out[0] = r1 * r1 * 100.0
        + s1 * s1
        + r2 * r2 * 90.0
        + s2 * s2
        + (s3.0 * s3.0 + s3.1 * s3.1) * 10.1
        + s3.0 * s3.1 * 19.8;
}

fn hs042(x: &[H], out: &mut [H]) {
    let sq = |v: H, t: f64| (v - t) * (v - t);
    out[0] = sq(x[0], 1.0) + sq(x[1], 2.0) + sq(x[2], 3.0) + sq(x[3], 4.0);
    out[1] = x[0] - 2.0;
    out[2] = x[2] * x[2] + x[3] * x[3] - 2.0;
}

fn hs065(x: &[H], out: &mut [H]) {
    let (a, b, d) = (x[0], x[1], x[2]);
    let (p, q, r) = (a - b, a + b - 10.0, d - 5.0);
    out[0] = p * p + q * q / 9.0 + r * r;
    out[1] = c(48.0) - a * a - b * b - d * d;
}

fn hs066(x: &[H], out: &mut [H]) {
    out[0] = x[2] * 0.2 - x[0] * 0.8;
    out[1] = x[1] - x[0].exp();
    out[2] = x[2] - x[1].exp();
}

fn pad<const K: usize>(v: &[f64], fill: f64) -> [f64; K] {
    let mut a = [fill; K];
    a[..v.len()].copy_from_slice(v);
    a
}

#[allow(clippy::too_many_arguments)]
fn problem(
    name: &'static str,
    functions: Functions,
    bounds: (&[f64], &[f64]),
    constraint_bounds: (&[f64], &[f64]),
    x0: &[f64],
    optimal_value: f64,
    minimiser: &[f64],
) -> HsProblem {
    HsProblem {
        name,
        functions,
        n: x0.len(),
        m: constraint_bounds.0.len(),
        zl: pad(bounds.0, -FREE),
        zu: pad(bounds.1, FREE),
        gl: pad(constraint_bounds.0, 0.0),
        gu: pad(constraint_bounds.1, 0.0),
        x0: pad(x0, 0.0),
        optimal_value,
        minimiser: pad(minimiser, 0.0),
        local_minimum: None,
    }
}

/// Nine problems of Hock & Schittkowski (1981) from their standard starts:
/// 6, 7, 10, 14, 35, 39, 40, 43 (Rosen–Suzuki) and 76. Equalities and
/// inequalities, bounds, and Lagrangian Hessians that are indefinite (7,
/// 10, 39, 40) or singular (6, 10) along the way. (HS071 is
/// [`super::Hs071`]; [`more_hock_schittkowski`] has thirteen more.)
pub fn hock_schittkowski() -> Vec<HsProblem> {
    let free2 = (&[-FREE; 2][..], &[FREE; 2][..]);
    let free4 = (&[-FREE; 4][..], &[FREE; 4][..]);
    let s7 = 3f64.sqrt();
    let s = 7f64.sqrt();
    vec![
        problem(
            "hs006",
            hs006,
            free2,
            (&[0.0], &[0.0]),
            &[-1.2, 1.0],
            0.0,
            &[1.0, 1.0],
        ),
        problem(
            "hs007",
            hs007,
            free2,
            (&[0.0], &[0.0]),
            &[2.0, 2.0],
            -s7,
            &[0.0, s7],
        ),
        problem(
            "hs010",
            hs010,
            free2,
            (&[0.0], &[FREE]),
            &[-10.0, 10.0],
            -1.0,
            &[0.0, 1.0],
        ),
        problem(
            "hs014",
            hs014,
            free2,
            (&[0.0, 0.0], &[0.0, FREE]),
            &[2.0, 2.0],
            9.0 - 2.875 * s,
            &[0.5 * (s - 1.0), 0.25 * (s + 1.0)],
        ),
        problem(
            "hs035",
            hs035,
            (&[0.0; 3], &[FREE; 3]),
            (&[0.0], &[FREE]),
            &[0.5; 3],
            1.0 / 9.0,
            &[4.0 / 3.0, 7.0 / 9.0, 4.0 / 9.0],
        ),
        problem(
            "hs039",
            hs039,
            free4,
            (&[0.0; 2], &[0.0; 2]),
            &[2.0; 4],
            -1.0,
            &[1.0, 1.0, 0.0, 0.0],
        ),
        problem(
            "hs040",
            hs040,
            free4,
            (&[0.0; 3], &[0.0; 3]),
            &[0.8; 4],
            -0.25,
            &[
                2f64.powf(-1.0 / 3.0),
                2f64.powf(-0.5),
                2f64.powf(-11.0 / 12.0),
                2f64.powf(-0.25),
            ],
        ),
        problem(
            "hs043",
            hs043,
            free4,
            (&[0.0; 3], &[FREE; 3]),
            &[0.0; 4],
            -44.0,
            &[0.0, 1.0, 2.0, -1.0],
        ),
        problem(
            "hs076",
            hs076,
            (&[0.0; 4], &[FREE; 4]),
            (&[0.0; 3], &[FREE; 3]),
            &[0.5; 4],
            -103.0 / 22.0,
            &[3.0 / 11.0, 23.0 / 11.0, 0.0, 6.0 / 11.0],
        ),
    ]
}

/// Thirteen more problems of Hock & Schittkowski (1981) from their standard
/// starts: 1, 4, 5, 12, 16, 18, 21, 23, 28, 38 (Colville), 42, 65 and 66.
/// Unconstrained (1, 38), bound-constrained (4, 5), equalities and
/// inequalities, starts outside the bounds (16, 21, 65), an exponential
/// chain (66). HS016's start projected onto its bounds, `(−0.5, 1)`, lies
/// in the basin of a second minimiser, `(−0.5, 1/√2)` with `f = 2.25 +
/// 100 (1/√2 − 1/4)²` (the bound on `x₁` and `x₁ + x₂² ≥ 0` active, both
/// multipliers positive): [`HsProblem::local_minimum`].
pub fn more_hock_schittkowski() -> Vec<HsProblem> {
    let free2 = (&[-FREE; 2][..], &[FREE; 2][..]);
    let free4 = (&[-FREE; 4][..], &[FREE; 4][..]);
    let none = (&[][..], &[][..]);
    let pi3 = std::f64::consts::FRAC_PI_3;
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let mut set = vec![
        problem(
            "hs001",
            hs001,
            (&[-FREE, -1.5], &[FREE; 2]),
            none,
            &[-2.0, 1.0],
            0.0,
            &[1.0, 1.0],
        ),
        problem(
            "hs004",
            hs004,
            (&[1.0, 0.0], &[FREE; 2]),
            none,
            &[1.125, 0.125],
            8.0 / 3.0,
            &[1.0, 0.0],
        ),
        problem(
            "hs005",
            hs005,
            (&[-1.5, -3.0], &[4.0, 3.0]),
            none,
            &[0.0, 0.0],
            -(3f64.sqrt()) / 2.0 - pi3,
            &[0.5 - pi3, -0.5 - pi3],
        ),
        problem(
            "hs012",
            hs012,
            free2,
            (&[0.0], &[FREE]),
            &[0.0, 0.0],
            -30.0,
            &[2.0, 3.0],
        ),
        problem(
            "hs016",
            hs016,
            (&[-0.5, -FREE], &[0.5, 1.0]),
            (&[0.0; 2], &[FREE; 2]),
            &[-2.0, 1.0],
            0.25,
            &[0.5, 0.25],
        ),
        problem(
            "hs018",
            hs018,
            (&[2.0, 0.0], &[50.0, 50.0]),
            (&[0.0; 2], &[FREE; 2]),
            &[2.0, 2.0],
            5.0,
            &[250f64.sqrt(), 2.5f64.sqrt()],
        ),
        problem(
            "hs021",
            hs021,
            (&[2.0, -50.0], &[50.0, 50.0]),
            (&[0.0], &[FREE]),
            &[-1.0, -1.0],
            -99.96,
            &[2.0, 0.0],
        ),
        problem(
            "hs023",
            hs023,
            (&[-50.0; 2], &[50.0; 2]),
            (&[0.0; 5], &[FREE; 5]),
            &[3.0, 1.0],
            2.0,
            &[1.0, 1.0],
        ),
        problem(
            "hs028",
            hs028,
            (&[-FREE; 3], &[FREE; 3]),
            (&[0.0], &[0.0]),
            &[-4.0, 1.0, 1.0],
            0.0,
            &[0.5, -0.5, 0.5],
        ),
        problem(
            "hs038",
            hs038,
            (&[-10.0; 4], &[10.0; 4]),
            none,
            &[-3.0, -1.0, -3.0, -1.0],
            0.0,
            &[1.0; 4],
        ),
        problem(
            "hs042",
            hs042,
            free4,
            (&[0.0; 2], &[0.0; 2]),
            &[1.0; 4],
            28.0 - 10.0 * 2f64.sqrt(),
            &[2.0, 2.0, 0.6 * 2f64.sqrt(), 0.8 * 2f64.sqrt()],
        ),
        problem(
            "hs065",
            hs065,
            (&[-4.5, -4.5, -5.0], &[4.5, 4.5, 5.0]),
            (&[0.0], &[FREE]),
            &[-5.0, 5.0, 0.0],
            0.953_528_856_804_783,
            &[
                3.650_461_725_213_036,
                3.650_461_725_213_036,
                4.620_417_555_320_008,
            ],
        ),
        problem(
            "hs066",
            hs066,
            (&[0.0; 3], &[100.0, 100.0, 10.0]),
            (&[0.0; 2], &[FREE; 2]),
            &[0.0, 1.05, 2.9],
            0.518_163_274_181_541,
            &[
                0.184_126_487_922_847_64,
                1.202_167_873_197_043,
                3.327_322_322_599_095_5,
            ],
        ),
    ];
    for p in &mut set {
        if p.name == "hs016" {
            let d = r - 0.25;
            p.local_minimum = Some((2.25 + 100.0 * d * d, pad(&[-0.5, r], 0.0)));
        }
    }
    set
}

impl HsProblem {
    /// Evaluates `[f, g]` with the seeds already in `x`.
    fn sweep(&self, x: &[H; MAX_VARIABLES], out: &mut [H; MAX_CONSTRAINTS + 1]) {
        (self.functions)(&x[..self.n], &mut out[..=self.m]);
    }

    fn point(&self, z: &[f64]) -> [H; MAX_VARIABLES] {
        let mut x = [H::from(0.0); MAX_VARIABLES];
        for (xi, &zi) in x.iter_mut().zip(z) {
            *xi = H::from(zi);
        }
        x
    }

    /// Values of `[f, g]`.
    fn values(&self, z: &[f64]) -> [f64; MAX_CONSTRAINTS + 1] {
        let mut out = [H::from(0.0); MAX_CONSTRAINTS + 1];
        self.sweep(&self.point(z), &mut out);
        out.map(|o| o.re)
    }

    /// Column `j` of the derivative of `[f, g]`.
    fn column(&self, z: &[f64], j: usize) -> [f64; MAX_CONSTRAINTS + 1] {
        let mut x = self.point(z);
        x[j].eps1 = 1.0;
        let mut out = [H::from(0.0); MAX_CONSTRAINTS + 1];
        self.sweep(&x, &mut out);
        out.map(|o| o.eps1)
    }
}

fn finite(what: &'static str, v: &[f64]) -> Result<(), EvalError> {
    EvalError::check(what, v)
}

impl Nlp for HsProblem {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: self.n,
            m: self.m,
            nnz_jacobian: self.n * self.m,
            nnz_hessian: self.n * (self.n + 1) / 2,
        }
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.zl[..self.n]);
        upper.copy_from_slice(&self.zu[..self.n]);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.gl[..self.m]);
        upper.copy_from_slice(&self.gu[..self.m]);
    }
    fn initial_point(&self, z: &mut [f64]) {
        z.copy_from_slice(&self.x0[..self.n]);
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        for (k, (r, c)) in rows.iter_mut().zip(cols.iter_mut()).enumerate() {
            *r = k / self.n;
            *c = k % self.n;
        }
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        let mut k = 0;
        for i in 0..self.n {
            for j in 0..=i {
                rows[k] = i;
                cols[k] = j;
                k += 1;
            }
        }
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        EvalError::check_len("z", z.len(), self.n)?;
        let f = self.values(z)[0];
        finite("objective", &[f]).map(|()| f)
    }
    fn gradient(&mut self, z: &[f64], grad: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.n)?;
        EvalError::check_len("gradient", grad.len(), self.n)?;
        for (j, gj) in grad.iter_mut().enumerate() {
            *gj = self.column(z, j)[0];
        }
        finite("gradient", grad)
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.n)?;
        EvalError::check_len("constraints", g.len(), self.m)?;
        g.copy_from_slice(&self.values(z)[1..=self.m]);
        finite("constraints", g)
    }
    fn jacobian_values(&mut self, z: &[f64], values: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.n)?;
        EvalError::check_len("jacobian", values.len(), self.n * self.m)?;
        for j in 0..self.n {
            let col = self.column(z, j);
            for i in 0..self.m {
                values[i * self.n + j] = col[i + 1];
            }
        }
        finite("jacobian", values)
    }
    fn hessian_values(
        &mut self,
        z: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.n)?;
        EvalError::check_len("lambda", lambda.len(), self.m)?;
        EvalError::check_len("hessian", values.len(), self.n * (self.n + 1) / 2)?;
        let mut k = 0;
        for i in 0..self.n {
            for j in 0..=i {
                let mut x = self.point(z);
                x[i].eps1 = 1.0;
                x[j].eps2 = 1.0;
                let mut out = [H::from(0.0); MAX_CONSTRAINTS + 1];
                self.sweep(&x, &mut out);
                values[k] = sigma * out[0].eps1eps2
                    + lambda
                        .iter()
                        .zip(&out[1..])
                        .map(|(l, o)| l * o.eps1eps2)
                        .sum::<f64>();
                k += 1;
            }
        }
        finite("hessian", values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CheckOptions, check_derivatives};

    #[test]
    fn derivatives_match_finite_differences_and_optima_are_feasible() {
        for mut p in hock_schittkowski()
            .into_iter()
            .chain(more_hock_schittkowski())
        {
            let d = p.dims();
            let z: Vec<f64> = (0..d.n).map(|j| 0.3 + 0.17 * j as f64).collect();
            let lambda: Vec<f64> = (0..d.m).map(|i| 0.5 - 0.4 * i as f64).collect();
            let report = check_derivatives(&mut p, &z, &lambda, &CheckOptions::default()).unwrap();
            assert!(report.passed(), "{}: {report}", p.name);
            // The stated optimum is feasible and has the stated value.
            let x = p.minimiser;
            let f = p.objective(&x[..d.n]).unwrap();
            assert!((f - p.optimal_value).abs() < 1e-12, "{}: f = {f}", p.name);
            if let Some((value, point)) = p.local_minimum {
                let f = p.objective(&point[..d.n]).unwrap();
                assert!((f - value).abs() < 1e-12, "{}: local f = {f}", p.name);
            }
            let mut g = vec![0.0; d.m];
            p.constraints(&x[..d.n], &mut g).unwrap();
            for (i, gi) in g.iter().enumerate() {
                assert!(
                    *gi >= p.gl[i] - 1e-12 && *gi <= p.gu[i] + 1e-12,
                    "{}: g[{i}] = {gi}",
                    p.name
                );
            }
        }
    }
}
