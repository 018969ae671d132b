//! `Panoc`: PANOC (Stella, Themelis, Sopasakis & Patrinos, 2017) for
//! `min Φ(z) s.t. zl ≤ z ≤ zu`, as an argmin [`Solver`] run by argmin's
//! executor like [`crate::box_lbfgs::BoxLbfgs`].
//!
//! Each iteration takes the projected-gradient (forward–backward) step
//! `z̄ = P(z − γ∇Φ(z))`, whose residual `r = z − z̄` is zero exactly at a
//! stationary point, and an L-BFGS step `d = −H r` on that residual (pairs
//! `s = Δz`, `y = Δr`), blended as `z⁺ = z − (1 − τ) r + τ d`, `τ = 1, ½, ¼,
//! …`, until the forward–backward envelope
//! `φ_γ(z) = Φ(z) − ∇Φ(z)ᵀ r + ‖r‖² / (2γ)` falls by `σ ‖r‖²`. At `τ = 0`
//! the step is the projected-gradient step, which decreases `φ_γ` by that
//! much whenever `γ L < 1`; `L` is estimated from a difference of
//! gradients and doubled whenever the quadratic upper bound fails at `z̄`.
//!
//! Unlike a face-following active set, the projection moves any number of
//! variables onto or off their bounds in one step, which is what the
//! optimal controls of the OCPs here do (they sit on their bounds and move
//! between them). Trial points are projected onto the box, so the NLP is
//! never evaluated outside its bounds; the `τ = 0` point is `z̄` itself.
//!
//! Converged: the projected gradient `‖P(z − ∇Φ) − z‖∞` is at most the
//! tolerance (the test of [`crate::box_lbfgs::BoxLbfgs`], so the outer loop
//! reads the same measure from either).

#![allow(clippy::needless_range_loop)] // index loops over z, its bounds and buffers together

use std::time::Instant;

use argmin::core::{IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus};

use crate::box_lbfgs::{InnerStop, projected_gradient_norm};
use crate::memory::Memory;
use crate::merit::{AugmentedLagrangian, Failure, MeritProblem};

/// argmin's state for a `Vec<f64>` gradient method.
type InnerState = IterState<Vec<f64>, Vec<f64>, (), (), (), f64>;

/// `γ = GAMMA_L / L`.
const GAMMA_L: f64 = 0.95;
/// Sufficient decrease of the envelope: `σ = SIGMA_BETA (1 − γL) / (2γ)`.
const SIGMA_BETA: f64 = 0.5;
/// Halvings of `τ` before the projected-gradient step is taken.
const MAX_HALVINGS: usize = 10;
/// Relative slack of the quadratic upper bound that doubles `L` (rounding
/// of `Φ`, not curvature).
const LIPSCHITZ_SLACK: f64 = 1e-10;
/// Relative and absolute size of the perturbation of the Lipschitz
/// estimate.
const LIPSCHITZ_PERTURBATION: (f64, f64) = (1e-6, 1e-12);
/// Doublings of `L` at one point before the iteration gives up.
const MAX_DOUBLINGS: usize = 60;
/// Iterations in a row with neither a measurable decrease of `φ_γ` nor a
/// new smallest projected gradient before the solve stops.
const STALL_LIMIT: usize = 20;

/// PANOC's workspace; one per solve, reused across subproblems.
pub(crate) struct Panoc {
    zl: Vec<f64>,
    zu: Vec<f64>,
    memory: Memory,
    all_free: Vec<bool>,
    tolerance: f64,
    deadline: Option<Instant>,
    /// Lipschitz estimate of `∇Φ` and the step `γ = GAMMA_L / L`.
    lipschitz: f64,
    gamma: f64,
    /// The current point's gradient, forward–backward point and residual.
    grad: Vec<f64>,
    bar: Vec<f64>,
    residual: Vec<f64>,
    /// The previous accepted point and residual, for the L-BFGS pair.
    prev_z: Vec<f64>,
    prev_residual: Vec<f64>,
    have_prev: bool,
    d: Vec<f64>,
    trial: Vec<f64>,
    /// The trial point's gradient, forward–backward point and residual.
    trial_grad: Vec<f64>,
    trial_bar: Vec<f64>,
    trial_residual: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
    stalls: usize,
    best_pg: f64,
    /// Set when the solver itself ended the run.
    pub(crate) stop: Option<InnerStop>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A failed evaluation: a panic stops the solve, anything else is a trial
/// point to avoid.
enum Eval {
    Ok(f64),
    Failed,
    Panic(String),
}

fn eval_value(al: &mut AugmentedLagrangian<'_>, z: &[f64]) -> Eval {
    match al.value(z) {
        Ok(v) => Eval::Ok(v),
        Err(Failure::Panic(m)) => Eval::Panic(m),
        Err(Failure::Eval(_)) => Eval::Failed,
    }
}

fn eval_gradient(al: &mut AugmentedLagrangian<'_>, z: &[f64], grad: &mut [f64]) -> Eval {
    match al.gradient(z) {
        Ok(g) => {
            grad.copy_from_slice(g);
            Eval::Ok(al.value(z).unwrap_or(f64::NAN))
        }
        Err(Failure::Panic(m)) => Eval::Panic(m),
        Err(Failure::Eval(_)) => Eval::Failed,
    }
}

impl Panoc {
    /// Workspaces for the box `[zl, zu]` and `memory` L-BFGS pairs.
    pub(crate) fn new(zl: &[f64], zu: &[f64], memory: usize) -> Self {
        let n = zl.len();
        Self {
            zl: zl.to_vec(),
            zu: zu.to_vec(),
            memory: Memory::new(n, memory),
            all_free: vec![true; n],
            tolerance: 1e-8,
            deadline: None,
            lipschitz: f64::NAN,
            gamma: f64::NAN,
            grad: vec![0.0; n],
            bar: vec![0.0; n],
            residual: vec![0.0; n],
            prev_z: vec![0.0; n],
            prev_residual: vec![0.0; n],
            have_prev: false,
            d: vec![0.0; n],
            trial: vec![0.0; n],
            trial_grad: vec![0.0; n],
            trial_bar: vec![0.0; n],
            trial_residual: vec![0.0; n],
            s: vec![0.0; n],
            y: vec![0.0; n],
            stalls: 0,
            best_pg: f64::INFINITY,
            stop: None,
        }
    }

    /// Sets up the next subproblem: a new `Φ`, so the memory and the
    /// Lipschitz estimate are dropped.
    pub(crate) fn prepare(&mut self, tolerance: f64, deadline: Option<Instant>) {
        self.tolerance = tolerance;
        self.deadline = deadline;
        self.memory.clear();
        self.have_prev = false;
        self.lipschitz = f64::NAN;
        self.stalls = 0;
        self.best_pg = f64::INFINITY;
        self.stop = None;
    }

    fn project(&self, z: &mut [f64]) {
        for ((v, &l), &u) in z.iter_mut().zip(&self.zl).zip(&self.zu) {
            *v = v.clamp(l, u);
        }
    }

    /// `z̄ = P(z − γ∇Φ)` and `r = z − z̄` from `self.grad`.
    fn forward_backward(&mut self, z: &[f64]) {
        forward_backward(
            z,
            &self.grad,
            self.gamma,
            (&self.zl, &self.zu),
            &mut self.bar,
            &mut self.residual,
        );
    }

    /// `L ≈ ‖∇Φ(z + h) − ∇Φ(z)‖ / ‖h‖` (`self.grad` holds `∇Φ(z)`), `h`
    /// pointing into the box; `None` if no perturbed point can be evaluated.
    fn estimate_lipschitz(
        &mut self,
        al: &mut AugmentedLagrangian<'_>,
        z: &[f64],
    ) -> Result<Option<f64>, String> {
        let (rel, abs) = LIPSCHITZ_PERTURBATION;
        for j in 0..z.len() {
            let h = (rel * z[j].abs()).max(abs);
            let up = z[j] + h;
            self.trial[j] = if up <= self.zu[j] { up } else { z[j] - h };
            self.trial[j] = self.trial[j].clamp(self.zl[j], self.zu[j]);
        }
        match eval_gradient(al, &self.trial, &mut self.d) {
            Eval::Ok(_) => {}
            Eval::Failed => return Ok(None),
            Eval::Panic(m) => return Err(m),
        }
        let (mut num, mut den) = (0.0, 0.0);
        for j in 0..z.len() {
            num += (self.d[j] - self.grad[j]).powi(2);
            den += (self.trial[j] - z[j]).powi(2);
        }
        // Restore the cache at z (the caller reads Φ and ∇Φ there).
        if let Eval::Panic(m) = eval_gradient(al, z, &mut self.d) {
            return Err(m);
        }
        let l = (num / den).sqrt();
        Ok(Some(if l.is_finite() && l > 0.0 {
            l
        } else {
            // A flat or degenerate gradient: a unit curvature guess that the
            // upper-bound test corrects.
            1.0
        }))
    }

    /// Doubles `L` until `Φ(z̄) ≤ Φ(z) − ∇Φᵀr + L/2 ‖r‖²` (the step `γ`
    /// is then a valid forward–backward step). Returns `Φ(z̄)`'s success.
    fn certify_step(
        &mut self,
        al: &mut AugmentedLagrangian<'_>,
        z: &[f64],
        cost: f64,
    ) -> Result<bool, String> {
        for _ in 0..MAX_DOUBLINGS {
            self.forward_backward(z);
            let rr = dot(&self.residual, &self.residual);
            if rr == 0.0 {
                return Ok(true);
            }
            let bound = cost - dot(&self.grad, &self.residual) + 0.5 * self.lipschitz * rr;
            let fits = match eval_value(al, &self.bar) {
                Eval::Ok(v) => v <= bound + LIPSCHITZ_SLACK * cost.abs().max(1.0),
                Eval::Failed => false,
                Eval::Panic(m) => return Err(m),
            };
            if fits {
                return Ok(true);
            }
            self.lipschitz *= 2.0;
            self.gamma = GAMMA_L / self.lipschitz;
            // Pairs built with another γ describe another residual map.
            self.memory.clear();
            self.have_prev = false;
        }
        Ok(false)
    }
}

/// `bar = P(z − γ grad)`, `residual = z − bar`.
fn forward_backward(
    z: &[f64],
    grad: &[f64],
    gamma: f64,
    (zl, zu): (&[f64], &[f64]),
    bar: &mut [f64],
    residual: &mut [f64],
) {
    for j in 0..z.len() {
        bar[j] = (z[j] - gamma * grad[j]).clamp(zl[j], zu[j]);
        residual[j] = z[j] - bar[j];
    }
}

/// `φ_γ = Φ − ∇Φᵀr + ‖r‖² / (2γ)`.
fn envelope(cost: f64, grad: &[f64], residual: &[f64], gamma: f64) -> f64 {
    cost - dot(grad, residual) + dot(residual, residual) / (2.0 * gamma)
}

fn exit(why: &str) -> TerminationReason {
    TerminationReason::SolverExit(why.to_string())
}

impl<'r, 'a> Solver<MeritProblem<'r, 'a>, InnerState> for Panoc {
    fn name(&self) -> &str {
        "PANOC"
    }

    fn init(
        &mut self,
        problem: &mut Problem<MeritProblem<'r, 'a>>,
        mut state: InnerState,
    ) -> Result<(InnerState, Option<KV>), argmin::core::Error> {
        let mut z = state
            .take_param()
            .ok_or_else(|| argmin::core::Error::msg("Panoc: no starting point"))?;
        self.project(&mut z);
        let cost = problem.cost(&z)?;
        let grad = problem.gradient(&z)?;
        self.grad.copy_from_slice(&grad);
        Ok((state.param(z).cost(cost).gradient(grad), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<MeritProblem<'r, 'a>>,
        mut state: InnerState,
    ) -> Result<(InnerState, Option<KV>), argmin::core::Error> {
        let z = state
            .take_param()
            .ok_or_else(|| argmin::core::Error::msg("Panoc: state without point"))?;
        let grad = state
            .take_gradient()
            .ok_or_else(|| argmin::core::Error::msg("Panoc: state without gradient"))?;
        let cost = state.get_cost();
        let merit = problem
            .problem
            .as_ref()
            .ok_or_else(|| argmin::core::Error::msg("Panoc: problem missing"))?;
        self.grad.copy_from_slice(&grad);
        let outcome = merit.with(|al| self.step(al, &z, cost));
        match outcome {
            Ok(Some((cost_new, z_new))) => {
                let grad_new = self.grad.clone();
                let pg = projected_gradient_norm(&z_new, &grad_new, &self.zl, &self.zu);
                let phi_old = cost;
                if phi_old - cost_new > f64::EPSILON * phi_old.abs().max(1.0)
                    || pg < 0.9 * self.best_pg
                {
                    self.stalls = 0;
                } else {
                    self.stalls += 1;
                }
                self.best_pg = self.best_pg.min(pg);
                let state = state.param(z_new).cost(cost_new).gradient(grad_new);
                if self.stalls >= STALL_LIMIT {
                    self.stop = Some(InnerStop::NoProgress);
                    return Ok((state.terminate_with(exit("no progress")), None));
                }
                Ok((state, None))
            }
            Ok(None) => {
                self.stop = Some(InnerStop::LineSearchFailed);
                let state = state.param(z).cost(cost).gradient(grad);
                Ok((state.terminate_with(exit("no valid step")), None))
            }
            Err(m) => {
                self.stop = Some(InnerStop::Failure(Failure::Panic(m)));
                let state = state.param(z).cost(cost).gradient(grad);
                Ok((state.terminate_with(exit("evaluation failed")), None))
            }
        }
    }

    fn terminate(&mut self, state: &InnerState) -> TerminationStatus {
        if let (Some(z), Some(g)) = (state.get_param(), state.get_gradient())
            && projected_gradient_norm(z, g, &self.zl, &self.zu) <= self.tolerance
        {
            self.stop = Some(InnerStop::Converged);
            return TerminationStatus::Terminated(TerminationReason::SolverConverged);
        }
        if self.deadline.is_some_and(|d| Instant::now() >= d) {
            return TerminationStatus::Terminated(TerminationReason::Timeout);
        }
        TerminationStatus::NotTerminated
    }
}

impl Panoc {
    /// One PANOC iteration from `z` (`self.grad` = `∇Φ(z)`, `cost` =
    /// `Φ(z)`): the accepted point and its `Φ` (`self.grad` then holds its
    /// gradient), `None` when no step can be certified, `Err` on a panic.
    fn step(
        &mut self,
        al: &mut AugmentedLagrangian<'_>,
        z: &[f64],
        cost: f64,
    ) -> Result<Option<(f64, Vec<f64>)>, String> {
        if !self.lipschitz.is_finite() {
            match self.estimate_lipschitz(al, z)? {
                Some(l) => {
                    self.lipschitz = l;
                    self.gamma = GAMMA_L / l;
                }
                None => return Ok(None),
            }
        }
        if !self.certify_step(al, z, cost)? {
            return Ok(None);
        }
        let rr = dot(&self.residual, &self.residual);
        if self.have_prev {
            for j in 0..z.len() {
                self.s[j] = z[j] - self.prev_z[j];
                self.y[j] = self.residual[j] - self.prev_residual[j];
            }
            self.memory.push(&self.s, &self.y);
        }
        self.prev_z.copy_from_slice(z);
        self.prev_residual.copy_from_slice(&self.residual);
        self.have_prev = true;
        let phi = envelope(cost, &self.grad, &self.residual, self.gamma);
        let sigma = SIGMA_BETA * (1.0 - GAMMA_L) / (2.0 * self.gamma);
        // d = −H r (the memory's two-loop recursion on a "gradient" r).
        self.memory
            .direction(&self.residual, &self.all_free, &mut self.d);
        let mut tau = if self.memory.len() == 0 { 0.0 } else { 1.0 };
        for _ in 0..=MAX_HALVINGS + 1 {
            for j in 0..z.len() {
                self.trial[j] = if tau == 0.0 {
                    self.bar[j]
                } else {
                    let v = z[j] - (1.0 - tau) * self.residual[j] + tau * self.d[j];
                    v.clamp(self.zl[j], self.zu[j])
                };
            }
            match eval_gradient(al, &self.trial, &mut self.trial_grad) {
                Eval::Ok(c) => {
                    forward_backward(
                        &self.trial,
                        &self.trial_grad,
                        self.gamma,
                        (&self.zl, &self.zu),
                        &mut self.trial_bar,
                        &mut self.trial_residual,
                    );
                    let phi_new = envelope(c, &self.trial_grad, &self.trial_residual, self.gamma);
                    if tau == 0.0 || phi_new <= phi - sigma * rr {
                        std::mem::swap(&mut self.grad, &mut self.trial_grad);
                        std::mem::swap(&mut self.bar, &mut self.trial_bar);
                        std::mem::swap(&mut self.residual, &mut self.trial_residual);
                        return Ok(Some((c, self.trial.clone())));
                    }
                }
                Eval::Failed if tau == 0.0 => return Ok(None),
                Eval::Failed => {}
                Eval::Panic(m) => return Err(m),
            }
            tau = if tau <= 0.5f64.powi(MAX_HALVINGS as i32) {
                0.0
            } else {
                0.5 * tau
            };
        }
        Ok(None)
    }
}
