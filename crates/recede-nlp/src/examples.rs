//! Small NLPs with known answers, shared by every backend's tests.

use crate::error::EvalError;
use crate::problem::{Nlp, NlpDims};

mod hock_schittkowski;
pub use hock_schittkowski::{
    HsProblem, MAX_CONSTRAINTS, MAX_VARIABLES, hock_schittkowski, more_hock_schittkowski,
};

/// Hock–Schittkowski problem 71, the example of Ipopt's documentation:
///
/// ```text
/// min  x1 x4 (x1 + x2 + x3) + x3
/// s.t. x1 x2 x3 x4 >= 25,  x1² + x2² + x3² + x4² = 40,  1 <= x <= 5,
/// ```
///
/// from `(1, 5, 5, 1)`; optimum `f* = 17.01401728915630` at
/// `(1, 4.742999637, 3.821149984, 1.379408293)`, from solving the KKT system
/// of the active set (`x1 = 1`, both constraints active) to 30 digits. (The
/// value 17.014017145 that Ipopt's documentation prints is that of an
/// iterate of the problem with bounds relaxed by 1e-8.)
#[derive(Debug, Clone, Default)]
pub struct Hs071;

impl Hs071 {
    /// The problem.
    pub fn new() -> Self {
        Self
    }

    /// The known optimal value.
    pub const OPTIMAL_VALUE: f64 = 17.014_017_289_156_302;

    /// The known minimiser.
    pub const MINIMISER: [f64; 4] = [
        1.0,
        4.742_999_637_264_417,
        3.821_149_984_184_874,
        1.379_408_293_172_672,
    ];
}

/// Lower-triangle pattern of a dense 4 × 4 matrix, row by row.
const HESS_PATTERN: [(usize, usize); 10] = [
    (0, 0),
    (1, 0),
    (1, 1),
    (2, 0),
    (2, 1),
    (2, 2),
    (3, 0),
    (3, 1),
    (3, 2),
    (3, 3),
];

impl Nlp for Hs071 {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: 4,
            m: 2,
            nnz_jacobian: 8,
            nnz_hessian: 10,
        }
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(1.0);
        upper.fill(5.0);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&[25.0, 40.0]);
        upper.copy_from_slice(&[f64::INFINITY, 40.0]);
    }
    fn initial_point(&self, z: &mut [f64]) {
        z.copy_from_slice(&[1.0, 5.0, 5.0, 1.0]);
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        for k in 0..8 {
            rows[k] = k / 4;
            cols[k] = k % 4;
        }
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        for (k, &(r, c)) in HESS_PATTERN.iter().enumerate() {
            rows[k] = r;
            cols[k] = c;
        }
    }
    fn objective(&mut self, x: &[f64]) -> Result<f64, EvalError> {
        EvalError::check_len("z", x.len(), 4)?;
        Ok(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
    }
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", x.len(), 4)?;
        EvalError::check_len("gradient", g.len(), 4)?;
        g[0] = x[3] * (2.0 * x[0] + x[1] + x[2]);
        g[1] = x[0] * x[3];
        g[2] = x[0] * x[3] + 1.0;
        g[3] = x[0] * (x[0] + x[1] + x[2]);
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", x.len(), 4)?;
        EvalError::check_len("constraints", g.len(), 2)?;
        g[0] = x[0] * x[1] * x[2] * x[3];
        g[1] = x.iter().map(|v| v * v).sum();
        Ok(())
    }
    fn jacobian_values(&mut self, x: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", x.len(), 4)?;
        EvalError::check_len("jacobian", v.len(), 8)?;
        v[0] = x[1] * x[2] * x[3];
        v[1] = x[0] * x[2] * x[3];
        v[2] = x[0] * x[1] * x[3];
        v[3] = x[0] * x[1] * x[2];
        for k in 0..4 {
            v[4 + k] = 2.0 * x[k];
        }
        Ok(())
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        s: f64,
        l: &[f64],
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        EvalError::check_len("z", x.len(), 4)?;
        EvalError::check_len("lambda", l.len(), 2)?;
        EvalError::check_len("hessian", v.len(), 10)?;
        v[0] = s * 2.0 * x[3] + 2.0 * l[1];
        v[1] = s * x[3] + l[0] * x[2] * x[3];
        v[2] = 2.0 * l[1];
        v[3] = s * x[3] + l[0] * x[1] * x[3];
        v[4] = l[0] * x[0] * x[3];
        v[5] = 2.0 * l[1];
        v[6] = s * (2.0 * x[0] + x[1] + x[2]) + l[0] * x[1] * x[2];
        v[7] = s * x[0] + l[0] * x[0] * x[2];
        v[8] = s * x[0] + l[0] * x[0] * x[1];
        v[9] = 2.0 * l[1];
        Ok(())
    }
}
