//! Finite-difference check of an [`Nlp`]'s exact derivatives, for users on
//! their own problems as much as for our tests.

use std::fmt;

use crate::error::NlpError;
use crate::problem::{Nlp, NlpProblemData};

/// Steps and tolerances of [`check_derivatives`].
#[derive(Debug, Clone, PartialEq)]
pub struct CheckOptions {
    /// Central-difference step, relative to `max(1, |z_j|)`.
    pub step: f64,
    /// Largest accepted error `|exact − fd| / max(1, |fd|)`.
    pub tolerance: f64,
    /// A finite difference larger than this where the declared sparsity has
    /// no entry counts as a missing nonzero.
    pub missing_threshold: f64,
    /// Objective weight σ in the Lagrangian Hessian.
    pub sigma: f64,
}

impl Default for CheckOptions {
    /// Step 1e-6, tolerance 1e-5, missing threshold 1e-6, σ = 1.
    fn default() -> Self {
        Self {
            step: 1e-6,
            tolerance: 1e-5,
            missing_threshold: 1e-6,
            sigma: 1.0,
        }
    }
}

/// One compared entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EntryError {
    /// Row (0 for the gradient).
    pub row: usize,
    /// Column.
    pub col: usize,
    /// The NLP's value (0 for an entry outside the sparsity).
    pub exact: f64,
    /// The finite difference.
    pub approx: f64,
    /// `|exact − approx| / max(1, |approx|)`.
    pub error: f64,
}

impl EntryError {
    fn new(row: usize, col: usize, exact: f64, approx: f64) -> Self {
        let error = (exact - approx).abs() / approx.abs().max(1.0);
        Self {
            row,
            col,
            exact,
            approx,
            error: if error.is_nan() { f64::INFINITY } else { error },
        }
    }
}

/// What [`check_derivatives`] found: the worst entry of each derivative and
/// the nonzeros the declared sparsity misses.
#[derive(Debug, Clone, PartialEq)]
pub struct DerivativeReport {
    /// Worst gradient entry.
    pub gradient: Option<EntryError>,
    /// Worst Jacobian entry inside the declared structure.
    pub jacobian: Option<EntryError>,
    /// Worst lower-triangle Hessian entry inside the declared structure.
    pub hessian: Option<EntryError>,
    /// Jacobian nonzeros outside the declared structure.
    pub jacobian_missing: Vec<EntryError>,
    /// Hessian (lower-triangle) nonzeros outside the declared structure.
    pub hessian_missing: Vec<EntryError>,
    /// The tolerance the verdict used.
    pub tolerance: f64,
}

impl DerivativeReport {
    /// Every worst error within tolerance and nothing missing.
    pub fn passed(&self) -> bool {
        let ok = |e: &Option<EntryError>| e.is_none_or(|e| e.error <= self.tolerance);
        ok(&self.gradient)
            && ok(&self.jacobian)
            && ok(&self.hessian)
            && self.jacobian_missing.is_empty()
            && self.hessian_missing.is_empty()
    }
}

impl fmt::Display for DerivativeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let line = |f: &mut fmt::Formatter<'_>, name: &str, e: &Option<EntryError>| match e {
            Some(e) => writeln!(
                f,
                "{name}: worst error {:.2e} at ({}, {}): exact {:.6e}, finite difference {:.6e}",
                e.error, e.row, e.col, e.exact, e.approx
            ),
            None => writeln!(f, "{name}: no entries"),
        };
        line(f, "gradient", &self.gradient)?;
        line(f, "jacobian", &self.jacobian)?;
        line(f, "hessian", &self.hessian)?;
        for (name, missing) in [
            ("jacobian", &self.jacobian_missing),
            ("hessian", &self.hessian_missing),
        ] {
            for e in missing.iter().take(10) {
                writeln!(
                    f,
                    "{name}: nonzero {:.3e} at ({}, {}) outside the declared sparsity",
                    e.approx, e.row, e.col
                )?;
            }
            if missing.len() > 10 {
                writeln!(f, "{name}: ... {} more missing entries", missing.len() - 10)?;
            }
        }
        write!(
            f,
            "verdict: {}",
            if self.passed() { "passed" } else { "FAILED" }
        )
    }
}

fn worst(acc: &mut Option<EntryError>, e: EntryError) {
    if acc.is_none_or(|a| e.error > a.error) {
        *acc = Some(e);
    }
}

/// Compares the gradient, the constraint Jacobian and the Lagrangian Hessian
/// (with multipliers `lambda`) of `nlp` at `z` with central differences —
/// of `f` and `g` for the first two, of the exact `σ∇f + Jᵀλ` for the
/// Hessian — and looks for nonzeros outside the declared sparsity. Dense
/// work (`O(n²)` memory): meant for tests and debugging, not hot loops.
pub fn check_derivatives(
    nlp: &mut dyn Nlp,
    z: &[f64],
    lambda: &[f64],
    opts: &CheckOptions,
) -> Result<DerivativeReport, NlpError> {
    let data = NlpProblemData::read(nlp)?;
    let (n, m) = (data.dims.n, data.dims.m);
    for (what, v, len) in [("z", z, n), ("lambda", lambda, m)] {
        if v.len() != len {
            return Err(NlpError::DimensionMismatch {
                what,
                expected: len,
                got: v.len(),
            });
        }
    }
    let mut report = DerivativeReport {
        gradient: None,
        jacobian: None,
        hessian: None,
        jacobian_missing: Vec::new(),
        hessian_missing: Vec::new(),
        tolerance: opts.tolerance,
    };

    // Exact first derivatives at z, densified.
    let mut grad = vec![0.0; n];
    nlp.gradient(z, &mut grad)?;
    let jac_dense =
        |nlp: &mut dyn Nlp, z: &[f64], vals: &mut [f64]| -> Result<Vec<f64>, NlpError> {
            nlp.jacobian_values(z, vals)?;
            let mut d = vec![0.0; m * n];
            for ((&r, &c), &v) in data.jac_rows.iter().zip(&data.jac_cols).zip(vals.iter()) {
                d[r * n + c] += v;
            }
            Ok(d)
        };
    let mut jvals = vec![0.0; data.dims.nnz_jacobian];
    let jac = jac_dense(nlp, z, &mut jvals)?;
    let mut in_jac = vec![false; m * n];
    for (&r, &c) in data.jac_rows.iter().zip(&data.jac_cols) {
        in_jac[r * n + c] = true;
    }
    let mut hvals = vec![0.0; data.dims.nnz_hessian];
    nlp.hessian_values(z, opts.sigma, lambda, &mut hvals)?;
    let mut hess = vec![0.0; n * n];
    let mut in_hess = vec![false; n * n];
    for ((&r, &c), &v) in data.hess_rows.iter().zip(&data.hess_cols).zip(&hvals) {
        hess[r * n + c] += v;
        in_hess[r * n + c] = true;
    }

    let lagrangian_gradient =
        |nlp: &mut dyn Nlp, z: &[f64], vals: &mut [f64]| -> Result<Vec<f64>, NlpError> {
            let mut g = vec![0.0; n];
            nlp.gradient(z, &mut g)?;
            let j = jac_dense(nlp, z, vals)?;
            for (c, gc) in g.iter_mut().enumerate() {
                *gc = opts.sigma * *gc + (0..m).map(|r| lambda[r] * j[r * n + c]).sum::<f64>();
            }
            Ok(g)
        };

    let mut zp = z.to_vec();
    let (mut gp, mut gm) = (vec![0.0; m], vec![0.0; m]);
    for j in 0..n {
        let h = opts.step * z[j].abs().max(1.0);
        zp[j] = z[j] + h;
        let fp = nlp.objective(&zp)?;
        nlp.constraints(&zp, &mut gp)?;
        let lp = lagrangian_gradient(nlp, &zp, &mut jvals)?;
        zp[j] = z[j] - h;
        let fm = nlp.objective(&zp)?;
        nlp.constraints(&zp, &mut gm)?;
        let lm = lagrangian_gradient(nlp, &zp, &mut jvals)?;
        zp[j] = z[j];

        worst(
            &mut report.gradient,
            EntryError::new(0, j, grad[j], (fp - fm) / (2.0 * h)),
        );
        for r in 0..m {
            let fd = (gp[r] - gm[r]) / (2.0 * h);
            let e = EntryError::new(r, j, jac[r * n + j], fd);
            if in_jac[r * n + j] {
                worst(&mut report.jacobian, e);
            } else if fd.abs() > opts.missing_threshold {
                report.jacobian_missing.push(e);
            }
        }
        // Column j of the Hessian; compare its lower part (rows i >= j).
        for i in j..n {
            let fd = (lp[i] - lm[i]) / (2.0 * h);
            let e = EntryError::new(i, j, hess[i * n + j], fd);
            if in_hess[i * n + j] {
                worst(&mut report.hessian, e);
            } else if fd.abs() > opts.missing_threshold {
                report.hessian_missing.push(e);
            }
        }
    }
    Ok(report)
}
