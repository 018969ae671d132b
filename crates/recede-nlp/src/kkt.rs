//! KKT residuals of `min f s.t. gl ≤ g ≤ gu, zl ≤ z ≤ zu` at a primal-dual
//! point, scaled as Ipopt scales them, so that every backend's convergence
//! test means the same thing by the same tolerance.
//!
//! ```
//! use recede_nlp::{examples::Hs071, kkt::KktPoint, Nlp, NlpProblemData};
//! let mut nlp = Hs071::new();
//! let data = NlpProblemData::read(&nlp).unwrap();
//! let z = Hs071::MINIMISER;
//! let (mut grad, mut g, mut jac) = ([0.0; 4], [0.0; 2], [0.0; 8]);
//! nlp.gradient(&z, &mut grad).unwrap();
//! nlp.constraints(&z, &mut g).unwrap();
//! nlp.jacobian_values(&z, &mut jac).unwrap();
//! // Multipliers that make the gradient vanish are the test's business, not
//! // this example's: only feasibility is checked here.
//! let r = KktPoint {
//!     data: &data, z: &z, grad: &grad, g: &g, jac: &jac,
//!     lambda: &[0.0; 2], lower: &[0.0; 4], upper: &[0.0; 4],
//! }
//! .residuals(&mut [0.0; 4]);
//! assert!(r.feasibility < 1e-9);
//! ```

use crate::NlpProblemData;

/// Ipopt's `s_max`: multipliers up to this size leave residuals unscaled.
const S_MAX: f64 = 100.0;

/// The three residuals the convergence test looks at.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Residuals {
    /// `‖∇f + Jᵀλ − μ_L + μ_U‖∞`, scaled.
    pub stationarity: f64,
    /// Largest bound or constraint violation (unscaled).
    pub feasibility: f64,
    /// Largest product of a multiplier and its constraint's slack, scaled;
    /// a multiplier of the wrong sign counts with its size.
    pub complementarity: f64,
}

impl Residuals {
    /// The worst of stationarity and complementarity.
    pub fn dual(&self) -> f64 {
        self.stationarity.max(self.complementarity)
    }
}

/// Everything the residuals are computed from.
pub struct KktPoint<'a> {
    /// Problem data.
    pub data: &'a NlpProblemData,
    /// Primal point.
    pub z: &'a [f64],
    /// `∇f(z)`.
    pub grad: &'a [f64],
    /// `g(z)`.
    pub g: &'a [f64],
    /// Jacobian values at `z`.
    pub jac: &'a [f64],
    /// Constraint multipliers.
    pub lambda: &'a [f64],
    /// Multipliers of `z ≥ zl`.
    pub lower: &'a [f64],
    /// Multipliers of `z ≤ zu`.
    pub upper: &'a [f64],
}

fn slack_product(mult: f64, value: f64, lower: f64, upper: f64) -> f64 {
    if mult > 0.0 {
        if upper.is_finite() {
            mult * (upper - value).abs()
        } else {
            mult
        }
    } else if mult < 0.0 {
        if lower.is_finite() {
            -mult * (value - lower).abs()
        } else {
            -mult
        }
    } else {
        0.0
    }
}

impl KktPoint<'_> {
    /// The residuals; `work` (length `n`) receives the stationarity vector.
    pub fn residuals(&self, work: &mut [f64]) -> Residuals {
        let d = self.data;
        let (n, m) = (d.dims.n, d.dims.m);
        for (w, ((&g, &l), &u)) in work
            .iter_mut()
            .zip(self.grad.iter().zip(self.lower).zip(self.upper))
        {
            *w = g - l + u;
        }
        for ((&r, &c), &v) in d.jac_rows.iter().zip(&d.jac_cols).zip(self.jac) {
            work[c] += self.lambda[r] * v;
        }
        let norm1 = |v: &[f64]| v.iter().map(|a| a.abs()).sum::<f64>();
        let bound_sum = norm1(self.lower) + norm1(self.upper);
        let all = n * 2 + m;
        let s_d = if all == 0 {
            1.0
        } else {
            ((norm1(self.lambda) + bound_sum) / all as f64).max(S_MAX) / S_MAX
        };
        let s_c = if n == 0 {
            1.0
        } else {
            (bound_sum / (2 * n) as f64).max(S_MAX) / S_MAX
        };
        let stationarity = work.iter().fold(0.0_f64, |a, w| a.max(w.abs())) / s_d;

        let mut comp = 0.0_f64;
        for i in 0..m {
            if d.gl[i] != d.gu[i] {
                comp = comp.max(slack_product(self.lambda[i], self.g[i], d.gl[i], d.gu[i]));
            }
        }
        for j in 0..n {
            if d.zl[j] != d.zu[j] {
                // lower[j] ≥ 0 is the multiplier of z ≥ zl: the sign convention
                // of slack_product wants it negative.
                comp = comp.max(slack_product(-self.lower[j], self.z[j], d.zl[j], d.zu[j]));
                comp = comp.max(slack_product(self.upper[j], self.z[j], d.zl[j], d.zu[j]));
            }
        }
        Residuals {
            stationarity,
            feasibility: d.max_violation(self.z, self.g),
            complementarity: comp / s_c,
        }
    }
}

/// `Σ_i max(gl_i − g_i, g_i − gu_i, 0)`: the l1 constraint violation.
pub fn l1_violation(data: &NlpProblemData, g: &[f64]) -> f64 {
    g.iter()
        .zip(data.gl.iter().zip(&data.gu))
        .map(|(&v, (&l, &u))| (l - v).max(v - u).max(0.0))
        .sum()
}
