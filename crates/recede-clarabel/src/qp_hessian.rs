//! The QP's Hessian `P`, and how an indefinite exact Hessian is made
//! convex without changing the step.
//!
//! Clarabel needs `P ⪰ 0`. At a regular local minimum the Lagrangian
//! Hessian `W` need only be positive definite on the null space of the
//! active constraints; in the full space it is often indefinite (multiple
//! shooting: every block `(x_k, u_k)` carries `λᵀ∇²F`). Mirroring its
//! negative eigenvalues changes the step and costs the superlinear rate
//! (measured: the unicycle through multiple shooting, 500 iterations). So
//! first `P = W + ρ Σ_{i ∈ A} ∇g_i ∇g_iᵀ + ρ Σ_{j ∈ B} e_j e_jᵀ` is tried,
//! over the equality rows and the inequalities and bounds estimated active
//! (non-zero multiplier or at the bound): on the QP's feasible set those
//! terms are fixed as long as the active set holds, so the step is the one
//! `W` would give, and by Debreu's lemma some `ρ` makes `P` positive
//! definite exactly when `W` is so on the null space of the active
//! constraints. A sparse Cholesky factorisation (faer, symbolic analysis
//! once) decides each trial `ρ`. The multipliers follow: `λ_i += ρ ∇g_iᵀd`,
//! `μ_U − μ_L += ρ d_j`. Only when no `ρ` up to the limit works are the
//! negative eigenvalues of `W`'s blocks mirrored instead.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::simplicial::{
    self, EliminationTreeRef, SymbolicSimplicialCholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use recede_nlp::NlpProblemData;

use crate::blocks::BlockHessian;

/// `P` over the NLP's variables: upper-triangle CSC pattern, fixed per NLP
/// structure, and where each entry's value comes from.
pub struct QpHessian {
    n: usize,
    /// Column pointers of the upper triangle.
    pub colptr: Vec<usize>,
    /// Row indices of the upper triangle (sorted per column).
    pub rowval: Vec<usize>,
    /// The values.
    pub values: Vec<f64>,
    /// Per entry: the block slot of `W` it takes, if in a block.
    block_slot: Vec<Option<usize>>,
    /// Per constraint row: `(entry, ka, kb)`, the entry gets `ρ J[ka] J[kb]`.
    products: Vec<Vec<(usize, usize, usize)>>,
    /// Per constraint row: its Jacobian triplets.
    row_terms: Vec<Vec<usize>>,
    /// Diagonal entry of each variable.
    diagonal: Vec<usize>,
    /// Rows and variables in the augmentation (equalities, fixed variables
    /// and the active-set estimate).
    pub active_rows: Vec<bool>,
    /// See `active_rows`.
    pub active_variables: Vec<bool>,
    cholesky: Cholesky,
    /// The last `ρ` and `δ` that made `P` positive definite (warm starts of
    /// the searches).
    last_rho: f64,
    last_shift: f64,
}

struct Cholesky {
    symbolic: Option<SymbolicSimplicialCholesky<usize>>,
    l_values: Vec<f64>,
    stack: MemBuffer,
}

/// What building `P` from the exact Hessian did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Convexification {
    /// The `ρ` of `ρ J_Aᵀ J_A` (0 when `W` itself was positive definite).
    pub rho: f64,
    /// The `δ` of `δ I`, when `ρ` alone did not suffice.
    pub shift: f64,
    /// Eigenvalues mirrored in the fallback (0 when `ρ` sufficed).
    pub modified_eigenvalues: usize,
}

/// Smallest and largest `ρ` tried, relative to `max|W| / max|J|²`.
const RHO_MIN: f64 = 1e-4;
const RHO_TOP: f64 = 1e4;

impl QpHessian {
    /// The pattern: `W`'s blocks together with `J_Eᵀ J_E`.
    pub fn new(data: &NlpProblemData, blocks: &BlockHessian) -> Self {
        let n = data.dims.n;
        let mut entries: Vec<(usize, usize)> = Vec::new();
        for members in &blocks.members {
            for (jc, &c) in members.iter().enumerate() {
                for &r in &members[..=jc] {
                    entries.push((c, r));
                }
            }
        }
        let mut row_terms: Vec<Vec<usize>> = vec![Vec::new(); data.dims.m];
        for (k, &r) in data.jac_rows.iter().enumerate() {
            row_terms[r].push(k);
        }
        let pairs = |ks: &[usize]| -> Vec<(usize, usize, usize, usize)> {
            let mut out = Vec::new();
            for &ka in ks {
                for &kb in ks {
                    let (ca, cb) = (data.jac_cols[ka], data.jac_cols[kb]);
                    if ca <= cb {
                        out.push((ca, cb, ka, kb));
                    }
                }
            }
            out
        };
        for ks in &row_terms {
            for (ca, cb, _, _) in pairs(ks) {
                entries.push((cb, ca));
            }
        }
        // Every diagonal entry, so the Cholesky pattern is complete.
        entries.extend((0..n).map(|j| (j, j)));
        entries.sort_unstable();
        entries.dedup();
        let mut colptr = vec![0; n + 1];
        for &(c, _) in &entries {
            colptr[c + 1] += 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let rowval: Vec<usize> = entries.iter().map(|e| e.1).collect();
        let find = |r: usize, c: usize| -> usize {
            let col = &rowval[colptr[c]..colptr[c + 1]];
            colptr[c] + col.partition_point(|&x| x < r)
        };
        let block_slot = entries
            .iter()
            .map(|&(c, r)| blocks.same_block(r, c).then(|| blocks.slot(r, c)))
            .collect();
        let products = row_terms
            .iter()
            .map(|ks| {
                pairs(ks)
                    .into_iter()
                    .map(|(ca, cb, ka, kb)| (find(ca, cb), ka, kb))
                    .collect()
            })
            .collect();
        let diagonal = (0..n).map(|j| find(j, j)).collect();
        let nnz = rowval.len();
        let cholesky = Cholesky::new(n, &colptr, &rowval);
        crate::blocks::clear_upper_vector_state();
        Self {
            n,
            colptr,
            rowval,
            values: vec![0.0; nnz],
            block_slot,
            products,
            row_terms,
            diagonal,
            active_rows: data.gl.iter().zip(&data.gu).map(|(l, u)| l == u).collect(),
            active_variables: data.zl.iter().zip(&data.zu).map(|(l, u)| l == u).collect(),
            cholesky,
            last_rho: 0.0,
            last_shift: 0.0,
        }
    }

    /// `P = blocks + ρ Σ_active ∇g_i∇g_iᵀ (+ e_j e_jᵀ) + δ I`.
    pub fn assemble(&mut self, blocks: &BlockHessian, jac: &[f64], rho: f64, shift: f64) {
        for (v, slot) in self.values.iter_mut().zip(&self.block_slot) {
            *v = slot.map_or(0.0, |s| blocks.values[s]);
        }
        if shift > 0.0 {
            for &e in &self.diagonal {
                self.values[e] += shift;
            }
        }
        if rho > 0.0 {
            for (row, active) in self.products.iter().zip(&self.active_rows) {
                if *active {
                    // An upper off-diagonal entry is visited once (ca < cb)
                    // and stands for both halves.
                    for &(e, ka, kb) in row {
                        self.values[e] += rho * jac[ka] * jac[kb];
                    }
                }
            }
            for (&e, active) in self.diagonal.iter().zip(&self.active_variables) {
                if *active {
                    self.values[e] += rho;
                }
            }
        }
    }

    /// Marks the constraints and bounds the augmentation covers: equalities
    /// and fixed variables always, inequalities and bounds whose multiplier
    /// is significant (strongly active). Merely touching a bound is not
    /// enough: augmenting such a bound penalises leaving it, which was seen
    /// to cut the steps of the unicycle OCP to 1e-3 for hundreds of
    /// iterations.
    pub fn estimate_active_set(
        &mut self,
        data: &NlpProblemData,
        lambda: &[f64],
        lower: &[f64],
        upper: &[f64],
    ) {
        // Interior-point duals of inactive rows are tiny but not zero.
        let largest = lambda
            .iter()
            .chain(lower)
            .chain(upper)
            .fold(1.0_f64, |a, v| a.max(v.abs()));
        let significant = |m: f64| m.abs() > 1e-8 * largest;
        for (i, a) in self.active_rows.iter_mut().enumerate() {
            *a = data.gl[i] == data.gu[i] || significant(lambda[i]);
        }
        for (j, a) in self.active_variables.iter_mut().enumerate() {
            *a = data.zl[j] == data.zu[j] || significant(lower[j]) || significant(upper[j]);
        }
    }

    /// Builds `P` from the exact Hessian in `blocks`: `W` if it is positive
    /// definite, else `W + ρ J_Eᵀ J_E` for the smallest `ρ` of a geometric
    /// search that is, else (or when `mirror` is set) `W` with its blocks'
    /// eigenvalues mirrored.
    pub fn convexify(
        &mut self,
        blocks: &mut BlockHessian,
        jac: &[f64],
        min_curvature: f64,
        mirror: bool,
    ) -> Convexification {
        let c = self.search(blocks, jac, min_curvature, mirror);
        crate::blocks::clear_upper_vector_state();
        c
    }

    fn search(
        &mut self,
        blocks: &mut BlockHessian,
        jac: &[f64],
        min_curvature: f64,
        mirror: bool,
    ) -> Convexification {
        self.assemble(blocks, jac, 0.0, 0.0);
        if self.factorises() {
            self.last_rho = 0.0;
            self.last_shift = 0.0;
            return Convexification::default();
        }
        let any_active = self
            .active_rows
            .iter()
            .chain(&self.active_variables)
            .any(|&a| a);
        if any_active && !mirror {
            // Scales: a Hessian without curvature (a linear objective with
            // zero multipliers) still needs some, so |W| counts as at least 1.
            let w_max = self
                .values
                .iter()
                .fold(0.0_f64, |a, v| a.max(v.abs()))
                .max(1.0);
            let j_max = jac.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let scale = w_max / (j_max * j_max).max(1e-8);
            let top = RHO_TOP * scale;
            let mut rho = (self.last_rho / 10.0).max(RHO_MIN * scale).min(top);
            loop {
                self.assemble(blocks, jac, rho, 0.0);
                if self.factorises() {
                    self.last_rho = rho;
                    self.last_shift = 0.0;
                    return Convexification {
                        rho,
                        ..Default::default()
                    };
                }
                if rho >= top {
                    break;
                }
                rho = (rho * 10.0).min(top);
            }
            // W is not positive definite on the active constraints' null
            // space: shift it there by the smallest δ I that makes it so, as
            // Ipopt's inertia correction does (δ from 1e-4 |W|, ×8).
            let base = 1e-4 * w_max;
            let mut shift = (self.last_shift / 4.0).max(base);
            while shift <= 1e8 * base {
                self.assemble(blocks, jac, top, shift);
                if self.factorises() {
                    self.last_rho = top;
                    self.last_shift = shift;
                    return Convexification {
                        rho: top,
                        shift,
                        modified_eigenvalues: 0,
                    };
                }
                shift *= 8.0;
            }
        }
        // Mirroring keeps at least 1e-4 max(1, |W|) of curvature: a floor
        // of 1e-8 let directions without curvature (free states of multiple
        // shooting) take steps of 1e30 (measured on the car).
        let w_ref = blocks.values.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
        let report = blocks.convexify(min_curvature.max(1e-4 * w_ref));
        self.assemble(blocks, jac, 0.0, 0.0);
        Convexification {
            modified_eigenvalues: report.modified_eigenvalues,
            ..Default::default()
        }
    }

    fn factorises(&mut self) -> bool {
        self.cholesky
            .positive_definite(self.n, &self.colptr, &self.rowval, &self.values)
    }

    /// The multipliers of `W`'s QP from those of `P`'s: `λ_i += ρ ∇g_iᵀd`
    /// for the augmented rows, `μ_U − μ_L += ρ d_j` for augmented bounds.
    #[allow(clippy::too_many_arguments)]
    pub fn correct_multipliers(
        &self,
        data: &NlpProblemData,
        jac: &[f64],
        d: &[f64],
        rho: f64,
        lambda: &mut [f64],
        lower: &mut [f64],
        upper: &mut [f64],
    ) {
        if rho == 0.0 {
            return;
        }
        let largest = lambda
            .iter()
            .chain(lower.iter())
            .chain(upper.iter())
            .fold(1.0_f64, |a, v| a.max(v.abs()));
        let significant = |m: f64| m.abs() > 1e-8 * largest;
        for (i, ks) in self.row_terms.iter().enumerate() {
            // An augmented inequality the QP left inactive keeps its zero
            // multiplier: a correction there would invent one, and with it
            // a sticky active-set estimate.
            let equality = data.gl[i] == data.gu[i];
            if self.active_rows[i] && (equality || significant(lambda[i])) {
                let jd: f64 = ks.iter().map(|&k| jac[k] * d[data.jac_cols[k]]).sum();
                lambda[i] += rho * jd;
            }
        }
        for j in 0..self.n {
            let fixed = data.zl[j] == data.zu[j];
            let active = significant(upper[j]) || significant(lower[j]);
            if self.active_variables[j] && (fixed || active) {
                let net = upper[j] - lower[j] + rho * d[j];
                upper[j] = net.max(0.0);
                lower[j] = (-net).max(0.0);
            }
        }
    }

    /// Forgets the searches' warm starts, so a solve does not depend on
    /// the ones before it.
    pub fn reset(&mut self) {
        self.last_rho = 0.0;
        self.last_shift = 0.0;
    }

    /// `P += δ I`.
    pub fn add_to_diagonal(&mut self, delta: f64) {
        for &e in &self.diagonal {
            self.values[e] += delta;
        }
    }

    /// `max |P_ij|`.
    pub fn max_abs(&self) -> f64 {
        self.values.iter().fold(0.0_f64, |a, v| a.max(v.abs()))
    }

    /// `xᵀ P x`.
    pub fn quadratic_form(&self, x: &[f64]) -> f64 {
        let mut total = 0.0;
        for c in 0..self.n {
            for e in self.colptr[c]..self.colptr[c + 1] {
                let r = self.rowval[e];
                let term = x[r] * self.values[e] * x[c];
                total += if r == c { term } else { 2.0 * term };
            }
        }
        total
    }
}

impl Cholesky {
    fn new(n: usize, colptr: &[usize], rowval: &[usize]) -> Self {
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, colptr, None, rowval);
        let mut etree = vec![0isize; n];
        let mut counts = vec![0usize; n];
        let mut stack = MemBuffer::new(StackReq::any_of(&[
            simplicial::prefactorize_symbolic_cholesky_scratch::<usize>(n, rowval.len()),
            simplicial::factorize_simplicial_symbolic_cholesky_scratch::<usize>(n),
        ]));
        let tree: EliminationTreeRef<'_, usize> = simplicial::prefactorize_symbolic_cholesky(
            &mut etree,
            &mut counts,
            pattern,
            MemStack::new(&mut stack),
        );
        let symbolic = simplicial::factorize_simplicial_symbolic_cholesky(
            pattern,
            tree,
            &counts,
            MemStack::new(&mut stack),
        )
        .ok();
        let len = symbolic.as_ref().map_or(0, |s| s.len_val());
        let numeric_stack = MemBuffer::new(simplicial::factorize_simplicial_numeric_llt_scratch::<
            usize,
            f64,
        >(n));
        Self {
            symbolic,
            l_values: vec![0.0; len],
            stack: numeric_stack,
        }
    }

    /// Whether the upper-triangle matrix `(colptr, rowval, values)` has a
    /// Cholesky factorisation (is positive definite).
    fn positive_definite(
        &mut self,
        n: usize,
        colptr: &[usize],
        rowval: &[usize],
        values: &[f64],
    ) -> bool {
        let Some(symbolic) = self.symbolic.as_ref() else {
            return false;
        };
        if values.iter().any(|v| !v.is_finite()) {
            return false;
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, colptr, None, rowval);
        let a = SparseColMatRef::new(pattern, values);
        simplicial::factorize_simplicial_numeric_llt(
            &mut self.l_values,
            a,
            LltRegularization {
                dynamic_regularization_delta: 0.0,
                dynamic_regularization_epsilon: 0.0,
            },
            symbolic,
            MemStack::new(&mut self.stack),
        )
        .is_ok()
    }
}
