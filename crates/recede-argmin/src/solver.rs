//! `AugLagSolver`: the outer augmented-Lagrangian loop around the inner
//! bound-constrained L-BFGS run by argmin's executor.
//!
//! Each outer iteration k minimises `Φ_k` (see [`crate::merit`]) over the
//! box to a projected-gradient tolerance `ε_k` (ten times tighter each time,
//! down to the KKT tolerance), then:
//! - tests the original problem's KKT conditions at the subproblem's
//!   solution with `λ = λ̂` and bound multipliers read off `∇Φ` — the same
//!   Ipopt-scaled test as the other backends ([`recede_nlp::kkt`]); only
//!   this test can end the solve as `Solved`;
//! - grows the penalty `ρ ← γρ` unless the infeasibility-complementarity
//!   measure `V = ‖g − clamp(g + λ̄/ρ)‖∞` fell by the required factor;
//! - sets `λ̄ ← clamp(λ̂, ±λ_max)` (Birgin & Martínez's safeguard, which
//!   keeps the global convergence theory of the pure penalty method).

use std::time::Instant;

use argmin::core::{Executor, State, TerminationReason};
use recede_nlp::kkt::{KktPoint, Residuals};
use recede_nlp::{
    CommonSettings, Nlp, NlpProblemData, ProblemDataCache, Solution, SolveError, SolveLimits,
    Solver, SolverStats, Status, WarmStart,
};

use crate::box_lbfgs::{BoxLbfgs, InnerStop};
use crate::merit::{AugmentedLagrangian, Failure, MeritProblem};
use crate::settings::AugLagSettings;

/// An objective below this at a feasible point means unbounded (Ipopt's).
const UNBOUNDED_OBJECTIVE: f64 = -1e20;
/// Outer iterations in a row at the largest penalty with a violation that
/// does not fall by 10% before the problem is declared infeasible.
const INFEASIBLE_STALLS: usize = 3;
/// From this penalty on, a subproblem that crawls (see `BoxLbfgs`) is
/// stopped: the converging OCPs here never need more than 1e4, and at
/// 1e8–1e12 a crawl is ill-conditioning (the car's degenerate S2
/// equality: 98 000 iterations in one subproblem before this rule).
const CRAWL_PENALTY: f64 = 1e8;
/// Outer iterations in a row whose inner solve made no step before the
/// solve ends as a numerical failure.
const IDLE_LIMIT: usize = 3;

/// How an inner (bound-constrained) solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InnerOutcome {
    /// The projected gradient met the subproblem's tolerance.
    Converged,
    /// No decrease along the quasi-Newton or steepest-descent direction.
    LineSearchFailed,
    /// The merit function stopped changing at machine precision.
    NoProgress,
    /// The iteration budget ran out.
    IterationLimit,
    /// The time limit ran out.
    TimeLimit,
    /// An evaluation failed where no shorter step avoided it.
    EvaluationFailed,
}

/// One outer iteration, for diagnostics ([`AugLagSolver::history`]).
#[derive(Debug, Clone, PartialEq)]
pub struct OuterIteration {
    /// Penalty `ρ` of the subproblem.
    pub penalty: f64,
    /// Projected-gradient tolerance of the subproblem.
    pub inner_tolerance: f64,
    /// L-BFGS iterations it took.
    pub inner_iterations: usize,
    /// How it ended.
    pub inner_outcome: InnerOutcome,
    /// Line searches in it that fell back from argmin's search to the
    /// slope-based one (see the crate docs).
    pub slope_searches: usize,
    /// `f` at its solution.
    pub objective: f64,
    /// ALGENCAN's infeasibility-complementarity measure `V`.
    pub infeasibility: f64,
    /// The original problem's KKT residuals there.
    pub residuals: Residuals,
}

/// An augmented-Lagrangian solver whose bound-constrained subproblems an
/// L-BFGS on argmin solves.
///
/// ```
/// use recede_argmin::AugLagSolver;
/// use recede_nlp::{examples::Hs071, Solver, Status};
/// let mut solver = AugLagSolver::default();
/// let sol = solver.solve(&mut Hs071::new(), None).unwrap();
/// assert_eq!(sol.status, Status::Solved);
/// assert!((sol.objective - Hs071::OPTIMAL_VALUE).abs() < 1e-6);
/// println!("{} outer iterations", solver.history().len());
/// ```
#[derive(Debug, Default)]
pub struct AugLagSolver {
    settings: AugLagSettings,
    history: Vec<OuterIteration>,
    /// The NLP's static data, kept between solves.
    data: ProblemDataCache,
}

impl AugLagSolver {
    /// A solver with `settings`, checked.
    pub fn new(settings: AugLagSettings) -> Result<Self, SolveError> {
        settings.validate()?;
        Ok(Self {
            settings,
            history: Vec::new(),
            data: ProblemDataCache::default(),
        })
    }

    /// The settings in force.
    pub fn auglag_settings(&self) -> &AugLagSettings {
        &self.settings
    }

    /// Mutable settings (checked again at the next solve).
    pub fn auglag_settings_mut(&mut self) -> &mut AugLagSettings {
        &mut self.settings
    }

    /// The outer iterations of the last solve.
    pub fn history(&self) -> &[OuterIteration] {
        &self.history
    }
}

/// Why the outer loop stopped without a status.
enum Stop {
    Panic(String),
    Backend(String),
}

/// The state of one solve.
struct Run<'s, 'a> {
    s: &'s AugLagSettings,
    data: &'a NlpProblemData,
    al: AugmentedLagrangian<'a>,
    inner: Option<BoxLbfgs>,
    history: &'s mut Vec<OuterIteration>,
    /// Stop at this instant (settings and the caller's limits).
    deadline: Option<Instant>,
    /// Total inner iterations allowed.
    max_iterations: usize,
    iterations: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    work: Vec<f64>,
    /// The last accepted iterate.
    z: Vec<f64>,
    /// L-BFGS's pairs carry over to a subproblem with the last one's
    /// penalty (a warm solve with [`AugLagSettings::warm_memory`]).
    keep_pairs: bool,
    /// The penalty of the last subproblem.
    last_penalty: Option<f64>,
}

fn initial_penalty(f: f64, violation_sq: f64) -> f64 {
    (10.0 * f.abs().max(1.0) / (0.5 * violation_sq).max(1.0)).clamp(1e-8, 1e8)
}

impl Run<'_, '_> {
    fn deadline(&self) -> Option<Instant> {
        self.deadline
    }

    fn timed_out(&self) -> bool {
        self.deadline().is_some_and(|d| Instant::now() >= d)
    }

    /// Bound multipliers from `∇Φ = ∇f + Jᵀλ̂` at the cached point: a
    /// component `∇Φ_j > 0` pushes against the lower bound, `< 0` against
    /// the upper one, at slack `s` from it; the multiplier `μ = |∇Φ_j| /
    /// (1 + s)` splits it so that stationarity (`|∇Φ_j| − μ`) and
    /// complementarity (`μ s`) are equal and as small as they can both be:
    /// all of it at the bound, almost none far from it.
    fn residuals(&mut self) -> Residuals {
        let d = self.data;
        let z = self.al.point();
        let grad = self.al.merit_gradient();
        for j in 0..d.dims.n {
            let (l, u, v, gj) = (d.zl[j], d.zu[j], z[j], grad[j]);
            self.lower[j] = 0.0;
            self.upper[j] = 0.0;
            if gj > 0.0 && l.is_finite() {
                self.lower[j] = gj / (1.0 + (v - l).max(0.0));
            } else if gj < 0.0 && u.is_finite() {
                self.upper[j] = -gj / (1.0 + (u - v).max(0.0));
            }
        }
        KktPoint {
            data: d,
            z,
            grad: self.al.grad_f(),
            g: self.al.g(),
            jac: self.al.jacobian(),
            lambda: self.al.lambda_hat(),
            lower: &self.lower,
            upper: &self.upper,
        }
        .residuals(&mut self.work)
    }

    fn converged(&self, r: &Residuals, tol: f64) -> bool {
        r.dual() <= tol && r.feasibility <= self.s.common.constraint_tolerance.max(tol)
    }

    /// The status of a solve stopped by a limit or a failure: acceptable
    /// residuals make it `AlmostSolved`.
    fn stopped(&self, r: &Residuals, otherwise: Status) -> Status {
        if self.converged(r, self.s.acceptable_tolerance) {
            Status::AlmostSolved
        } else {
            otherwise
        }
    }

    fn inner_solve(
        &mut self,
        z: Vec<f64>,
        tolerance: f64,
        at_max_penalty: bool,
    ) -> Result<(Vec<f64>, usize, usize, InnerOutcome), Stop> {
        let budget = self.max_iterations.saturating_sub(self.iterations);
        let mut inner = match self.inner.take() {
            Some(inner) => inner,
            None => BoxLbfgs::new(
                &self.data.zl,
                &self.data.zu,
                self.s.memory,
                self.s.line_search,
                self.s.precondition,
            ),
        };
        let rho = self.al.rho();
        let keep = self.keep_pairs && self.last_penalty == Some(rho);
        self.last_penalty = Some(rho);
        inner.prepare(tolerance, self.deadline(), at_max_penalty, keep);
        let searches_before = inner.slope_searches();
        let result = Executor::new(MeritProblem::new(&mut self.al), inner)
            .configure(|state| state.param(z).max_iters(budget as u64))
            .ctrlc(false)
            .timer(false)
            .run();
        let mut result = match result {
            Ok(r) => r,
            Err(e) => {
                // Only `init` can fail (the start point's evaluation).
                return Err(match self.al.take_failure() {
                    Some(Failure::Panic(m)) => Stop::Panic(m),
                    Some(Failure::Eval(_)) => {
                        return Ok((Vec::new(), 0, 0, InnerOutcome::EvaluationFailed));
                    }
                    None => Stop::Backend(e.to_string()),
                });
            }
        };
        let iterations = result.state.get_iter() as usize;
        let reason = result.state.get_termination_reason().cloned();
        let z = result
            .state
            .take_param()
            .ok_or_else(|| Stop::Backend("inner solve returned no point".to_string()))?;
        let stop = result.solver.stop.take();
        let slope_searches = result.solver.slope_searches() - searches_before;
        self.inner = Some(result.solver);
        let outcome = match (stop, reason) {
            (Some(InnerStop::Converged), _) => InnerOutcome::Converged,
            (Some(InnerStop::LineSearchFailed), _) => InnerOutcome::LineSearchFailed,
            (Some(InnerStop::NoProgress), _) => InnerOutcome::NoProgress,
            (Some(InnerStop::Failure(Failure::Panic(m))), _) => return Err(Stop::Panic(m)),
            (Some(InnerStop::Failure(Failure::Eval(_))), _) => InnerOutcome::EvaluationFailed,
            (None, Some(TerminationReason::Timeout)) => InnerOutcome::TimeLimit,
            (None, _) => InnerOutcome::IterationLimit,
        };
        Ok((z, iterations, slope_searches, outcome))
    }

    fn iterate(&mut self, mut lambda_bar: Vec<f64>) -> Result<Status, Stop> {
        let s = self.s;
        let common: &CommonSettings = &s.common;
        let f0 = match self.al.values(&self.z) {
            Ok(f) => f,
            Err(Failure::Panic(m)) => return Err(Stop::Panic(m)),
            Err(Failure::Eval(_)) => return Ok(Status::EvaluationError),
        };
        let d = self.data;
        let violation_sq: f64 = self
            .al
            .g()
            .iter()
            .zip(d.gl.iter().zip(&d.gu))
            .map(|(&g, (&l, &u))| (l - g).max(g - u).max(0.0).powi(2))
            .sum();
        let mut rho = s
            .initial_penalty
            .unwrap_or_else(|| initial_penalty(f0, violation_sq))
            .min(s.max_penalty);
        let mut tolerance = s.initial_inner_tolerance.max(common.tolerance);
        let mut previous_v = f64::INFINITY;
        let (mut infeasible_stalls, mut idle) = (0, 0);
        for _ in 0..s.max_outer_iterations {
            self.al.set_merit(&lambda_bar, rho);
            let (z_new, inner_iterations, slope_searches, outcome) =
                self.inner_solve(self.z.clone(), tolerance, rho >= CRAWL_PENALTY)?;
            if outcome == InnerOutcome::EvaluationFailed && z_new.is_empty() {
                return Ok(Status::EvaluationError);
            }
            self.z = z_new;
            self.iterations += inner_iterations;
            // The cache holds z unless the inner solve ended on a failed
            // trial; re-evaluating there is a cache hit otherwise.
            match self.al.gradient(&self.z) {
                Ok(_) => {}
                Err(Failure::Panic(m)) => return Err(Stop::Panic(m)),
                Err(Failure::Eval(_)) => return Ok(Status::EvaluationError),
            }
            let residuals = self.residuals();
            let v = self.al.infeasibility();
            let objective = self.al.values(&self.z).unwrap_or(f64::NAN);
            self.history.push(OuterIteration {
                penalty: rho,
                inner_tolerance: tolerance,
                inner_iterations,
                inner_outcome: outcome,
                slope_searches,
                objective,
                infeasibility: v,
                residuals,
            });
            if common.verbosity > 0 {
                eprintln!(
                    "auglag {:>3}: rho {rho:9.2e} inner {inner_iterations:5} {outcome:?} f {objective:.10e} V {v:9.2e} dual {:9.2e} feas {:9.2e} evals {} slope-searches {slope_searches}",
                    self.history.len(),
                    residuals.dual(),
                    residuals.feasibility,
                    self.al.counts().objective,
                );
            }
            if self.converged(&residuals, common.tolerance) {
                return Ok(Status::Solved);
            }
            if objective <= UNBOUNDED_OBJECTIVE {
                return Ok(Status::Unbounded);
            }
            match outcome {
                InnerOutcome::TimeLimit => return Ok(self.stopped(&residuals, Status::TimeLimit)),
                InnerOutcome::IterationLimit => {
                    return Ok(self.stopped(&residuals, Status::MaxIterations));
                }
                InnerOutcome::EvaluationFailed => {
                    return Ok(self.stopped(&residuals, Status::EvaluationError));
                }
                InnerOutcome::Converged => idle = 0,
                InnerOutcome::LineSearchFailed | InnerOutcome::NoProgress => {
                    idle = if inner_iterations == 0 { idle + 1 } else { 0 };
                    if idle >= IDLE_LIMIT {
                        return Ok(self.stopped(&residuals, Status::NumericalError));
                    }
                }
            }
            if self.timed_out() {
                return Ok(self.stopped(&residuals, Status::TimeLimit));
            }
            if v > common.constraint_tolerance && v > s.required_reduction * previous_v {
                if rho >= s.max_penalty {
                    infeasible_stalls = if v > 0.9 * previous_v {
                        infeasible_stalls + 1
                    } else {
                        0
                    };
                    if infeasible_stalls >= INFEASIBLE_STALLS {
                        return Ok(self.stopped(&residuals, Status::Infeasible));
                    }
                }
                rho = (rho * s.penalty_growth).min(s.max_penalty);
            }
            previous_v = v;
            let bound = s.max_multiplier;
            for (lb, &lh) in lambda_bar.iter_mut().zip(self.al.lambda_hat()) {
                *lb = lh.clamp(-bound, bound);
            }
            tolerance = (0.1 * tolerance).max(common.tolerance);
        }
        let residuals = self.history.last().map(|h| h.residuals).unwrap_or_default();
        Ok(self.stopped(&residuals, Status::MaxIterations))
    }
}

impl Solver for AugLagSolver {
    fn name(&self) -> &'static str {
        crate::NAME
    }

    fn settings(&self) -> &CommonSettings {
        &self.settings.common
    }

    fn settings_mut(&mut self) -> &mut CommonSettings {
        &mut self.settings.common
    }

    /// Pure Rust with no shared state: a fresh solver with the settings.
    fn fork(&self) -> Option<Box<dyn Solver>> {
        Some(Box::new(Self {
            settings: self.settings.clone(),
            history: Vec::new(),
            data: ProblemDataCache::default(),
        }))
    }

    fn solve_within(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
        limits: SolveLimits,
    ) -> Result<Solution, SolveError> {
        let start = Instant::now();
        self.settings.validate()?;
        let data = self.data.refresh(nlp)?;
        if let Some(ws) = warm_start {
            ws.validate(data.dims)?;
        }
        self.history.clear();
        let (n, m) = (data.dims.n, data.dims.m);
        let mut z = warm_start.map_or_else(|| data.z0.clone(), |w| w.z.clone());
        // The box is kept exactly: a start outside it is projected.
        for ((v, &l), &u) in z.iter_mut().zip(&data.zl).zip(&data.zu) {
            *v = v.clamp(l, u);
        }
        let bound = self.settings.max_multiplier;
        let lambda_bar: Vec<f64> = match warm_start.and_then(|w| w.lambda.as_ref()) {
            Some(l) => l.iter().map(|v| v.clamp(-bound, bound)).collect(),
            None => vec![0.0; m],
        };
        let mut run = Run {
            s: &self.settings,
            data,
            al: AugmentedLagrangian::new(nlp, data),
            inner: None,
            history: &mut self.history,
            deadline: limits.deadline(&self.settings.common, start),
            max_iterations: limits.max_iterations(&self.settings.common),
            iterations: 0,
            lower: vec![0.0; n],
            upper: vec![0.0; n],
            work: vec![0.0; n],
            z,
            keep_pairs: self.settings.warm_memory && warm_start.is_some_and(|w| w.lambda.is_some()),
            last_penalty: None,
        };
        let status = match run.iterate(lambda_bar) {
            Ok(status) => status,
            Err(Stop::Panic(message)) => {
                return Err(SolveError::CallbackPanicked {
                    backend: crate::NAME,
                    message,
                });
            }
            Err(Stop::Backend(message)) => {
                return Err(SolveError::Backend {
                    backend: crate::NAME,
                    message,
                });
            }
        };
        // Report the last accepted iterate (not a failed trial point the
        // cache may hold), re-evaluated if need be.
        let z = std::mem::take(&mut run.z);
        let (objective, lambda, max_violation) = match run.al.value(&z) {
            Ok(_) => (
                run.al.values(&z).unwrap_or(f64::NAN),
                run.al.lambda_hat().to_vec(),
                data.max_violation(&z, run.al.g()),
            ),
            Err(_) => (f64::NAN, vec![0.0; m], f64::NAN),
        };
        let (lower, upper, iterations, counts) = (
            run.lower.clone(),
            run.upper.clone(),
            run.iterations,
            run.al.counts(),
        );
        Ok(Solution {
            status,
            z,
            lambda,
            z_lower_multipliers: lower,
            z_upper_multipliers: upper,
            objective,
            max_violation,
            stats: SolverStats {
                iterations,
                solve_time: start.elapsed(),
                evaluations: counts,
            },
        })
    }
}
