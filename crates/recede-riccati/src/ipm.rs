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
//! A soft row (`ρ < ∞`) has a second slack `s ≥ 0`, its violation, with
//! multiplier `μ` and stationarity `ρ − λ − μ = 0`: `σ a_iᵀ v − d_i + s_i = t_i`.
//! Its `Δs` and `Δμ` are eliminated as well, which leaves the row in the
//! condensed system with the weight `W Z/(W + Z)` (`W = λ/t`, `Z = μ/s`)
//! in place of `λ/t`: the recursion keeps its shape and its cost (HPIPM's
//! soft constraints in the same form).
//!
//! Memory is sized once from the dimensions ([`RiccatiSolver::new`]); a
//! solve allocates nothing.

use crate::block::{link, parts};
use crate::dense::{Dynamic, gemv_t_acc, solve_lower, solve_lower_transposed};
use crate::dims::OcpQpDims;
use crate::error::QpError;
use crate::qp::OcpQp;
use crate::settings::{ColdStart, FractionRule, RiccatiSettings, WarmStartSettings};
use crate::shape::with_shape;
use crate::solution::{QpInfo, QpStatus, StageSolution};
use crate::stage::{
    Row, StageWork, Step, factor, max_abs, residuals as stage_residuals, rollout, sweep_backward,
    sweep_forward,
};

/// Smallest step length before the iteration is declared stuck.
const MIN_STEP: f64 = 1e-14;

/// Which point the iteration starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Start {
    Cold,
    /// From the last solution, slacks and multipliers lifted to `floor`.
    Warm {
        floor: f64,
    },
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
    /// Largest `|ρ − λ − μ| / max(1, ρ)` of a soft row.
    soft: f64,
}

/// Sizes of the data the tolerances are relative to.
#[derive(Debug, Clone, Copy, Default)]
struct Scales {
    gradient: f64,
    dynamics: f64,
    bounds: f64,
    /// The largest soft row's penalty (0 without soft rows): its
    /// multipliers reach it, so the stationarity and the soft rows' dual
    /// residual `ρ − λ − μ` are measured relative to it (at `ρ = 1e8` the
    /// latter's rounding alone is 1e-8).
    penalty: f64,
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
                    slack_lg: vec![0.0; ng],
                    slack_ug: vec![0.0; ng],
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

    /// Solves `qp` from a cold start: the plain point (controls at the
    /// point of their box nearest 0, states rolled out through the
    /// dynamics, slacks at `max(1, constraint value)`, multipliers 1) or
    /// Mehrotra's point from it, as [`RiccatiSettings::cold_start`] says.
    pub fn solve(&mut self, qp: &OcpQp) -> Result<QpStatus, QpError> {
        self.run(qp, Start::Cold)
    }

    /// Solves `qp` from the last solution (primal, dynamics multipliers),
    /// slacks and multipliers lifted off the boundary to the default
    /// [`WarmStartSettings`]' floor; a cold start when there is no previous
    /// solution.
    pub fn solve_warm(&mut self, qp: &OcpQp) -> Result<QpStatus, QpError> {
        self.solve_warm_with(qp, &WarmStartSettings::default())
    }

    /// [`RiccatiSolver::solve_warm`] with the floor and iteration limit of
    /// `warm`: a QP that differs little from the last one (the same
    /// linearisation at a slightly different initial state) converges in a
    /// few iterations from a floor far below the default, where a changed
    /// active set would take many; the limit bounds what such a start may
    /// cost before a caller starts again cold.
    ///
    /// ```
    /// use recede_riccati::{OcpQp, OcpQpDims, QpStatus, RiccatiSettings, RiccatiSolver, WarmStartSettings};
    /// // N = 1, min ½u² + ½x₁² with x₁ = u + 1 and u ≥ −0.2: u = −0.2.
    /// let dims = OcpQpDims::new(vec![0, 1], vec![1, 0], vec![0, 0]).unwrap();
    /// let mut qp = OcpQp::new(dims.clone());
    /// qp.stage_mut(0).h[0] = 1.0;
    /// qp.stage_mut(0).b[0] = 1.0;
    /// qp.stage_mut(0).c[0] = 1.0;
    /// qp.stage_mut(0).lb[0] = -0.2;
    /// qp.stage_mut(1).h[0] = 1.0;
    /// let mut solver = RiccatiSolver::new(&dims, RiccatiSettings::default()).unwrap();
    /// assert_eq!(solver.solve(&qp).unwrap(), QpStatus::Solved);
    /// qp.stage_mut(0).c[0] = 1.01;
    /// let warm = WarmStartSettings::default().floor(1e-6).max_iterations(10);
    /// assert_eq!(solver.solve_warm_with(&qp, &warm).unwrap(), QpStatus::Solved);
    /// assert!((solver.solution(0).v[0] + 0.2).abs() < 1e-9);
    /// assert!(solver.info().iterations <= 10);
    /// ```
    pub fn solve_warm_with(
        &mut self,
        qp: &OcpQp,
        warm: &WarmStartSettings,
    ) -> Result<QpStatus, QpError> {
        warm.validate()?;
        if !self.has_solution {
            return self.run(qp, Start::Cold);
        }
        let limit = warm.max_iterations.unwrap_or(self.settings.max_iterations);
        self.run_limited(qp, Start::Warm { floor: warm.floor }, limit)
    }

    /// The smallest shift `δ ≥ 0` in Ipopt's inertia-correction sequence
    /// that makes `qp` strictly convex on the null space of its dynamics
    /// (every `R̃_k` of the recursion on `H_k + δ I` alone, without the
    /// inequalities, positive definite): 0 when it already is; otherwise
    /// the search starts at a third of `previous` (×8) or, when `previous`
    /// is 0, at the settings' `regularisation` (×100). `None` when no `δ`
    /// up to 1e40 does. A QP with `H_k + δ I` has one minimiser, which an
    /// SQP uses when the exact Hessian's QP has a far-away local one.
    ///
    /// ```
    /// use recede_riccati::{OcpQp, OcpQpDims, RiccatiSettings, RiccatiSolver};
    /// // N = 1: a control u_0 with h = −1 (concave), x_1 = 1 whatever u_0:
    /// // δ = 1e-4 · 100^k until h + δ > 0.
    /// let dims = OcpQpDims::new(vec![0, 1], vec![1, 0], vec![0, 0]).unwrap();
    /// let mut qp = OcpQp::new(dims.clone());
    /// qp.stage_mut(0).c[0] = 1.0;
    /// qp.stage_mut(0).h[0] = -1.0;
    /// let mut solver = RiccatiSolver::new(&dims, RiccatiSettings::default()).unwrap();
    /// let shift = solver.convexity_shift(&qp, 0.0).unwrap().unwrap();
    /// assert!((shift - 100.0).abs() < 1e-9);
    /// qp.stage_mut(0).h[0] = 1.0;
    /// assert_eq!(solver.convexity_shift(&qp, 0.0).unwrap(), Some(0.0));
    /// ```
    pub fn convexity_shift(&mut self, qp: &OcpQp, previous: f64) -> Result<Option<f64>, QpError> {
        self.check(qp)?;
        for (k, w) in self.stages.iter_mut().enumerate() {
            w.load(qp.stage(k));
            for row in w.rows.active_mut() {
                row.weight = 0.0;
            }
        }
        if self.backward(qp, 0.0, false) {
            return Ok(Some(0.0));
        }
        let (mut delta, growth) = if previous > 0.0 {
            ((previous / 3.0).max(1e-20), 8.0)
        } else {
            (self.settings.regularisation, 100.0)
        };
        while delta <= 1e40 {
            if self.backward(qp, delta, false) {
                return Ok(Some(delta));
            }
            delta *= growth;
        }
        Ok(None)
    }

    /// `qp` fits this solver and its data are valid.
    fn check(&self, qp: &OcpQp) -> Result<(), QpError> {
        if qp.dims() != &self.dims {
            return Err(QpError::WrongDimensions(format!(
                "QP horizon {}, solver horizon {}",
                qp.dims().horizon(),
                self.dims.horizon()
            )));
        }
        qp.validate()
    }

    fn run(&mut self, qp: &OcpQp, start: Start) -> Result<QpStatus, QpError> {
        self.run_limited(qp, start, self.settings.max_iterations)
    }

    /// The interior point from `start`, at most `max_iterations` iterations.
    fn run_limited(
        &mut self,
        qp: &OcpQp,
        start: Start,
        max_iterations: usize,
    ) -> Result<QpStatus, QpError> {
        self.check(qp)?;
        let scales = self.initialise(qp, start);
        let mehrotra = match self.settings.cold_start {
            ColdStart::Plain => false,
            ColdStart::Mehrotra => true,
            ColdStart::Auto => scales.penalty > 0.0,
        };
        if start == Start::Cold && scales.rows > 0 && mehrotra {
            self.mehrotra_start(qp);
        }
        let adaptive = match self.settings.fraction_rule {
            FractionRule::Fixed => false,
            FractionRule::Adaptive => true,
            FractionRule::Auto => scales.penalty == 0.0,
        };
        self.info = QpInfo::default();
        self.delta = 0.0;
        self.last_delta = 0.0;
        let s = self.settings.clone();
        let mut status = QpStatus::MaxIterations;
        let mut norms;
        let mut iterations = 0;
        // The last step's lengths, taken by the next residuals' pass.
        let mut step = Step::default();
        // Step lengths from the boundary ratios: each to `fraction` of its
        // own, or both to the shorter one; never beyond 1.
        let lengths = |ratio: Step, fraction: f64| {
            let cut = |r: f64| (fraction * r).min(1.0);
            if s.split_step {
                Step {
                    primal: cut(ratio.primal),
                    dual: cut(ratio.dual),
                }
            } else {
                Step::both(cut(ratio.min()))
            }
        };
        loop {
            norms = self.residuals(qp, step);
            let finite = norms.stationarity.is_finite()
                && norms.equality.is_finite()
                && norms.inequality.is_finite()
                && norms.mu.is_finite()
                && norms.complementarity.is_finite()
                && norms.soft.is_finite();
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
            if iterations >= max_iterations {
                if self.converged(&norms, &scales, s.acceptable_tolerance) {
                    status = QpStatus::AlmostSolved;
                }
                break;
            }
            iterations += 1;
            if !self.factorise(qp, true) {
                status = QpStatus::Indefinite;
                break;
            }
            // Predictor: the affine-scaling direction, for the target
            // `r_m = λ t` the residuals' pass set.
            let mut ratio = self.direction(qp, 0.0, true, true);
            let alpha_aff = lengths(ratio, 1.0);
            if scales.rows > 0 {
                let mu_aff = self.predicted_complementarity(alpha_aff) / scales.rows as f64;
                let sigma = (mu_aff / norms.mu).clamp(0.0, 1.0).powi(3);
                // Never aim below a tenth of the tolerance: a smaller μ only
                // makes Λ/T larger, and with it the rounding errors of the
                // recovered multipliers.
                let sigma_mu = (sigma * norms.mu).max(0.1 * s.tolerance);
                // Corrector: centring and the second-order term.
                ratio = self.direction(qp, sigma_mu, false, false);
            }
            let tau = if adaptive {
                s.fraction_to_boundary.max(1.0 - norms.mu)
            } else {
                s.fraction_to_boundary
            };
            let alpha = lengths(ratio, tau);
            if alpha.min() < MIN_STEP {
                status = QpStatus::NumericalError;
                break;
            }
            step = alpha;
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
            w.load(s);
            for row in w.rows.active() {
                scales.bounds = scales.bounds.max(row.bound.abs());
            }
            scales.rows += w.rows.ni + w.rows.soft;
            for row in w.rows.soft_rows() {
                scales.penalty = scales.penalty.max(row.rho);
            }
            let nu = w.nu;
            let p = w.parts();
            if matches!(start, Start::Warm { .. }) {
                p.v.copy_from_slice(&self.solution[k].v);
                if k > 0 {
                    p.pi.copy_from_slice(&self.solution[k].pi);
                }
                continue;
            }
            // Controls (and a free x_0) at the box point nearest 0.
            let free = if k == 0 { p.v.len() } else { nu };
            for i in 0..free {
                p.v[i] = 0.0f64.clamp(s.lb[i], s.ub[i]);
            }
            p.pi.fill(0.0);
        }
        if start == Start::Cold {
            // States rolled out: the dynamics hold from the start.
            for k in 0..n {
                let (head, tail) = self.stages.split_at_mut(k + 1);
                let (w, next) = (&mut head[k], &mut tail[0]);
                let nu1 = next.nu;
                let x1 = &mut next.parts().v[nu1..];
                with_shape!(sh = (w.nu, w.nx, w.nx1) => rollout(sh, w, x1));
            }
        }
        for k in 0..=n {
            let s = qp.stage(k);
            let w = &mut self.stages[k];
            w.constraint_values(s);
            let previous = &self.solution[k];
            let nb = w.rows.nb;
            for (r, row) in w.rows.active_mut().iter_mut().enumerate() {
                let c = row.rd;
                match (start, row.is_soft()) {
                    (Start::Cold, false) => {
                        row.t = c.max(1.0);
                        row.lam = 1.0;
                    }
                    // `t − s = c` and `λ + μ = ρ`: the row's residuals
                    // start at 0. The side the start violates gets the
                    // large multiplier (a violated soft row's multiplier
                    // ends at `ρ`), the other `a = min(1, ρ/2)`, and the
                    // slacks `ε = 1 / max(λ, μ)` beyond `c`, so that no
                    // complementarity product starts above `max(1, |c|)`
                    // whatever `ρ` (with `λ = μ = 1` an elastic penalty of
                    // 1e8 left a dual residual the first step could not
                    // remove).
                    (Start::Cold, true) => {
                        let rho = row.rho;
                        let a = (0.5 * rho).min(1.0);
                        let (lam, mu) = if c >= 0.0 { (a, rho - a) } else { (rho - a, a) };
                        let eps = 1.0 / lam.max(mu);
                        row.t = c.max(0.0) + eps;
                        row.s = (-c).max(0.0) + eps;
                        row.lam = lam;
                        row.mu = mu;
                    }
                    (Start::Warm { floor }, false) => {
                        row.t = c.max(floor);
                        row.lam = previous_multiplier(previous, row, r < nb).max(floor);
                    }
                    (Start::Warm { floor }, true) => {
                        let rho = row.rho;
                        let lam = previous_multiplier(previous, row, r < nb);
                        row.s = previous_slack(previous, row).max(floor);
                        row.t = (c + row.s).max(floor);
                        row.lam = lam.clamp(floor, (rho - floor).max(floor));
                        row.mu = (rho - row.lam).max(floor);
                    }
                }
            }
        }
        scales
    }

    fn converged(&self, n: &Norms, s: &Scales, tol: f64) -> bool {
        n.stationarity <= tol * s.gradient.max(s.penalty).max(1.0)
            && n.equality <= tol * s.dynamics.max(1.0)
            && n.inequality <= tol * s.bounds.max(1.0)
            && n.complementarity <= tol
            && n.soft <= tol * s.penalty.max(1.0)
    }

    /// The iterate advanced by `step` along the last direction, then the
    /// residuals of the KKT conditions there (and what the next Newton
    /// systems need of them, [`stage_residuals`]). Backward over the
    /// stages: a stage's residuals need its successor's advanced iterate.
    fn residuals(&mut self, qp: &OcpQp, step: Step) -> Norms {
        let n = self.dims.horizon();
        let mut norms = Norms::default();
        let (mut comp, mut probe, mut rows) = (0.0, 0.0, 0usize);
        for k in (0..=n).rev() {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            rows += w.rows.ni + w.rows.soft;
            let next = tail.first();
            let s = qp.stage(k);
            let stage = with_shape!(sh = (w.nu, w.nx, w.nx1) =>
                stage_residuals(sh, w, next, s, k > 0, step));
            norms.stationarity = max_abs(norms.stationarity, stage.stationarity);
            norms.equality = max_abs(norms.equality, stage.equality);
            norms.inequality = max_abs(norms.inequality, stage.inequality);
            norms.dual = max_abs(norms.dual, stage.dual);
            norms.complementarity = max_abs(norms.complementarity, stage.complementarity);
            norms.soft = max_abs(norms.soft, stage.soft);
            comp += stage.complementarity_sum;
            probe += stage.probe;
        }
        norms.mu = if rows > 0 { comp / rows as f64 } else { 0.0 };
        if !probe.is_finite() {
            norms.stationarity = f64::NAN;
        }
        norms
    }

    /// Mehrotra's starting point from the plain cold one: the full
    /// affine-scaling step (the Newton step to complementarity 0), then
    /// every slack shifted by `δt` and every multiplier by `δλ`, first to
    /// make the smallest positive (1.5 times its deficit), then by half
    /// the mean product each (`δt += ½ tᵀλ / Σλ`, `δλ += ½ tᵀλ / Σt`).
    /// Soft rows' `(s, μ)` count as pairs of their own. `false` (the plain
    /// start kept) when the Newton system does not factor or the shifts
    /// are not finite.
    fn mehrotra_start(&mut self, qp: &OcpQp) -> bool {
        self.residuals(qp, Step::default());
        if !self.factorise(qp, true) {
            return false;
        }
        self.direction(qp, 0.0, false, true);
        let (mut least_t, mut least_l) = (f64::INFINITY, f64::INFINITY);
        for w in &self.stages {
            for (t, l) in stepped_pairs(w) {
                least_t = least_t.min(t);
                least_l = least_l.min(l);
            }
        }
        let (mut shift_t, mut shift_l) = ((-1.5 * least_t).max(0.0), (-1.5 * least_l).max(0.0));
        let (mut product, mut sum_t, mut sum_l) = (0.0, 0.0, 0.0);
        for w in &self.stages {
            for (t, l) in stepped_pairs(w) {
                let (t, l) = (t + shift_t, l + shift_l);
                product += t * l;
                sum_t += t;
                sum_l += l;
            }
        }
        shift_t += 0.5 * product / sum_l;
        shift_l += 0.5 * product / sum_t;
        if !(shift_t.is_finite() && shift_l.is_finite() && product > 0.0) {
            return false;
        }
        for w in &mut self.stages {
            let p = w.parts();
            for (v, dv) in p.v.iter_mut().zip(&*p.dv) {
                *v += dv;
            }
            for (pi, dpi) in p.pi.iter_mut().zip(&*p.dpi) {
                *pi += dpi;
            }
            for row in w.rows.active_mut() {
                row.t += row.dt + shift_t;
                row.lam += row.dlam + shift_l;
                if row.is_soft() {
                    row.s += row.ds + shift_t;
                    row.mu += row.dmu + shift_l;
                }
            }
        }
        true
    }

    /// `Σ (λ + α_d Δλ)(t + α_p Δt)` over a stage's rows, then its soft
    /// rows' `(μ + α_d Δμ)(s + α_p Δs)`, stage by stage: the
    /// complementarity the predictor's steps `alpha` reach (its direction
    /// the last one). Summed in this order, which the iteration's path
    /// depends on through σ.
    fn predicted_complementarity(&self, alpha: Step) -> f64 {
        let (ap, ad) = (alpha.primal, alpha.dual);
        let mut reached = 0.0;
        for w in &self.stages {
            for row in w.rows.active() {
                reached += (row.lam + ad * row.dlam) * (row.t + ap * row.dt);
            }
            for row in w.rows.soft_rows() {
                reached += (row.mu + ad * row.dmu) * (row.s + ap * row.ds);
            }
        }
        reached
    }

    /// Whether the current multipliers prove the constraints inconsistent:
    /// `y = (π, λ)`, `λ >= 0`, with `‖Eᵀπ + Dᵀλ‖∞ <= tol · c` and
    /// `c = eᵀπ + dᵀλ > 0` (Farkas). No point with `‖v‖₁ < 1/tol` is then
    /// feasible. Soft rows take no part (they can always be met).
    fn farkas_certificate(&mut self, qp: &OcpQp, tol: f64) -> bool {
        let n = self.dims.horizon();
        let mut c = 0.0;
        let mut residual: f64 = 0.0;
        for k in 0..=n {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let next = tail.first();
            let s = qp.stage(k);
            let (nu, nx, nx1, nv) = (w.nu, w.nx, w.nx1, w.nv);
            let p = parts(w.shape(), &mut w.block);
            let gg = p.gg;
            // Eᵀπ on (u_k, x_k): [−Bᵀπ_{k+1}; π_k − Aᵀπ_{k+1}]; here into gg.
            gg.fill(0.0);
            if let Some(next) = next {
                let pi1 = link(Dynamic(nx1), next.nu, &next.block).pi;
                for i in 0..nx1 {
                    c += p.c[i] * pi1[i];
                }
                gemv_t_acc(Dynamic(nx1), Dynamic(nu), -1.0, p.b, pi1, &mut gg[..nu]);
                gemv_t_acc(Dynamic(nx1), Dynamic(nx), -1.0, p.a, pi1, &mut gg[nu..]);
            }
            if k > 0 {
                for i in 0..nx {
                    gg[nu + i] += p.pi[i];
                }
            }
            let hard = |row: &Row| if row.is_soft() { 0.0 } else { row.lam };
            for row in w.rows.active() {
                c += row.bound * hard(row);
            }
            w.rows
                .add_transposed(Dynamic(nv), w.ng, &s.d, 1.0, hard, gg, &mut w.tmp);
            residual = residual.max(inf_norm(gg));
        }
        c > 0.0 && residual <= tol * c
    }

    /// The Newton system's factorisation. When the recursion finds a stage
    /// not positive definite, the whole Hessian is shifted by `δ I` and the
    /// recursion run again, `δ` chosen as Ipopt's inertia correction does
    /// (first 1e-4 or a third of the last `δ`, then ×100 or ×8 until it
    /// factors). `false` when a stage is not positive definite and
    /// regularisation is off, or no `δ` up to 1e40 helps. With `predictor`,
    /// each stage's part of the predictor's backward sweep follows its
    /// factorisation in the same pass ([`RiccatiSolver::backward`]).
    fn factorise(&mut self, qp: &OcpQp, predictor: bool) -> bool {
        if self.backward(qp, 0.0, predictor) {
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
            if self.backward(qp, delta, predictor) {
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
    /// With `predictor`, each stage's step of the predictor's backward
    /// sweep (the target `r_m`, no shift) right after its factorisation:
    /// one pass over the stages fewer, the same values.
    fn backward(&mut self, qp: &OcpQp, delta: f64, predictor: bool) -> bool {
        let n = self.dims.horizon();
        for k in (0..=n).rev() {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let next = tail.first();
            let s = qp.stage(k);
            let positive = with_shape!(sh = (w.nu, w.nx, w.nx1) => {
                let positive = factor(sh, w, next, s, delta, k == 0);
                if positive && predictor {
                    sweep_backward(sh, w, next, s, 0.0);
                }
                positive
            });
            if !positive {
                return false;
            }
        }
        true
    }

    /// The Newton direction for the complementarity target `r_m − shift`
    /// (`r_m` in `rm`): the vector pass of the recursion (unless `swept`:
    /// the factorisation's pass made it), the forward sweep, then `Δt`,
    /// `Δλ`. Returns the largest primal step length that keeps every slack
    /// nonnegative and the largest dual one for the multipliers (infinite
    /// when every length does). With `predictor`, the corrector's target
    /// `r_m = λ t + Δλ Δt` is set as well (the centring `σμ` left to the
    /// corrector's shift).
    fn direction(&mut self, qp: &OcpQp, shift: f64, predictor: bool, swept: bool) -> Step {
        let n = self.dims.horizon();
        if !swept {
            for k in (0..=n).rev() {
                let (head, tail) = self.stages.split_at_mut(k + 1);
                let w = &mut head[k];
                let next = tail.first();
                let s = qp.stage(k);
                with_shape!(sh = (w.nu, w.nx, w.nx1) => sweep_backward(sh, w, next, s, shift));
            }
        }
        {
            // A free x_0: Δx_0 = −P₀⁻¹ p₀.
            let w = &mut self.stages[0];
            let (nu, nx) = (w.nu, w.nx);
            if nx > 0 {
                let p = parts(w.shape(), &mut w.block);
                let dx = &mut p.dv[nu..];
                for i in 0..nx {
                    dx[i] = -p.pv[i];
                }
                solve_lower(Dynamic(nx), &w.l0, dx);
                solve_lower_transposed(Dynamic(nx), &w.l0, dx);
            }
        }
        let mut ratio = Step::both(f64::INFINITY);
        for k in 0..=n {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let w = &mut head[k];
            let next = tail.first_mut();
            let s = qp.stage(k);
            let stage_ratio = with_shape!(sh = (w.nu, w.nx, w.nx1) =>
                    sweep_forward(sh, w, next, s, shift, predictor));
            ratio = ratio.min_with(stage_ratio);
        }
        ratio
    }

    fn store_solution(&mut self) {
        for (w, sol) in self.stages.iter_mut().zip(&mut self.solution) {
            let p = parts(w.shape(), &mut w.block);
            sol.v.copy_from_slice(p.v);
            let npi = sol.pi.len();
            sol.pi.copy_from_slice(&p.pi[..npi]);
            for v in [
                &mut sol.lam_lb,
                &mut sol.lam_ub,
                &mut sol.lam_lg,
                &mut sol.lam_ug,
                &mut sol.slack_lg,
                &mut sol.slack_ug,
            ] {
                v.fill(0.0);
            }
            let nb = w.rows.nb;
            for (r, row) in w.rows.active().iter().enumerate() {
                let target = match (r < nb, row.sign > 0.0) {
                    (true, true) => &mut sol.lam_lb,
                    (true, false) => &mut sol.lam_ub,
                    (false, true) => &mut sol.lam_lg,
                    (false, false) => &mut sol.lam_ug,
                };
                target[row.index] = row.lam;
                if row.is_soft() {
                    let slack = if row.sign > 0.0 {
                        &mut sol.slack_lg
                    } else {
                        &mut sol.slack_ug
                    };
                    slack[row.index] = row.s;
                }
            }
        }
        self.has_solution = true;
    }
}

/// Stage `w`'s slack–multiplier pairs `(t + Δt, λ + Δλ)` after a full step
/// along the direction, each soft row's `(s + Δs, μ + Δμ)` after them.
fn stepped_pairs(w: &StageWork) -> impl Iterator<Item = (f64, f64)> + '_ {
    let rows = w.rows.active().iter().map(|r| (r.t + r.dt, r.lam + r.dlam));
    let soft = w.rows.soft_rows().map(|r| (r.s + r.ds, r.mu + r.dmu));
    rows.chain(soft)
}

/// The violation of soft row `row` in a stored solution.
fn previous_slack(sol: &StageSolution, row: &Row) -> f64 {
    if row.sign > 0.0 {
        sol.slack_lg[row.index]
    } else {
        sol.slack_ug[row.index]
    }
}

/// The multiplier of inequality row `row` (a box row if `is_box`) in a
/// stored solution.
fn previous_multiplier(sol: &StageSolution, row: &Row, is_box: bool) -> f64 {
    match (is_box, row.sign > 0.0) {
        (true, true) => sol.lam_lb[row.index],
        (true, false) => sol.lam_ub[row.index],
        (false, true) => sol.lam_lg[row.index],
        (false, false) => sol.lam_ug[row.index],
    }
}

/// `max |v_i|`, NaN if an entry is NaN (the iteration stops on a
/// non-finite residual).
fn inf_norm(v: &[f64]) -> f64 {
    let (mut m, mut nan) = (0.0f64, false);
    for x in v {
        let a = x.abs();
        nan |= a.is_nan();
        m = m.max(a);
    }
    if nan { f64::NAN } else { m }
}
