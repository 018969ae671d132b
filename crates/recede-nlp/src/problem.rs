//! The [`Nlp`] trait and the static data of a problem.

use std::collections::HashSet;

use crate::error::{EvalError, NlpError};
use crate::stages::StageStructure;

/// Sizes of an NLP, fixed at construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NlpDims {
    /// Number of variables `z`.
    pub n: usize,
    /// Number of constraints `g`.
    pub m: usize,
    /// Structural nonzeros of the constraint Jacobian.
    pub nnz_jacobian: usize,
    /// Structural nonzeros of the lower triangle of the Lagrangian Hessian.
    pub nnz_hessian: usize,
}

/// `min f(z) s.t. gl <= g(z) <= gu, zl <= z <= zu`, with exact first and
/// second derivatives in triplet form.
///
/// Conventions: infinite bounds are `±f64::INFINITY`; an equality has
/// `gl == gu`; the Hessian is that of the Lagrangian `σ f + λᵀ g`, lower
/// triangle (`row >= col`); triplet lists have no duplicates. Structure
/// methods take `&self` and are called once; evaluations take `&mut self` so
/// an implementation can keep its workspaces, and must not allocate.
/// Evaluations return [`EvalError`] instead of NaN or infinite values.
pub trait Nlp {
    /// Sizes.
    fn dims(&self) -> NlpDims;
    /// `zl`, `zu` (length `n`).
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// `gl`, `gu` (length `m`).
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// The default starting point (length `n`).
    fn initial_point(&self, z: &mut [f64]);
    /// Jacobian rows and columns (length `nnz_jacobian`).
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]);
    /// Hessian rows and columns, `row >= col` (length `nnz_hessian`).
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]);
    /// `f(z)`.
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError>;
    /// `∇f(z)`.
    fn gradient(&mut self, z: &[f64], grad: &mut [f64]) -> Result<(), EvalError>;
    /// `g(z)`.
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError>;
    /// Jacobian values in the order of [`Nlp::jacobian_structure`].
    fn jacobian_values(&mut self, z: &[f64], values: &mut [f64]) -> Result<(), EvalError>;
    /// Values of the lower triangle of `σ ∇²f(z) + Σ λ_i ∇²g_i(z)`.
    fn hessian_values(
        &mut self,
        z: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> Result<(), EvalError>;
    /// The problem as stages, if it has that structure (multiple shooting
    /// does); backends that exploit it check it with
    /// [`StageStructure::validate`]. `None` by default.
    fn stages(&self) -> Option<StageStructure> {
        None
    }
    /// A name for constraint `i`, for diagnostics (e.g. `"continuity[3].x"`).
    fn constraint_label(&self, i: usize) -> String {
        format!("g[{i}]")
    }
}

/// Everything static about an [`Nlp`], read once and validated.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NlpProblemData {
    /// Sizes.
    pub dims: NlpDims,
    /// Variable lower bounds.
    pub zl: Vec<f64>,
    /// Variable upper bounds.
    pub zu: Vec<f64>,
    /// Constraint lower bounds.
    pub gl: Vec<f64>,
    /// Constraint upper bounds.
    pub gu: Vec<f64>,
    /// Default starting point.
    pub z0: Vec<f64>,
    /// Jacobian rows.
    pub jac_rows: Vec<usize>,
    /// Jacobian columns.
    pub jac_cols: Vec<usize>,
    /// Hessian rows.
    pub hess_rows: Vec<usize>,
    /// Hessian columns.
    pub hess_cols: Vec<usize>,
}

fn check_bounds(what: &'static str, lower: &[f64], upper: &[f64]) -> Result<(), NlpError> {
    for (index, (&l, &u)) in lower.iter().zip(upper).enumerate() {
        if l.is_nan() || u.is_nan() || l > u || l == f64::INFINITY || u == f64::NEG_INFINITY {
            return Err(NlpError::InvalidBounds {
                what,
                index,
                lower: l,
                upper: u,
            });
        }
    }
    Ok(())
}

fn check_structure(
    what: &'static str,
    rows: &[usize],
    cols: &[usize],
    nrows: usize,
    ncols: usize,
    lower: bool,
) -> Result<(), NlpError> {
    let mut seen = HashSet::with_capacity(rows.len());
    for (index, (&row, &col)) in rows.iter().zip(cols).enumerate() {
        if row >= nrows || col >= ncols || (lower && col > row) || !seen.insert((row, col)) {
            return Err(NlpError::InvalidStructure {
                what,
                index,
                row,
                col,
            });
        }
    }
    Ok(())
}

impl NlpProblemData {
    /// Reads and validates the static data of `nlp`: bounds neither NaN nor
    /// empty, a finite starting point, structure entries in range, Hessian in
    /// the lower triangle, no duplicate entries.
    pub fn read(nlp: &dyn Nlp) -> Result<Self, NlpError> {
        let dims = nlp.dims();
        let (n, m) = (dims.n, dims.m);
        let mut d = Self {
            dims,
            zl: vec![0.0; n],
            zu: vec![0.0; n],
            gl: vec![0.0; m],
            gu: vec![0.0; m],
            z0: vec![0.0; n],
            jac_rows: vec![0; dims.nnz_jacobian],
            jac_cols: vec![0; dims.nnz_jacobian],
            hess_rows: vec![0; dims.nnz_hessian],
            hess_cols: vec![0; dims.nnz_hessian],
        };
        d.read_values(nlp)?;
        nlp.jacobian_structure(&mut d.jac_rows, &mut d.jac_cols);
        nlp.hessian_structure(&mut d.hess_rows, &mut d.hess_cols);
        d.check_structure()?;
        Ok(d)
    }

    /// Reads the bounds and the starting point into the buffers held (of
    /// the right sizes) and checks them.
    fn read_values(&mut self, nlp: &dyn Nlp) -> Result<(), NlpError> {
        nlp.variable_bounds(&mut self.zl, &mut self.zu);
        nlp.constraint_bounds(&mut self.gl, &mut self.gu);
        nlp.initial_point(&mut self.z0);
        check_bounds("variable bounds", &self.zl, &self.zu)?;
        check_bounds("constraint bounds", &self.gl, &self.gu)?;
        if let Some(index) = self.z0.iter().position(|v| !v.is_finite()) {
            return Err(NlpError::NonFinite {
                what: "initial point",
                index,
                value: self.z0[index],
            });
        }
        Ok(())
    }

    fn check_structure(&self) -> Result<(), NlpError> {
        let (n, m) = (self.dims.n, self.dims.m);
        check_structure("Jacobian", &self.jac_rows, &self.jac_cols, m, n, false)?;
        check_structure("Hessian", &self.hess_rows, &self.hess_cols, n, n, true)
    }

    /// Largest violation of the bounds and constraints at `z` with
    /// constraint values `g`: `max(zl − z, z − zu, gl − g, g − gu, 0)`.
    pub fn max_violation(&self, z: &[f64], g: &[f64]) -> f64 {
        let over = |v: f64, l: f64, u: f64| (l - v).max(v - u).max(0.0);
        let zv = z
            .iter()
            .zip(self.zl.iter().zip(&self.zu))
            .map(|(&v, (&l, &u))| over(v, l, u));
        let gv = g
            .iter()
            .zip(self.gl.iter().zip(&self.gu))
            .map(|(&v, (&l, &u))| over(v, l, u));
        zv.chain(gv).fold(0.0, f64::max)
    }
}

/// An NLP's static data kept from one solve to the next:
/// [`ProblemDataCache::refresh`] reads it again into the same buffers with
/// the checks of [`NlpProblemData::read`], but checks the sparsity
/// structure (a hash of every entry) only when it differs from the one
/// held. A backend solving the same NLP from new states pays for copying
/// the bounds, not for validating the structure or allocating.
///
/// ```
/// use recede_nlp::{ProblemDataCache, examples::Hs071};
/// let mut cache = ProblemDataCache::default();
/// let nlp = Hs071::new();
/// assert_eq!(cache.refresh(&nlp).unwrap().dims.n, 4);
/// assert_eq!(cache.refresh(&nlp).unwrap().dims.n, 4); // the same buffers
/// ```
#[derive(Debug, Clone, Default)]
pub struct ProblemDataCache {
    data: NlpProblemData,
    /// `data` was read and checked completely.
    valid: bool,
    jac_rows: Vec<usize>,
    jac_cols: Vec<usize>,
    hess_rows: Vec<usize>,
    hess_cols: Vec<usize>,
}

impl ProblemDataCache {
    /// The data the last successful [`ProblemDataCache::refresh`] read.
    pub fn current(&self) -> Option<&NlpProblemData> {
        self.valid.then_some(&self.data)
    }

    /// `nlp`'s static data, read and checked (see the type's docs).
    pub fn refresh(&mut self, nlp: &dyn Nlp) -> Result<&NlpProblemData, NlpError> {
        let dims = nlp.dims();
        if !self.valid || dims != self.data.dims {
            self.valid = false;
            self.data = NlpProblemData::read(nlp)?;
            self.valid = true;
            return Ok(&self.data);
        }
        self.valid = false;
        self.data.read_values(nlp)?;
        self.jac_rows.resize(dims.nnz_jacobian, 0);
        self.jac_cols.resize(dims.nnz_jacobian, 0);
        self.hess_rows.resize(dims.nnz_hessian, 0);
        self.hess_cols.resize(dims.nnz_hessian, 0);
        nlp.jacobian_structure(&mut self.jac_rows, &mut self.jac_cols);
        nlp.hessian_structure(&mut self.hess_rows, &mut self.hess_cols);
        let d = &mut self.data;
        if self.jac_rows != d.jac_rows
            || self.jac_cols != d.jac_cols
            || self.hess_rows != d.hess_rows
            || self.hess_cols != d.hess_cols
        {
            std::mem::swap(&mut self.jac_rows, &mut d.jac_rows);
            std::mem::swap(&mut self.jac_cols, &mut d.jac_cols);
            std::mem::swap(&mut self.hess_rows, &mut d.hess_rows);
            std::mem::swap(&mut self.hess_cols, &mut d.hess_cols);
            d.check_structure()?;
        }
        self.valid = true;
        Ok(&self.data)
    }
}

/// Validates the static data of `nlp` (see [`NlpProblemData::read`]).
pub fn validate(nlp: &dyn Nlp) -> Result<(), NlpError> {
    NlpProblemData::read(nlp).map(|_| ())
}
