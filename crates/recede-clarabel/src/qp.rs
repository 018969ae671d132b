//! The QP subproblem in Clarabel's form
//! `min ½ xᵀPx + qᵀx  s.t.  Ax + s = b, s ∈ {0}ᵖ × ℝ₊ʳ`, with its sparsity
//! fixed once per NLP structure and values rewritten every iteration.
//!
//! For a step `d` from `z`: equalities `J_i d = gl_i − g_i` and fixed
//! variables go to the zero cone; finite constraint and variable bounds
//! become rows of the nonnegative cone (`J_i d ≤ gu_i − g_i`,
//! `−J_i d ≤ g_i − gl_i`, `d_j ≤ zu_j − z_j`, `−d_j ≤ z_j − zl_j`). The
//! elastic variant adds `p_i, q_i ≥ 0` to every constraint row
//! (`J_i d + p_i − q_i`) with cost `ρ (p_i + q_i)`: it is always feasible,
//! and is the l1-penalty model of the merit function.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use recede_nlp::{NlpProblemData, SolveError};

use crate::qp_hessian::QpHessian;

/// What a QP row stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Row {
    /// `J_i d (+ p_i − q_i) = gl_i − g_i`.
    ConstraintEquality(usize),
    /// `J_i d (+ p_i − q_i) ≤ gu_i − g_i`.
    ConstraintUpper(usize),
    /// `−J_i d (− p_i + q_i) ≤ g_i − gl_i`.
    ConstraintLower(usize),
    /// `d_j = zl_j − z_j`.
    VariableFixed(usize),
    /// `d_j ≤ zu_j − z_j`.
    VariableUpper(usize),
    /// `−d_j ≤ z_j − zl_j`.
    VariableLower(usize),
    /// `−p_i ≤ 0` or `−q_i ≤ 0` (elastic variables).
    ElasticSign,
}

/// Where an entry of `A` takes its value from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Source {
    /// `sign · J[k]` (Jacobian triplet `k`).
    Jacobian(usize, f64),
    /// A constant.
    Constant(f64),
}

/// How a QP solve ended, as far as the SQP cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved (to full or reduced accuracy).
    Solved,
    /// Clarabel found the linearised constraints inconsistent.
    Infeasible,
    /// Iteration limit, numerical trouble, or lack of progress.
    Failed,
    /// The deadline set by [`Qp::set_deadline`] passed during the solve.
    OutOfTime,
}

/// One QP: its layout, data and Clarabel solver.
pub struct Qp {
    n: usize,
    elastic: bool,
    rows: Vec<Row>,
    zero_rows: usize,
    a_source: Vec<Source>,
    p_slot: Vec<usize>,
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// Primal solution of the last solve (`d`, then elastic variables).
    pub x: Vec<f64>,
    /// Dual solution of the last solve (one per row).
    pub y: Vec<f64>,
    /// Clarabel iterations of the last solve.
    pub iterations: u32,
    /// Clarabel stops at its next iteration after this instant.
    deadline: Option<Instant>,
    /// The deadline the solver's termination callback holds (set again
    /// only when it changes: the callback is boxed).
    installed: Option<Instant>,
}

fn csc_from_entries<T: Copy>(
    nrows: usize,
    ncols: usize,
    mut entries: Vec<(usize, usize, T)>,
) -> (CscMatrix<f64>, Vec<T>) {
    entries.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0; ncols + 1];
    for &(_, c, _) in &entries {
        colptr[c + 1] += 1;
    }
    for c in 0..ncols {
        colptr[c + 1] += colptr[c];
    }
    let rowval = entries.iter().map(|e| e.0).collect();
    let source = entries.iter().map(|e| e.2).collect();
    let nz = vec![0.0; entries.len()];
    (CscMatrix::new(nrows, ncols, colptr, rowval, nz), source)
}

impl Qp {
    /// Lays out the QP of `data` (elastic or not) with the Hessian pattern
    /// of `h`.
    pub fn new(
        data: &NlpProblemData,
        h: &QpHessian,
        elastic: bool,
        tolerance: f64,
        max_iterations: u32,
    ) -> Result<Self, SolveError> {
        let (n, m) = (data.dims.n, data.dims.m);
        let nvar = if elastic { n + 2 * m } else { n };
        let mut zero = Vec::new();
        let mut nonneg = Vec::new();
        for i in 0..m {
            let (l, u) = (data.gl[i], data.gu[i]);
            if l == u {
                zero.push(Row::ConstraintEquality(i));
            } else {
                if u.is_finite() {
                    nonneg.push(Row::ConstraintUpper(i));
                }
                if l.is_finite() {
                    nonneg.push(Row::ConstraintLower(i));
                }
            }
        }
        for j in 0..n {
            let (l, u) = (data.zl[j], data.zu[j]);
            if l == u {
                zero.push(Row::VariableFixed(j));
            } else {
                if u.is_finite() {
                    nonneg.push(Row::VariableUpper(j));
                }
                if l.is_finite() {
                    nonneg.push(Row::VariableLower(j));
                }
            }
        }
        let elastic_start = zero.len() + nonneg.len();
        if elastic {
            nonneg.extend(std::iter::repeat_n(Row::ElasticSign, 2 * m));
        }
        let zero_rows = zero.len();
        let rows: Vec<Row> = zero.into_iter().chain(nonneg).collect();

        // Rows of each constraint, for the Jacobian entries.
        let mut rows_of: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m];
        let mut entries: Vec<(usize, usize, Source)> = Vec::new();
        for (r, row) in rows.iter().enumerate() {
            match *row {
                Row::ConstraintEquality(i) | Row::ConstraintUpper(i) => rows_of[i].push((r, 1.0)),
                Row::ConstraintLower(i) => rows_of[i].push((r, -1.0)),
                Row::VariableFixed(j) | Row::VariableUpper(j) => {
                    entries.push((r, j, Source::Constant(1.0)))
                }
                Row::VariableLower(j) => entries.push((r, j, Source::Constant(-1.0))),
                Row::ElasticSign => {
                    entries.push((r, n + (r - elastic_start), Source::Constant(-1.0)))
                }
            }
        }
        for (k, (&i, &j)) in data.jac_rows.iter().zip(&data.jac_cols).enumerate() {
            for &(r, sign) in &rows_of[i] {
                entries.push((r, j, Source::Jacobian(k, sign)));
            }
        }
        if elastic {
            for (i, rs) in rows_of.iter().enumerate() {
                for &(r, sign) in rs {
                    entries.push((r, n + 2 * i, Source::Constant(sign)));
                    entries.push((r, n + 2 * i + 1, Source::Constant(-sign)));
                }
            }
        }
        let (mut a, a_source) = csc_from_entries(rows.len(), nvar, entries);
        for (v, s) in a.nzval.iter_mut().zip(&a_source) {
            if let Source::Constant(c) = *s {
                *v = c;
            }
        }

        // P: the pattern of `h` on d, nothing on the elastic variables.
        let mut p_entries = Vec::new();
        for c in 0..n {
            for e in h.colptr[c]..h.colptr[c + 1] {
                p_entries.push((h.rowval[e], c, e));
            }
        }
        let (p, p_slot) = csc_from_entries(nvar, nvar, p_entries);

        let mut q = vec![0.0; nvar];
        if elastic {
            q[n..].fill(1.0);
        }
        let mut cones = Vec::new();
        if zero_rows > 0 {
            cones.push(SupportedConeT::ZeroConeT(zero_rows));
        }
        if rows.len() > zero_rows {
            cones.push(SupportedConeT::NonnegativeConeT(rows.len() - zero_rows));
        }
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(max_iterations)
            .tol_gap_abs(tolerance)
            .tol_gap_rel(tolerance)
            .tol_feas(tolerance)
            .build()
            .map_err(|e| SolveError::Backend {
                backend: crate::NAME,
                message: format!("Clarabel settings: {e}"),
            })?;
        let nrows = rows.len();
        Ok(Self {
            n,
            elastic,
            rows,
            zero_rows,
            a_source,
            p_slot,
            p,
            a,
            q,
            b: vec![0.0; nrows],
            cones,
            settings,
            solver: None,
            x: vec![0.0; nvar],
            y: vec![0.0; nrows],
            iterations: 0,
            deadline: None,
            installed: None,
        })
    }

    /// Writes `P` from `h`, `q` from `∇f` (and the elastic penalty `rho`)
    /// and `A` from the Jacobian values.
    pub fn set_matrices(&mut self, h: &QpHessian, grad: &[f64], jac: &[f64], rho: f64) {
        for (v, &s) in self.p.nzval.iter_mut().zip(&self.p_slot) {
            *v = h.values[s];
        }
        self.q[..self.n].copy_from_slice(grad);
        if self.elastic {
            self.q[self.n..].fill(rho);
        }
        for (v, s) in self.a.nzval.iter_mut().zip(&self.a_source) {
            if let Source::Jacobian(k, sign) = *s {
                *v = sign * jac[k];
            }
        }
    }

    /// Writes `b` for a step from `z` with constraint values `g` (for a
    /// second-order correction, `g(z + d) − J d`).
    pub fn set_rhs(&mut self, data: &NlpProblemData, z: &[f64], g: &[f64]) {
        for (b, row) in self.b.iter_mut().zip(&self.rows) {
            *b = match *row {
                Row::ConstraintEquality(i) => data.gl[i] - g[i],
                Row::ConstraintUpper(i) => data.gu[i] - g[i],
                Row::ConstraintLower(i) => g[i] - data.gl[i],
                Row::VariableFixed(j) => data.zl[j] - z[j],
                Row::VariableUpper(j) => data.zu[j] - z[j],
                Row::VariableLower(j) => z[j] - data.zl[j],
                Row::ElasticSign => 0.0,
            };
        }
    }

    /// The instant after which a solve stops (at the end of Clarabel's
    /// iteration in progress) with [`QpStatus::OutOfTime`]; `None`: no limit.
    pub fn set_deadline(&mut self, deadline: Option<Instant>) {
        self.deadline = deadline;
    }

    /// Solves with the data set; on the first call (or when Clarabel
    /// refuses an update) the solver is built, later calls update values.
    /// An updated solver keeps the equilibration of the data it was built
    /// with; when it fails on data of another scale (seen: HS038, whose
    /// Hessian and gradient shrink by 10 and 300 from the first QP to the
    /// eighth: `InsufficientProgress` in 6 iterations), it is built again
    /// for the data at hand and the QP solved once more.
    pub fn solve(&mut self) -> Result<QpStatus, SolveError> {
        let (status, updated) = self.solve_once()?;
        if status == QpStatus::Failed && updated {
            self.solver = None;
            let first = self.iterations;
            let (again, _) = self.solve_once()?;
            self.iterations += first;
            return Ok(again);
        }
        Ok(status)
    }

    /// One solve (see [`Self::solve`]), and whether the solver was updated
    /// rather than built.
    fn solve_once(&mut self) -> Result<(QpStatus, bool), SolveError> {
        let updated = match self.solver.as_mut() {
            Some(s) => s
                .update_P(&self.p.nzval)
                .and_then(|()| s.update_A(&self.a.nzval))
                .and_then(|()| s.update_q(&self.q))
                .and_then(|()| s.update_b(&self.b))
                .is_ok(),
            None => false,
        };
        if !updated {
            let built = DefaultSolver::new(
                &self.p,
                &self.q,
                &self.a,
                &self.b,
                &self.cones,
                self.settings.clone(),
            );
            self.solver = Some(built.map_err(|e| SolveError::Backend {
                backend: crate::NAME,
                message: format!("Clarabel set-up: {e}"),
            })?);
        }
        let Some(solver) = self.solver.as_mut() else {
            return Ok((QpStatus::Failed, updated));
        };
        // A solver just built has no callback.
        if !updated {
            self.installed = None;
        }
        if self.installed != self.deadline {
            match self.deadline {
                Some(deadline) => {
                    solver.set_termination_callback(move |_| Instant::now() >= deadline);
                }
                None => solver.unset_termination_callback(),
            }
        }
        self.installed = self.deadline;
        // Clarabel is Rust, but a panic inside it must not end the solve
        // without a status; the solver is rebuilt next time.
        if catch_unwind(AssertUnwindSafe(|| solver.solve())).is_err() {
            self.solver = None;
            return Ok((QpStatus::Failed, updated));
        }
        let sol = &solver.solution;
        self.iterations = sol.iterations;
        let status = match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpStatus::Infeasible
            }
            SolverStatus::CallbackTerminated => QpStatus::OutOfTime,
            _ => QpStatus::Failed,
        };
        if status == QpStatus::Solved {
            if sol.x.iter().chain(&sol.z).any(|v| !v.is_finite()) {
                return Ok((QpStatus::Failed, updated));
            }
            self.x.copy_from_slice(&sol.x);
            self.y.copy_from_slice(&sol.z);
        }
        Ok((status, updated))
    }

    /// Drops the Clarabel solver: the next solve builds it again, with an
    /// equilibration of its own data (updates keep the first build's).
    pub fn reset(&mut self) {
        self.solver = None;
    }

    /// The step `d` of the last solve.
    pub fn step(&self) -> &[f64] {
        &self.x[..self.n]
    }

    /// `Σ (p_i + q_i)`: the linearised violation the elastic step leaves.
    pub fn elastic_violation(&self) -> f64 {
        self.x[self.n..].iter().map(|v| v.max(0.0)).sum()
    }

    /// The QP's multipliers in the NLP's convention: `λ` for `g` (Lagrangian
    /// `f + λᵀg`), and the non-negative multipliers of `z ≥ zl`, `z ≤ zu`.
    pub fn multipliers(&self, lambda: &mut [f64], lower: &mut [f64], upper: &mut [f64]) {
        lambda.fill(0.0);
        lower.fill(0.0);
        upper.fill(0.0);
        for (r, (&row, &y)) in self.rows.iter().zip(&self.y).enumerate() {
            // Duals of the nonnegative cone are >= 0 up to round-off.
            let y = if r >= self.zero_rows { y.max(0.0) } else { y };
            match row {
                Row::ConstraintEquality(i) | Row::ConstraintUpper(i) => lambda[i] += y,
                Row::ConstraintLower(i) => lambda[i] -= y,
                Row::VariableFixed(j) if y >= 0.0 => upper[j] += y,
                Row::VariableFixed(j) => lower[j] -= y,
                Row::VariableUpper(j) => upper[j] += y,
                Row::VariableLower(j) => lower[j] += y,
                Row::ElasticSign => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests fail by panicking

    use std::time::{Duration, Instant};

    use recede_nlp::NlpProblemData;
    use recede_nlp::examples::Hs071;

    use super::{Qp, QpStatus};
    use crate::blocks::BlockHessian;
    use crate::qp_hessian::QpHessian;

    /// HS071's QP at its starting point with `P = I`.
    fn hs071_qp() -> Qp {
        let nlp = Hs071::new();
        let data = NlpProblemData::read(&nlp).unwrap();
        let mut blocks = BlockHessian::new(data.dims.n, &data.hess_rows, &data.hess_cols);
        blocks.set_identity(1.0);
        let mut hessian = QpHessian::new(&data, &blocks);
        let jac = vec![1.0; data.dims.nnz_jacobian];
        hessian.assemble(&blocks, &jac, 0.0, 0.0);
        let mut qp = Qp::new(&data, &hessian, false, 1e-9, 100).unwrap();
        let grad = vec![1.0; data.dims.n];
        qp.set_matrices(&hessian, &grad, &jac, 0.0);
        // g = (25, 40) at z0 = (1, 5, 5, 1): the linearisation is consistent.
        qp.set_rhs(&data, &data.z0, &[25.0, 40.0]);
        qp
    }

    #[test]
    fn a_passed_deadline_stops_clarabel_and_a_later_one_does_not() {
        let mut qp = hs071_qp();
        assert_eq!(qp.solve().unwrap(), QpStatus::Solved);
        let iterations = qp.iterations;
        assert!(iterations > 1, "{iterations}");
        qp.set_deadline(Some(Instant::now()));
        assert_eq!(qp.solve().unwrap(), QpStatus::OutOfTime);
        assert_eq!(qp.iterations, 0, "stopped at its first check");
        qp.set_deadline(Some(Instant::now() + Duration::from_secs(3600)));
        assert_eq!(qp.solve().unwrap(), QpStatus::Solved);
        qp.set_deadline(None);
        assert_eq!(qp.solve().unwrap(), QpStatus::Solved);
        assert_eq!(qp.iterations, iterations);
        // A rebuilt solver gets the deadline again.
        qp.reset();
        qp.set_deadline(Some(Instant::now()));
        assert_eq!(qp.solve().unwrap(), QpStatus::OutOfTime);
    }
}
