//! `BoxLbfgs`: L-BFGS for `min Φ(z) s.t. zl ≤ z ≤ zu` as an argmin
//! [`Solver`], so that argmin's executor runs it and argmin's line searches
//! (Moré–Thuente, Hager–Zhang) choose its steps.
//!
//! argmin's own L-BFGS has no bounds; this one keeps them exactly by an
//! active-set treatment (the face-following part of L-BFGS-B, without its
//! Cauchy point):
//! - a variable at a bound whose gradient pushes it outwards is *binding*
//!   and held fixed; every other variable is free;
//! - the direction is the two-loop recursion on the free variables only
//!   ([`Memory::direction`]); components at a bound that would point
//!   outwards are dropped, and if what is left is not a descent direction
//!   the memory is cleared and steepest descent on the free set is used;
//! - the line search runs on `[0, α_max]`, where `α_max` is the step at
//!   which the first free variable reaches its bound, so every trial point
//!   is feasible; a variable that ends within rounding of a bound is set
//!   exactly onto it and becomes a candidate for binding next iteration.
//!
//! Variables therefore join the active set one line search at a time and
//! leave it as soon as their gradient changes sign. Iterates never leave
//! the box (the NLP is never evaluated outside its bounds).
//!
//! Converged: the projected gradient `‖P(z − ∇Φ) − z‖∞` is at most the
//! tolerance.

use std::cell::{Cell, RefCell};
use std::time::Instant;

use argmin::core::{
    CostFunction, Executor, Gradient, IterState, KV, LineSearch, Problem, Solver, State,
    TerminationReason, TerminationStatus,
};
use argmin::solver::linesearch::{HagerZhangLineSearch, MoreThuenteLineSearch};

use crate::dot::dot;
use crate::memory::Memory;
use crate::merit::{Failure, MeritProblem};
use crate::precondition::Preconditioner;
use crate::settings::LineSearchMethod;

/// argmin's state for a `Vec<f64>` gradient method.
pub(crate) type InnerState = IterState<Vec<f64>, Vec<f64>, (), (), (), f64>;

/// Iterations of one line search before it is abandoned.
const LINE_SEARCH_ITERATIONS: u64 = 20;
/// Evaluations (value or gradient) of one line search before it is
/// abandoned, whatever its own iteration count says.
const LINE_SEARCH_EVALUATIONS: usize = 80;
/// Times the largest step is cut by 10 after an evaluation error at a trial
/// point, before the error is reported.
const EVAL_ERROR_RETRIES: usize = 10;
/// Iterations of the slope-based fallback search.
const SLOPE_SEARCH_ITERATIONS: usize = 20;
/// Relative increase of `Φ` the fallback search treats as rounding noise.
const SLOPE_SEARCH_NOISE: f64 = 1e-12;
/// Iterations in a row without progress (no measurable decrease of `Φ`, no
/// new smallest projected gradient) before the solve stops.
const STALL_LIMIT: usize = 20;
/// Length of the window over which a crawl is recognised.
const STALL_WINDOW: usize = 100;

/// Why the inner solve stopped, beyond argmin's own reasons.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum InnerStop {
    /// The projected gradient met the tolerance.
    Converged,
    /// Neither the quasi-Newton nor the steepest-descent direction gave a
    /// decrease.
    LineSearchFailed,
    /// Neither `Φ` nor the projected gradient improved for a while.
    NoProgress,
    /// An evaluation failed where no shorter step could avoid it, or the
    /// NLP panicked.
    Failure(Failure),
}

/// The bound-constrained L-BFGS; one per solve, reused across subproblems.
pub(crate) struct BoxLbfgs {
    zl: Vec<f64>,
    zu: Vec<f64>,
    memory: Memory,
    method: LineSearchMethod,
    tolerance: f64,
    deadline: Option<Instant>,
    free: Vec<bool>,
    d: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
    stalls: usize,
    /// Smallest projected gradient of the current subproblem.
    best_pg: f64,
    /// Steps in the current window, `Φ` and the smallest projected
    /// gradient at its start.
    window: (usize, f64, f64),
    /// Whether a crawl over a window counts as no progress.
    crawl_is_stall: bool,
    slope_searches: usize,
    /// The initial matrix with the penalty's curvature, when enabled.
    precond: Option<Preconditioner>,
    /// Its rows, a buffer.
    rows: Vec<usize>,
    /// Set when the solver itself ended the run.
    pub(crate) stop: Option<InnerStop>,
}

/// A borrowed problem for the line search's own executor (the merit
/// function stays with the outer executor), which projects every trial
/// point onto the box: argmin's Hager–Zhang may step past the interval it
/// was given (seen: 0.19 outside HS071's box), and the NLP must never be
/// evaluated outside its bounds.
///
/// It also caps the evaluations of one search: argmin's Hager–Zhang has
/// inner loops without an iteration limit, and on a merit function made
/// flat beyond the box by the projection one of them ran for minutes
/// (the car from (2, 3, π), single shooting, S2). Past the cap every
/// evaluation fails, which ends the search with an error.
struct Line<'p, O> {
    problem: &'p O,
    zl: &'p [f64],
    zu: &'p [f64],
    scratch: RefCell<Vec<f64>>,
    evaluations: Cell<usize>,
}

impl<O> Line<'_, O> {
    fn projected<T>(
        &self,
        z: &Vec<f64>,
        f: impl FnOnce(&Vec<f64>) -> Result<T, argmin::core::Error>,
    ) -> Result<T, argmin::core::Error> {
        let count = self.evaluations.get() + 1;
        self.evaluations.set(count);
        if count > LINE_SEARCH_EVALUATIONS {
            return Err(argmin::core::Error::msg(
                "line search: evaluation cap reached",
            ));
        }
        let inside = z
            .iter()
            .zip(self.zl.iter().zip(self.zu))
            .all(|(v, (l, u))| l <= v && v <= u);
        if inside {
            return f(z);
        }
        let mut scratch = self.scratch.borrow_mut();
        scratch.clear();
        scratch.extend(
            z.iter()
                .zip(self.zl.iter().zip(self.zu))
                .map(|(v, (&l, &u))| v.clamp(l, u)),
        );
        f(&scratch)
    }
}

impl<O: CostFunction<Param = Vec<f64>, Output = f64>> CostFunction for Line<'_, O> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, z: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        self.projected(z, |z| self.problem.cost(z))
    }
}

impl<O: Gradient<Param = Vec<f64>, Gradient = Vec<f64>>> Gradient for Line<'_, O> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, z: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        self.projected(z, |z| self.problem.gradient(z))
    }
}

/// `‖P(z − g) − z‖∞`.
pub(crate) fn projected_gradient_norm(z: &[f64], g: &[f64], zl: &[f64], zu: &[f64]) -> f64 {
    (0..z.len())
        .map(|j| ((z[j] - g[j]).clamp(zl[j], zu[j]) - z[j]).abs())
        .fold(0.0, f64::max)
}

/// One line search along `d` from `z`, on `[0, alpha_max]`, starting at
/// `alpha0`; returns argmin's final point (its decrease is checked by the
/// caller: argmin's searches may end at their iteration limit or interval
/// width without one).
#[allow(clippy::too_many_arguments)]
fn line_search<O>(
    method: LineSearchMethod,
    problem: &O,
    bounds: (&[f64], &[f64]),
    z: &[f64],
    grad: &[f64],
    cost: f64,
    d: &[f64],
    alpha0: f64,
    alpha_max: f64,
) -> Result<Vec<f64>, argmin::core::Error>
where
    O: CostFunction<Param = Vec<f64>, Output = f64>
        + Gradient<Param = Vec<f64>, Gradient = Vec<f64>>,
{
    match method {
        LineSearchMethod::MoreThuente => {
            let mut search = MoreThuenteLineSearch::new().with_c(1e-4, 0.9)?;
            if alpha_max.is_finite() {
                search = search.with_bounds(0.0, alpha_max)?;
            }
            search.search_direction(d.to_vec());
            search.initial_step_length(alpha0)?;
            execute(search, problem, bounds, z, grad, cost)
        }
        LineSearchMethod::HagerZhang => {
            // Hager–Zhang brackets in [a, b] and evaluates at b first:
            // argmin's default b = 1e5 would evaluate the NLP at absurd
            // points, so b is the feasible limit or ten initial steps.
            let upper = alpha_max.min(10.0 * alpha0);
            let first = if alpha0 < upper { alpha0 } else { 0.5 * upper };
            let mut search = HagerZhangLineSearch::new().with_bounds(0.0, upper)?;
            search.search_direction(d.to_vec());
            search.initial_step_length(first)?;
            execute(search, problem, bounds, z, grad, cost)
        }
    }
}

fn execute<'p, O, L>(
    search: L,
    problem: &'p O,
    (zl, zu): (&'p [f64], &'p [f64]),
    z: &[f64],
    grad: &[f64],
    cost: f64,
) -> Result<Vec<f64>, argmin::core::Error>
where
    L: Solver<Line<'p, O>, InnerState>,
{
    let line = Line {
        problem,
        zl,
        zu,
        // Allocated only if a trial point leaves the box.
        scratch: RefCell::new(Vec::new()),
        evaluations: Cell::new(0),
    };
    let result = Executor::new(line, search)
        .configure(|s| {
            s.param(z.to_vec())
                .gradient(grad.to_vec())
                .cost(cost)
                .max_iters(LINE_SEARCH_ITERATIONS)
        })
        .ctrlc(false)
        .timer(false)
        .run()?;
    let mut state = result.state;
    state
        .take_param()
        .ok_or_else(|| argmin::core::Error::msg("line search returned no point"))
}

/// What one attempt along a direction gave.
enum Attempt {
    /// A point with `Φ` lower than at the start.
    Decrease {
        z: Vec<f64>,
        cost: f64,
        grad: Vec<f64>,
    },
    /// No decrease along this direction.
    NoDecrease,
    /// The solve must stop.
    Stop(InnerStop),
}

impl BoxLbfgs {
    /// Workspaces for the box `[zl, zu]` and `memory` pairs.
    /// With `precondition`, the initial matrix carries the penalty's
    /// curvature ([`Preconditioner`]).
    pub(crate) fn new(
        zl: &[f64],
        zu: &[f64],
        memory: usize,
        method: LineSearchMethod,
        precondition: bool,
    ) -> Self {
        let n = zl.len();
        Self {
            zl: zl.to_vec(),
            zu: zu.to_vec(),
            memory: Memory::new(n, memory),
            method,
            tolerance: 1e-8,
            deadline: None,
            free: vec![true; n],
            d: vec![0.0; n],
            s: vec![0.0; n],
            y: vec![0.0; n],
            stalls: 0,
            best_pg: f64::INFINITY,
            window: (0, f64::INFINITY, f64::INFINITY),
            crawl_is_stall: false,
            slope_searches: 0,
            precond: precondition.then(|| Preconditioner::new(n)),
            rows: Vec::with_capacity(crate::precondition::MAX_ROWS + 1),
            stop: None,
        }
    }

    /// Sets up the next subproblem: a new `Φ`, so the memory is cleared
    /// unless `keep_memory` (the caller's judgement that the last
    /// subproblem's pairs still describe this one's curvature: a warm solve
    /// at an unchanged penalty).
    /// `crawl_is_stall`: the penalty is very large (see `next_iter`).
    pub(crate) fn prepare(
        &mut self,
        tolerance: f64,
        deadline: Option<Instant>,
        crawl_is_stall: bool,
        keep_memory: bool,
    ) {
        self.tolerance = tolerance;
        self.crawl_is_stall = crawl_is_stall;
        self.deadline = deadline;
        if !keep_memory {
            self.memory.clear();
        }
        self.stalls = 0;
        self.best_pg = f64::INFINITY;
        self.window = (0, f64::INFINITY, f64::INFINITY);
        self.stop = None;
    }

    /// Projects `z` onto the box.
    pub(crate) fn project(&self, z: &mut [f64]) {
        for ((v, &l), &u) in z.iter_mut().zip(&self.zl).zip(&self.zu) {
            *v = v.clamp(l, u);
        }
    }

    /// Projects `z` onto the box and sets values within rounding of a bound
    /// exactly onto it, so that the active-set test can compare exactly.
    fn project_and_snap(&self, z: &mut [f64]) {
        for ((v, &l), &u) in z.iter_mut().zip(&self.zl).zip(&self.zu) {
            let c = v.clamp(l, u);
            *v = if l.is_finite() && c - l <= 4.0 * f64::EPSILON * l.abs().max(1.0) {
                l
            } else if u.is_finite() && u - c <= 4.0 * f64::EPSILON * u.abs().max(1.0) {
                u
            } else {
                c
            };
        }
    }

    fn mark_free(&mut self, z: &[f64], grad: &[f64]) {
        for j in 0..z.len() {
            let binding = self.zl[j] == self.zu[j]
                || (z[j] <= self.zl[j] && grad[j] > 0.0)
                || (z[j] >= self.zu[j] && grad[j] < 0.0);
            self.free[j] = !binding;
        }
    }

    /// Fills `d`: quasi-Newton or steepest descent on the free set, with
    /// components pointing out of the box at a bound removed.
    fn fill_direction(&mut self, z: &[f64], grad: &[f64], steepest: bool) {
        if steepest {
            for ((d, &g), &free) in self.d.iter_mut().zip(grad).zip(&self.free) {
                *d = if free { -g } else { 0.0 };
            }
        } else {
            let precond = self.precond.as_mut().filter(|p| p.rows() > 0);
            self.memory
                .direction(grad, &self.free, &mut self.d, precond);
        }
        for ((d, &v), (&l, &u)) in self.d.iter_mut().zip(z).zip(self.zl.iter().zip(&self.zu)) {
            if (v <= l && *d < 0.0) || (v >= u && *d > 0.0) {
                *d = 0.0;
            }
        }
    }

    /// The largest `α` with `z + α d` in the box.
    fn max_step(&self, z: &[f64]) -> f64 {
        let mut alpha = f64::INFINITY;
        for ((&d, &v), (&l, &u)) in self.d.iter().zip(z).zip(self.zl.iter().zip(&self.zu)) {
            if d < 0.0 && l.is_finite() {
                alpha = alpha.min((l - v) / d);
            } else if d > 0.0 && u.is_finite() {
                alpha = alpha.min((u - v) / d);
            }
        }
        alpha.max(0.0)
    }

    /// A line search along the current `d`, retried with shorter steps when
    /// a trial point cannot be evaluated.
    fn attempt(
        &mut self,
        problem: &mut Problem<MeritProblem<'_, '_>>,
        z: &[f64],
        grad: &[f64],
        cost: f64,
    ) -> Result<Attempt, argmin::core::Error> {
        let Some(merit) = problem.problem.as_ref() else {
            return Err(argmin::core::Error::msg("BoxLbfgs: problem missing"));
        };
        let alpha_max = self.max_step(z);
        if alpha_max.is_nan() || alpha_max <= 0.0 {
            return Ok(Attempt::NoDecrease);
        }
        let d_norm = self.d.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let natural = if self.memory.len() == 0 {
            (1.0 / d_norm).min(1.0)
        } else {
            1.0
        };
        let (mut alpha0, mut cap) = (natural.min(alpha_max), alpha_max);
        // When the decrease the step predicts is within a thousand ulps of
        // Φ, value tests cannot judge it: go to the slope search at once
        // rather than let argmin's search spend its iterations on noise.
        let predicted = -0.5 * alpha0 * dot(grad, &self.d);
        if predicted <= 1e3 * f64::EPSILON * cost.abs().max(1.0) {
            return Ok(self.slope_search(merit, z, cost, grad, alpha0, cap));
        }
        let mut last_eval = None;
        for _ in 0..=EVAL_ERROR_RETRIES {
            let bounds = (self.zl.as_slice(), self.zu.as_slice());
            match line_search(
                self.method,
                merit,
                bounds,
                z,
                grad,
                cost,
                &self.d,
                alpha0,
                cap,
            ) {
                Ok(mut trial) => {
                    self.project_and_snap(&mut trial);
                    let evaluated = merit
                        .cost(&trial)
                        .and_then(|c| merit.gradient(&trial).map(|g| (c, g)));
                    return Ok(match evaluated {
                        Ok((c, g)) if accept(cost, dot(grad, &self.d), c, dot(&g, &self.d)) => {
                            Attempt::Decrease {
                                z: trial,
                                cost: c,
                                grad: g,
                            }
                        }
                        Ok(_) => self.slope_search(merit, z, cost, grad, alpha0, cap),
                        Err(_) => match merit.with(|al| al.take_failure()) {
                            Some(Failure::Panic(m)) => {
                                Attempt::Stop(InnerStop::Failure(Failure::Panic(m)))
                            }
                            _ => self.slope_search(merit, z, cost, grad, alpha0, cap),
                        },
                    });
                }
                Err(e) => match merit.with(|al| al.take_failure()) {
                    Some(Failure::Eval(err)) => {
                        // A trial point outside the NLP's domain: look closer.
                        last_eval = Some(err);
                        cap = 0.1 * alpha0;
                        alpha0 = cap;
                    }
                    Some(Failure::Panic(m)) => {
                        return Ok(Attempt::Stop(InnerStop::Failure(Failure::Panic(m))));
                    }
                    None => {
                        // argmin refused (e.g. a direction that is not one of
                        // descent at rounding level).
                        let _ = e;
                        return Ok(self.slope_search(merit, z, cost, grad, alpha0, cap));
                    }
                },
            }
        }
        Ok(match last_eval {
            Some(err) => Attempt::Stop(InnerStop::Failure(Failure::Eval(err))),
            None => Attempt::NoDecrease,
        })
    }
}

impl BoxLbfgs {
    /// The fallback when argmin's search ends without an acceptable point:
    /// a bracketing search on the *slope* `φ'(α) = ∇Φ(z + αd)ᵀd` for Hager
    /// & Zhang's approximate Wolfe conditions `σφ'(0) ≤ φ'(α) ≤ (1 −
    /// 2δ)|φ'(0)|` with `φ(α) ≤ φ(0) + ε_f`. Near a minimiser of a
    /// subproblem with a large penalty, the decrease a step can make is
    /// below the rounding of `Φ` (`‖∇Φ‖² / ρ` against `ε|Φ|`), and
    /// Moré–Thuente, which tests values, cannot tell good steps from bad
    /// ones; slopes are still accurate there. When the conditions are not
    /// met within its iterations, the lowest trial below `φ(0)` is taken
    /// (the slope can leap over the Wolfe interval within a tiny step where
    /// a penalised row becomes active). Counted in
    /// [`Self::slope_searches`].
    fn slope_search(
        &mut self,
        merit: &MeritProblem<'_, '_>,
        z: &[f64],
        cost: f64,
        grad: &[f64],
        alpha0: f64,
        alpha_max: f64,
    ) -> Attempt {
        const SIGMA: f64 = 0.9;
        const DELTA: f64 = 0.1;
        self.slope_searches += 1;
        let slope0 = dot(grad, &self.d);
        let noise = SLOPE_SEARCH_NOISE * cost.abs().max(1.0);
        // The bracket [lo, hi] on α with the slopes at its ends; the next
        // trial is the secant root of the slope (φ' is nearly linear this
        // close to a minimiser), kept inside the middle 80 % of the bracket.
        let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
        let (mut slope_lo, mut slope_hi) = (slope0, f64::NAN);
        let mut alpha = alpha0.min(alpha_max);
        // The lowest trial below Φ(z): taken when the curvature condition
        // cannot be met in the iterations (across a jump in curvature, as
        // where a penalised row becomes active, the slope leaps over the
        // Wolfe interval within a tiny step).
        let mut best: Option<(Vec<f64>, f64, Vec<f64>)> = None;
        for _ in 0..SLOPE_SEARCH_ITERATIONS {
            let mut trial: Vec<f64> = z.iter().zip(&self.d).map(|(a, b)| a + alpha * b).collect();
            self.project_and_snap(&mut trial);
            let evaluated = merit
                .cost(&trial)
                .and_then(|c| merit.gradient(&trial).map(|g| (c, g)));
            let (c, g) = match evaluated {
                Ok(v) => v,
                Err(_) => {
                    if let Some(Failure::Panic(m)) = merit.with(|al| al.take_failure()) {
                        return Attempt::Stop(InnerStop::Failure(Failure::Panic(m)));
                    }
                    hi = alpha;
                    slope_hi = f64::NAN;
                    alpha = 0.5 * (lo + hi);
                    continue;
                }
            };
            let slope = dot(&g, &self.d);
            let low_enough = c <= cost + noise;
            let descending = slope < SIGMA * slope0;
            let wolfe = !descending && slope <= (1.0 - 2.0 * DELTA) * -slope0;
            let at_bound = descending && alpha >= alpha_max;
            if low_enough && (wolfe || at_bound) {
                if trial.as_slice() == z {
                    return Attempt::NoDecrease;
                }
                return Attempt::Decrease {
                    z: trial,
                    cost: c,
                    grad: g,
                };
            }
            if low_enough && descending {
                lo = alpha;
                slope_lo = slope;
                if c < cost && best.as_ref().is_none_or(|b| c < b.1) && trial.as_slice() != z {
                    best = Some((trial, c, g));
                }
            } else {
                hi = alpha;
                slope_hi = if low_enough { slope } else { f64::NAN };
            }
            if hi.is_finite() && hi - lo <= f64::EPSILON * hi {
                break;
            }
            alpha = if !hi.is_finite() {
                (4.0 * alpha).min(alpha_max)
            } else if slope_hi.is_finite() && slope_hi > slope_lo {
                let secant = lo - slope_lo * (hi - lo) / (slope_hi - slope_lo);
                secant.clamp(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
            } else {
                0.5 * (lo + hi)
            };
        }
        match best {
            Some((z, cost, grad)) => Attempt::Decrease { z, cost, grad },
            None => Attempt::NoDecrease,
        }
    }

    /// How often [`Self::slope_search`] ran since the solver was built.
    pub(crate) fn slope_searches(&self) -> usize {
        self.slope_searches
    }
}

impl<'r, 'a> Solver<MeritProblem<'r, 'a>, InnerState> for BoxLbfgs {
    fn name(&self) -> &str {
        "box-constrained L-BFGS"
    }

    fn init(
        &mut self,
        problem: &mut Problem<MeritProblem<'r, 'a>>,
        mut state: InnerState,
    ) -> Result<(InnerState, Option<KV>), argmin::core::Error> {
        let mut z = state
            .take_param()
            .ok_or_else(|| argmin::core::Error::msg("BoxLbfgs: no starting point"))?;
        self.project(&mut z);
        let cost = problem.cost(&z)?;
        let grad = problem.gradient(&z)?;
        Ok((state.param(z).cost(cost).gradient(grad), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<MeritProblem<'r, 'a>>,
        mut state: InnerState,
    ) -> Result<(InnerState, Option<KV>), argmin::core::Error> {
        let z = state
            .take_param()
            .ok_or_else(|| argmin::core::Error::msg("BoxLbfgs: state without point"))?;
        let grad = state
            .take_gradient()
            .ok_or_else(|| argmin::core::Error::msg("BoxLbfgs: state without gradient"))?;
        let cost = state.get_cost();
        self.mark_free(&z, &grad);
        let mut steepest = self.memory.len() == 0;
        if let (Some(p), Some(merit)) = (self.precond.as_mut(), problem.problem.as_ref()) {
            let (rows, free, memory) = (&mut self.rows, &self.free, &self.memory);
            merit.with(|al| {
                al.penalised_rows(rows, crate::precondition::MAX_ROWS);
                p.build(rows, al.rho(), free, memory.newest(), |r, out| {
                    al.jacobian_row(r, out)
                });
            });
        }
        loop {
            self.fill_direction(&z, &grad, steepest);
            let slope = dot(&grad, &self.d);
            let outcome = if slope < 0.0 {
                self.attempt(problem, &z, &grad, cost)?
            } else {
                Attempt::NoDecrease
            };
            match outcome {
                Attempt::Decrease {
                    z: z_new,
                    cost: cost_new,
                    grad: grad_new,
                } => {
                    for j in 0..z.len() {
                        self.s[j] = z_new[j] - z[j];
                        self.y[j] = grad_new[j] - grad[j];
                    }
                    self.memory.push(&self.s, &self.y);
                    // Progress is a measurable decrease of Φ or a new
                    // smallest projected gradient: near a minimiser only the
                    // second can be seen.
                    let pg = projected_gradient_norm(&z_new, &grad_new, &self.zl, &self.zu);
                    if cost - cost_new > f64::EPSILON * cost.abs().max(1.0)
                        || pg < 0.9 * self.best_pg
                    {
                        self.stalls = 0;
                    } else {
                        self.stalls += 1;
                    }
                    self.best_pg = self.best_pg.min(pg);
                    // And, at a very large penalty, over a window: a crawl
                    // whose every step is measurable but which neither
                    // halves the projected gradient nor moves Φ by 1e-10 in
                    // STALL_WINDOW steps is no progress either (seen at
                    // ρ ≥ 1e8 with a degenerate constraint: 98 000 such
                    // steps). At moderate penalties a crawl is how
                    // collocation converges.
                    self.window.0 += 1;
                    if self.crawl_is_stall && self.window.0 >= STALL_WINDOW {
                        let (_, start_cost, start_pg) = self.window;
                        if start_cost - cost_new <= 1e-10 * start_cost.abs().max(1.0)
                            && self.best_pg > 0.5 * start_pg
                        {
                            self.stalls = STALL_LIMIT;
                        }
                        self.window = (0, cost_new, self.best_pg);
                    }
                    let state = state.param(z_new).cost(cost_new).gradient(grad_new);
                    if self.stalls >= STALL_LIMIT {
                        self.stop = Some(InnerStop::NoProgress);
                        return Ok((state.terminate_with(exit("no progress")), None));
                    }
                    return Ok((state, None));
                }
                Attempt::NoDecrease if !steepest => {
                    self.memory.clear();
                    steepest = true;
                }
                Attempt::NoDecrease => {
                    self.stop = Some(InnerStop::LineSearchFailed);
                    let state = state.param(z).cost(cost).gradient(grad);
                    return Ok((state.terminate_with(exit("line search failed")), None));
                }
                Attempt::Stop(stop) => {
                    self.stop = Some(stop);
                    let state = state.param(z).cost(cost).gradient(grad);
                    return Ok((state.terminate_with(exit("evaluation failed")), None));
                }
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

/// Whether a line search's point is taken: a decrease of `Φ`, or — near a
/// minimiser, where differences of `Φ` are rounding noise — a value equal
/// to within a few ulps whose directional derivative shrank (the reasoning
/// of Hager & Zhang's approximate Wolfe conditions: derivatives stay
/// accurate where function differences do not).
fn accept(cost: f64, slope: f64, trial_cost: f64, trial_slope: f64) -> bool {
    trial_cost < cost
        || (trial_cost - cost <= 16.0 * f64::EPSILON * cost.abs().max(1.0)
            && trial_slope.abs() < 0.9 * slope.abs())
}

fn exit(why: &str) -> TerminationReason {
    TerminationReason::SolverExit(why.to_string())
}
