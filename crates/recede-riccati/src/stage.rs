//! One stage's memory and its part of each pass of the interior point:
//! residuals, the Riccati factorisation, the backward and forward sweeps
//! of a Newton direction. Each pass is generic over the stage's
//! [`Shape`], so the solver runs it with the sizes as constants where
//! it can ([`crate::shape::with_shape`]); a pass is one function per
//! shape (not inlined into its callers: one call a stage costs nothing
//! beside its hundreds of flops, and each copy is compiled once).

use crate::block::{Parts, block_len, link, link_mut, parts};
use crate::dense::{
    Dim, Dynamic, cholesky, copy, gemm_nn, gemm_tn_acc, gemm_tn_sym_acc, gemv_n, gemv_t_acc,
    solve_lower, solve_lower_matrix, solve_lower_transposed,
};
use crate::dims::OcpQpDims;
use crate::qp::StageData;
use crate::shape::{DynamicShape, Shape};

/// Pivots of a Cholesky factorisation at or below this fraction of their
/// diagonal entry (a few hundred units of round-off) count as not positive.
const PIVOT_FLOOR: f64 = 1e-13;

/// One inequality row in use, `σ a_rᵀ v ≥ d_r` (a finite box bound or
/// general bound), with everything the iteration keeps of it side by side:
/// a pass over the rows walks one slice.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Row {
    /// The variable (box row) or the row of `C` (general row).
    pub index: usize,
    /// `+1` for a lower bound, `−1` for an upper one.
    pub sign: f64,
    /// The `d_r` of `σ_r a_rᵀ v ≥ d_r`.
    pub bound: f64,
    /// The l1 penalty `ρ_r` of a soft row, `+∞` for a hard one.
    pub rho: f64,
    /// Slack `t ≥ 0` and multiplier `λ ≥ 0`.
    pub t: f64,
    pub lam: f64,
    /// A soft row's violation `s ≥ 0` and its multiplier `μ ≥ 0`.
    pub s: f64,
    pub mu: f64,
    /// `σ a_rᵀ v − d_r − t (+ s)`.
    pub rd: f64,
    /// A soft row's `ρ − λ − μ`.
    pub rs: f64,
    /// The complementarity target residual: `λ t` for the predictor,
    /// `λ t + Δλ Δt` for the corrector (the shift `σμ` apart).
    pub rm: f64,
    /// A soft row's, `μ s` (`+ Δμ Δs`).
    pub rms: f64,
    /// `1/t`, `1/λ`, a soft row's `1/s`, computed once per iteration.
    pub tinv: f64,
    pub laminv: f64,
    pub sinv: f64,
    /// The row's weight in the condensed Hessian: `λ/t` for a hard row,
    /// `W Z / (W + Z)` with `W = λ/t`, `Z = μ/s` for a soft one (its two
    /// barriers in series).
    pub weight: f64,
    /// The direction: `Δt`, `Δλ`, a soft row's `Δs`, `Δμ`.
    pub dt: f64,
    pub dlam: f64,
    pub ds: f64,
    pub dmu: f64,
}

impl Default for Row {
    fn default() -> Self {
        Self {
            index: 0,
            sign: 0.0,
            bound: 0.0,
            rho: f64::INFINITY,
            t: 0.0,
            lam: 0.0,
            s: 0.0,
            mu: 0.0,
            rd: 0.0,
            rs: 0.0,
            rm: 0.0,
            rms: 0.0,
            tinv: 0.0,
            laminv: 0.0,
            sinv: 0.0,
            weight: 0.0,
            dt: 0.0,
            dlam: 0.0,
            ds: 0.0,
            dmu: 0.0,
        }
    }
}

impl Row {
    /// Whether the row is soft.
    #[inline(always)]
    pub fn is_soft(&self) -> bool {
        self.rho.is_finite()
    }
}

/// The inequality rows of a stage in use: one per finite bound, the box
/// rows first, then the general ones; laid out at the start of a solve.
#[derive(Debug, Clone)]
pub(crate) struct Rows {
    /// Rows in use.
    pub ni: usize,
    /// Box rows among them.
    pub nb: usize,
    /// Soft rows among them.
    pub soft: usize,
    /// The rows, `ni` of them in use.
    pub row: Vec<Row>,
}

impl Rows {
    fn new(capacity: usize) -> Self {
        Self {
            ni: 0,
            nb: 0,
            soft: 0,
            row: vec![Row::default(); capacity],
        }
    }

    /// Lays out the rows of the finite bounds of `s`.
    pub fn build(&mut self, s: &StageData) {
        let r = self.push(0, &s.lb, &s.ub, None);
        self.nb = r;
        self.ni = self.push(r, &s.lg, &s.ug, Some(&s.penalty));
        self.soft = self.row[..self.ni].iter().filter(|r| r.is_soft()).count();
    }

    /// Appends a row for each finite entry of `lower` and `upper` from row
    /// `r` on, with the rows' penalties (`None`: hard); returns the next
    /// free row.
    fn push(
        &mut self,
        mut r: usize,
        lower: &[f64],
        upper: &[f64],
        penalty: Option<&[f64]>,
    ) -> usize {
        for (i, (&l, &u)) in lower.iter().zip(upper).enumerate() {
            for (bound, sign) in [(l, 1.0), (-u, -1.0)] {
                if bound.is_finite() {
                    self.row[r] = Row {
                        index: i,
                        sign,
                        bound,
                        rho: penalty.map_or(f64::INFINITY, |p| p[i]),
                        ..Row::default()
                    };
                    r += 1;
                }
            }
        }
        r
    }

    /// The rows in use.
    #[inline(always)]
    pub fn active(&self) -> &[Row] {
        &self.row[..self.ni]
    }

    /// The rows in use, to change.
    #[inline(always)]
    pub fn active_mut(&mut self) -> &mut [Row] {
        &mut self.row[..self.ni]
    }

    /// The soft rows (none, at the cost of one comparison, on a stage
    /// without any).
    #[inline(always)]
    pub fn soft_rows(&self) -> impl Iterator<Item = &Row> {
        let end = if self.soft > 0 { self.ni } else { self.nb };
        self.row[self.nb..end].iter().filter(|r| r.is_soft())
    }

    /// The rows in use: the box rows, and the general ones.
    #[inline(always)]
    pub fn split_mut(&mut self) -> (&mut [Row], &mut [Row]) {
        self.row[..self.ni].split_at_mut(self.nb)
    }

    /// `out += alpha Σ_r σ_r a_r w(row_r)` (`alpha Dᵀ w`); `tmp` holds `ng`
    /// values.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add_transposed<V: Dim>(
        &self,
        v: V,
        ng: usize,
        d: &[f64],
        alpha: f64,
        w: impl Fn(&Row) -> f64,
        out: &mut [f64],
        tmp: &mut [f64],
    ) {
        let (boxes, general) = self.row[..self.ni].split_at(self.nb);
        for row in boxes {
            out[row.index] += alpha * row.sign * w(row);
        }
        if !general.is_empty() {
            tmp[..ng].fill(0.0);
            for row in general {
                tmp[row.index] += row.sign * w(row);
            }
            gemv_t_acc(Dynamic(ng), v, alpha, d, &tmp[..ng], out);
        }
    }
}

/// Per-stage memory: iterate, residuals, directions, Riccati factors and
/// a copy of the stage's QP data in one block ([`crate::block`]), the
/// inequality rows' in [`Rows`].
#[derive(Debug, Clone)]
pub(crate) struct StageWork {
    pub nx: usize,
    pub nu: usize,
    pub nv: usize,
    pub ng: usize,
    pub nx1: usize,
    pub rows: Rows,
    /// The parts of [`crate::block::Parts`].
    pub block: Vec<f64>,
    /// `C v` (or `C Δv`), and scratch of `ng` values.
    pub cv: Vec<f64>,
    /// Scratch of `max(nv, nx1, ng)` values.
    pub tmp: Vec<f64>,
    /// `L₀` of `P₀` when `x_0` is free.
    pub l0: Vec<f64>,
}

impl StageWork {
    pub fn new(dims: &OcpQpDims, k: usize) -> Self {
        let (nx, nu, nv, ng) = (dims.nx(k), dims.nu(k), dims.nv(k), dims.ng(k));
        let nx1 = if k < dims.horizon() {
            dims.nx(k + 1)
        } else {
            0
        };
        let ni = 2 * nv + 2 * ng;
        Self {
            nx,
            nu,
            nv,
            ng,
            nx1,
            rows: Rows::new(ni),
            block: vec![0.0; block_len(nu, nx, nx1)],
            cv: vec![0.0; ng],
            tmp: vec![0.0; nv.max(nx1).max(ng)],
            l0: if k == 0 {
                vec![0.0; nx * nx]
            } else {
                Vec::new()
            },
        }
    }

    /// The stage's shape with its sizes at run time (for the code outside
    /// the passes).
    pub fn shape(&self) -> DynamicShape {
        DynamicShape {
            u: self.nu,
            x: self.nx,
            x1: self.nx1,
        }
    }

    /// The block's parts, the sizes at run time.
    pub fn parts(&mut self) -> Parts<'_> {
        parts(self.shape(), &mut self.block)
    }

    /// The stage's QP data copied into the block, and its rows laid out.
    pub fn load(&mut self, s: &StageData) {
        let p = self.parts();
        p.h.copy_from_slice(&s.h);
        p.g.copy_from_slice(&s.g);
        p.a.copy_from_slice(&s.a);
        p.b.copy_from_slice(&s.b);
        p.c.copy_from_slice(&s.c);
        self.rows.build(s);
    }

    /// `σ_r a_rᵀ v − d_r` for every row at the current iterate, into `rd`.
    pub fn constraint_values(&mut self, s: &StageData) {
        let (ng, nv) = (self.ng, self.nv);
        let v = &*parts(self.shape(), &mut self.block).v;
        gemv_n(Dynamic(ng), Dynamic(nv), 1.0, &s.d, v, &mut self.cv, false);
        let (boxes, general) = self.rows.split_mut();
        for row in boxes {
            row.rd = row.sign * v[row.index] - row.bound;
        }
        for row in general {
            row.rd = row.sign * self.cv[row.index] - row.bound;
        }
    }
}

/// `x_{k+1} = A x + B u + b` from stage `w`'s iterate, into `x1`.
#[inline(never)]
pub(crate) fn rollout<S: Shape>(sh: S, w: &mut StageWork, x1: &mut [f64]) {
    let (u, x, n1) = (sh.u(), sh.x(), sh.x1());
    let nu = u.n();
    let p = parts(sh, &mut w.block);
    copy(n1, p.c, x1);
    gemv_n(n1, x, 1.0, p.a, &p.v[nu..], x1, true);
    gemv_n(n1, u, 1.0, p.b, &p.v[..nu], x1, true);
}

/// A stage's part of the residual norms ([`residuals`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StageNorms {
    /// `max |r_v|`.
    pub stationarity: f64,
    /// `max |r_b|`.
    pub equality: f64,
    /// `max |r_d|`.
    pub inequality: f64,
    /// `max |π|, λ`.
    pub dual: f64,
    /// `Σ λ t + Σ μ s`.
    pub complementarity_sum: f64,
    /// `max λ t, μ s`.
    pub complementarity: f64,
    /// `max |ρ − λ − μ| / max(1, ρ)` over the soft rows.
    pub soft: f64,
    /// The sum of every residual: not finite when one of them is not
    /// (the maxima above skip NaN).
    pub probe: f64,
}

/// `max(acc, |x|)`; a NaN `x` leaves `acc` (one comparison, no branch on
/// NaN: [`StageNorms::probe`] catches those).
#[inline(always)]
pub(crate) fn max_abs(acc: f64, x: f64) -> f64 {
    let a = x.abs();
    if a > acc { a } else { acc }
}

/// `max |x_i|` and `Σ x_i`.
#[inline(always)]
fn max_abs_sum(x: &[f64]) -> (f64, f64) {
    x.iter()
        .fold((0.0, 0.0), |(m, sum), &r| (max_abs(m, r), sum + r))
}

/// The stage's variables and dynamics multipliers moved along the
/// direction, the variables by `alpha.primal`, the multipliers by
/// `alpha.dual` (both 0: not at all; the rows' slacks and multipliers move
/// in the residuals' pass).
#[inline(always)]
fn advance(p: &mut Parts<'_>, alpha: Step) {
    let Step { primal, dual } = alpha;
    if primal == 0.0 && dual == 0.0 {
        return;
    }
    axpy(primal, p.dv, p.v);
    axpy(dual, p.dpi, p.pi);
}

/// Step lengths: the primal one (`v`, `t`, `s`) and the dual one (`π`,
/// `λ`, `μ`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Step {
    pub primal: f64,
    pub dual: f64,
}

impl Step {
    /// Both the same.
    pub fn both(alpha: f64) -> Self {
        Self {
            primal: alpha,
            dual: alpha,
        }
    }
    /// The shorter of the two.
    pub fn min(self) -> f64 {
        self.primal.min(self.dual)
    }
    /// Each the shorter of its own and `other`'s.
    pub fn min_with(self, other: Step) -> Self {
        Self {
            primal: self.primal.min(other.primal),
            dual: self.dual.min(other.dual),
        }
    }
}

#[inline(always)]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// The rows' part of [`StageNorms`], summed row by row.
#[derive(Debug, Clone, Copy, Default)]
struct RowSums {
    dual: f64,
    complementarity_sum: f64,
    complementarity: f64,
    soft_sum: f64,
    inequality: f64,
    inequality_sum: f64,
    soft: f64,
}

impl RowSums {
    /// A row's `r_d` into the inequality norm and sum.
    #[inline(always)]
    fn add_inequality(&mut self, rd: f64) {
        self.inequality = max_abs(self.inequality, rd);
        self.inequality_sum += rd;
    }
}

/// A hard row's slack and multiplier advanced by `alpha` (if `moving`),
/// then its residual `r_d` (`a = σ aᵀv`), the predictor's target
/// `r_m = λ t`, the inverses and the weight `λ/t`.
#[inline(always)]
fn row_residual(row: &mut Row, a: f64, moving: bool, alpha: Step, sums: &mut RowSums) {
    if moving {
        row.t += alpha.primal * row.dt;
        row.lam += alpha.dual * row.dlam;
    }
    row.rd = a - (row.bound + row.t);
    sums.dual = max_abs(sums.dual, row.lam);
    let product = row.lam * row.t;
    row.rm = product;
    sums.complementarity_sum += product;
    sums.complementarity = max_abs(sums.complementarity, product);
    row.tinv = 1.0 / row.t;
    row.laminv = 1.0 / row.lam;
    row.weight = row.lam * row.tinv;
}

/// [`row_residual`] for a soft row: also its violation and multiplier
/// advanced, `r_d` with `+ s`, `r_s = ρ − λ − μ`, `r_ms = μ s`, `1/s` and
/// the two barriers' weight in series.
#[inline(never)]
fn soft_row_residual(row: &mut Row, a: f64, moving: bool, alpha: Step, sums: &mut RowSums) {
    if moving {
        row.s += alpha.primal * row.ds;
        row.mu += alpha.dual * row.dmu;
    }
    row_residual(row, a, moving, alpha, sums);
    row.rd += row.s;
    row.rs = row.rho - row.lam - row.mu;
    sums.soft_sum += row.rs;
    // `μ s` joins the complementarity sum after every row's `λ t`
    // ([`residuals`]).
    let product = row.mu * row.s;
    row.rms = product;
    sums.complementarity = max_abs(sums.complementarity, product);
    sums.soft = max_abs(sums.soft, row.rs / row.rho.max(1.0));
    row.sinv = 1.0 / row.s;
    let (big_w, big_z) = (row.weight, row.mu * row.sinv);
    row.weight = big_w * big_z / (big_w + big_z);
}

/// The stage's iterate advanced by the steps `alpha` along the last
/// direction (its successor's already is), then its residuals: `r_v = H v + g + [Bᵀ; Aᵀ] π_{k+1} − [0; π_k] − Dᵀλ`,
/// `r_b = x_{k+1} − A x − B u − b`, `r_d = σ a_iᵀ v − d_i − t_i (+ s_i)`,
/// and a soft row's `r_s = ρ_i − λ_i − μ_i`; with them what the next
/// Newton systems need of the rows: `1/t`, `1/λ`, `1/s`, the weights of
/// the condensed Hessian and the predictor's complementarity target
/// `r_m = λ t` (`μ s`). Returns the stage's part of the norms.
/// `has_pi`: the stage's states have a dynamics multiplier (`k > 0`).
#[inline(never)]
pub(crate) fn residuals<S: Shape>(
    sh: S,
    w: &mut StageWork,
    next: Option<&StageWork>,
    s: &StageData,
    has_pi: bool,
    alpha: Step,
) -> StageNorms {
    let (u, x, n1, v) = (sh.u(), sh.x(), sh.x1(), sh.v());
    let (nu, nx) = (u.n(), x.n());
    let mut p = parts(sh, &mut w.block);
    advance(&mut p, alpha);
    let mut norms = StageNorms::default();
    let wv = &*p.v;
    // The rows first (their slacks and multipliers advanced here), then
    // the stationarity, which needs their multipliers.
    gemv_n(Dynamic(w.ng), v, 1.0, &s.d, wv, &mut w.cv, false);
    let mut sums = RowSums::default();
    let moving = alpha.primal != 0.0 || alpha.dual != 0.0;
    let (boxes, general) = w.rows.split_mut();
    for row in boxes {
        let a = row.sign * wv[row.index];
        row_residual(row, a, moving, alpha, &mut sums);
        sums.add_inequality(row.rd);
    }
    for row in general {
        let a = row.sign * w.cv[row.index];
        if row.is_soft() {
            soft_row_residual(row, a, moving, alpha, &mut sums);
        } else {
            row_residual(row, a, moving, alpha, &mut sums);
        }
        sums.add_inequality(row.rd);
    }
    // The soft rows' `μ s` after every row's `λ t`: the sum's order is the
    // iteration's (its rounding moves σ, and the SQP's path with it).
    for row in w.rows.soft_rows() {
        sums.complementarity_sum += row.rms;
    }
    let RowSums {
        dual,
        complementarity_sum: sum,
        complementarity: largest,
        soft_sum: rs_sum,
        inequality,
        inequality_sum: rd_sum,
        soft,
    } = sums;
    let rv = &mut *p.rv;
    copy(v, p.g, rv);
    gemv_n(v, v, 1.0, p.h, wv, rv, true);
    if let Some(next) = next {
        let next = link(n1, next.nu, &next.block);
        gemv_t_acc(n1, u, 1.0, p.b, next.pi, &mut rv[..nu]);
        gemv_t_acc(n1, x, 1.0, p.a, next.pi, &mut rv[nu..]);
        let rb = &mut *p.rb;
        for i in 0..n1.n() {
            rb[i] = next.x[i] - p.c[i];
        }
        gemv_n(n1, x, -1.0, p.a, &wv[nu..], rb, true);
        gemv_n(n1, u, -1.0, p.b, &wv[..nu], rb, true);
        (norms.equality, norms.probe) = max_abs_sum(rb);
    }
    let pi = &*p.pi;
    if has_pi {
        for i in 0..nx {
            rv[nu + i] -= pi[i];
        }
    }
    let (pi_max, pi_sum) = max_abs_sum(pi);
    w.rows
        .add_transposed(v, w.ng, &s.d, -1.0, |row| row.lam, rv, &mut w.tmp);
    let rv_sum;
    (norms.stationarity, rv_sum) = max_abs_sum(rv);
    norms.inequality = inequality;
    norms.soft = soft;
    norms.dual = max_abs(dual, pi_max);
    norms.probe += pi_sum + rv_sum + rd_sum + sum + rs_sum;
    norms.complementarity_sum = sum;
    norms.complementarity = largest;
    norms
}

/// The stage's step of the backward recursion on the matrices:
/// `Ĥ = H + δ I + Dᵀ W D` (`W` the rows' weights), `R̃ = R + BᵀP_{k+1}B = L Lᵀ`, `Y = L⁻¹ S̃`,
/// `P = Q̃ − YᵀY`; with `first`, also `P₀ = L₀ L₀ᵀ` for a free `x_0`.
/// `false` when `R̃` (or `P₀`) is not positive definite.
#[inline(never)]
pub(crate) fn factor<S: Shape>(
    sh: S,
    w: &mut StageWork,
    next: Option<&StageWork>,
    s: &StageData,
    delta: f64,
    first: bool,
) -> bool {
    let (u, x, n1, v) = (sh.u(), sh.x(), sh.x1(), sh.v());
    let (nu, nx, nv, ng) = (u.n(), x.n(), v.n(), w.ng);
    let parts = parts(sh, &mut w.block);
    // R̃ into l, S̃ into y, Q̃ into p: the blocks of H, the shift on the
    // diagonal, then the rows' weights.
    let (l, y, p, h) = (parts.l, parts.y, parts.p, &*parts.h);
    for i in 0..nu {
        for j in 0..nu {
            l[i * nu + j] = h[i * nv + j];
        }
        for j in 0..nx {
            y[i * nx + j] = h[i * nv + nu + j];
        }
        l[i * nu + i] += delta;
    }
    for i in 0..nx {
        for j in 0..nx {
            p[i * nx + j] = h[(nu + i) * nv + nu + j];
        }
        p[i * nx + i] += delta;
    }
    let (boxes, general) = w.rows.active().split_at(w.rows.nb);
    for row in boxes {
        let i = row.index;
        if i < nu {
            l[i * nu + i] += row.weight;
        } else {
            p[(i - nu) * nx + i - nu] += row.weight;
        }
    }
    if !general.is_empty() {
        // The general rows' weights, per row of C, into cv (free here),
        // then `Dᵀ W D` into the blocks (its lower-left block is `S̃ᵀ`'s).
        let cv = &mut w.cv[..ng];
        cv.fill(0.0);
        for row in general {
            cv[row.index] += row.weight;
        }
        for j in 0..ng {
            let wj = cv[j];
            if wj != 0.0 {
                let row = &s.d[j * nv..(j + 1) * nv];
                let (ru, rx) = row.split_at(nu);
                for a in 0..nu {
                    let ra = wj * ru[a];
                    for b in 0..nu {
                        l[a * nu + b] += ra * ru[b];
                    }
                    for b in 0..nx {
                        y[a * nx + b] += ra * rx[b];
                    }
                }
                for a in 0..nx {
                    let ra = wj * rx[a];
                    for b in 0..nx {
                        p[a * nx + b] += ra * rx[b];
                    }
                }
            }
        }
    }
    if let Some(next) = next {
        let pn = link(n1, next.nu, &next.block).p;
        let (a, b, pa, pb) = (&*parts.a, &*parts.b, parts.pa, parts.pb);
        gemm_nn(n1, x, n1, pn, a, pa, false);
        gemm_nn(n1, u, n1, pn, b, pb, false);
        gemm_tn_acc(u, u, n1, 1.0, b, pb, l);
        gemm_tn_acc(u, x, n1, 1.0, b, pa, y);
        gemm_tn_sym_acc(x, n1, 1.0, a, pa, p);
    }
    if nu > 0 {
        if !cholesky(u, l, PIVOT_FLOOR) {
            return false;
        }
        solve_lower_matrix(u, x, l, y);
        gemm_tn_sym_acc(x, u, -1.0, y, y, p);
    }
    if first && nx > 0 {
        w.l0.copy_from_slice(p);
        if !cholesky(x, &mut w.l0, PIVOT_FLOOR) {
            return false;
        }
    }
    true
}

/// A row's term `q` of the condensed gradient `ĝ = r_v + Dᵀq` for the
/// complementarity target `r_m − shift`: `(λ r_d + r_m − shift)/t` for a
/// hard row; a soft row's also eliminates its `Δs`, `Δμ`:
/// `(q Z − W (r_s + (r_ms − shift)/s)) / (W + Z)`.
#[inline(always)]
fn row_gradient(row: &Row, shift: f64) -> f64 {
    let q = (row.lam * row.rd + (row.rm - shift)) * row.tinv;
    if row.is_soft() {
        let big_w = row.lam * row.tinv;
        let big_z = row.mu * row.sinv;
        let e = row.rs + (row.rms - shift) * row.sinv;
        (q * big_z - big_w * e) / (big_w + big_z)
    } else {
        q
    }
}

/// The stage's step of the backward sweep of a Newton direction for the
/// complementarity target `r_m − shift` (`rm`, `rms` hold `r_m`):
/// `ĝ = r_v + Dᵀq` with `q = (λ r_d + r_m − shift)/t`
/// for a hard row (a soft row's `q` also eliminates its `Δs`, `Δμ`), then
/// `y = L⁻¹(r̃ + Bᵀ m)` and `p = q̃ + Aᵀ m − Yᵀ y` with
/// `m = p_{k+1} − P_{k+1} r_b`.
#[inline(never)]
pub(crate) fn sweep_backward<S: Shape>(
    sh: S,
    w: &mut StageWork,
    next: Option<&StageWork>,
    s: &StageData,
    shift: f64,
) {
    let (u, x, n1, v) = (sh.u(), sh.x(), sh.x1(), sh.v());
    let nu = u.n();
    let p = parts(sh, &mut w.block);
    let gg = p.gg;
    copy(v, p.rv, gg);
    w.rows.add_transposed(
        v,
        w.ng,
        &s.d,
        1.0,
        |row| row_gradient(row, shift),
        gg,
        &mut w.tmp,
    );
    let (yv, pv) = (p.yv, p.pv);
    copy(u, gg, yv);
    copy(x, &gg[nu..], pv);
    if let Some(next) = next {
        let next = link(n1, next.nu, &next.block);
        let m = p.m;
        copy(n1, next.pv, m);
        gemv_n(n1, n1, -1.0, next.p, p.rb, m, true);
        gemv_t_acc(n1, u, 1.0, p.b, m, yv);
        gemv_t_acc(n1, x, 1.0, p.a, m, pv);
    }
    if nu > 0 {
        solve_lower(u, p.l, yv);
        gemv_t_acc(u, x, -1.0, p.y, yv, pv);
    }
}

/// A row's `Δt = σ aᵀΔv + r_d` (`a` the first term, with a soft row's
/// `Δs`) and `Δλ = −(r_m − shift + λ Δt)/t`. The largest relative
/// decrease `−Δt/t`, `−Δλ/λ` so far (`fastest`) bounds the step at its
/// inverse: multiplications by the stored inverses and no branch (the
/// signs are data, mispredicted half the time).
/// With `predictor`, the corrector's target is set: `r_m = λ t + Δλ Δt`.
#[inline(always)]
fn row_direction(row: &mut Row, a: f64, shift: f64, fastest: &mut (f64, f64), predictor: bool) {
    let dt = a + row.rd;
    row.dt = dt;
    let dl = -((row.rm - shift) + row.lam * dt) * row.tinv;
    row.dlam = dl;
    fastest.0 = fastest.0.max(-dt * row.tinv);
    fastest.1 = fastest.1.max(-dl * row.laminv);
    if predictor {
        row.rm = row.lam * row.t + dl * dt;
    }
}

/// A soft row's violation step, from `r_s`'s equation:
/// `Δs = −(r_s + q + r_ms/s + W σaᵀΔv) / (W + Z)` (`a = σ aᵀΔv`), then
/// `Δμ`; `alpha` shortened to keep `s`, `μ` nonnegative; with
/// `predictor`, the corrector's target `r_ms = μ s + Δμ Δs` set. Returns
/// `Δs`.
#[inline(never)]
fn soft_row_direction(row: &mut Row, a: f64, shift: f64, alpha: &mut Step, predictor: bool) -> f64 {
    let big_w = row.lam * row.tinv;
    let big_z = row.mu * row.sinv;
    let rms = row.rms - shift;
    let q = (row.rm - shift + row.lam * row.rd) * row.tinv;
    let ds = -(row.rs + q + rms * row.sinv + big_w * a) / (big_w + big_z);
    row.ds = ds;
    row.dmu = -(rms + row.mu * ds) * row.sinv;
    if ds < 0.0 {
        alpha.primal = alpha.primal.min(-row.s / ds);
    }
    if row.dmu < 0.0 {
        alpha.dual = alpha.dual.min(-row.mu / row.dmu);
    }
    if predictor {
        row.rms = row.mu * row.s + row.dmu * ds;
    }
    ds
}

/// The stage's step of the forward sweep, its `Δx` already set:
/// `Δu = −L⁻ᵀ(Y Δx + y)`, then the next stage's `Δx_{k+1} = A Δx + B Δu − r_b`
/// and `Δπ_{k+1} = P_{k+1} Δx_{k+1} + p_{k+1}`, and this stage's
/// `Δt = D Δv + r_d (+ Δs)`, `Δλ = −(r_m − shift + λ Δt)/t` (a soft row's `Δs`,
/// `Δμ` first). Returns the largest primal `α` that keeps `t + α Δt`
/// (and `s + α Δs`) nonnegative and the largest dual one for `λ + α Δλ`
/// (and `μ + α Δμ`), each infinite if every length does. With
/// `predictor`, the corrector's target `r_m = λ t + Δλ Δt` is set.
#[inline(never)]
pub(crate) fn sweep_forward<S: Shape>(
    sh: S,
    w: &mut StageWork,
    next: Option<&mut StageWork>,
    s: &StageData,
    shift: f64,
    predictor: bool,
) -> Step {
    let (u, x, n1, v) = (sh.u(), sh.x(), sh.x1(), sh.v());
    let nu = u.n();
    let p = parts(sh, &mut w.block);
    let dv = p.dv;
    if nu > 0 {
        let (du, dx) = dv.split_at_mut(nu);
        copy(u, p.yv, du);
        gemv_n(u, x, 1.0, p.y, dx, du, true);
        for d in du.iter_mut() {
            *d = -*d;
        }
        solve_lower_transposed(u, p.l, du);
    }
    if let Some(next) = next {
        let next = link_mut(n1, next.nu, &mut next.block);
        let dx1 = next.dx;
        for i in 0..n1.n() {
            dx1[i] = -p.rb[i];
        }
        gemv_n(n1, x, 1.0, p.a, &dv[nu..], dx1, true);
        gemv_n(n1, u, 1.0, p.b, &dv[..nu], dx1, true);
        copy(n1, next.pv, next.dpi);
        gemv_n(n1, n1, 1.0, next.p, dx1, next.dpi, true);
    }
    gemv_n(Dynamic(w.ng), v, 1.0, &s.d, dv, &mut w.cv, false);
    let mut alpha = Step::both(f64::INFINITY);
    let mut fastest = (0.0f64, 0.0f64);
    let (boxes, general) = w.rows.split_mut();
    for row in boxes {
        let a = row.sign * dv[row.index];
        row_direction(row, a, shift, &mut fastest, predictor);
    }
    for row in general {
        let mut a = row.sign * w.cv[row.index];
        if row.is_soft() {
            a += soft_row_direction(row, a, shift, &mut alpha, predictor);
        }
        row_direction(row, a, shift, &mut fastest, predictor);
    }
    let (fastest_t, fastest_l) = fastest;
    if fastest_t > 0.0 {
        alpha.primal = alpha.primal.min(1.0 / fastest_t);
    }
    if fastest_l > 0.0 {
        alpha.dual = alpha.dual.min(1.0 / fastest_l);
    }
    alpha
}
