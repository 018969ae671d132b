//! The interior-point iteration (Mehrotra predictor–corrector) and its
//! Newton systems, solved by a Riccati recursion over the stages.
//!
//! Every inequality `i` of stage `k` (finite box bounds and general
//! constraint bounds, each side its own row `σ_i a_iᵀ v − d_i ≥ 0`) gets a
//! slack `t_i ≥ 0` and a multiplier `λ_i ≥ 0`. Eliminating `Δt` and `Δλ`
//! from the Newton system leaves an equality-constrained QP with the same
//! stages: `Ĥ_k = H_k + D_kᵀ (Λ/T) D_k` and a modified gradient. Its
//! solution is the Riccati recursion backward (`P_k`, the stage's reduced
//! Hessian `R̃_k = R + BᵀP_{k+1}B` factored by Cholesky) and a forward
//! sweep. The recursion needs `R̃_k ≻ 0` only, not `H_k ⪰ 0`: an indefinite
//! Hessian whose reduced Hessian on the dynamics' null space is positive
//! definite is solved with its own Newton step. Where the recursion finds
//! a `R̃_k` not positive definite, that Newton system (only) is shifted by
//! `δ I` over all variables, `δ` searched as Ipopt's inertia correction
//! does; the residuals stay those of the QP as given, so a converged solve
//! is a KKT point of the given QP, and near a solution whose active bounds
//! make the reduced Hessian positive definite (the barrier terms grow
//! there) the steps are exact Newton steps again. A shift in the last step
//! is reported. (Shifting only the failing stage's controls does not work:
//! an indefinite state Hessian makes `P_k` ever more negative backward
//! along the horizon, and the per-stage shifts measured on the car's SQP
//! grew from 8 at the end to 4800 at stage 0 while the step length fell to
//! 1e-11.)
//!
//! Memory is sized once from the dimensions ([`RiccatiSolver::new`]); a
//! solve allocates nothing.

use crate::dense::{
    cholesky, gemm_nn, gemm_tn_acc, gemv_n, gemv_t_acc, solve_lower, solve_lower_matrix,
    solve_lower_transposed,
};
use crate::dims::OcpQpDims;
use crate::error::QpError;
use crate::qp::{OcpQp, StageData};
use crate::settings::RiccatiSettings;
use crate::solution::{QpInfo, QpStatus, StageSolution};

/// Slacks and multipliers of a warm start are lifted to at least this.
const WARM_FLOOR: f64 = 1e-2;
/// Pivots of a Cholesky factorisation at or below this fraction of their
/// diagonal entry (a few hundred units of round-off) count as not positive.
const PIVOT_FLOOR: f64 = 1e-13;
/// Smallest step length before the iteration is declared stuck.
const MIN_STEP: f64 = 1e-14;

/// Per-stage memory: iterate, residuals, directions, Riccati factors.
#[derive(Debug, Clone)]
struct StageWork {
    nx: usize,
    nu: usize,
    nv: usize,
    ng: usize,
    nx1: usize,
    /// Inequality rows in use: one per finite bound, the box rows first
    /// (`nb` of them), then the general ones; set at the start of a solve.
    ni: usize,
    /// Box rows among them.
    nb: usize,
    /// Per row: the variable (box) or the row of `C` (general).
    row_index: Vec<usize>,
    /// Per row: `+1` for a lower bound, `−1` for an upper one.
    row_sign: Vec<f64>,
    // Iterate.
    v: Vec<f64>,
    pi: Vec<f64>,
    t: Vec<f64>,
    lam: Vec<f64>,
    // Residuals.
    rv: Vec<f64>,
    rb: Vec<f64>,
    rd: Vec<f64>,
    cv: Vec<f64>,
    // Directions.
    dv: Vec<f64>,
    dpi: Vec<f64>,
    dt: Vec<f64>,
    dlam: Vec<f64>,
    dt_aff: Vec<f64>,
    dlam_aff: Vec<f64>,
    rm: Vec<f64>,
    // Riccati.
    hh: Vec<f64>,
    gg: Vec<f64>,
    p: Vec<f64>,
    pv: Vec<f64>,
    l: Vec<f64>,
    y: Vec<f64>,
    yv: Vec<f64>,
    pa: Vec<f64>,
    pb: Vec<f64>,
    m: Vec<f64>,
    tmp: Vec<f64>,
    /// `L₀` of `P₀` when `x_0` is free.
    l0: Vec<f64>,
    /// Scratch of one value per inequality row.
    wni: Vec<f64>,
    /// `1 / t`, computed once per iteration.
    tinv: Vec<f64>,
}

impl StageWork {
    fn new(dims: &OcpQpDims, k: usize) -> Self {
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
            ni: 0,
            nb: 0,
            row_index: vec![0; ni],
            row_sign: z(ni),
            v: z(nv),
            pi: z(nx),
            t: z(ni),
            lam: z(ni),
            rv: z(nv),
            rb: z(nx1),
            rd: z(ni),
            cv: z(ng),
            dv: z(nv),
            dpi: z(nx),
            dt: z(ni),
            dlam: z(ni),
            dt_aff: z(ni),
            dlam_aff: z(ni),
            rm: z(ni),
            hh: z(nv * nv),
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
        }
    }

    /// Lays out the rows of the finite bounds of `s`: the box's, then the
    /// general constraints'.
    fn build_rows(&mut self, s: &StageData) {
        let mut r = 0;
        r = self.push_rows(r, &s.lb, &s.ub);
        self.nb = r;
        r = self.push_rows(r, &s.lg, &s.ug);
        self.ni = r;
    }

    /// Appends a row for each finite entry of `lower` and `upper` from row
    /// `r` on; returns the next free row.
    fn push_rows(&mut self, mut r: usize, lower: &[f64], upper: &[f64]) -> usize {
        for (i, (&l, &u)) in lower.iter().zip(upper).enumerate() {
            for (bound, sign) in [(l, 1.0), (u, -1.0)] {
                if bound.is_finite() {
                    self.row_index[r] = i;
                    self.row_sign[r] = sign;
                    r += 1;
                }
            }
        }
        r
    }

    /// The bound of row `r`, as the `d_r` of `σ_r a_rᵀ v ≥ d_r`.
    fn row_bound(&self, s: &StageData, r: usize) -> f64 {
        let (i, lower) = (self.row_index[r], self.row_sign[r] > 0.0);
        match (r < self.nb, lower) {
            (true, true) => s.lb[i],
            (true, false) => -s.ub[i],
            (false, true) => s.lg[i],
            (false, false) => -s.ug[i],
        }
    }

    /// `σ_r a_rᵀ x` for every row, into `out` (`cx` is `C x`).
    fn rows_times(&self, x: &[f64], cx: &[f64], out: &mut [f64]) {
        for r in 0..self.nb {
            out[r] = self.row_sign[r] * x[self.row_index[r]];
        }
        for r in self.nb..self.ni {
            out[r] = self.row_sign[r] * cx[self.row_index[r]];
        }
    }

    /// `out += Σ_r σ_r a_r w_r` (`Dᵀ w`).
    fn add_rows_transposed(&self, s: &StageData, w: &[f64], out: &mut [f64], tmp: &mut [f64]) {
        for r in 0..self.nb {
            out[self.row_index[r]] += self.row_sign[r] * w[r];
        }
        if self.ni > self.nb {
            tmp[..self.ng].fill(0.0);
            for r in self.nb..self.ni {
                tmp[self.row_index[r]] += self.row_sign[r] * w[r];
            }
            gemv_t_acc(self.ng, self.nv, 1.0, &s.d, &tmp[..self.ng], out);
        }
    }
}

/// Which point the iteration starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Start {
    Cold,
    Warm,
}

/// An interior-point solver for one size of OCP-structured QP, its memory
/// allocated once.
///
/// ```
/// use recede_riccati::{OcpQp, OcpQpDims, QpStatus, RiccatiSettings, RiccatiSolver};
/// // x_{k+1} = x_k + u_k from x_0 = 1 (so b_0 = 1), cost Σ ½(x² + u²), |u| ≤ 0.3.
/// let dims = OcpQpDims::uniform(10, 1, 1, 0).unwrap();
/// let mut qp = OcpQp::new(dims.clone());
/// for k in 0..=10 {
///     let s = qp.stage_mut(k);
///     s.h.iter_mut().for_each(|h| *h = 0.0);
///     if k < 10 {
///         s.b[0] = 1.0;
///         s.h[0] = 1.0;
///         s.lb[0] = -0.3;
///         s.ub[0] = 0.3;
///     }
///     match k {
///         0 => s.c[0] = 1.0,
///         10 => s.h[0] = 1.0,
///         _ => { s.a[0] = 1.0; s.h[3] = 1.0; }
///     }
/// }
/// let mut solver = RiccatiSolver::new(&dims, RiccatiSettings::default()).unwrap();
/// assert_eq!(solver.solve(&qp).unwrap(), QpStatus::Solved);
/// assert!((solver.solution(0).v[0] + 0.3).abs() < 1e-8); // the bound is active
/// ```
#[derive(Debug, Clone)]
pub struct RiccatiSolver {
    dims: OcpQpDims,
    settings: RiccatiSettings,
    stages: Vec<StageWork>,
    info: QpInfo,
    solution: Vec<StageSolution>,
    /// A previous solution is loaded (the warm start can use it).
    has_solution: bool,
    /// The shift `δ` of the last Newton system.
    delta: f64,
    /// The last nonzero `δ` of this solve (the next search starts below it).
    last_delta: f64,
}

/// Residual norms and the scales they are compared with.
#[derive(Debug, Clone, Copy, Default)]
struct Norms {
    stationarity: f64,
    equality: f64,
    inequality: f64,
    /// Mean complementarity (the barrier parameter).
    mu: f64,
    /// Largest complementarity product.
    complementarity: f64,
    /// Largest multiplier `|π|`, `λ`.
    dual: f64,
}

/// Sizes of the data the tolerances are relative to.
#[derive(Debug, Clone, Copy, Default)]
struct Scales {
    gradient: f64,
    dynamics: f64,
    bounds: f64,
    rows: usize,
}

impl RiccatiSolver {
    /// A solver for QPs of `dims`, with `settings` (checked).
    pub fn new(dims: &OcpQpDims, settings: RiccatiSettings) -> Result<Self, QpError> {
        settings.validate()?;
        let n = dims.horizon();
        let stages = (0..=n).map(|k| StageWork::new(dims, k)).collect();
        let solution = (0..=n)
            .map(|k| {
                let (nv, nx, ng) = (dims.nv(k), dims.nx(k), dims.ng(k));
                StageSolution {
                    v: vec![0.0; nv],
                    pi: vec![0.0; if k == 0 { 0 } else { nx }],
                    lam_lb: vec![0.0; nv],
                    lam_ub: vec![0.0; nv],
                    lam_lg: vec![0.0; ng],
                    lam_ug: vec![0.0; ng],
                }
            })
            .collect();
        Ok(Self {
            dims: dims.clone(),
            settings,
            stages,
            info: QpInfo::default(),
            solution,
            has_solution: false,
            delta: 0.0,
            last_delta: 0.0,
        })
    }

    /// The settings in force.
    pub fn settings(&self) -> &RiccatiSettings {
        &self.settings
    }

    /// Replaces the settings (checked).
    pub fn set_settings(&mut self, settings: RiccatiSettings) -> Result<(), QpError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The dimensions this solver is sized for.
    pub fn dims(&self) -> &OcpQpDims {
        &self.dims
    }

    /// Statistics of the last solve.
    pub fn info(&self) -> &QpInfo {
        &self.info
    }

    /// The solution of stage `k` from the last solve (the last iterate if it
    /// did not converge).
    pub fn solution(&self, k: usize) -> &StageSolution {
        &self.solution[k]
    }

    /// Solves `qp` from a cold start: controls at the point of their box
    /// nearest 0, states rolled out through the dynamics, slacks at
    /// `max(1, constraint value)`, multipliers 1.
    pub fn solve(&mut self, qp: &OcpQp) -> Result<QpStatus, QpError> {
        self.run(qp, Start::Cold)
    }

    /// Solves `qp` from the last solution (primal, dynamics multipliers),
    /// slacks and multipliers lifted off the boundary; a cold start when
    /// there is no previous solution.
    pub fn solve_warm(&mut self, qp: &OcpQp) -> Result<QpStatus, QpError> {
        let start = if self.has_solution {
            Start::Warm
        } else {
            Start::Cold
        };
        self.run(qp, start)
    }

    fn run(&mut self, qp: &OcpQp, start: Start) -> Result<QpStatus, QpError> {
        if qp.dims() != &self.dims {
            return Err(QpError::WrongDimensions(format!(
                "QP horizon {}, solver horizon {}",
                qp.dims().horizon(),
                self.dims.horizon()
            )));
        }
        qp.validate()?;
        let scales = self.initialise(qp, start);
        self.info = QpInfo::default();
        self.delta = 0.0;
        self.last_delta = 0.0;
        let s = self.settings.clone();
        let mut status = QpStatus::MaxIterations;
        let mut norms;
        let mut iterations = 0;
        loop {
            norms = self.residuals(qp);
            let finite = norms.stationarity.is_finite()
                && norms.equality.is_finite()
                && norms.inequality.is_finite()
                && norms.mu.is_finite()
                && norms.complementarity.is_finite();
            if !finite {
                status = QpStatus::NumericalError;
                break;
            }
            if self.converged(&norms, &scales, s.tolerance) {
                status = QpStatus::Solved;
                break;
            }
            // A certificate needs multipliers far above the gradient (its
            // residual `H v + g` must vanish relative to them): only then is
            // it worth computing.
            if norms.dual > 1e3 * scales.gradient.max(1.0)
                && self.farkas_certificate(qp, s.infeasibility_tolerance)
            {
                status = QpStatus::Infeasible;
                break;
            }
            if iterations >= s.max_iterations {
                if self.converged(&norms, &scales, s.acceptable_tolerance) {
                    status = QpStatus::AlmostSolved;
                }
                break;
            }
            iterations += 1;
            if !self.factorise(qp) {
                status = QpStatus::Indefinite;
                break;
            }
            // Predictor: the affine-scaling direction.
            for w in &mut self.stages {
                for i in 0..w.ni {
                    w.rm[i] = w.lam[i] * w.t[i];
                }
            }
            self.direction(qp);
            let alpha_aff = self.max_step(1.0);
            if scales.rows > 0 {
                let mut mu_aff = 0.0;
                for w in &self.stages {
                    for i in 0..w.ni {
                        mu_aff +=
                            (w.lam[i] + alpha_aff * w.dlam[i]) * (w.t[i] + alpha_aff * w.dt[i]);
                    }
                }
                mu_aff /= scales.rows as f64;
                let sigma = (mu_aff / norms.mu).clamp(0.0, 1.0).powi(3);
                // Never aim below a tenth of the tolerance: a smaller μ only
                // makes Λ/T larger, and with it the rounding errors of the
                // recovered multipliers.
                let sigma_mu = (sigma * norms.mu).max(0.1 * s.tolerance);
                // Corrector: centring and the second-order term.
                for w in &mut self.stages {
                    let ni = w.ni;
                    w.dt_aff[..ni].copy_from_slice(&w.dt[..ni]);
                    w.dlam_aff[..ni].copy_from_slice(&w.dlam[..ni]);
                    for i in 0..w.ni {
                        w.rm[i] = w.lam[i] * w.t[i] + w.dlam_aff[i] * w.dt_aff[i] - sigma_mu;
                    }
                }
                self.direction(qp);
            }
            let alpha = if scales.rows > 0 {
                self.max_step(s.fraction_to_boundary).min(1.0)
            } else {
                1.0
            };
            if alpha < MIN_STEP {
                status = QpStatus::NumericalError;
                break;
            }
            for w in &mut self.stages {
                axpy(alpha, &w.dv, &mut w.v);
                axpy(alpha, &w.dpi, &mut w.pi);
                let ni = w.ni;
                axpy(alpha, &w.dt[..ni], &mut w.t[..ni]);
                axpy(alpha, &w.dlam[..ni], &mut w.lam[..ni]);
            }
        }
        self.info.iterations = iterations;
        self.info.stationarity = norms.stationarity;
        self.info.equality = norms.equality;
        self.info.inequality = norms.inequality;
        self.info.complementarity = norms.complementarity;
        self.info.regularisation = self.delta;
        self.store_solution();
        Ok(status)
    }

    /// Sets the starting point and returns the scales of the data.
    fn initialise(&mut self, qp: &OcpQp, start: Start) -> Scales {
        let n = self.dims.horizon();
        let mut scales = Scales::default();
        for k in 0..=n {
            let s = qp.stage(k);
            let w = &mut self.stages[k];
            scales.gradient = scales.gradient.max(inf_norm(&s.g));
            scales.dynamics = scales.dynamics.max(inf_norm(&s.c));
            w.build_rows(s);
            for r in 0..w.ni {
                scales.bounds = scales.bounds.max(w.row_bound(s, r).abs());
            }
            scales.rows += w.ni;
            if start == Start::Warm {
                w.v.copy_from_slice(&self.solution[k].v);
                if k > 0 {
                    w.pi.copy_from_slice(&self.solution[k].pi);
                }
                continue;
            }
            let nu = w.nu;
            // Controls (and a free x_0) at the box point nearest 0.
            for i in 0..nu {
                w.v[i] = 0.0f64.clamp(s.lb[i], s.ub[i]);
            }
            if k == 0 {
                for i in nu..w.nv {
                    w.v[i] = 0.0f64.clamp(s.lb[i], s.ub[i]);
                }
            }
            w.pi.fill(0.0);
        }
        if start == Start::Cold {
            // States rolled out: the dynamics hold from the start.
            for k in 0..n {
                let (head, tail) = self.stages.split_at_mut(k + 1);
                let (w, next) = (&head[k], &mut tail[0]);
                let s = qp.stage(k);
                let (nu, nx, nx1) = (w.nu, w.nx, w.nx1);
                let x1 = &mut next.v[next.nu..];
                x1.copy_from_slice(&s.c);
                gemv_n(nx1, nx, &s.a, &w.v[nu..], x1, true);
                gemv_n(nx1, nu, &s.b, &w.v[..nu], x1, true);
            }
        }
        for k in 0..=n {
            let s = qp.stage(k);
            let w = &mut self.stages[k];
            gemv_n(w.ng, w.nv, &s.d, &w.v, &mut w.cv, false);
            let (mut value, mut tmp) = (std::mem::take(&mut w.rd), std::mem::take(&mut w.tmp));
            w.rows_times(&w.v, &w.cv, &mut value);
            for r in 0..w.ni {
                let c = value[r] - w.row_bound(s, r);
                match start {
                    Start::Cold => {
                        w.t[r] = c.max(1.0);
                        w.lam[r] = 1.0;
                    }
                    Start::Warm => {
                        w.t[r] = c.max(WARM_FLOOR);
                        w.lam[r] = previous_multiplier(&self.solution[k], w, r).max(WARM_FLOOR);
                    }
                }
            }
            tmp.fill(0.0);
            w.rd = value;
            w.tmp = tmp;
        }
        scales
    }

    fn converged(&self, n: &Norms, s: &Scales, tol: f64) -> bool {
        n.stationarity <= tol * s.gradient.max(1.0)
            && n.equality <= tol * s.dynamics.max(1.0)
            && n.inequality <= tol * s.bounds.max(1.0)
            && n.complementarity <= tol
    }

    /// The residuals of the KKT conditions at the current iterate.
    fn residuals(&mut self, qp: &OcpQp) -> Norms {
        let n = self.dims.horizon();
        let mut norms = Norms::default();
        let mut comp = 0.0;
        let mut rows = 0usize;
        for k in 0..=n {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let next = tail.first();
            let s = qp.stage(k);
            let (nu, nx, nv, ng, nx1) = (w.nu, w.nx, w.nv, w.ng, w.nx1);
            // r_v = H v + g + [Bᵀ; Aᵀ] π_{k+1} − [0; π_k] − Dᵀλ.
            w.rv.copy_from_slice(&s.g);
            gemv_n(nv, nv, &s.h, &w.v, &mut w.rv, true);
            if let Some(next) = next {
                gemv_t_acc(nx1, nu, 1.0, &s.b, &next.pi, &mut w.rv[..nu]);
                gemv_t_acc(nx1, nx, 1.0, &s.a, &next.pi, &mut w.rv[nu..]);
                // r_b = x_{k+1} − A x − B u − b.
                for i in 0..nx1 {
                    w.rb[i] = next.v[next.nu + i] - s.c[i];
                }
                w.m.fill(0.0);
                gemv_n(nx1, nx, &s.a, &w.v[nu..], &mut w.m, false);
                gemv_n(nx1, nu, &s.b, &w.v[..nu], &mut w.m, true);
                for i in 0..nx1 {
                    w.rb[i] -= w.m[i];
                }
            }
            if k > 0 {
                for i in 0..nx {
                    w.rv[nu + i] -= w.pi[i];
                }
            }
            let mut neg = std::mem::take(&mut w.wni);
            for i in 0..w.ni {
                neg[i] = -w.lam[i];
            }
            let mut tmp = std::mem::take(&mut w.tmp);
            let mut rv = std::mem::take(&mut w.rv);
            w.add_rows_transposed(s, &neg, &mut rv, &mut tmp);
            w.rv = rv;
            w.tmp = tmp;
            w.wni = neg;
            // r_d = σ a_iᵀ v − d_i − t_i.
            gemv_n(ng, nv, &s.d, &w.v, &mut w.cv, false);
            let mut rd = std::mem::take(&mut w.rd);
            w.rows_times(&w.v, &w.cv, &mut rd);
            for r in 0..w.ni {
                rd[r] -= w.row_bound(s, r) + w.t[r];
            }
            w.rd = rd;
            let ni = w.ni;
            norms.stationarity = norms.stationarity.max(inf_norm(&w.rv));
            norms.equality = norms.equality.max(inf_norm(&w.rb));
            norms.inequality = norms.inequality.max(inf_norm(&w.rd[..ni]));
            norms.dual = norms.dual.max(inf_norm(&w.pi)).max(inf_norm(&w.lam[..ni]));
            for r in 0..ni {
                let product = w.lam[r] * w.t[r];
                comp += product;
                norms.complementarity = norms.complementarity.max(product.abs());
            }
            rows += ni;
        }
        norms.mu = if rows > 0 { comp / rows as f64 } else { 0.0 };
        norms
    }

    /// Whether the current multipliers prove the constraints inconsistent:
    /// `y = (π, λ)`, `λ >= 0`, with `‖Eᵀπ + Dᵀλ‖∞ <= tol · c` and
    /// `c = eᵀπ + dᵀλ > 0` (Farkas). No point with `‖v‖₁ < 1/tol` is then
    /// feasible.
    fn farkas_certificate(&mut self, qp: &OcpQp, tol: f64) -> bool {
        let n = self.dims.horizon();
        let mut c = 0.0;
        let mut residual: f64 = 0.0;
        for k in 0..=n {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let next = tail.first();
            let s = qp.stage(k);
            let (nu, nx, nx1) = (w.nu, w.nx, w.nx1);
            // Eᵀπ on (u_k, x_k): [−Bᵀπ_{k+1}; π_k − Aᵀπ_{k+1}]; here into gg.
            w.gg.fill(0.0);
            if let Some(next) = next {
                for i in 0..nx1 {
                    w.m[i] = -next.pi[i];
                    c += s.c[i] * next.pi[i];
                }
                gemv_t_acc(nx1, nu, 1.0, &s.b, &w.m, &mut w.gg[..nu]);
                gemv_t_acc(nx1, nx, 1.0, &s.a, &w.m, &mut w.gg[nu..]);
            }
            if k > 0 {
                for i in 0..nx {
                    w.gg[nu + i] += w.pi[i];
                }
            }
            let mut tmp = std::mem::take(&mut w.tmp);
            let mut gg = std::mem::take(&mut w.gg);
            w.add_rows_transposed(s, &w.lam, &mut gg, &mut tmp);
            w.tmp = tmp;
            for r in 0..w.ni {
                c += w.row_bound(s, r) * w.lam[r];
            }
            residual = residual.max(inf_norm(&gg));
            w.gg = gg;
        }
        c > 0.0 && residual <= tol * c
    }

    /// The Newton system's factorisation. When the recursion finds a stage
    /// not positive definite, the whole Hessian is shifted by `δ I` and the
    /// recursion run again, `δ` chosen as Ipopt's inertia correction does
    /// (first 1e-4 or a third of the last `δ`, then ×100 or ×8 until it
    /// factors). `false` when a stage is not positive definite and
    /// regularisation is off, or no `δ` up to 1e40 helps.
    fn factorise(&mut self, qp: &OcpQp) -> bool {
        for w in &mut self.stages {
            for i in 0..w.ni {
                w.tinv[i] = 1.0 / w.t[i];
            }
        }
        if self.backward(qp, 0.0) {
            self.delta = 0.0;
            return true;
        }
        if !self.settings.regularise {
            return false;
        }
        let first = self.settings.regularisation;
        let mut delta = if self.last_delta == 0.0 {
            first
        } else {
            (self.last_delta / 3.0).max(1e-20)
        };
        let growth = if self.last_delta == 0.0 { 100.0 } else { 8.0 };
        while delta <= 1e40 {
            if self.backward(qp, delta) {
                self.delta = delta;
                self.last_delta = delta;
                self.info.max_regularisation = self.info.max_regularisation.max(delta);
                return true;
            }
            delta *= growth;
        }
        false
    }

    /// `Ĥ_k = H_k + δ I + Dᵀ(Λ/T)D` and the backward Riccati recursion on
    /// the matrices: `P_k`, the Cholesky factor `L_k` of `R̃_k` and
    /// `Y_k = L_k⁻¹ S̃_k`. `false` at the first stage not positive definite.
    fn backward(&mut self, qp: &OcpQp, delta: f64) -> bool {
        let n = self.dims.horizon();
        for k in (0..=n).rev() {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let next = tail.first();
            let s = qp.stage(k);
            let (nu, nx, nv, ng, nx1) = (w.nu, w.nx, w.nv, w.ng, w.nx1);
            w.hh.copy_from_slice(&s.h);
            for i in 0..nv {
                w.hh[i * nv + i] += delta;
            }
            for r in 0..w.nb {
                let i = w.row_index[r];
                w.hh[i * nv + i] += w.lam[r] * w.tinv[r];
            }
            // Λ/T of the general rows, per row of C, into cv (free here).
            w.cv.fill(0.0);
            for r in w.nb..w.ni {
                w.cv[w.row_index[r]] += w.lam[r] * w.tinv[r];
            }
            for j in 0..ng {
                let wj = w.cv[j];
                if wj != 0.0 {
                    let row = &s.d[j * nv..(j + 1) * nv];
                    for a in 0..nv {
                        let ra = wj * row[a];
                        if ra != 0.0 {
                            for b in 0..nv {
                                w.hh[a * nv + b] += ra * row[b];
                            }
                        }
                    }
                }
            }
            // R̃ into l, S̃ into y, Q̃ into p.
            for i in 0..nu {
                w.l[i * nu..(i + 1) * nu].copy_from_slice(&w.hh[i * nv..i * nv + nu]);
                w.y[i * nx..(i + 1) * nx].copy_from_slice(&w.hh[i * nv + nu..(i + 1) * nv]);
            }
            for i in 0..nx {
                w.p[i * nx..(i + 1) * nx]
                    .copy_from_slice(&w.hh[(nu + i) * nv + nu..(nu + i + 1) * nv]);
            }
            if let Some(next) = next {
                gemm_nn(nx1, nx, nx1, &next.p, &s.a, &mut w.pa, false);
                gemm_nn(nx1, nu, nx1, &next.p, &s.b, &mut w.pb, false);
                gemm_tn_acc(nu, nu, nx1, 1.0, &s.b, &w.pb, &mut w.l);
                gemm_tn_acc(nu, nx, nx1, 1.0, &s.b, &w.pa, &mut w.y);
                gemm_tn_acc(nx, nx, nx1, 1.0, &s.a, &w.pa, &mut w.p);
            }
            if nu > 0 {
                if !cholesky(nu, &mut w.l, PIVOT_FLOOR) {
                    return false;
                }
                solve_lower_matrix(nu, nx, &w.l, &mut w.y);
                // P = Q̃ − YᵀY.
                gemm_tn_acc(nx, nx, nu, -1.0, &w.y, &w.y, &mut w.p);
            }
            if k == 0 && nx > 0 {
                w.l0.copy_from_slice(&w.p);
                if !cholesky(nx, &mut w.l0, PIVOT_FLOOR) {
                    return false;
                }
            }
        }
        true
    }

    /// The Newton direction for the complementarity target in `rm`: the
    /// vector pass of the recursion, the forward sweep, then `Δt`, `Δλ`.
    fn direction(&mut self, qp: &OcpQp) {
        let n = self.dims.horizon();
        // ĝ = r_v + Dᵀ((λ r_d + r_m)/t), backward vector recursion.
        for k in (0..=n).rev() {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let next = tail.first();
            let s = qp.stage(k);
            let (nu, nx, nx1) = (w.nu, w.nx, w.nx1);
            w.gg.copy_from_slice(&w.rv);
            let mut coef = std::mem::take(&mut w.wni);
            for i in 0..w.ni {
                coef[i] = (w.lam[i] * w.rd[i] + w.rm[i]) * w.tinv[i];
            }
            let mut tmp = std::mem::take(&mut w.tmp);
            let mut gg = std::mem::take(&mut w.gg);
            w.add_rows_transposed(s, &coef, &mut gg, &mut tmp);
            w.gg = gg;
            w.tmp = tmp;
            w.wni = coef;
            // r̃ into yv, q̃ into pv.
            w.yv.copy_from_slice(&w.gg[..nu]);
            w.pv.copy_from_slice(&w.gg[nu..]);
            if let Some(next) = next {
                // m = P_{k+1} b̂ + p_{k+1}, b̂ = −r_b.
                for i in 0..nx1 {
                    w.tmp[i] = -w.rb[i];
                }
                w.m.copy_from_slice(&next.pv);
                gemv_n(nx1, nx1, &next.p, &w.tmp[..nx1], &mut w.m, true);
                gemv_t_acc(nx1, nu, 1.0, &s.b, &w.m, &mut w.yv);
                gemv_t_acc(nx1, nx, 1.0, &s.a, &w.m, &mut w.pv);
            }
            if nu > 0 {
                solve_lower(nu, &w.l, &mut w.yv);
                // p = q̃ − Yᵀ y.
                gemv_t_acc(nu, nx, -1.0, &w.y, &w.yv, &mut w.pv);
            }
        }
        // Forward sweep.
        {
            let w = &mut self.stages[0];
            let (nu, nx) = (w.nu, w.nx);
            if nx > 0 {
                for i in 0..nx {
                    w.dv[nu + i] = -w.pv[i];
                }
                solve_lower(nx, &w.l0, &mut w.dv[nu..]);
                solve_lower_transposed(nx, &w.l0, &mut w.dv[nu..]);
            }
        }
        for k in 0..=n {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let s = qp.stage(k);
            let (nu, nx, nx1) = (w.nu, w.nx, w.nx1);
            if nu > 0 {
                // Δu = −L⁻ᵀ(Y Δx + y).
                let (du, dx) = w.dv.split_at_mut(nu);
                du.copy_from_slice(&w.yv);
                gemv_n(nu, nx, &w.y, dx, du, true);
                for d in du.iter_mut() {
                    *d = -*d;
                }
                solve_lower_transposed(nu, &w.l, du);
            }
            if let Some(next) = tail.first_mut() {
                let nnu = next.nu;
                let dx1 = &mut next.dv[nnu..];
                for i in 0..nx1 {
                    dx1[i] = -w.rb[i];
                }
                gemv_n(nx1, nx, &s.a, &w.dv[nu..], dx1, true);
                gemv_n(nx1, nu, &s.b, &w.dv[..nu], dx1, true);
                // Δπ_{k+1} = P_{k+1} Δx_{k+1} + p_{k+1}.
                next.dpi.copy_from_slice(&next.pv);
                gemv_n(nx1, nx1, &next.p, &next.dv[nnu..], &mut next.dpi, true);
            }
            // Δt = D Δv + r_d, Δλ = −(r_m + λ Δt)/t.
            gemv_n(w.ng, w.nv, &s.d, &w.dv, &mut w.cv, false);
            let mut dt = std::mem::take(&mut w.dt);
            w.rows_times(&w.dv, &w.cv, &mut dt);
            for r in 0..w.ni {
                dt[r] += w.rd[r];
                w.dlam[r] = -(w.rm[r] + w.lam[r] * dt[r]) * w.tinv[r];
            }
            w.dt = dt;
        }
    }

    /// The largest `α <= 1` with `t + α Δt >= (1 − τ) t` and the same for
    /// `λ`, `τ = fraction`.
    fn max_step(&self, fraction: f64) -> f64 {
        let mut alpha: f64 = 1.0;
        for w in &self.stages {
            for i in 0..w.ni {
                if w.dt[i] < 0.0 {
                    alpha = alpha.min(-fraction * w.t[i] / w.dt[i]);
                }
                if w.dlam[i] < 0.0 {
                    alpha = alpha.min(-fraction * w.lam[i] / w.dlam[i]);
                }
            }
        }
        alpha
    }

    fn store_solution(&mut self) {
        for (w, sol) in self.stages.iter().zip(&mut self.solution) {
            sol.v.copy_from_slice(&w.v);
            let npi = sol.pi.len();
            sol.pi.copy_from_slice(&w.pi[..npi]);
            for v in [
                &mut sol.lam_lb,
                &mut sol.lam_ub,
                &mut sol.lam_lg,
                &mut sol.lam_ug,
            ] {
                v.fill(0.0);
            }
            for r in 0..w.ni {
                let i = w.row_index[r];
                let target = match (r < w.nb, w.row_sign[r] > 0.0) {
                    (true, true) => &mut sol.lam_lb,
                    (true, false) => &mut sol.lam_ub,
                    (false, true) => &mut sol.lam_lg,
                    (false, false) => &mut sol.lam_ug,
                };
                target[i] = w.lam[r];
            }
        }
        self.has_solution = true;
    }
}

/// The multiplier of inequality row `i` in a stored solution.
fn previous_multiplier(sol: &StageSolution, w: &StageWork, r: usize) -> f64 {
    let i = w.row_index[r];
    match (r < w.nb, w.row_sign[r] > 0.0) {
        (true, true) => sol.lam_lb[i],
        (true, false) => sol.lam_ub[i],
        (false, true) => sol.lam_lg[i],
        (false, false) => sol.lam_ug[i],
    }
}

fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}
