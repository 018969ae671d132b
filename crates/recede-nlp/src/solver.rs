//! The [`Solver`] trait, its settings, and what a solve returns.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::error::{EvalError, NlpError, SolveError};
use crate::problem::{Nlp, NlpDims};

/// How a solve ended. Not converging is a status, not an error.
/// Serialised by its name (`"Solved"`, `"TimeLimit"`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Status {
    /// KKT conditions hold to the tolerance.
    Solved,
    /// Hold to a looser, "acceptable" tolerance.
    AlmostSolved,
    /// Stopped at the iteration limit.
    MaxIterations,
    /// Stopped at the time limit.
    TimeLimit,
    /// The problem (or its linearisation, persistently) is infeasible.
    Infeasible,
    /// The objective decreases without bound or iterates diverge.
    Unbounded,
    /// A numerical breakdown (singular system, failed line search, ...).
    NumericalError,
    /// A callback returned an [`EvalError`].
    EvaluationError,
    /// Stopped by the user (callback or cancellation).
    Interrupted,
}

impl Status {
    /// `Solved` or `AlmostSolved`.
    pub fn is_success(self) -> bool {
        matches!(self, Status::Solved | Status::AlmostSolved)
    }
}

/// Settings every backend honours. Backend-specific settings live in the
/// backend's own settings type.
#[derive(Debug, Clone, PartialEq)]
pub struct CommonSettings {
    /// Tolerance on the KKT residuals (stationarity, complementarity).
    pub tolerance: f64,
    /// Tolerance on constraint and bound violation.
    pub constraint_tolerance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Wall-clock limit for one solve.
    pub time_limit: Option<Duration>,
    /// 0 = silent (the default), higher = more output.
    pub verbosity: u8,
}

impl Default for CommonSettings {
    /// Tolerances 1e-8, 500 iterations, no time limit, silent.
    fn default() -> Self {
        Self {
            tolerance: 1e-8,
            constraint_tolerance: 1e-8,
            max_iterations: 500,
            time_limit: None,
            verbosity: 0,
        }
    }
}

impl CommonSettings {
    /// Sets the KKT and constraint tolerances.
    pub fn with_tolerance(mut self, tol: f64) -> Self {
        self.tolerance = tol;
        self.constraint_tolerance = tol;
        self
    }

    /// Sets the iteration limit.
    pub fn with_max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }

    /// Sets the time limit.
    pub fn with_time_limit(mut self, limit: Duration) -> Self {
        self.time_limit = Some(limit);
        self
    }

    /// Checks that tolerances are positive and finite and the iteration
    /// limit is at least 1.
    pub fn validate(&self) -> Result<(), SolveError> {
        SolveError::require_positive(&[
            ("tolerance", self.tolerance),
            ("constraint_tolerance", self.constraint_tolerance),
        ])?;
        if self.max_iterations == 0 {
            return Err(SolveError::invalid_setting(
                "max_iterations",
                0,
                "must be >= 1",
            ));
        }
        Ok(())
    }
}

/// A starting point, optionally with multipliers (primal-dual warm start).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WarmStart {
    /// Primal point (length `n`).
    pub z: Vec<f64>,
    /// Constraint multipliers (length `m`).
    pub lambda: Option<Vec<f64>>,
    /// Multipliers of the lower and upper variable bounds (length `n` each).
    pub bound_multipliers: Option<(Vec<f64>, Vec<f64>)>,
}

impl WarmStart {
    /// Checks lengths against `dims` and that every value is finite, naming
    /// the first bad vector, for every backend to call before using it.
    pub fn validate(&self, dims: NlpDims) -> Result<(), NlpError> {
        let check = |what: &'static str, v: &[f64], expected: usize| {
            if v.len() != expected {
                return Err(NlpError::DimensionMismatch {
                    what,
                    expected,
                    got: v.len(),
                });
            }
            match v.iter().position(|a| !a.is_finite()) {
                Some(index) => Err(NlpError::NonFinite {
                    what,
                    index,
                    value: v[index],
                }),
                None => Ok(()),
            }
        };
        check("warm start z", &self.z, dims.n)?;
        if let Some(l) = &self.lambda {
            check("warm start lambda", l, dims.m)?;
        }
        if let Some((l, u)) = &self.bound_multipliers {
            check("warm start lower-bound multipliers", l, dims.n)?;
            check("warm start upper-bound multipliers", u, dims.n)?;
        }
        Ok(())
    }

    /// A primal-dual warm start from a previous solution.
    pub fn from_solution(s: &Solution) -> Self {
        Self {
            z: s.z.clone(),
            lambda: Some(s.lambda.clone()),
            bound_multipliers: Some((s.z_lower_multipliers.clone(), s.z_upper_multipliers.clone())),
        }
    }
}

/// Evaluation counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EvalCounts {
    /// Objective evaluations.
    pub objective: usize,
    /// Gradient evaluations.
    pub gradient: usize,
    /// Constraint evaluations.
    pub constraints: usize,
    /// Jacobian evaluations.
    pub jacobian: usize,
    /// Hessian evaluations.
    pub hessian: usize,
}

/// Statistics of one solve.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SolverStats {
    /// Iterations taken.
    pub iterations: usize,
    /// Wall time of the solve.
    pub solve_time: Duration,
    /// Callback counts.
    pub evaluations: EvalCounts,
}

/// The result of a solve that ran (whatever its [`Status`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// How it ended.
    pub status: Status,
    /// The last primal iterate.
    pub z: Vec<f64>,
    /// Constraint multipliers, sign convention of the Lagrangian
    /// `σ f + λᵀ g` (Ipopt's).
    pub lambda: Vec<f64>,
    /// Multipliers of `z >= zl` (non-negative).
    pub z_lower_multipliers: Vec<f64>,
    /// Multipliers of `z <= zu` (non-negative).
    pub z_upper_multipliers: Vec<f64>,
    /// `f(z)`.
    pub objective: f64,
    /// Largest bound or constraint violation at `z`.
    pub max_violation: f64,
    /// Iterations, time, evaluation counts.
    pub stats: SolverStats,
}

impl Default for Solution {
    /// No iterate yet (empty vectors, NaN objective and violation): the
    /// buffer a caller passes to [`Solver::solve_within_into`].
    fn default() -> Self {
        Self {
            status: Status::MaxIterations,
            z: Vec::new(),
            lambda: Vec::new(),
            z_lower_multipliers: Vec::new(),
            z_upper_multipliers: Vec::new(),
            objective: f64::NAN,
            max_violation: f64::NAN,
            stats: SolverStats::default(),
        }
    }
}

/// A nonlinear-programming backend.
///
/// ```
/// use recede_nlp::{CommonSettings, Nlp, Solution, SolveError, Solver, WarmStart};
/// fn solve_twice(s: &mut dyn Solver, nlp: &mut dyn Nlp) -> Result<Solution, SolveError> {
///     let first = s.solve(nlp, None)?;
///     s.solve(nlp, Some(&WarmStart::from_solution(&first)))
/// }
/// ```
pub trait Solver: Send {
    /// The backend's name, as the facade knows it (e.g. `"ipopt"`).
    fn name(&self) -> &'static str;
    /// The common settings in force.
    fn settings(&self) -> &CommonSettings;
    /// Mutable access to the common settings.
    fn settings_mut(&mut self) -> &mut CommonSettings;
    /// Solves `nlp` from `warm_start`, or from its initial point, within
    /// the settings' limits.
    fn solve(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
    ) -> Result<Solution, SolveError> {
        self.solve_within(nlp, warm_start, SolveLimits::default())
    }
    /// [`Solver::solve`] under `limits` as well: the tighter of each limit
    /// and the settings' applies. A caller with a deadline of its own (a
    /// controller's sampling step) passes it here instead of changing the
    /// shared settings.
    fn solve_within(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
        limits: SolveLimits,
    ) -> Result<Solution, SolveError>;
    /// [`Solver::solve_within`] with the solution written into `out`, whose
    /// vectors are reused: a backend that implements it allocates nothing
    /// per solve once `out` has held a solution of the same NLP (a
    /// controller's steady state). By default `out` is replaced by
    /// [`Solver::solve_within`]'s solution. On an error `out` is unchanged
    /// or holds a partial result; it is no solution.
    fn solve_within_into(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
        limits: SolveLimits,
        out: &mut Solution,
    ) -> Result<(), SolveError> {
        *out = self.solve_within(nlp, warm_start, limits)?;
        Ok(())
    }
    /// An independent backend with the same settings, for solving other
    /// NLPs at the same time on another thread; `None` when the backend
    /// cannot run beside itself (a system library with global state).
    fn fork(&self) -> Option<Box<dyn Solver>> {
        None
    }
    /// Whether the backend splits a real-time iteration into
    /// [`Solver::prepare`] and [`Solver::feedback`].
    fn splits_real_time_iteration(&self) -> bool {
        false
    }
    /// The preparation phase of a real-time iteration, before the
    /// measurement: evaluates and stores at `warm_start` what one
    /// iteration needs and the measurement does not change (the Hessian),
    /// so that [`Solver::feedback`] after it only evaluates the first
    /// derivatives again with `nlp`'s constants as they are then (the
    /// measured initial state) and solves one QP. Backends without the
    /// split return [`SolveError::Unsupported`].
    fn prepare(&mut self, nlp: &mut dyn Nlp, warm_start: &WarmStart) -> Result<(), SolveError> {
        let _ = (nlp, warm_start);
        Err(SolveError::Unsupported {
            backend: self.name(),
            what: "a prepared real-time iteration",
        })
    }
    /// The feedback phase: one full step from the point of the last
    /// [`Solver::prepare`] of `nlp` (same structure), its constraints,
    /// Jacobian and gradient evaluated there again now. Consumes the
    /// preparation; the status is [`Status::MaxIterations`] (one
    /// iteration, optimality unchecked).
    fn feedback(&mut self, nlp: &mut dyn Nlp) -> Result<Solution, SolveError> {
        let _ = nlp;
        Err(SolveError::Unsupported {
            backend: self.name(),
            what: "a prepared real-time iteration",
        })
    }
    /// [`Solver::feedback`] with the solution written into `out`, as
    /// [`Solver::solve_within_into`] does.
    fn feedback_into(&mut self, nlp: &mut dyn Nlp, out: &mut Solution) -> Result<(), SolveError> {
        *out = self.feedback(nlp)?;
        Ok(())
    }
}

/// Limits of one solve on top of the backend's own settings.
///
/// ```
/// use std::time::{Duration, Instant};
/// use recede_nlp::{CommonSettings, SolveLimits};
/// let start = Instant::now();
/// let limits = SolveLimits::default().with_max_iterations(3);
/// let settings = CommonSettings::default().with_time_limit(Duration::from_secs(1));
/// assert_eq!(limits.max_iterations(&settings), 3);
/// assert_eq!(limits.deadline(&settings, start), Some(start + Duration::from_secs(1)));
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolveLimits {
    /// At most this many iterations.
    pub max_iterations: Option<usize>,
    /// Stop at this instant.
    pub deadline: Option<Instant>,
}

impl SolveLimits {
    /// At most `n` iterations.
    pub fn with_max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = Some(n);
        self
    }

    /// Stop at `deadline`.
    pub fn with_deadline(mut self, deadline: Instant) -> Self {
        self.deadline = Some(deadline);
        self
    }

    /// The iteration limit in force with `settings`.
    pub fn max_iterations(&self, settings: &CommonSettings) -> usize {
        self.max_iterations
            .map_or(settings.max_iterations, |n| n.min(settings.max_iterations))
    }

    /// The deadline in force with `settings` for a solve that started at
    /// `start`.
    pub fn deadline(&self, settings: &CommonSettings, start: Instant) -> Option<Instant> {
        let own = settings.time_limit.map(|limit| start + limit);
        match (own, self.deadline) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

/// An [`Nlp`] wrapper that counts evaluations, for backends' statistics.
pub struct Counted<'a> {
    inner: &'a mut dyn Nlp,
    /// The counts so far.
    pub counts: EvalCounts,
}

impl<'a> Counted<'a> {
    /// Wraps `inner` with zero counts.
    pub fn new(inner: &'a mut dyn Nlp) -> Self {
        Self {
            inner,
            counts: EvalCounts::default(),
        }
    }
}

impl Nlp for Counted<'_> {
    fn dims(&self) -> NlpDims {
        self.inner.dims()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.variable_bounds(lower, upper);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.constraint_bounds(lower, upper);
    }
    fn initial_point(&self, z: &mut [f64]) {
        self.inner.initial_point(z);
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        self.inner.jacobian_structure(rows, cols);
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        self.inner.hessian_structure(rows, cols);
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        self.counts.objective += 1;
        self.inner.objective(z)
    }
    fn gradient(&mut self, z: &[f64], grad: &mut [f64]) -> Result<(), EvalError> {
        self.counts.gradient += 1;
        self.inner.gradient(z, grad)
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.counts.constraints += 1;
        self.inner.constraints(z, g)
    }
    fn jacobian_values(&mut self, z: &[f64], values: &mut [f64]) -> Result<(), EvalError> {
        self.counts.jacobian += 1;
        self.inner.jacobian_values(z, values)
    }
    fn hessian_values(
        &mut self,
        z: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> Result<(), EvalError> {
        self.counts.hessian += 1;
        self.inner.hessian_values(z, sigma, lambda, values)
    }
    fn stages(&self) -> Option<crate::StageStructure> {
        self.inner.stages()
    }
    fn constraint_label(&self, i: usize) -> String {
        self.inner.constraint_label(i)
    }
}
