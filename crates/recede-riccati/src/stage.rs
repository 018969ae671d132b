//! One stage's memory and its part of each pass of the interior point:
//! residuals, the Riccati factorisation, the backward and forward sweeps
//! of a Newton direction. Each pass is generic over the stage's
//! [`Shape`], so the solver runs it with the sizes as constants where
//! it can ([`crate::shape::with_shape`]); a pass is one function per
//! shape (not inlined into its callers: one call a stage costs nothing
//! beside its hundreds of flops, and each copy is compiled once).

use crate::dense::{
    Dim, Dynamic, cholesky, copy, gemm_nn, gemm_tn_acc, gemm_tn_sym_acc, gemv_n, gemv_t_acc,
    solve_lower, solve_lower_matrix, solve_lower_transposed,
};
use crate::dims::OcpQpDims;
use crate::qp::StageData;
use crate::shape::Shape;

/// Pivots of a Cholesky factorisation at or below this fraction of their
/// diagonal entry (a few hundred units of round-off) count as not positive.
const PIVOT_FLOOR: f64 = 1e-13;

/// The inequality rows of a stage in use: one per finite bound, the box
/// rows first, then the general ones; laid out at the start of a solve.
#[derive(Debug, Clone)]
pub(crate) struct Rows {
    /// Rows in use.
    pub ni: usize,
    /// Box rows among them.
    pub nb: usize,
    /// Per row: the variable (box) or the row of `C` (general).
    pub index: Vec<usize>,
    /// Per row: `+1` for a lower bound, `−1` for an upper one.
    pub sign: Vec<f64>,
    /// Per row: the `d_r` of `σ_r a_rᵀ v ≥ d_r`.
    pub bound: Vec<f64>,
    /// Per row: the l1 penalty `ρ_r` of a soft row, `+∞` for a hard one.
    pub rho: Vec<f64>,
    /// Soft rows among them.
    pub soft: usize,
}

impl Rows {
    fn new(capacity: usize) -> Self {
        Self {
            ni: 0,
            nb: 0,
            index: vec![0; capacity],
            sign: vec![0.0; capacity],
            bound: vec![0.0; capacity],
            rho: vec![f64::INFINITY; capacity],
            soft: 0,
        }
    }

    /// Lays out the rows of the finite bounds of `s`.
    pub fn build(&mut self, s: &StageData) {
        let r = self.push(0, &s.lb, &s.ub, None);
        self.nb = r;
        self.ni = self.push(r, &s.lg, &s.ug, Some(&s.penalty));
        self.soft = self.rho[..self.ni].iter().filter(|p| p.is_finite()).count();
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
                    self.index[r] = i;
                    self.sign[r] = sign;
                    self.bound[r] = bound;
                    self.rho[r] = penalty.map_or(f64::INFINITY, |p| p[i]);
                    r += 1;
                }
            }
        }
        r
    }

    /// Whether row `r` is soft.
    #[inline(always)]
    pub fn is_soft(&self, r: usize) -> bool {
        self.rho[r].is_finite()
    }

    /// The soft rows (none, at the cost of one comparison, on a stage
    /// without any).
    #[inline(always)]
    pub fn soft_rows(&self) -> SoftRows<'_> {
        let end = if self.soft > 0 { self.ni } else { self.nb };
        SoftRows {
            rho: &self.rho[..end],
            next: self.nb,
        }
    }

    /// Whether row `r` is a box row of a lower bound, a box row of an
    /// upper one, a general row's lower bound or its upper one.
    pub fn kind(&self, r: usize) -> (bool, bool) {
        (r < self.nb, self.sign[r] > 0.0)
    }

    /// `σ_r a_rᵀ x` for every row, into `out` (`cx` is `C x`).
    #[inline(always)]
    fn times(&self, x: &[f64], cx: &[f64], out: &mut [f64]) {
        for r in 0..self.nb {
            out[r] = self.sign[r] * x[self.index[r]];
        }
        for r in self.nb..self.ni {
            out[r] = self.sign[r] * cx[self.index[r]];
        }
    }

    /// `out += alpha Σ_r σ_r a_r w_r` (`alpha Dᵀ w`); `tmp` holds `ng`
    /// values.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add_transposed<V: Dim>(
        &self,
        v: V,
        ng: usize,
        d: &[f64],
        alpha: f64,
        w: &[f64],
        out: &mut [f64],
        tmp: &mut [f64],
    ) {
        for r in 0..self.nb {
            out[self.index[r]] += alpha * self.sign[r] * w[r];
        }
        if self.ni > self.nb {
            tmp[..ng].fill(0.0);
            for r in self.nb..self.ni {
                tmp[self.index[r]] += self.sign[r] * w[r];
            }
            gemv_t_acc(Dynamic(ng), v, alpha, d, &tmp[..ng], out);
        }
    }
}

/// The indices of a stage's soft rows, from [`Rows::soft_rows`].
pub(crate) struct SoftRows<'a> {
    rho: &'a [f64],
    next: usize,
}

impl Iterator for SoftRows<'_> {
    type Item = usize;

    #[inline(always)]
    fn next(&mut self) -> Option<usize> {
        while self.next < self.rho.len() {
            let r = self.next;
            self.next += 1;
            if self.rho[r].is_finite() {
                return Some(r);
            }
        }
        None
    }
}

/// Per-stage memory: iterate, residuals, directions, Riccati factors.
#[derive(Debug, Clone)]
pub(crate) struct StageWork {
    pub nx: usize,
    pub nu: usize,
    pub nv: usize,
    pub ng: usize,
    pub nx1: usize,
    pub rows: Rows,
    // Iterate.
    pub v: Vec<f64>,
    pub pi: Vec<f64>,
    pub t: Vec<f64>,
    pub lam: Vec<f64>,
    /// A soft row's violation `s ≥ 0` and its multiplier `μ ≥ 0`.
    pub s: Vec<f64>,
    pub mu: Vec<f64>,
    // Residuals.
    pub rv: Vec<f64>,
    pub rb: Vec<f64>,
    pub rd: Vec<f64>,
    pub cv: Vec<f64>,
    /// A soft row's `ρ − λ − μ`.
    pub rs: Vec<f64>,
    // Directions.
    pub dv: Vec<f64>,
    pub dpi: Vec<f64>,
    pub dt: Vec<f64>,
    pub dlam: Vec<f64>,
    pub dt_aff: Vec<f64>,
    pub dlam_aff: Vec<f64>,
    pub rm: Vec<f64>,
    pub ds: Vec<f64>,
    pub dmu: Vec<f64>,
    pub ds_aff: Vec<f64>,
    pub dmu_aff: Vec<f64>,
    /// A soft row's complementarity target residual (`μ s − target`).
    pub rms: Vec<f64>,
    // Riccati.
    pub gg: Vec<f64>,
    pub p: Vec<f64>,
    pub pv: Vec<f64>,
    l: Vec<f64>,
    y: Vec<f64>,
    yv: Vec<f64>,
    pa: Vec<f64>,
    pb: Vec<f64>,
    m: Vec<f64>,
    pub tmp: Vec<f64>,
    /// `L₀` of `P₀` when `x_0` is free.
    pub l0: Vec<f64>,
    /// Scratch of one value per inequality row.
    pub wni: Vec<f64>,
    /// `1 / t`, computed once per iteration.
    pub tinv: Vec<f64>,
    /// `1 / λ`, computed once per iteration.
    pub laminv: Vec<f64>,
    /// A soft row's `1 / s`, computed once per iteration.
    pub sinv: Vec<f64>,
    /// Each row's weight in the condensed Hessian: `λ/t` for a hard row,
    /// `W Z / (W + Z)` with `W = λ/t`, `Z = μ/s` for a soft one (its two
    /// barriers in series).
    pub weight: Vec<f64>,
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
        let z = |len: usize| vec![0.0; len];
        Self {
            nx,
            nu,
            nv,
            ng,
            nx1,
            rows: Rows::new(ni),
            v: z(nv),
            pi: z(nx),
            t: z(ni),
            lam: z(ni),
            s: z(ni),
            mu: z(ni),
            rv: z(nv),
            rb: z(nx1),
            rd: z(ni),
            cv: z(ng),
            rs: z(ni),
            dv: z(nv),
            dpi: z(nx),
            dt: z(ni),
            dlam: z(ni),
            dt_aff: z(ni),
            dlam_aff: z(ni),
            rm: z(ni),
            ds: z(ni),
            dmu: z(ni),
            ds_aff: z(ni),
            dmu_aff: z(ni),
            rms: z(ni),
            gg: z(nv),
            p: z(nx * nx),
            pv: z(nx),
            l: z(nu * nu),
            y: z(nu * nx),
            yv: z(nu),
            pa: z(nx1 * nx),
            pb: z(nx1 * nu),
            m: z(nx1),
            tmp: z(nv.max(nx1).max(ng)),
            l0: if k == 0 { z(nx * nx) } else { Vec::new() },
            wni: z(ni),
            tinv: z(ni),
            laminv: z(ni),
            sinv: z(ni),
            weight: z(ni),
        }
    }

    /// `σ_r a_rᵀ v − d_r` for every row at the current iterate, into `rd`.
    pub fn constraint_values(&mut self, s: &StageData) {
        gemv_n(
            Dynamic(self.ng),
            Dynamic(self.nv),
            1.0,
            &s.d,
            &self.v,
            &mut self.cv,
            false,
        );
        self.rows.times(&self.v, &self.cv, &mut self.rd);
        for r in 0..self.rows.ni {
            self.rd[r] -= self.rows.bound[r];
        }
    }
}

/// `x_{k+1} = A x + B u + b` from stage `w`'s iterate, into `x1`.
#[inline(never)]
pub(crate) fn rollout<S: Shape>(sh: S, w: &StageWork, s: &StageData, x1: &mut [f64]) {
    let (u, x, n1, v) = (sh.u(), sh.x(), sh.x1(), sh.v());
    let nu = u.n();
    let wv = &w.v[..v.n()];
    copy(n1, &s.c, x1);
    gemv_n(n1, x, 1.0, &s.a, &wv[nu..], x1, true);
    gemv_n(n1, u, 1.0, &s.b, &wv[..nu], x1, true);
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

/// The iterate moved along the direction, the primal variables and slacks
/// by `alpha.primal`, the multipliers by `alpha.dual` (both 0: not at
/// all).
#[inline(always)]
fn advance(w: &mut StageWork, nv: usize, nx: usize, alpha: Step) {
    let Step { primal, dual } = alpha;
    if primal == 0.0 && dual == 0.0 {
        return;
    }
    axpy(primal, &w.dv[..nv], &mut w.v[..nv]);
    axpy(dual, &w.dpi[..nx], &mut w.pi[..nx]);
    let ni = w.rows.ni;
    axpy(primal, &w.dt[..ni], &mut w.t[..ni]);
    axpy(dual, &w.dlam[..ni], &mut w.lam[..ni]);
    if w.rows.soft > 0 {
        for i in w.rows.soft_rows() {
            w.s[i] += primal * w.ds[i];
            w.mu[i] += dual * w.dmu[i];
        }
    }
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
    let (nu, nx, nv) = (u.n(), x.n(), v.n());
    advance(w, nv, nx, alpha);
    let mut norms = StageNorms::default();
    let wv = &w.v[..nv];
    let rv = &mut w.rv[..nv];
    copy(v, &s.g, rv);
    gemv_n(v, v, 1.0, &s.h, wv, rv, true);
    if let Some(next) = next {
        let pi1 = &next.pi[..n1.n()];
        gemv_t_acc(n1, u, 1.0, &s.b, pi1, &mut rv[..nu]);
        gemv_t_acc(n1, x, 1.0, &s.a, pi1, &mut rv[nu..]);
        let rb = &mut w.rb[..n1.n()];
        let (x1, c) = (&next.v[next.nu..next.nu + n1.n()], &s.c[..n1.n()]);
        for i in 0..n1.n() {
            rb[i] = x1[i] - c[i];
        }
        gemv_n(n1, x, -1.0, &s.a, &wv[nu..], rb, true);
        gemv_n(n1, u, -1.0, &s.b, &wv[..nu], rb, true);
        (norms.equality, norms.probe) = max_abs_sum(rb);
    }
    let pi = &w.pi[..nx];
    if has_pi {
        for i in 0..nx {
            rv[nu + i] -= pi[i];
        }
    }
    let (mut dual, pi_sum) = max_abs_sum(pi);
    w.rows
        .add_transposed(v, w.ng, &s.d, -1.0, &w.lam, rv, &mut w.tmp);
    let rv_sum;
    (norms.stationarity, rv_sum) = max_abs_sum(rv);
    gemv_n(Dynamic(w.ng), v, 1.0, &s.d, wv, &mut w.cv, false);
    w.rows.times(wv, &w.cv, &mut w.rd);
    let ni = w.rows.ni;
    let (rd, bound) = (&mut w.rd[..ni], &w.rows.bound[..ni]);
    let (t, lam) = (&w.t[..ni], &w.lam[..ni]);
    let (tinv, laminv) = (&mut w.tinv[..ni], &mut w.laminv[..ni]);
    let (weight, rm) = (&mut w.weight[..ni], &mut w.rm[..ni]);
    let (mut sum, mut largest, mut rs_sum) = (0.0, 0.0, 0.0);
    for r in 0..ni {
        rd[r] -= bound[r] + t[r];
        dual = max_abs(dual, lam[r]);
        let product = lam[r] * t[r];
        rm[r] = product;
        sum += product;
        largest = max_abs(largest, product);
        tinv[r] = 1.0 / t[r];
        laminv[r] = 1.0 / lam[r];
        weight[r] = lam[r] * tinv[r];
    }
    if w.rows.soft > 0 {
        for r in w.rows.soft_rows() {
            w.rd[r] += w.s[r];
            w.rs[r] = w.rows.rho[r] - w.lam[r] - w.mu[r];
            rs_sum += w.rs[r];
            let product = w.mu[r] * w.s[r];
            w.rms[r] = product;
            sum += product;
            largest = max_abs(largest, product);
            norms.soft = max_abs(norms.soft, w.rs[r] / w.rows.rho[r].max(1.0));
            w.sinv[r] = 1.0 / w.s[r];
            let (big_w, big_z) = (w.weight[r], w.mu[r] * w.sinv[r]);
            w.weight[r] = big_w * big_z / (big_w + big_z);
        }
    }
    let rd_sum;
    (norms.inequality, rd_sum) = max_abs_sum(&w.rd[..ni]);
    norms.dual = dual;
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
    next_p: Option<&[f64]>,
    s: &StageData,
    delta: f64,
    first: bool,
) -> bool {
    let (u, x, n1, v) = (sh.u(), sh.x(), sh.x1(), sh.v());
    let (nu, nx, nv, ng) = (u.n(), x.n(), v.n(), w.ng);
    // R̃ into l, S̃ into y, Q̃ into p: the blocks of H, the shift on the
    // diagonal, then the rows' weights.
    let (l, y, p) = (
        &mut w.l[..nu * nu],
        &mut w.y[..nu * nx],
        &mut w.p[..nx * nx],
    );
    let h = &s.h[..nv * nv];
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
    let rows = &w.rows;
    let (ni, nb) = (rows.ni, rows.nb);
    let weight = &w.weight[..ni];
    for (&i, wr) in rows.index[..nb].iter().zip(weight) {
        if i < nu {
            l[i * nu + i] += wr;
        } else {
            p[(i - nu) * nx + i - nu] += wr;
        }
    }
    if ni > nb {
        // The general rows' weights, per row of C, into cv (free here),
        // then `Dᵀ W D` into the blocks (its lower-left block is `S̃ᵀ`'s).
        let cv = &mut w.cv[..ng];
        cv.fill(0.0);
        for r in nb..ni {
            cv[rows.index[r]] += weight[r];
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
    if let Some(pn) = next_p {
        let (pa, pb) = (&mut w.pa[..], &mut w.pb[..]);
        gemm_nn(n1, x, n1, pn, &s.a, pa, false);
        gemm_nn(n1, u, n1, pn, &s.b, pb, false);
        gemm_tn_acc(u, u, n1, 1.0, &s.b, pb, l);
        gemm_tn_acc(u, x, n1, 1.0, &s.b, pa, y);
        gemm_tn_sym_acc(x, n1, 1.0, &s.a, pa, p);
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
    let (nu, nx, nv) = (u.n(), x.n(), v.n());
    let ni = w.rows.ni;
    let wni = &mut w.wni[..ni];
    for (((c, l), (d, m)), t) in wni
        .iter_mut()
        .zip(&w.lam[..ni])
        .zip(w.rd[..ni].iter().zip(&w.rm[..ni]))
        .zip(&w.tinv[..ni])
    {
        *c = (l * d + (m - shift)) * t;
    }
    if w.rows.soft > 0 {
        // A soft row: q' = (q Z − W (r_s + r_ms/s)) / (W + Z).
        for r in w.rows.soft_rows() {
            let big_w = w.lam[r] * w.tinv[r];
            let big_z = w.mu[r] * w.sinv[r];
            let e = w.rs[r] + (w.rms[r] - shift) * w.sinv[r];
            wni[r] = (wni[r] * big_z - big_w * e) / (big_w + big_z);
        }
    }
    let gg = &mut w.gg[..nv];
    copy(v, &w.rv, gg);
    w.rows
        .add_transposed(v, w.ng, &s.d, 1.0, wni, gg, &mut w.tmp);
    let (yv, pv) = (&mut w.yv[..nu], &mut w.pv[..nx]);
    copy(u, gg, yv);
    copy(x, &gg[nu..], pv);
    if let Some(next) = next {
        let m = &mut w.m[..n1.n()];
        copy(n1, &next.pv, m);
        gemv_n(n1, n1, -1.0, &next.p, &w.rb, m, true);
        gemv_t_acc(n1, u, 1.0, &s.b, m, yv);
        gemv_t_acc(n1, x, 1.0, &s.a, m, pv);
    }
    if nu > 0 {
        solve_lower(u, &w.l, yv);
        gemv_t_acc(u, x, -1.0, &w.y, yv, pv);
    }
}

/// The stage's step of the forward sweep, its `Δx` already set:
/// `Δu = −L⁻ᵀ(Y Δx + y)`, then the next stage's `Δx_{k+1} = A Δx + B Δu − r_b`
/// and `Δπ_{k+1} = P_{k+1} Δx_{k+1} + p_{k+1}`, and this stage's
/// `Δt = D Δv + r_d (+ Δs)`, `Δλ = −(r_m − shift + λ Δt)/t` (a soft row's `Δs`,
/// `Δμ` first). Returns the largest primal `α` that keeps `t + α Δt`
/// (and `s + α Δs`) nonnegative and the largest dual one for `λ + α Δλ`
/// (and `μ + α Δμ`), each infinite if every length does.
#[inline(never)]
pub(crate) fn sweep_forward<S: Shape>(
    sh: S,
    w: &mut StageWork,
    next: Option<&mut StageWork>,
    s: &StageData,
    shift: f64,
) -> Step {
    let (u, x, n1, v) = (sh.u(), sh.x(), sh.x1(), sh.v());
    let (nu, nv) = (u.n(), v.n());
    let dv = &mut w.dv[..nv];
    if nu > 0 {
        let (du, dx) = dv.split_at_mut(nu);
        copy(u, &w.yv, du);
        gemv_n(u, x, 1.0, &w.y, dx, du, true);
        for d in du.iter_mut() {
            *d = -*d;
        }
        solve_lower_transposed(u, &w.l, du);
    }
    if let Some(next) = next {
        let nnu = next.nu;
        let dx1 = &mut next.dv[nnu..nnu + n1.n()];
        let rb = &w.rb[..n1.n()];
        for i in 0..n1.n() {
            dx1[i] = -rb[i];
        }
        gemv_n(n1, x, 1.0, &s.a, &dv[nu..], dx1, true);
        gemv_n(n1, u, 1.0, &s.b, &dv[..nu], dx1, true);
        let dpi = &mut next.dpi[..n1.n()];
        copy(n1, &next.pv, dpi);
        gemv_n(n1, n1, 1.0, &next.p, dx1, dpi, true);
    }
    gemv_n(Dynamic(w.ng), v, 1.0, &s.d, dv, &mut w.cv, false);
    let ni = w.rows.ni;
    let (dt, dlam) = (&mut w.dt[..ni], &mut w.dlam[..ni]);
    w.rows.times(dv, &w.cv, dt);
    let mut alpha = Step::both(f64::INFINITY);
    if w.rows.soft > 0 {
        // A soft row's violation first: from r_s's equation,
        // Δs = −(r_s + q + r_ms/s + W σaᵀΔv) / (W + Z), then Δμ.
        for r in w.rows.soft_rows() {
            let big_w = w.lam[r] * w.tinv[r];
            let big_z = w.mu[r] * w.sinv[r];
            let rms = w.rms[r] - shift;
            let q = (w.rm[r] - shift + w.lam[r] * w.rd[r]) * w.tinv[r];
            let ds = -(w.rs[r] + q + rms * w.sinv[r] + big_w * dt[r]) / (big_w + big_z);
            w.ds[r] = ds;
            w.dmu[r] = -(rms + w.mu[r] * ds) * w.sinv[r];
            dt[r] += ds;
            if ds < 0.0 {
                alpha.primal = alpha.primal.min(-w.s[r] / ds);
            }
            if w.dmu[r] < 0.0 {
                alpha.dual = alpha.dual.min(-w.mu[r] / w.dmu[r]);
            }
        }
    }
    // The largest relative decrease `−Δt/t`, `−Δλ/λ` of a hard row's slack
    // or multiplier bounds the step at its inverse: multiplications by the
    // stored inverses and no branch (the signs are data, mispredicted half
    // the time).
    let (mut fastest_t, mut fastest_l) = (0.0f64, 0.0f64);
    let (rd, rm, lam) = (&w.rd[..ni], &w.rm[..ni], &w.lam[..ni]);
    let (tinv, laminv) = (&w.tinv[..ni], &w.laminv[..ni]);
    for r in 0..ni {
        let dtr = dt[r] + rd[r];
        dt[r] = dtr;
        let dl = -((rm[r] - shift) + lam[r] * dtr) * tinv[r];
        dlam[r] = dl;
        fastest_t = fastest_t.max(-dtr * tinv[r]);
        fastest_l = fastest_l.max(-dl * laminv[r]);
    }
    if fastest_t > 0.0 {
        alpha.primal = alpha.primal.min(1.0 / fastest_t);
    }
    if fastest_l > 0.0 {
        alpha.dual = alpha.dual.min(1.0 / fastest_l);
    }
    alpha
}
