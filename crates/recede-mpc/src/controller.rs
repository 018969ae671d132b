//! The controller: one call per sampling instant, from the measured state
//! to the control for the next δ. It owns the OCP's NLPs, the backend and
//! the warm-start state, and nothing of the plant.
//!
//! A step has four stages, each its own function: the *candidate* (the
//! previous plan shifted by δ and completed by the auxiliary strategy —
//! the feasible plan of the stability proof), the *attempts* (the branch
//! solves within the step's budget), the *decision* (the acceptance rule
//! and the fallback chain) and the *application* (the controls on
//! `[t, t + δ)` and the step's record). With a real-time iteration in two
//! phases, [`Controller::prepare`] between steps builds the next candidate
//! at the predicted state and the backend's preparation there, and the next
//! step's attempt is the backend's feedback phase.

use std::time::{Duration, Instant};

use recede_models::Dynamics;
use recede_models::design::{
    Design, PlanBuffer, Segment, TerminalSet, plan_average, skip_plan, truncate_plan,
};
use recede_models::integrate::DormandPrince;
use recede_nlp::guard::panic_message;
use recede_nlp::{
    Nlp, NlpProblemData, Solution, SolveError, SolveLimits, Solver, Status, WarmStart,
};
use recede_ocp::{GuessWorkspace, Ocp, OcpError, OcpNlp};

use crate::error::{MpcError, check_state};
use crate::faults::{Fault, FaultInjector};
use crate::pool::VecPool;
use crate::record::{PlanSource, StepRecord, wrapped_norm};
use crate::settings::MpcSettings;

/// The plan kept at a step, for the next step's shifted candidate.
#[derive(Debug, Clone)]
struct Plan {
    branch: usize,
    z: Vec<f64>,
    /// The sampling time it starts at.
    t: f64,
    /// Where the part of it that a solve produced ends: a fallback applies
    /// a shifted plan only up to here, then the auxiliary strategy.
    solved_until: f64,
    /// Multipliers of the solve that produced it (none for a kept candidate).
    duals: Option<Duals>,
}

/// Constraint and bound multipliers of a solution.
#[derive(Debug, Clone)]
struct Duals {
    lambda: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

/// The feasible plan of the proof (or, on a cold step, a feasible guess).
#[derive(Debug, Clone)]
struct Candidate {
    branch: usize,
    z: Vec<f64>,
    value: f64,
    /// Multipliers to start its own branch's solve with.
    duals: Option<Duals>,
    /// Built from a default guess on a cold step: it bounds what is
    /// accepted but is no fallback.
    is_guess: bool,
    /// Where the solved part of the plan it shifts ends.
    solved_until: f64,
    /// Its constraint violation is within the candidate tolerance (set
    /// once the step has measured it).
    feasible: bool,
    /// Its constraint violation (NaN until the step has measured it).
    violation: f64,
    /// Where its branch's solve starts instead of at the candidate: for a
    /// solve to convergence, the previous plan shifted with its last
    /// control repeated; for a real-time iteration, the iterate the last
    /// step refused, shifted like the candidate.
    restart: Option<Restart>,
}

/// A start point and its multipliers.
#[derive(Debug, Clone)]
struct Restart {
    z: Vec<f64>,
    duals: Option<Duals>,
}

impl Candidate {
    /// The warm start of its own branch's solve, into `warm`.
    fn fill_warm_start(&self, warm: &mut WarmStart, pool: &mut VecPool) {
        match &self.restart {
            Some(r) => fill_warm_start(warm, &r.z, r.duals.as_ref(), pool),
            None => fill_warm_start(warm, &self.z, self.duals.as_ref(), pool),
        }
    }

    /// Feasible and of value ~0: optimal, since `V >= 0`.
    fn at_rest(&self, value_tolerance: f64) -> bool {
        self.feasible && self.value <= value_tolerance
    }
}

/// A plan solved until `until` covers the step `[t, t + δ]` (to rounding).
fn lasts_over_step(t: f64, delta: f64, until: f64) -> bool {
    t + delta <= until + 1e-9 * delta
}

/// A usable plan from a solve.
#[derive(Debug, Clone)]
struct Solved {
    branch: usize,
    z: Vec<f64>,
    value: f64,
    status: Status,
    duals: Duals,
}

/// A solve's start from `z` and, where there are some, its multipliers,
/// written into `warm` (its vectors reused; those it no longer needs go
/// back to `pool`).
fn fill_warm_start(warm: &mut WarmStart, z: &[f64], duals: Option<&Duals>, pool: &mut VecPool) {
    copy_into(&mut warm.z, z);
    match duals {
        Some(d) => {
            copy_into(warm.lambda.get_or_insert_with(|| pool.take()), &d.lambda);
            let (lower, upper) = warm
                .bound_multipliers
                .get_or_insert_with(|| (pool.take(), pool.take()));
            copy_into(lower, &d.lower);
            copy_into(upper, &d.upper);
        }
        None => {
            if let Some(lambda) = warm.lambda.take() {
                pool.give(lambda);
            }
            if let Some((lower, upper)) = warm.bound_multipliers.take() {
                pool.give(lower);
                pool.give(upper);
            }
        }
    }
}

/// `to` becomes a copy of `from` (no allocation within its capacity).
fn copy_into(to: &mut Vec<f64>, from: &[f64]) {
    to.clear();
    to.extend_from_slice(from);
}

/// `segments` becomes the `(duration, control)` pairs of `items`, its
/// entries reused.
fn write_segments<'c>(segments: &mut Vec<Segment>, items: impl Iterator<Item = (f64, &'c [f64])>) {
    let mut len = 0;
    for (duration, control) in items {
        match segments.get_mut(len) {
            Some(s) => {
                s.duration = duration;
                copy_into(&mut s.control, control);
            }
            None => segments.push(Segment {
                duration,
                control: control.to_vec(),
            }),
        }
        len += 1;
    }
    segments.truncate(len);
}

/// What the solves of a step gave.
#[derive(Debug, Default)]
struct Attempts {
    best: Option<Solved>,
    /// Status of the first solve that returned.
    first_status: Option<Status>,
    /// The first solve error.
    first_error: Option<String>,
    iterations: usize,
    injected: usize,
    pruned: usize,
    solve_ms: f64,
    /// A solve was the feedback phase of a preparation.
    fed_back: bool,
    /// The candidate branch's real-time iterate when it was not usable.
    iterate: Option<Solved>,
}

/// The plan a step applies.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Choice {
    /// The candidate, kept for the next step's shift with its solved part
    /// ending at `solved_until`.
    Candidate { solved_until: f64 },
    /// The best solved plan, kept for the next step's shift.
    Solved,
    /// The previous plan itself, where it left off (its shift could not be
    /// evaluated).
    Stale,
    /// The auxiliary strategy from the measured state.
    Auxiliary,
    /// The rest control (the state stays).
    Rest,
    /// The input held at the zero-clamped value.
    Hold,
}

/// What the acceptance rule and the fallback chain chose.
#[derive(Debug)]
struct Decision {
    source: PlanSource,
    choice: Choice,
    status: Option<Status>,
}

/// The share of a step's budget its solvers leave unused: a solver stops
/// at the first check after its deadline (between QP iterations, line
/// search trials, Ipopt iterations), so it returns a little after it
/// (measured on the car's SQP, three branches side by side on two cores:
/// up to 0.45 ms past a 157 ms deadline on a quiet machine, 2.2 ms with a
/// build running beside it).
const DEADLINE_MARGIN: f64 = 0.01;

/// What a step returns: the controls for `[t, t + δ)` and the record.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlStep {
    /// Piecewise-constant controls covering `[t, t + δ)` (durations sum
    /// to δ).
    pub segments: Vec<Segment>,
    /// The state the controller predicts at `t + δ` (its model from the
    /// measured state under `segments`); `None` when the model failed
    /// along them.
    pub predicted_state: Option<Vec<f64>>,
    /// The step's record.
    pub record: StepRecord,
}

impl Default for ControlStep {
    /// No controls yet: the buffer [`Controller::step_into`] fills (its
    /// record is a placeholder until then).
    fn default() -> Self {
        Self {
            segments: Vec::new(),
            predicted_state: None,
            record: StepRecord {
                step: 0,
                t: f64::NAN,
                state: Vec::new(),
                control: Vec::new(),
                source: PlanSource::FallbackHold,
                branch: None,
                status: None,
                solver_error: None,
                iterations: 0,
                solve_ms: 0.0,
                preparation_ms: None,
                step_ms: 0.0,
                value: None,
                candidate_value: None,
                candidate_violation: None,
                running_cost: f64::NAN,
                lyapunov_decrease: None,
                lyapunov_margin: None,
                injected_faults: 0,
                pruned_branches: 0,
                disturbance: Vec::new(),
            },
        }
    }
}

impl ControlStep {
    /// The control to apply first.
    pub fn control(&self) -> &[f64] {
        self.segments.first().map_or(&[], |s| &s.control)
    }

    /// Where the control came from.
    pub fn source(&self) -> PlanSource {
        self.record.source
    }

    /// The control at `tau` seconds into the step (the last segment's past
    /// its end).
    pub fn control_at(&self, tau: f64) -> &[f64] {
        let mut end = 0.0;
        for s in &self.segments {
            end += s.duration;
            if tau < end {
                return &s.control;
            }
        }
        self.segments.last().map_or(&[], |s| &s.control)
    }
}

/// Fontes' sampled-data MPC as a controller: call [`Controller::step`] at
/// each sampling instant with the measured state and apply the returned
/// controls until the next one.
///
/// ```
/// use recede_clarabel::SqpSolver;
/// use recede_models::Dynamics;
/// use recede_models::design::Design;
/// use recede_mpc::{Controller, MpcSettings};
/// use recede_ocp::paper;
/// let ocp = paper::unicycle(20).unwrap();
/// let settings = MpcSettings { budget_fraction: None, ..MpcSettings::default() };
/// let mut controller = Controller::new(&ocp, Box::new(SqpSolver::default()), settings).unwrap();
/// // The plant: here an Euler step of the model, in the user's own loop.
/// let (mut x, delta) = (vec![1.0, 1.0, 0.0], 0.1);
/// for i in 0..5 {
///     let step = controller.step(i as f64 * delta, &x).unwrap();
///     let mut dx = [0.0; 3];
///     ocp.design().model().rhs(0.0, &x, step.control(), &mut dx);
///     x.iter_mut().zip(dx).for_each(|(x, d)| *x += delta * d);
/// }
/// assert!(x[0].hypot(x[1]) < 1.4);
/// ```
pub struct Controller<'a, D: Design> {
    ocp: &'a Ocp<D>,
    solver: Box<dyn Solver>,
    /// One independent backend per further branch, when the backend forks
    /// and the settings ask for parallel branches.
    forks: Vec<Box<dyn Solver>>,
    settings: MpcSettings,
    nlps: Vec<OcpNlp<'a, D>>,
    data: Vec<NlpProblemData>,
    g: Vec<Vec<f64>>,
    previous: Option<Plan>,
    /// `(V, ∫L)` of the last step that applied a plan (not a fallback).
    last_value: Option<(f64, f64)>,
    /// The last control applied (the rest control keeps what it must).
    last_control: Option<Vec<f64>>,
    fault: Option<FaultInjector>,
    predictor: DormandPrince,
    /// The manoeuvre guesses, built once ([`Controller::manoeuvres`]).
    manoeuvres: Vec<Vec<Segment>>,
    steps: usize,
    /// Where the last step predicted the state at the next sampling time.
    prediction: Option<(f64, Vec<f64>)>,
    /// The backend's preparation of the next step ([`Controller::prepare`]).
    prepared: Option<Prepared>,
    /// The last step's real-time iterate when the step fell back.
    refused: Option<Plan>,
    /// Buffers of the steps, so that a step in steady state allocates
    /// nothing.
    work: StepWork,
}

/// A controller's buffers: vectors recycled between steps, one warm start
/// and one solution per branch, and scratch for shifting plans.
#[derive(Debug)]
struct StepWork {
    pool: VecPool,
    guess: GuessWorkspace,
    /// The auxiliary plan completing a shift.
    aux: PlanBuffer,
    /// A control (the rest control after the auxiliary plan).
    u: Vec<f64>,
    warm: Vec<WarmStart>,
    solutions: Vec<Solution>,
    order: Vec<usize>,
    jobs: Vec<Job>,
    outcomes: Vec<Result<(), SolveError>>,
}

impl StepWork {
    fn recycle_duals(&mut self, duals: Option<Duals>) {
        if let Some(d) = duals {
            self.pool.give(d.lambda);
            self.pool.give(d.lower);
            self.pool.give(d.upper);
        }
    }

    fn recycle_plan(&mut self, plan: Option<Plan>) {
        if let Some(p) = plan {
            self.pool.give(p.z);
            self.recycle_duals(p.duals);
        }
    }

    fn recycle_solved(&mut self, solved: Option<Solved>) {
        if let Some(s) = solved {
            self.pool.give(s.z);
            self.recycle_duals(Some(s.duals));
        }
    }

    fn recycle_candidate(&mut self, candidate: Option<Candidate>) {
        if let Some(c) = candidate {
            self.pool.give(c.z);
            self.recycle_duals(c.duals);
            self.recycle_restart(c.restart);
        }
    }

    fn recycle_restart(&mut self, restart: Option<Restart>) {
        if let Some(r) = restart {
            self.pool.give(r.z);
            self.recycle_duals(r.duals);
        }
    }

    fn copy_duals(&mut self, duals: &Duals) -> Duals {
        Duals {
            lambda: self.pool.copy(&duals.lambda),
            lower: self.pool.copy(&duals.lower),
            upper: self.pool.copy(&duals.upper),
        }
    }

    /// The plan and multipliers of `sol` (the solution buffer of `branch`),
    /// its vectors swapped for pooled ones.
    fn take_solved(&mut self, branch: usize) -> Solved {
        let pool = &mut self.pool;
        let sol = &mut self.solutions[branch];
        let mut swap = |v: &mut Vec<f64>| std::mem::replace(v, pool.take());
        Solved {
            branch,
            value: sol.objective,
            status: sol.status,
            duals: Duals {
                lambda: swap(&mut sol.lambda),
                lower: swap(&mut sol.z_lower_multipliers),
                upper: swap(&mut sol.z_upper_multipliers),
            },
            z: swap(&mut sol.z),
        }
    }
}

/// A backend's preparation of a step's solve.
#[derive(Debug, Clone, Copy)]
struct Prepared {
    /// The sampling time it was prepared for.
    t: f64,
    /// The branch NLP it was prepared on.
    branch: usize,
    /// Its wall time, in milliseconds.
    ms: f64,
}

impl<'a, D: Design> Controller<'a, D> {
    /// A controller for `ocp` solved by `solver`; the NLPs (one per
    /// terminal branch) are built here, once.
    pub fn new(
        ocp: &'a Ocp<D>,
        solver: Box<dyn Solver>,
        settings: MpcSettings,
    ) -> Result<Self, MpcError> {
        settings.validate(ocp.horizon())?;
        let nx = ocp.model().nx();
        let zero = vec![0.0; nx];
        let nlps = (0..ocp.branch_count())
            .map(|b| OcpNlp::new(ocp, settings.transcription, b, 0.0, &zero))
            .collect::<Result<Vec<_>, _>>()?;
        let data = nlps
            .iter()
            .map(|n| NlpProblemData::read(n))
            .collect::<Result<Vec<_>, _>>()?;
        let g = data.iter().map(|d| vec![0.0; d.dims.m]).collect();
        let forks = if settings.parallel_branches {
            (1..nlps.len()).map_while(|_| solver.fork()).collect()
        } else {
            Vec::new()
        };
        let capacity = data
            .iter()
            .map(|d| d.dims.n.max(d.dims.m))
            .fold(nx, usize::max);
        let branches = nlps.len();
        let work = StepWork {
            pool: VecPool::new(capacity, 32 * branches),
            guess: nlps
                .first()
                .map(|n| n.guess_workspace())
                .unwrap_or_default(),
            aux: PlanBuffer::default(),
            u: vec![0.0; ocp.model().nu()],
            warm: vec![WarmStart::default(); branches],
            solutions: vec![Solution::default(); branches],
            order: Vec::with_capacity(branches),
            jobs: Vec::with_capacity(branches),
            outcomes: Vec::with_capacity(branches),
        };
        Ok(Self {
            ocp,
            solver,
            forks,
            predictor: DormandPrince::new(nx + 1, settings.plant.clone())?,
            settings,
            nlps,
            data,
            g,
            previous: None,
            last_value: None,
            last_control: None,
            fault: None,
            manoeuvres: Self::manoeuvres(ocp),
            steps: 0,
            prediction: None,
            prepared: None,
            refused: None,
            work,
        })
    }

    /// Installs a fault injector (see [`FaultInjector`]): chosen solves fail,
    /// stall or return garbage, to test what the controller does then.
    pub fn with_fault_injector(mut self, fault: FaultInjector) -> Self {
        self.fault = Some(fault);
        self
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// The OCP it solves.
    pub fn ocp(&self) -> &'a Ocp<D> {
        self.ocp
    }

    /// Whether the branches are solved side by side (the backend forks).
    pub fn solves_branches_in_parallel(&self) -> bool {
        !self.forks.is_empty()
    }

    /// Forgets the plan and the value: the next step starts cold.
    pub fn reset(&mut self) {
        self.previous = None;
        self.last_value = None;
        self.last_control = None;
        self.steps = 0;
        self.prediction = None;
        self.prepared = None;
        self.refused = None;
    }

    /// The preparation phase of the next step's real-time iteration (with
    /// [`MpcSettings::prepared_feedback`] and a backend that splits it):
    /// the shifted candidate at the state the last step predicted, and the
    /// backend's preparation there ([`Solver::prepare`]), so that the next
    /// [`Controller::step`] at that time only runs the feedback phase from
    /// its measured state. Call it after applying a step's control, while
    /// the plant moves. Returns its wall time in milliseconds, `None` when
    /// there was nothing to prepare (no prediction or previous plan, a
    /// candidate at rest, the setting off) or the backend refused; the next
    /// step then solves as without it.
    ///
    /// ```
    /// use recede_clarabel::SqpSolver;
    /// use recede_mpc::{Controller, MpcSettings};
    /// use recede_ocp::paper;
    /// let ocp = paper::unicycle_quadratic(20).unwrap();
    /// let settings = MpcSettings {
    ///     budget_fraction: None,
    ///     iterations_per_step: Some(1),
    ///     prepared_feedback: true,
    ///     ..MpcSettings::default()
    /// };
    /// let mut controller = Controller::new(&ocp, Box::new(SqpSolver::default()), settings).unwrap();
    /// let mut x = vec![2.0, -1.0, std::f64::consts::PI];
    /// for i in 0..3 {
    ///     let step = controller.step(0.1 * i as f64, &x).unwrap();
    ///     // The first step solves cold; the others are prepared feedbacks.
    ///     assert_eq!(step.record.preparation_ms.is_some(), i > 0);
    ///     // Apply step.control() to the plant; while it moves:
    ///     controller.prepare();
    ///     // Here the plant is the controller's own prediction.
    ///     x = step.predicted_state.unwrap();
    /// }
    /// ```
    pub fn prepare(&mut self) -> Option<f64> {
        self.prepared = None;
        if !self.settings.prepared_feedback || !self.solver.splits_real_time_iteration() {
            return None;
        }
        let start = Instant::now();
        let (t, x) = self.prediction.take()?;
        let previous = self.previous.take();
        let candidate = previous
            .as_ref()
            .and_then(|p| self.prepared_candidate(p, t, &x));
        self.previous = previous;
        self.prediction = Some((t, x));
        let c = candidate?;
        let branch = c.branch;
        c.fill_warm_start(&mut self.work.warm[branch], &mut self.work.pool);
        self.work.recycle_candidate(Some(c));
        self.solver
            .prepare(&mut self.nlps[branch], &self.work.warm[branch])
            .ok()?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        self.prepared = Some(Prepared { t, branch, ms });
        Some(ms)
    }

    /// The candidate a step at `(t, x)` would start from, unless it rests.
    fn prepared_candidate(&mut self, previous: &Plan, t: f64, x: &[f64]) -> Option<Candidate> {
        for nlp in &mut self.nlps {
            nlp.set_initial_state(t, x).ok()?;
        }
        let mut c = self.shifted_candidate(previous, t)?;
        self.restart_from_refused(&mut c, t);
        // A candidate at rest (feasible, value ~0) is kept by the step
        // without a solve; its violation is measured only when its value
        // is that small.
        if c.value <= self.settings.value_tolerance {
            c.violation = self.violation(c.branch, &c.z);
            c.feasible = c.violation <= self.settings.candidate_tolerance;
        }
        if c.at_rest(self.settings.value_tolerance) {
            self.work.recycle_candidate(Some(c));
            return None;
        }
        Some(c)
    }

    /// Real-time iteration: when the last step refused its iterate (too
    /// far from feasible after its few iterations: the acceptance rule fell
    /// back to the shifted plan), this step's iteration continues from that
    /// iterate, shifted like the candidate, instead of linearising again
    /// at the candidate the iterate has already left. (From the candidate,
    /// each step proposes the same refused step again: measured on the
    /// quadratic unicycle from (1, 1, 0), one prepared iteration per step,
    /// 16 steps falling back; continuing, 6.) The candidate itself still
    /// bounds what is accepted and is still the fallback.
    fn restart_from_refused(&mut self, c: &mut Candidate, t: f64) {
        if self.settings.iterations_per_step.is_none() {
            return;
        }
        let Some(refused) = self.refused.take() else {
            return;
        };
        let shifted = self.shifted_candidate(&refused, t);
        self.work.recycle_plan(Some(refused));
        match shifted {
            Some(r) if r.branch == c.branch => {
                let old = c.restart.replace(Restart {
                    z: r.z,
                    duals: r.duals,
                });
                self.work.recycle_restart(old);
            }
            other => self.work.recycle_candidate(other),
        }
    }

    /// One sampling step from the measured state `x` at time `t`: the
    /// controls for `[t, t + δ)`, where they came from, and the record. The
    /// step's time budget (`budget_fraction · δ`) counts from this call;
    /// the step returns within it with the best usable plan found so far.
    /// [`Controller::step_into`] is the same step into a caller's buffer.
    pub fn step(&mut self, t: f64, x: &[f64]) -> Result<ControlStep, MpcError> {
        let mut out = ControlStep::default();
        self.step_into(t, x, &mut out)?;
        Ok(out)
    }

    /// [`Controller::step`] into `out`, whose vectors are reused: in steady
    /// state (a warm step whose plan is solved or kept, by a backend that
    /// writes its solutions in place and allocates nothing itself, as the
    /// SQP's real-time iteration on the Riccati QP) the step and
    /// [`Controller::prepare`] allocate nothing. Cold steps, fallbacks,
    /// solve errors and branches solved side by side may. On an error
    /// `out` holds no step.
    ///
    /// ```
    /// use recede_clarabel::SqpSolver;
    /// use recede_mpc::{ControlStep, Controller, MpcSettings};
    /// use recede_ocp::paper;
    /// let ocp = paper::unicycle_quadratic(20).unwrap();
    /// let settings = MpcSettings { budget_fraction: None, ..MpcSettings::default() };
    /// let mut controller = Controller::new(&ocp, Box::new(SqpSolver::default()), settings).unwrap();
    /// let mut step = ControlStep::default();
    /// let mut x = vec![1.0, 1.0, 0.0];
    /// for i in 0..3 {
    ///     controller.step_into(0.1 * i as f64, &x, &mut step).unwrap();
    ///     // The plant: here the controller's own prediction.
    ///     x.copy_from_slice(step.predicted_state.as_deref().unwrap());
    /// }
    /// assert_eq!(step.record.step, 2);
    /// ```
    pub fn step_into(&mut self, t: f64, x: &[f64], out: &mut ControlStep) -> Result<(), MpcError> {
        let start = Instant::now();
        self.check_state(t, x)?;
        let i = self.steps;
        // A preparation serves the step at its own sampling time only.
        let prepared = self
            .prepared
            .take()
            .filter(|p| (p.t - t).abs() <= 1e-9 * self.settings.delta);
        // At the prepared time itself (equal to `t` to rounding), so that
        // the NLPs keep what the preparation evaluated and re-evaluate only
        // what reads the measured state.
        let t_nlp = prepared.as_ref().map_or(t, |p| p.t);
        for nlp in &mut self.nlps {
            nlp.set_initial_state(t_nlp, x)?;
        }
        let warm_up = self.settings.warm_up && i == 0;
        // The solvers' deadline keeps a margin of the budget for what a
        // solver does between its last check and its return (a QP
        // iteration, an evaluation, joining the branches' threads).
        let deadline = if warm_up {
            self.settings.warm_up_limit
        } else {
            self.settings
                .budget_fraction
                .map(|f| (1.0 - DEADLINE_MARGIN) * f * self.settings.delta)
        }
        .map(|seconds| start + Duration::from_secs_f64(seconds));

        let mut previous = self.previous.take();
        // Without an evaluable shift (no previous plan, or a model that
        // returned NaN along it) the step is cold: a feasible default guess
        // bounds what is accepted, and every manoeuvre is tried.
        let shifted = previous
            .as_ref()
            .and_then(|prev| self.shifted_candidate(prev, t));
        let cold = shifted.is_none();
        let shifted = shifted.map(|mut c| {
            self.restart_from_refused(&mut c, t);
            c
        });
        let refused = self.refused.take();
        self.work.recycle_plan(refused);
        let mut candidate = match shifted {
            Some(c) => Some(c),
            None => self.feasible_default_guess(t),
        };
        let candidate_violation = candidate.as_ref().map(|c| self.violation(c.branch, &c.z));
        if let (Some(c), Some(v)) = (candidate.as_mut(), candidate_violation) {
            c.feasible = v <= self.settings.candidate_tolerance;
            c.violation = v;
        }
        let at_rest = candidate
            .as_ref()
            .is_some_and(|c| c.at_rest(self.settings.value_tolerance));
        let mut attempts = if at_rest {
            Attempts::default()
        } else {
            self.attempts(t, x, candidate.as_ref(), cold, deadline, prepared)?
        };
        let candidate_value = candidate.as_ref().map(|c| c.value);
        let mut best = attempts.best.take();
        let decision = self.decide(t, x, best.as_ref(), candidate.as_ref(), previous.as_ref());
        let status = decision.status.or(attempts.first_status);
        // The plan kept for the next step's shift, and its value.
        let horizon = self.ocp.horizon();
        let (plan, value) = match decision.choice {
            Choice::Candidate { solved_until } => match candidate.take() {
                Some(c) => {
                    let value = c.value;
                    let plan = Plan {
                        branch: c.branch,
                        z: c.z,
                        t,
                        solved_until,
                        duals: None,
                    };
                    self.work.recycle_duals(c.duals);
                    self.work.recycle_restart(c.restart);
                    (Some(plan), Some(value))
                }
                None => (None, None),
            },
            Choice::Solved => match best.take() {
                Some(b) => {
                    let value = b.value;
                    let plan = Plan {
                        branch: b.branch,
                        z: b.z,
                        t,
                        solved_until: t + horizon,
                        duals: Some(b.duals),
                    };
                    (Some(plan), Some(value))
                }
                None => (None, None),
            },
            // A stale plan stays the previous one: the next shift starts
            // from it.
            Choice::Stale => (previous.take(), None),
            Choice::Auxiliary | Choice::Rest | Choice::Hold => (None, None),
        };
        self.work.recycle_solved(best);
        self.work.recycle_candidate(candidate);
        self.work.recycle_plan(previous);
        self.application(t, x, decision.choice, plan.as_ref(), &mut out.segments)?;
        // A model that fails along the applied controls leaves the step
        // without a prediction (and the next without a decrease check), not
        // without its controls.
        let mut predicted = out
            .predicted_state
            .take()
            .unwrap_or_else(|| Vec::with_capacity(x.len() + 1));
        let running_cost = match self.predict(t, x, &out.segments, &mut predicted) {
            Ok(cost) => {
                out.predicted_state = Some(predicted);
                cost
            }
            Err(_) => f64::NAN,
        };

        let vtol = |v: f64| self.settings.value_tolerance * (1.0 + v.abs());
        let source = decision.source;
        let lyapunov_margin = match (self.last_value, value, source.is_fallback()) {
            (Some((v_prev, l_prev)), Some(v), false) => Some(v_prev - l_prev - v),
            _ => None,
        };
        let lyapunov_decrease = lyapunov_margin
            .zip(self.last_value)
            .map(|(m, (v_prev, _))| m >= -vtol(v_prev));
        self.last_value = value
            .filter(|_| !source.is_fallback() && running_cost.is_finite())
            .map(|v| (v, running_cost));
        let branch = plan.as_ref().map(|p| p.branch);
        match attempts.iterate.take() {
            Some(s) if source.is_fallback() => {
                self.refused = Some(Plan {
                    branch: s.branch,
                    z: s.z,
                    t,
                    solved_until: t + horizon,
                    duals: Some(s.duals),
                });
            }
            other => self.work.recycle_solved(other),
        }
        self.previous = plan;
        let next_t = t + self.settings.delta;
        match (&mut self.prediction, &out.predicted_state) {
            (Some((at, state)), Some(predicted)) => {
                *at = next_t;
                copy_into(state, predicted);
            }
            (slot, predicted) => *slot = predicted.as_ref().map(|p| (next_t, p.clone())),
        }
        match (&mut self.last_control, out.segments.first()) {
            (Some(last), Some(s)) => copy_into(last, &s.control),
            (slot, first) => *slot = first.map(|s| s.control.clone()),
        }
        self.steps += 1;
        let record = &mut out.record;
        record.step = i;
        record.t = t;
        copy_into(&mut record.state, x);
        copy_into(
            &mut record.control,
            out.segments.first().map_or(&[], |s| &s.control),
        );
        record.source = source;
        record.branch = branch;
        record.status = status;
        record.solver_error = attempts.first_error;
        record.iterations = attempts.iterations;
        record.solve_ms = attempts.solve_ms;
        record.preparation_ms = attempts.fed_back.then(|| prepared.map(|p| p.ms)).flatten();
        record.step_ms = start.elapsed().as_secs_f64() * 1e3;
        record.value = value;
        record.candidate_value = candidate_value;
        record.candidate_violation = candidate_violation;
        record.running_cost = running_cost;
        record.lyapunov_decrease = lyapunov_decrease;
        record.lyapunov_margin = lyapunov_margin;
        record.injected_faults = attempts.injected;
        record.pruned_branches = attempts.pruned;
        record.disturbance.clear();
        Ok(())
    }

    /// A measured state of the model's dimension, finite; a finite time.
    fn check_state(&self, t: f64, x: &[f64]) -> Result<(), MpcError> {
        check_state("measured state", x, self.ocp.model().nx())?;
        if !t.is_finite() {
            return Err(MpcError::InvalidSetting {
                name: "t",
                value: t,
                reason: "the sampling time must be finite",
            });
        }
        Ok(())
    }

    fn violation(&mut self, branch: usize, z: &[f64]) -> f64 {
        match self.nlps[branch].constraints(z, &mut self.g[branch]) {
            Ok(()) => self.data[branch].max_violation(z, &self.g[branch]),
            Err(_) => f64::INFINITY,
        }
    }

    /// The feasible candidate of the proof: the previous plan shifted to
    /// `t`, completed by the auxiliary plan from its end state (averaged
    /// over each new interval), on the branch its end state lies on. `None`
    /// when the shift cannot be evaluated (a model that returned NaN).
    fn shifted_candidate(&mut self, prev: &Plan, t: f64) -> Option<Candidate> {
        let design: &'a D = self.ocp.design();
        // Averaging the auxiliary plan over each new interval, instead of
        // sampling the feedback k_aux, keeps a heading error at the
        // terminal tolerance from turning for a whole interval out of S.
        let h = self.ocp.interval_length();
        let horizon = self.ocp.horizon();
        let StepWork {
            pool,
            guess,
            aux,
            u: rest,
            ..
        } = &mut self.work;
        // When the auxiliary plan starts: at the first state of the tail
        // where it is defined (before, the last control is repeated).
        let mut aux_start: Option<f64> = None;
        let mut tail = |t: f64, x: &[f64], u: &mut [f64]| {
            if aux_start.is_none() && design.auxiliary_plan_into(x, aux).is_ok() {
                // Then rest: an interval across the plan's end averages
                // the two.
                if let Some(last) = aux.segments().last() {
                    design.rest_control(&last.control, rest);
                    aux.push(horizon, rest);
                }
                aux_start = Some(t);
            }
            if let Some(t_start) = aux_start {
                plan_average(aux.segments(), t - t_start, t - t_start + h, u);
            }
        };
        let n = self.nlps[prev.branch].dims().n;
        let mut z = pool.zeros(n);
        let shift = self.nlps[prev.branch].shifted_guess_into(
            &prev.z,
            t - prev.t,
            Some(&mut tail),
            guess,
            &mut z,
        );
        if shift.is_err() {
            pool.give(z);
            return None;
        }
        // The auxiliary strategy keeps the state in S, not on one branch
        // (the car's S3 runs into S2): the candidate belongs to the branch
        // its end state lies on.
        let branch = self.branch_of_end(prev.branch, &z);
        let z = self.on_branch(z, prev.branch, branch)?;
        let value = self.nlps[branch].objective(&z).ok();
        let Some(value) = value.filter(|v| v.is_finite() && z.iter().all(|v| v.is_finite())) else {
            self.work.pool.give(z);
            return None;
        };
        // The multipliers go with the start the solve will use; they are
        // of the previous plan's branch.
        let mut duals = prev
            .duals
            .as_ref()
            .filter(|_| self.settings.dual_warm_start && branch == prev.branch)
            .map(|d| self.work.copy_duals(d));
        let restart = if self.settings.iterations_per_step.is_none() {
            self.plain_shift(prev, t, branch).map(|z| Restart {
                z,
                duals: duals.take(),
            })
        } else {
            None
        };
        Some(Candidate {
            branch,
            z,
            value,
            duals,
            is_guess: false,
            solved_until: prev.solved_until,
            feasible: false,
            violation: f64::NAN,
            restart,
        })
    }

    /// The start of a solve to convergence: the previous plan shifted with
    /// its last control repeated beyond its horizon, on `branch`. The
    /// auxiliary tail makes the candidate the proof's, which bounds what is
    /// accepted, but as a start it costs iterations: measured without
    /// budget over 80 steps of the unicycle through multiple shooting from
    /// (1, 1, 0) and (2, −1, π), Ipopt's median iterations per step
    /// 13 / 13 → 11 / 11 (quadratic design) and 19 / 17 → 15 / 12
    /// (full-state); the SQP's 38 / 8 → 7 / 6 (full-state; 2.5 and 1.6× less
    /// time) and 5 / 3 → 4 / 3 (quadratic; 11 % more iterations in all from
    /// (1, 1, 0), 2 % fewer from (2, −1, π)).
    fn plain_shift(&mut self, prev: &Plan, t: f64, branch: usize) -> Option<Vec<f64>> {
        let work = &mut self.work;
        let mut z = work.pool.zeros(self.nlps[prev.branch].dims().n);
        let shifted = self.nlps[prev.branch].shifted_guess_into(
            &prev.z,
            t - prev.t,
            None,
            &mut work.guess,
            &mut z,
        );
        if shifted.is_err() {
            work.pool.give(z);
            return None;
        }
        let z = self.on_branch(z, prev.branch, branch)?;
        if z.iter().all(|v| v.is_finite()) {
            Some(z)
        } else {
            self.work.pool.give(z);
            None
        }
    }

    /// `z`, a point of branch `from`'s NLP, as a point of branch `to`'s
    /// ([`OcpNlp::from_sibling_into`] when they differ); `None` when that
    /// fails. The vectors it no longer needs go back to the pool.
    fn on_branch(&mut self, z: Vec<f64>, from: usize, to: usize) -> Option<Vec<f64>> {
        if from == to {
            return Some(z);
        }
        let work = &mut self.work;
        let mut moved = work.pool.zeros(self.nlps[to].dims().n);
        let ok = self.nlps[to]
            .from_sibling_into(&z, &mut work.guess, &mut moved)
            .is_ok();
        work.pool.give(z);
        if ok {
            Some(moved)
        } else {
            work.pool.give(moved);
            None
        }
    }

    /// On a cold step, the best default guess that is feasible (within the
    /// candidate tolerance): where the auxiliary strategy is defined (x in
    /// S) its plan is the proof's candidate, and the solver, pushed off it
    /// into the interior, can end in a worse local minimum.
    fn feasible_default_guess(&mut self, t: f64) -> Option<Candidate> {
        let mut best: Option<Candidate> = None;
        for b in 0..self.nlps.len() {
            let Ok(z) = self.nlps[b].default_guess() else {
                continue;
            };
            // NaN (a model that failed along the guess) is no feasibility.
            let violation = self.violation(b, &z);
            if violation.is_nan() || violation > self.settings.candidate_tolerance {
                continue;
            }
            if let Ok(value) = self.nlps[b].objective(&z) {
                if best.as_ref().is_none_or(|c| value < c.value) {
                    best = Some(Candidate {
                        branch: b,
                        z,
                        value,
                        duals: None,
                        is_guess: true,
                        solved_until: t,
                        feasible: false,
                        violation,
                        restart: None,
                    });
                }
            }
        }
        best
    }

    /// The branch solves of a step, within `deadline`. First pass: each
    /// branch from the candidate (its own branch) or the default guess at
    /// the measured state. Further passes try constant manoeuvres (the
    /// corners of U and its midpoint): on every branch when the step is
    /// cold (local minima bite), otherwise only while nothing is feasible.
    fn attempts(
        &mut self,
        t: f64,
        x: &[f64],
        candidate: Option<&Candidate>,
        cold: bool,
        deadline: Option<Instant>,
        prepared: Option<Prepared>,
    ) -> Result<Attempts, MpcError> {
        // The step's index: `steps` counts the steps before this one.
        let i = self.steps;
        let start = Instant::now();
        let design: &'a D = self.ocp.design();
        let mut out = Attempts::default();
        // The candidate's branch first: with a budget the others are
        // challengers that get what is left. Branches out of reach within T
        // are hopeless: not solved, counted.
        let own_branch = candidate.map_or(0, |c| c.branch);
        let horizon = self.ocp.horizon();
        let n_branches = self.nlps.len();
        let mut order = std::mem::take(&mut self.work.order);
        order.clear();
        order.extend(
            std::iter::once(own_branch)
                .chain((0..n_branches).filter(|&b| b != own_branch))
                .filter(|&b| {
                    candidate.is_some_and(|c| c.branch == b)
                        || design.branch_reachable(b, x, horizon)
                }),
        );
        out.pruned = n_branches - order.len();
        // Real-time iteration caps the warm solves only.
        let rti = self.settings.iterations_per_step.is_some() && !cold;
        let limits = SolveLimits {
            max_iterations: self.settings.iterations_per_step.filter(|_| rti),
            deadline,
        };
        // A capped real-time iterate is not converged and gets the
        // candidate's feasibility slack, or the violation of the shifted
        // plan itself where that is larger and the plan lasts over the
        // step: the fallback would apply it, so an iterate no less feasible
        // is no worse a choice.
        let delta = self.settings.delta;
        let fallback_violation = candidate
            .filter(|c| {
                !c.is_guess && c.violation.is_finite() && lasts_over_step(t, delta, c.solved_until)
            })
            .map_or(0.0, |c| c.violation);
        let (candidate_tolerance, feasibility_tolerance) = (
            self.settings.candidate_tolerance.max(fallback_violation),
            self.settings.feasibility_tolerance,
        );
        let solved_branch = move |sol: &Solution| {
            // Suboptimal MPC: a feasible plan is usable even if the solver
            // stopped at a limit (the acceptance rule still bounds its
            // value by the candidate's).
            let usable = sol.status.is_success()
                || matches!(sol.status, Status::MaxIterations | Status::TimeLimit);
            let tol = if rti && sol.status == Status::MaxIterations {
                candidate_tolerance
            } else {
                feasibility_tolerance
            };
            // A plan with a non-finite entry is never applied, whatever the
            // backend says of it.
            usable
                && sol.objective.is_finite()
                && sol.max_violation <= tol
                && sol.z.iter().all(|v| v.is_finite())
        };
        // The prepared branch's own solve is the preparation's feedback.
        let fed_back = prepared.filter(|_| rti).map(|p| p.branch);
        for pass in 0..=self.manoeuvres.len() {
            // A refused real-time iterate gets a solve from itself
            // (`retry_refused_iterate`) before the step falls back.
            let correction = rti
                && pass == 1
                && self.settings.retry_refused_iterate
                && out.best.is_none()
                && out.iterate.is_some();
            if (out.best.is_some() || (rti && pass > 0 && !correction)) && !cold {
                break;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
            let mut jobs = std::mem::take(&mut self.work.jobs);
            jobs.clear();
            match out.iterate.as_ref().filter(|_| correction) {
                Some(it) => {
                    let work = &mut self.work;
                    fill_warm_start(
                        &mut work.warm[it.branch],
                        &it.z,
                        Some(&it.duals),
                        &mut work.pool,
                    );
                    jobs.push(Job {
                        branch: it.branch,
                        feedback: false,
                        fault: None,
                    });
                }
                None => self.pass_jobs(&mut jobs, i, pass, &order, candidate, cold, &out, fed_back),
            }
            out.injected += jobs.iter().filter(|j| j.fault.is_some()).count();
            jobs.retain(|j| j.fault != Some(Fault::Skip));
            // In a fallback pass of a warm step the first usable plan ends
            // the search.
            let first_usable = pass > 0 && !cold;
            // The retry is a solve to convergence within what is left of
            // the budget: a plan it gives is no capped iterate.
            let pass_limits = if correction {
                SolveLimits {
                    max_iterations: None,
                    deadline,
                }
            } else {
                limits
            };
            let mut outcomes = std::mem::take(&mut self.work.outcomes);
            self.run_jobs(
                &jobs,
                pass_limits,
                first_usable.then_some(&solved_branch),
                &mut outcomes,
            );
            let mut invalid = None;
            for (job, result) in jobs.iter().zip(outcomes.drain(..)) {
                out.fed_back |= job.feedback;
                let sol = &mut self.work.solutions[job.branch];
                let result = match (result, job.fault) {
                    (Ok(()), Some(Fault::Error)) => Err(SolveError::Backend {
                        backend: "fault-injection",
                        message: "injected solver error".into(),
                    }),
                    (Ok(()), Some(Fault::Corrupt)) => {
                        if let Some(v) = sol.z.first_mut() {
                            *v = f64::NAN;
                        }
                        sol.status = Status::Solved;
                        Ok(())
                    }
                    (r, _) => r,
                };
                match result {
                    Ok(()) => {
                        out.iterations += sol.stats.iterations;
                        out.first_status.get_or_insert(sol.status);
                        let usable = solved_branch(sol);
                        // A real-time iterate of the candidate's branch
                        // that is not usable is kept: the next step (or
                        // this step's retry) starts from it.
                        let refused_iterate = !usable
                            && rti
                            && pass <= 1
                            && candidate.is_some_and(|c| c.branch == job.branch)
                            && sol.z.iter().all(|v| v.is_finite());
                        let better = out.best.as_ref().is_none_or(|b| sol.objective < b.value);
                        if (usable && better) || refused_iterate {
                            let solved = self.work.take_solved(job.branch);
                            let replaced = if usable {
                                out.best.replace(solved)
                            } else {
                                out.iterate.replace(solved)
                            };
                            self.work.recycle_solved(replaced);
                        }
                    }
                    Err(SolveError::InvalidProblem(p)) => {
                        invalid.get_or_insert(p);
                    }
                    Err(e) => {
                        out.first_error.get_or_insert_with(|| e.to_string());
                    }
                }
            }
            self.work.outcomes = outcomes;
            self.work.jobs = jobs;
            if let Some(p) = invalid {
                self.work.order = order;
                return Err(MpcError::Nlp(p));
            }
        }
        self.work.order = order;
        out.solve_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(out)
    }

    /// The solves of one pass into `jobs`: per branch in `order`, its start
    /// point and warm start (into the branch's warm-start buffer), and the
    /// fault injected into it.
    #[allow(clippy::too_many_arguments)]
    fn pass_jobs(
        &mut self,
        jobs: &mut Vec<Job>,
        i: usize,
        pass: usize,
        order: &[usize],
        candidate: Option<&Candidate>,
        cold: bool,
        out: &Attempts,
        fed_back: Option<usize>,
    ) {
        for &b in order {
            if out.best.is_some() && pass > 0 && !cold {
                break;
            }
            let fault = self.fault.as_mut().and_then(|f| f(i, b));
            let own = candidate.filter(|c| pass == 0 && c.branch == b);
            // A feedback starts from its preparation: no warm start to copy.
            let feedback = own.is_some() && fed_back == Some(b);
            let work = &mut self.work;
            let warm = &mut work.warm[b];
            match own {
                Some(_) if feedback => {}
                Some(c) => c.fill_warm_start(warm, &mut work.pool),
                None => {
                    let guess = match pass {
                        0 => self.nlps[b].default_guess(),
                        p => self.nlps[b].guess_from_plan(&self.manoeuvres[p - 1]),
                    };
                    // A guess built through a model that returned NaN is no
                    // start.
                    match guess {
                        Ok(z) if z.iter().all(|v| v.is_finite()) => {
                            *warm = WarmStart {
                                z,
                                ..WarmStart::default()
                            };
                        }
                        _ => continue,
                    }
                }
            }
            if !feedback && !warm.z.iter().all(|v| v.is_finite()) {
                continue;
            }
            jobs.push(Job {
                branch: b,
                feedback,
                fault,
            });
        }
    }

    /// Runs `jobs` (one per branch), side by side when the backend forks;
    /// in turn otherwise, until the deadline or, with `stop_when`, the
    /// first result it accepts. One outcome per job run, in order, into
    /// `outcomes`; the solutions into the branches' solution buffers.
    fn run_jobs(
        &mut self,
        jobs: &[Job],
        limits: SolveLimits,
        stop_when: Option<&dyn Fn(&Solution) -> bool>,
        outcomes: &mut Vec<Result<(), SolveError>>,
    ) {
        outcomes.clear();
        let work = &mut self.work;
        if jobs.len() > 1 && self.forks.len() + 1 >= jobs.len() && stop_when.is_none() {
            // Each branch NLP, solution buffer and backend is used by one
            // thread only.
            let mut nlps: Vec<Option<(&mut OcpNlp<'a, D>, &mut Solution)>> = self
                .nlps
                .iter_mut()
                .zip(work.solutions.iter_mut())
                .map(Some)
                .collect();
            let solvers = std::iter::once(&mut self.solver).chain(self.forks.iter_mut());
            let work_items: Vec<_> = jobs
                .iter()
                .zip(solvers)
                .filter_map(|(job, solver)| {
                    nlps.get_mut(job.branch)
                        .and_then(Option::take)
                        .map(|(nlp, sol)| (job, solver, nlp, sol, &work.warm[job.branch]))
                })
                .collect();
            if work_items.len() == jobs.len() {
                std::thread::scope(|scope| {
                    let handles: Vec<_> = work_items
                        .into_iter()
                        .map(|(job, solver, nlp, sol, warm)| {
                            scope.spawn(move || run_job(job, &mut **solver, nlp, warm, limits, sol))
                        })
                        .collect();
                    outcomes.extend(handles.into_iter().filter_map(|h| {
                        h.join().unwrap_or_else(|p| {
                            Some(Err(SolveError::CallbackPanicked {
                                backend: "controller",
                                message: panic_message(&*p),
                            }))
                        })
                    }));
                });
                return;
            }
        }
        for job in jobs {
            let sol = &mut work.solutions[job.branch];
            let warm = &work.warm[job.branch];
            let Some(result) = run_job(
                job,
                &mut *self.solver,
                &mut self.nlps[job.branch],
                warm,
                limits,
                sol,
            ) else {
                break;
            };
            let done = stop_when.is_some_and(|f| result.is_ok() && f(sol));
            outcomes.push(result);
            if done {
                break;
            }
        }
    }
    /// The acceptance rule (a solved plan only if no worse than the
    /// candidate) and the fallback chain when no solve gave a usable plan:
    /// the shifted plan while its solved part lasts (within the rest radius
    /// only while it keeps the state there); then, within the rest radius,
    /// the rest control; else the auxiliary strategy from `x` (in S); else
    /// the input held.
    fn decide(
        &self,
        t: f64,
        x: &[f64],
        best: Option<&Solved>,
        candidate: Option<&Candidate>,
        previous: Option<&Plan>,
    ) -> Decision {
        let candidate_feasible = candidate.is_some_and(|c| c.feasible);
        let at_rest = candidate.is_some_and(|c| c.at_rest(self.settings.value_tolerance));
        let vtol = |v: f64| self.settings.value_tolerance * (1.0 + v.abs());
        let horizon = self.ocp.horizon();
        let delta = self.settings.delta;
        let lasts = |until: f64| lasts_over_step(t, delta, until);
        let keep = Choice::Candidate {
            solved_until: t + horizon,
        };
        if at_rest && candidate.is_some() {
            return Decision {
                source: PlanSource::CandidateOptimal,
                choice: keep,
                status: None,
            };
        }
        match (best, candidate) {
            (Some(b), Some(c)) if candidate_feasible && b.value > c.value + vtol(c.value) => {
                Decision {
                    source: PlanSource::CandidateKept,
                    choice: keep,
                    status: Some(b.status),
                }
            }
            (Some(b), _) => Decision {
                source: PlanSource::Solved,
                choice: Choice::Solved,
                status: Some(b.status),
            },
            (None, candidate) => {
                let fallback = |source, choice| Decision {
                    source,
                    choice,
                    status: None,
                };
                let design = self.ocp.design();
                let norm = wrapped_norm(x, self.ocp.model().angle_states());
                let resting = self.settings.rest_radius.is_some_and(|r| norm <= r);
                // Within the rest radius the shifted plan only while it
                // keeps the state there over this step.
                let stays = |branch: usize, z: &[f64]| {
                    !resting || self.stays_within(branch, z, self.rest_radius())
                };
                // A guess bounds what is accepted but is no fallback.
                let shifted = candidate.filter(|c| !c.is_guess);
                match (shifted, previous) {
                    (Some(c), _) if lasts(c.solved_until) && stays(c.branch, &c.z) => fallback(
                        PlanSource::FallbackShifted,
                        Choice::Candidate {
                            solved_until: c.solved_until,
                        },
                    ),
                    // No evaluable shift: the previous plan itself, where it
                    // left off (not within the rest radius: its states are
                    // not checked).
                    (None, Some(prev)) if !resting && lasts(prev.solved_until) => {
                        fallback(PlanSource::FallbackShifted, Choice::Stale)
                    }
                    _ if resting => fallback(PlanSource::FallbackRest, Choice::Rest),
                    _ if design.auxiliary_plan(x).is_ok() => {
                        fallback(PlanSource::FallbackAuxiliary, Choice::Auxiliary)
                    }
                    _ => fallback(PlanSource::FallbackHold, Choice::Hold),
                }
            }
        }
    }

    fn rest_radius(&self) -> f64 {
        self.settings.rest_radius.unwrap_or(f64::INFINITY)
    }

    /// Whether the plan `z` of `branch` keeps `‖x‖ <= radius` at the grid
    /// nodes of the next δ.
    fn stays_within(&self, branch: usize, z: &[f64], radius: f64) -> bool {
        let Ok(traj) = self.nlps[branch].trajectory(z) else {
            return false;
        };
        let h = self.ocp.interval_length();
        let delta = self.settings.delta;
        let angles = self.ocp.model().angle_states();
        traj.states
            .iter()
            .enumerate()
            .take_while(|(k, _)| (*k as f64) * h <= delta * (1.0 + 1e-9))
            .all(|(_, x)| wrapped_norm(x, angles) <= radius)
    }

    /// The controls on `[t, t + δ)` for `choice` (of `plan` for a planned
    /// choice), written into `segments`.
    fn application(
        &self,
        t: f64,
        x: &[f64],
        choice: Choice,
        plan: Option<&Plan>,
        segments: &mut Vec<Segment>,
    ) -> Result<(), MpcError> {
        let design: &'a D = self.ocp.design();
        let delta = self.settings.delta;
        let h = self.ocp.interval_length();
        let nu = self.ocp.model().nu();
        match (choice, plan) {
            (Choice::Candidate { .. } | Choice::Solved, Some(plan)) => {
                let nlp = &self.nlps[plan.branch];
                let n = nlp.dims().n;
                if plan.z.len() != n {
                    return Err(OcpError::DimensionMismatch {
                        what: "plan",
                        expected: n,
                        got: plan.z.len(),
                    }
                    .into());
                }
                let items = (0..self.ocp.intervals())
                    .take_while(|&k| (k as f64) * h < delta - 1e-12 * delta)
                    .map(|k| (h.min(delta - k as f64 * h), nlp.control(&plan.z, k)));
                write_segments(segments, items);
            }
            (Choice::Stale, Some(prev)) => {
                let traj = self.nlps[prev.branch].trajectory(&prev.z)?;
                let plan: Vec<Segment> = traj
                    .controls
                    .iter()
                    .map(|u| Segment {
                        duration: h,
                        control: u.clone(),
                    })
                    .collect();
                *segments = truncate_plan(&skip_plan(&plan, t - prev.t), delta);
            }
            (Choice::Auxiliary, _) => {
                let mut plan = design
                    .auxiliary_plan(x)
                    .map(|p| truncate_plan(&p, delta))
                    .unwrap_or_default();
                let used: f64 = plan.iter().map(|s| s.duration).sum();
                if used < delta - 1e-12 * delta {
                    let mut rest = vec![0.0; nu];
                    let last = plan
                        .last()
                        .map(|s| s.control.clone())
                        .unwrap_or_else(|| vec![0.0; nu]);
                    design.rest_control(&last, &mut rest);
                    plan.push(Segment {
                        duration: delta - used,
                        control: rest,
                    });
                }
                *segments = plan;
            }
            (Choice::Rest, _) => {
                let last = self.last_control.clone().unwrap_or_else(|| vec![0.0; nu]);
                let mut rest = vec![0.0; nu];
                design.rest_control(&last, &mut rest);
                *segments = vec![Segment {
                    duration: delta,
                    control: rest,
                }];
            }
            // A planned choice always comes with its plan; the held input
            // is what remains.
            (Choice::Hold | Choice::Candidate { .. } | Choice::Solved | Choice::Stale, _) => {
                let mut hold = vec![0.0; nu];
                self.ocp.model().input_bounds().clamp(&mut hold);
                *segments = vec![Segment {
                    duration: delta,
                    control: hold,
                }];
            }
        }
        Ok(())
    }

    /// The model from `x` under `segments`: the state at the end (into
    /// `state`) and `∫ L dt`.
    fn predict(
        &mut self,
        t: f64,
        x: &[f64],
        segments: &[Segment],
        state: &mut Vec<f64>,
    ) -> Result<f64, MpcError> {
        let design: &'a D = self.ocp.design();
        crate::mpc::simulate_guarded_into(
            design.model(),
            design,
            &mut self.predictor,
            t,
            x,
            segments,
            state,
        )
    }

    /// Manoeuvres for the later passes, as plans over the horizon: each
    /// corner of the input box held (full speed turning left or right,
    /// ...), the box's midpoint, then each corner held for the first
    /// eighth and quarter of the horizon and mirrored in one input after
    /// (turn right, then left): the car's best plan from `(0, y < Rmin, π)`
    /// has that shape, and no constant control is in its basin.
    fn manoeuvres(ocp: &Ocp<D>) -> Vec<Vec<Segment>> {
        let b = ocp.model().input_bounds();
        let nu = b.len();
        let horizon = ocp.horizon();
        let finite = |v: f64| if v.is_finite() { v } else { v.signum() };
        let hold = |u: Vec<f64>| {
            vec![Segment {
                duration: horizon,
                control: u,
            }]
        };
        let mut corners = Vec::new();
        if nu <= 4 {
            for mask in 0..(1usize << nu) {
                corners.push(
                    (0..nu)
                        .map(|j| {
                            finite(if (mask >> j) & 1 == 1 {
                                b.upper()[j]
                            } else {
                                b.lower()[j]
                            })
                        })
                        .collect::<Vec<f64>>(),
                );
            }
        }
        let mid: Vec<f64> = (0..nu)
            .map(|j| 0.5 * (finite(b.lower()[j]) + finite(b.upper()[j])))
            .collect();
        let mut out: Vec<Vec<Segment>> = corners.iter().cloned().map(hold).collect();
        out.push(hold(mid));
        for fraction in [0.125, 0.25] {
            for corner in &corners {
                for j in 0..nu {
                    let mut mirrored = corner.clone();
                    mirrored[j] = finite(b.lower()[j]) + finite(b.upper()[j]) - corner[j];
                    if mirrored[j] == corner[j] {
                        continue;
                    }
                    out.push(vec![
                        Segment {
                            duration: fraction * horizon,
                            control: corner.clone(),
                        },
                        Segment {
                            duration: (1.0 - fraction) * horizon,
                            control: mirrored,
                        },
                    ]);
                }
            }
        }
        out
    }

    /// The branch nearest the end state of `z` (a point of branch
    /// `branch`'s NLP); `branch` itself when it is as near as any.
    fn branch_of_end(&mut self, branch: usize, z: &[f64]) -> usize {
        let nx = self.ocp.model().nx();
        let Ok(states) = self.nlps[branch].states_into(z, &mut self.work.guess) else {
            return branch;
        };
        let Some(end) = states.len().checked_sub(nx).map(|at| &states[at..]) else {
            return branch;
        };
        let set = self.ocp.design().terminal_set();
        let own = set.branch_distance(branch, end);
        let (nearest, d) = set.nearest_branch(end);
        if d < own { nearest } else { branch }
    }
}

/// One branch solve of a pass (its warm start is the branch's buffer).
#[derive(Debug, Clone, Copy)]
struct Job {
    branch: usize,
    /// Run the backend's feedback phase (its preparation is of this
    /// branch's NLP) instead of a solve.
    feedback: bool,
    fault: Option<Fault>,
}

/// Runs one branch solve into `sol`: an injected stall first (a stalled
/// solver that still honours the step's deadline), then the backend;
/// `None` when the deadline has passed before the solve could start.
fn run_job(
    job: &Job,
    solver: &mut dyn Solver,
    nlp: &mut dyn Nlp,
    warm: &WarmStart,
    limits: SolveLimits,
    sol: &mut Solution,
) -> Option<Result<(), SolveError>> {
    if let Some(Fault::Stall(d)) = job.fault {
        let d = limits.deadline.map_or(d, |end| {
            d.min(end.saturating_duration_since(Instant::now()))
        });
        std::thread::sleep(d);
    }
    if limits.deadline.is_some_and(|d| Instant::now() >= d) {
        return None;
    }
    if job.feedback {
        return Some(solver.feedback_into(nlp, sol));
    }
    Some(solver.solve_within_into(nlp, Some(warm), limits, sol))
}
