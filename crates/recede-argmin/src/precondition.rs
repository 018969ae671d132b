//! The L-BFGS initial matrix with the penalty's known curvature: on the
//! rows the merit function penalises, `Φ` has the curvature `ρ J_Aᵀ J_A`
//! (exactly, up to `λ̂ ∇²g`), which L-BFGS would otherwise have to learn
//! from its pairs. The initial matrix is `H₀ = (a I + U ᵀU)⁻¹` on the free
//! variables, `U = √ρ J_A` (a few rows), applied by the Woodbury identity
//! `H₀ q = (q − Uᵀ (a I + U Uᵀ)⁻¹ U q) / a`; `a` is the curvature of what
//! is left, `yᵀỹ / sᵀỹ`-like from the newest pair with the penalty's part
//! `ρ J_Aᵀ J_A s` taken out of `y`.

use crate::dot::dot;

/// Penalised rows beyond this many: no preconditioning (the Woodbury
/// system is dense in them).
pub(crate) const MAX_ROWS: usize = 8;

/// `H₀` for the current point and free set.
pub(crate) struct Preconditioner {
    n: usize,
    rows: usize,
    /// `U`, row-major `rows × n`, zero on fixed variables.
    u: Vec<f64>,
    /// Cholesky factor (lower, row-major) of `a I + U Uᵀ`.
    chol: Vec<f64>,
    a: f64,
    t: Vec<f64>,
}

impl Preconditioner {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            n,
            rows: 0,
            u: vec![0.0; MAX_ROWS * n],
            chol: vec![0.0; MAX_ROWS * MAX_ROWS],
            a: 1.0,
            t: vec![0.0; MAX_ROWS],
        }
    }

    /// Rows in `H₀` (zero when the last [`Self::build`] declined).
    pub(crate) fn rows(&self) -> usize {
        self.rows
    }

    /// Builds `H₀` from the penalised rows' Jacobian (`jac_row(r, out)`
    /// fills row `r` densely), the penalty, the free set and the newest
    /// pair; `false` (and `H₀` unused) when there is nothing to add or no
    /// usable curvature estimate.
    pub(crate) fn build(
        &mut self,
        rows: &[usize],
        rho: f64,
        free: &[bool],
        pair: Option<(&[f64], &[f64])>,
        mut jac_row: impl FnMut(usize, &mut [f64]),
    ) -> bool {
        self.rows = 0;
        let n = self.n;
        let k = rows.len();
        if k == 0 || k > MAX_ROWS {
            return false;
        }
        let Some((s, y)) = pair else {
            return false;
        };
        let scale = rho.sqrt();
        for (r, &row) in rows.iter().enumerate() {
            let out = &mut self.u[r * n..(r + 1) * n];
            jac_row(row, out);
            for (v, &f) in out.iter_mut().zip(free) {
                *v = if f { *v * scale } else { 0.0 };
            }
        }
        // ỹ = y − Uᵀ U s on the free set: the curvature L-BFGS must learn.
        let (mut sy, mut yy) = (0.0, 0.0);
        for r in 0..k {
            let ur = &self.u[r * n..(r + 1) * n];
            self.t[r] = dot(ur, s);
        }
        for j in 0..n {
            if !free[j] {
                continue;
            }
            let mut yt = y[j];
            for r in 0..k {
                yt -= self.u[r * n + j] * self.t[r];
            }
            sy += s[j] * yt;
            yy += yt * yt;
        }
        if !(sy > 0.0 && yy > 0.0) {
            return false;
        }
        self.a = yy / sy;
        // a I + U Uᵀ, then its Cholesky factor.
        for i in 0..k {
            for j in 0..=i {
                let (ui, uj) = (&self.u[i * n..(i + 1) * n], &self.u[j * n..(j + 1) * n]);
                let mut v = dot(ui, uj);
                if i == j {
                    v += self.a;
                }
                self.chol[i * MAX_ROWS + j] = v;
            }
        }
        for j in 0..k {
            let mut d = self.chol[j * MAX_ROWS + j];
            for p in 0..j {
                d -= self.chol[j * MAX_ROWS + p].powi(2);
            }
            // Written to refuse NaN as well.
            if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return false;
            }
            let d = d.sqrt();
            self.chol[j * MAX_ROWS + j] = d;
            for i in j + 1..k {
                let mut v = self.chol[i * MAX_ROWS + j];
                for p in 0..j {
                    v -= self.chol[i * MAX_ROWS + p] * self.chol[j * MAX_ROWS + p];
                }
                self.chol[i * MAX_ROWS + j] = v / d;
            }
        }
        self.rows = k;
        true
    }

    /// `q ← H₀ q`.
    pub(crate) fn apply(&mut self, q: &mut [f64]) {
        let (n, k) = (self.n, self.rows);
        for r in 0..k {
            self.t[r] = dot(&self.u[r * n..(r + 1) * n], q);
        }
        // Forward and back substitution with the factor.
        for i in 0..k {
            let mut v = self.t[i];
            for p in 0..i {
                v -= self.chol[i * MAX_ROWS + p] * self.t[p];
            }
            self.t[i] = v / self.chol[i * MAX_ROWS + i];
        }
        for i in (0..k).rev() {
            let mut v = self.t[i];
            for p in i + 1..k {
                v -= self.chol[p * MAX_ROWS + i] * self.t[p];
            }
            self.t[i] = v / self.chol[i * MAX_ROWS + i];
        }
        for r in 0..k {
            let (t, ur) = (self.t[r], &self.u[r * n..(r + 1) * n]);
            for (qj, &u) in q.iter_mut().zip(ur) {
                *qj -= u * t;
            }
        }
        let inv = 1.0 / self.a;
        for qj in q.iter_mut() {
            *qj *= inv;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `H₀ = (a I + ρ J_Aᵀ J_A)⁻¹` on the free variables, with `a` from a
    /// pair of a quadratic with Hessian `c I + ρ J_Aᵀ J_A`: the pair's
    /// penalty part is taken out, so `a = c`, and multiplying `H₀ q` by the
    /// Hessian gives `q` back.
    #[test]
    fn applies_the_inverse_of_the_penalised_curvature() {
        let n = 5;
        let jac = [
            [1.0, -2.0, 0.5, 0.0, 3.0],
            [0.0, 1.0, 1.0, -1.0, 0.2],
            [2.0, 0.0, 0.0, 1.0, -1.0],
        ];
        let (rho, c) = (40.0, 0.7);
        let free = [true, true, false, true, true];
        let rows = [0, 2];
        // y = (c I + ρ J_Aᵀ J_A) s on the free set.
        let s = [0.3, -0.1, 0.0, 0.8, 0.25];
        let mut y = [0.0; 5];
        for i in 0..n {
            if !free[i] {
                continue;
            }
            y[i] = c * s[i];
            for &r in &rows {
                let js: f64 = (0..n).filter(|&k| free[k]).map(|k| jac[r][k] * s[k]).sum();
                y[i] += rho * jac[r][i] * js;
            }
        }
        let mut p = Preconditioner::new(n);
        assert!(p.build(&rows, rho, &free, Some((&s, &y)), |r, out| {
            out.copy_from_slice(&jac[r])
        }));
        assert!((p.a - c).abs() < 1e-12, "a = {}", p.a);
        let q = [1.0, -0.5, 0.0, 2.0, 0.3];
        let mut h = q;
        p.apply(&mut h);
        // (c I + ρ J_Aᵀ J_A) H₀ q = q on the free variables.
        for i in (0..n).filter(|&i| free[i]) {
            let mut v = c * h[i];
            for &r in &rows {
                let jh: f64 = (0..n).filter(|&k| free[k]).map(|k| jac[r][k] * h[k]).sum();
                v += rho * jac[r][i] * jh;
            }
            assert!((v - q[i]).abs() < 1e-12, "component {i}: {v} vs {}", q[i]);
        }
    }

    #[test]
    fn declines_without_rows_curvature_or_room() {
        let mut p = Preconditioner::new(2);
        let pair = Some((&[1.0, 0.0][..], &[1.0, 0.0][..]));
        let row = |_: usize, out: &mut [f64]| out.copy_from_slice(&[1.0, 1.0]);
        assert!(!p.build(&[], 1.0, &[true; 2], pair, row));
        assert!(!p.build(&[0], 1.0, &[true; 2], None, row));
        // A pair whose curvature is all the penalty's: nothing left for a.
        let s = [1.0, 0.0];
        assert!(!p.build(&[0], 1.0, &[true; 2], Some((&s, &[1.0, 1.0])), row));
        assert!(!p.build(&[0; MAX_ROWS + 1], 1.0, &[true; 2], pair, row));
        assert_eq!(p.rows(), 0);
    }
}
