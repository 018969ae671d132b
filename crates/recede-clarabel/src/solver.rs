//! `SqpSolver`: the SQP iteration (state and workspace apart from the QP
//! and Hessian kernels).

use std::time::Instant;

use recede_nlp::{
    CommonSettings, EvalCounts, Nlp, NlpDims, NlpError, NlpProblemData, ProblemDataCache, Solution,
    SolveError, SolveLimits, Solver, SolverStats, StageError, StageStructure, Status, WarmStart,
};

use recede_nlp::guard::{CallbackPanic, Guard, Guarded};
use recede_nlp::kkt::{KktPoint, Residuals, l1_violation};

use crate::blocks::BlockHessian;
use crate::filter::{Filter, Verdict};
use crate::observer::{IterationStats, SqpObserver};
use crate::qp::{Qp, QpStatus};
use crate::qp_hessian::QpHessian;
use crate::settings::{Globalisation, HessianModel, QpSolverChoice, SqpSettings};
use crate::staged::StagedQp;
use recede_riccati::QpStatus as StagedStatus;

/// Armijo constant of the merit line search.
const ARMIJO: f64 = 1e-4;
/// Smallest step length before the line search gives up.
const MIN_STEP: f64 = 1e-12;
/// Elastic iterations in a row at the largest penalty over which the
/// violation must fall by [`ELASTIC_STALL_DECREASE`], else the solve ends
/// `Infeasible`. Seen without it: the full-state unicycle from a manoeuvre
/// guess at (2, −1, π) held its violation at 1.0 for 460 such iterations,
/// each step 2.7e-5 long and lowering f by 1.3e-5, ~600 QP iterations
/// apiece, until the iteration limit (33 s in a release build). The
/// longest such run that still ended `Solved` in the paper's OCPs is 27
/// iterations (the car's S3 lower branch from (0, 0.5, π)).
const ELASTIC_STALL_ITERATIONS: usize = 50;
/// The relative decrease of the violation those iterations must make.
const ELASTIC_STALL_DECREASE: f64 = 0.01;

/// A sequential-quadratic-programming solver whose QPs Clarabel solves.
///
/// ```
/// use recede_clarabel::SqpSolver;
/// use recede_nlp::{examples::Hs071, Solver};
/// let sol = SqpSolver::default().solve(&mut Hs071::new(), None).unwrap();
/// assert!(sol.status.is_success());
/// assert!((sol.objective - Hs071::OPTIMAL_VALUE).abs() < 1e-6);
/// ```
///
/// A real-time iteration in two phases: the Hessian at the predicted plan
/// before the measurement, one QP from the measured state after it.
///
/// ```
/// use recede_clarabel::SqpSolver;
/// use recede_nlp::{Solver, Status, WarmStart};
/// use recede_ocp::{OcpNlp, Transcription, paper};
/// let ocp = paper::unicycle_quadratic(20).unwrap();
/// let predicted = [1.0, 1.0, 0.0];
/// let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &predicted).unwrap();
/// let warm = WarmStart { z: nlp.default_guess().unwrap(), ..WarmStart::default() };
/// let mut sqp = SqpSolver::default();
/// sqp.prepare(&mut nlp, &warm).unwrap();
/// nlp.set_initial_state(0.0, &[1.02, 0.99, 0.01]).unwrap(); // the measurement
/// let sol = sqp.feedback(&mut nlp).unwrap();
/// assert_eq!((sol.status, sol.stats.iterations), (Status::MaxIterations, 1));
/// ```
#[derive(Default)]
pub struct SqpSolver {
    settings: SqpSettings,
    observer: Option<Box<dyn SqpObserver>>,
    history: Vec<IterationStats>,
    work: Option<Workspace>,
    /// The NLP's static data, kept between solves.
    data: ProblemDataCache,
    /// What the last [`Solver::prepare`] left for [`Solver::feedback`].
    prepared: Option<Preparation>,
}

/// The outcome of a preparation.
#[derive(Debug, Clone, Copy)]
enum Preparation {
    /// Derivatives evaluated at the point, whose objective this is;
    /// `qp_solved`: the staged QP there solved, and the feedback's starts
    /// from its solution.
    Ready { objective: f64, qp_solved: bool },
    /// A callback refused at the point: the feedback reports this status.
    Failed(Status),
}

impl SqpSolver {
    /// A solver with `settings`, checked.
    pub fn new(settings: SqpSettings) -> Result<Self, SolveError> {
        settings.validate()?;
        Ok(Self {
            settings,
            ..Self::default()
        })
    }

    /// The settings in force.
    pub fn sqp_settings(&self) -> &SqpSettings {
        &self.settings
    }

    /// Mutable settings (checked again at the next solve).
    pub fn sqp_settings_mut(&mut self) -> &mut SqpSettings {
        &mut self.settings
    }

    /// Sends every iteration's statistics to `observer`.
    pub fn set_observer(&mut self, observer: Box<dyn SqpObserver>) {
        self.observer = Some(observer);
    }

    /// The statistics of every iteration of the last solve.
    pub fn history(&self) -> &[IterationStats] {
        &self.history
    }
}

/// What of an NLP's static data decides the QP layout.
#[derive(Debug, Clone, PartialEq)]
struct StructureKey {
    dims: NlpDims,
    jacobian: (Vec<usize>, Vec<usize>),
    hessian: (Vec<usize>, Vec<usize>),
    /// Per constraint, then per variable: which bounds are finite/equal.
    bound_kinds: Vec<u8>,
}

/// Whether a bound pair is an equality, or which of its sides are finite.
fn bound_kind(l: f64, u: f64) -> u8 {
    if l == u {
        4
    } else {
        u8::from(l.is_finite()) | (u8::from(u.is_finite()) << 1)
    }
}

impl StructureKey {
    /// Whether `d` has this layout (compared in place, nothing allocated).
    fn matches(&self, d: &NlpProblemData) -> bool {
        self.dims == d.dims
            && self.jacobian.0 == d.jac_rows
            && self.jacobian.1 == d.jac_cols
            && self.hessian.0 == d.hess_rows
            && self.hessian.1 == d.hess_cols
            && self.bound_kinds.len() == d.gl.len() + d.zl.len()
            && d.gl
                .iter()
                .zip(&d.gu)
                .chain(d.zl.iter().zip(&d.zu))
                .zip(&self.bound_kinds)
                .all(|((&l, &u), &k)| bound_kind(l, u) == k)
    }

    fn of(d: &NlpProblemData) -> Self {
        let bound_kinds =
            d.gl.iter()
                .zip(&d.gu)
                .chain(d.zl.iter().zip(&d.zu))
                .map(|(&l, &u)| bound_kind(l, u))
                .collect();
        Self {
            dims: d.dims,
            jacobian: (d.jac_rows.clone(), d.jac_cols.clone()),
            hessian: (d.hess_rows.clone(), d.hess_cols.clone()),
            bound_kinds,
        }
    }
}

/// Vectors of one solve, allocated once per structure.
struct Vectors {
    z: Vec<f64>,
    trial: Vec<f64>,
    d: Vec<f64>,
    grad: Vec<f64>,
    grad_new: Vec<f64>,
    g: Vec<f64>,
    g_trial: Vec<f64>,
    g_soc: Vec<f64>,
    jac: Vec<f64>,
    jac_new: Vec<f64>,
    hess: Vec<f64>,
    lambda: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    lambda_qp: Vec<f64>,
    /// Zero multipliers: the Gauss–Newton model's weights.
    no_multipliers: Vec<f64>,
    lower_qp: Vec<f64>,
    upper_qp: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
    work: Vec<f64>,
}

impl Vectors {
    fn new(d: NlpDims) -> Self {
        let (n, m) = (d.n, d.m);
        Self {
            z: vec![0.0; n],
            trial: vec![0.0; n],
            d: vec![0.0; n],
            grad: vec![0.0; n],
            grad_new: vec![0.0; n],
            g: vec![0.0; m],
            g_trial: vec![0.0; m],
            g_soc: vec![0.0; m],
            jac: vec![0.0; d.nnz_jacobian],
            jac_new: vec![0.0; d.nnz_jacobian],
            hess: vec![0.0; d.nnz_hessian],
            lambda: vec![0.0; m],
            lower: vec![0.0; n],
            upper: vec![0.0; n],
            lambda_qp: vec![0.0; m],
            no_multipliers: vec![0.0; m],
            lower_qp: vec![0.0; n],
            upper_qp: vec![0.0; n],
            s: vec![0.0; n],
            y: vec![0.0; n],
            work: vec![0.0; n],
        }
    }
}

/// Everything kept between solves of NLPs of one structure: the Hessian
/// blocks, the two QPs (the elastic one built when first needed) and the
/// vectors.
struct Workspace {
    key: StructureKey,
    blocks: BlockHessian,
    hessian: QpHessian,
    normal: Qp,
    elastic: Option<Qp>,
    /// The stage-form QP, when the NLP has stages and the settings allow.
    staged: Option<StagedQp>,
    /// The last step came from the staged QP (its correction must too).
    last_staged: bool,
    /// The QP solver choice the workspace was built for.
    choice: QpSolverChoice,
    v: Vectors,
    /// The line search's filter, kept so that its entries' buffer is
    /// allocated once; each run resets it.
    filter: Filter,
}

impl Workspace {
    fn new(
        data: &NlpProblemData,
        key: StructureKey,
        s: &SqpSettings,
        stages: Option<&StageStructure>,
    ) -> Result<Self, SolveError> {
        let blocks = BlockHessian::new(data.dims.n, &data.hess_rows, &data.hess_cols);
        let hessian = QpHessian::new(data, &blocks);
        let normal = Qp::new(data, &hessian, false, s.qp_tolerance, s.qp_max_iterations)?;
        let staged = match (s.qp_solver, stages) {
            (QpSolverChoice::Clarabel, _) => None,
            (QpSolverChoice::Auto, None) => None,
            (QpSolverChoice::Riccati, None) => {
                return Err(SolveError::InvalidProblem(NlpError::Stages(StageError(
                    "the Riccati QP solver needs an NLP that describes itself as stages (multiple shooting)"
                        .to_string(),
                ))));
            }
            (choice, Some(st)) => match StagedQp::new(data, st, &blocks, s.riccati.clone()) {
                Ok(q) => Some(q),
                Err(_) if choice == QpSolverChoice::Auto => None,
                Err(e) => return Err(SolveError::InvalidProblem(NlpError::Stages(StageError(e)))),
            },
        };
        Ok(Self {
            key,
            blocks,
            hessian,
            normal,
            elastic: None,
            staged,
            last_staged: false,
            choice: s.qp_solver,
            v: Vectors::new(data.dims),
            filter: Filter::default(),
        })
    }
}

/// Why the iteration stopped early.
enum Stop {
    /// A callback returned an error at an accepted point.
    Eval,
    /// A callback panicked.
    Panic(String),
    /// Clarabel could not be set up.
    Backend(SolveError),
    /// The deadline passed inside an iteration: the solve ends at the last
    /// accepted iterate.
    TimeLimit,
}

impl From<CallbackPanic> for Stop {
    fn from(p: CallbackPanic) -> Self {
        Stop::Panic(p.0)
    }
}

/// A QP stopped at the deadline ends the solve.
fn out_of_time(status: QpStatus) -> Result<(), Stop> {
    if status == QpStatus::OutOfTime {
        Err(Stop::TimeLimit)
    } else {
        Ok(())
    }
}

/// `Ok(())` or stop with [`Stop::Eval`].
fn required(r: Guard<()>) -> Result<(), Stop> {
    match r? {
        Ok(()) => Ok(()),
        Err(_) => Err(Stop::Eval),
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |a, x| a.max(x.abs()))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `out = grad + Jᵀ λ`.
fn lagrangian_gradient(
    d: &NlpProblemData,
    grad: &[f64],
    jac: &[f64],
    lambda: &[f64],
    out: &mut [f64],
) {
    out.copy_from_slice(grad);
    for ((&r, &c), &v) in d.jac_rows.iter().zip(&d.jac_cols).zip(jac) {
        out[c] += v * lambda[r];
    }
}

/// The state of one solve, borrowed from the solver.
struct Run<'a> {
    s: &'a SqpSettings,
    data: &'a NlpProblemData,
    w: &'a mut Workspace,
    nlp: Guarded<'a>,
    history: &'a mut Vec<IterationStats>,
    observer: Option<&'a mut Box<dyn SqpObserver>>,
    /// Stop at this instant (settings and the caller's limits).
    deadline: Option<Instant>,
    /// Iteration limit (settings and the caller's limits).
    max_iterations: usize,
    /// Take the QP's full step, whatever the globalisation (a prepared
    /// real-time iteration's feedback).
    full_step: bool,
    /// The next staged QP starts from the last one's solution.
    warm_qp: bool,
    objective: f64,
    iterations: usize,
    /// The l1 merit's penalty `ν`.
    penalty: f64,
    /// The elastic QP's penalty, raised while the violation stalls.
    elastic_penalty: f64,
    /// The trust radius on the staged QP's control steps: infinite until an
    /// exact staged step is refused, then shrunk on each refusal and grown
    /// when a step at the radius is taken whole.
    trust_radius: f64,
    /// An inconsistent linearisation's elastic QP is the staged one (the
    /// settings' choice, until its steps stall at a violated point; then
    /// Clarabel's, which relaxes the dynamics too, for the rest of the
    /// solve).
    elastic_staged: bool,
}

/// What the QP gave, for the line search.
struct Step {
    /// l1 violation at the current point.
    violation: f64,
    /// The violation the (elastic) QP leaves to first order.
    linear_violation: f64,
    /// `∇fᵀd`.
    slope: f64,
    /// `P` was augmented (a mirrored model is still to try).
    augmented: bool,
}

/// How a line search ended.
enum Search {
    /// At this objective, with this step length (1 for a correction).
    Accepted { objective: f64, alpha: f64 },
    /// The augmented model's full step was refused: try the mirrored one.
    TryMirrored,
    /// Every step length was refused.
    Failed,
}

/// How far one run goes.
struct RunLimits {
    deadline: Option<Instant>,
    max_iterations: usize,
    full_step: bool,
}

impl RunLimits {
    /// A phase of a prepared real-time iteration: one full step, no deadline.
    const REAL_TIME_PHASE: Self = Self {
        deadline: None,
        max_iterations: 1,
        full_step: true,
    };
}

impl<'a> Run<'a> {
    fn new(
        s: &'a SqpSettings,
        data: &'a NlpProblemData,
        w: &'a mut Workspace,
        nlp: &'a mut dyn Nlp,
        history: &'a mut Vec<IterationStats>,
        observer: Option<&'a mut Box<dyn SqpObserver>>,
        limits: RunLimits,
    ) -> Self {
        w.normal.set_deadline(limits.deadline);
        if let Some(qp) = w.elastic.as_mut() {
            qp.set_deadline(limits.deadline);
        }
        Self {
            s,
            data,
            w,
            nlp: Guarded::new(nlp),
            history,
            observer,
            deadline: limits.deadline,
            max_iterations: limits.max_iterations,
            full_step: limits.full_step,
            warm_qp: false,
            objective: f64::NAN,
            iterations: 0,
            penalty: 0.0,
            elastic_penalty: 0.0,
            trust_radius: f64::INFINITY,
            elastic_staged: s.elastic_staged,
        }
    }
}

impl Run<'_> {
    /// `Err(Stop::TimeLimit)` once the deadline has passed: checked at the
    /// top of each iteration and before each QP model after the first and
    /// each backtracking trial, so that one iteration
    /// (on the car, up to four models with Clarabel's QPs and their line
    /// searches, tens of milliseconds) does not run past it.
    fn check_time(&self) -> Result<(), Stop> {
        if self.deadline.is_some_and(|d| Instant::now() >= d) {
            Err(Stop::TimeLimit)
        } else {
            Ok(())
        }
    }

    fn record(&mut self, stats: IterationStats) {
        self.history.push(stats);
        if let Some(o) = self.observer.as_mut() {
            o.observe(&stats);
        }
    }

    /// Evaluates `f`, `g` at `trial`; `None` if a callback refused.
    fn evaluate_trial(&mut self) -> Result<Option<(f64, f64)>, Stop> {
        let v = &mut self.w.v;
        let Ok(f) = self.nlp.objective(&v.trial)? else {
            return Ok(None);
        };
        if self.nlp.constraints(&v.trial, &mut v.g_trial)?.is_err() {
            return Ok(None);
        }
        Ok(Some((f, l1_violation(self.data, &v.g_trial))))
    }

    /// `trial = clamp(z + α d)` onto the bounds (the QP keeps `z + d`
    /// inside them up to its tolerance).
    fn set_trial(&mut self, alpha: f64, step: StepKind) {
        let d = self.data;
        let v = &mut self.w.v;
        let dir = match step {
            StepKind::Newton => &v.d,
            StepKind::Corrected => &v.s,
        };
        for (j, t) in v.trial.iter_mut().enumerate() {
            *t = (v.z[j] + alpha * dir[j]).clamp(d.zl[j], d.zu[j]);
        }
    }

    /// Loads the starting point (clamped into the bounds) and multipliers,
    /// and evaluates everything there.
    fn start(&mut self, warm: Option<&WarmStart>) -> Result<(), Stop> {
        let data = self.data;
        let v = &mut self.w.v;
        v.z.copy_from_slice(warm.map_or(&data.z0, |ws| &ws.z));
        match warm.and_then(|ws| ws.lambda.as_ref()) {
            Some(l) => v.lambda.copy_from_slice(l),
            None => v.lambda.fill(0.0),
        }
        match warm.and_then(|ws| ws.bound_multipliers.as_ref()) {
            Some((l, u)) => {
                v.lower.copy_from_slice(l);
                v.upper.copy_from_slice(u);
            }
            None => {
                v.lower.fill(0.0);
                v.upper.fill(0.0);
            }
        }
        for (j, z) in v.z.iter_mut().enumerate() {
            *z = z.clamp(data.zl[j], data.zu[j]);
        }
        // First derivatives first: an NLP that caches its point (ours do)
        // then has the values from the same evaluation.
        required(self.nlp.gradient(&v.z, &mut v.grad))?;
        required(self.nlp.jacobian(&v.z, &mut v.jac))?;
        self.objective = match self.nlp.objective(&v.z)? {
            Ok(f) => f,
            Err(_) => return Err(Stop::Eval),
        };
        required(self.nlp.constraints(&v.z, &mut v.g))?;
        let model = self.s.hessian;
        match model {
            HessianModel::Exact | HessianModel::GaussNewton => {
                // Gauss–Newton weighs the constraints' curvature by zero.
                let weights = if model == HessianModel::GaussNewton {
                    &v.no_multipliers
                } else {
                    &v.lambda
                };
                required(self.nlp.hessian(&v.z, weights, &mut v.hess))?
            }
            HessianModel::DampedBfgs => self.w.blocks.set_identity(1.0),
        }
        self.w.filter.reset(l1_violation(data, &self.w.v.g));
        Ok(())
    }

    /// The KKT residuals at the current point.
    fn residuals(&mut self) -> Residuals {
        let v = &mut self.w.v;
        KktPoint {
            data: self.data,
            z: &v.z,
            grad: &v.grad,
            g: &v.g,
            jac: &v.jac,
            lambda: &v.lambda,
            lower: &v.lower,
            upper: &v.upper,
        }
        .residuals(&mut v.work)
    }

    fn iterate(&mut self, warm: Option<&WarmStart>) -> Result<Status, Stop> {
        let s = self.s;
        let common: &CommonSettings = &s.common;
        self.start(warm)?;
        let mut stats = IterationStats::default();
        let mut acceptable_run = 0;
        // Elastic iterations in a row at the largest penalty, and the
        // violation when they began.
        let mut elastic_at_max: Option<(usize, f64)> = None;
        loop {
            let res = self.residuals();
            stats.iteration = self.iterations;
            stats.objective = self.objective;
            stats.infeasibility = res.feasibility;
            stats.stationarity = res.stationarity;
            stats.complementarity = res.complementarity;
            stats.penalty = self.penalty;
            self.record(stats);
            if res.dual() <= common.tolerance && res.feasibility <= common.constraint_tolerance {
                return Ok(Status::Solved);
            }
            if self.iterations >= self.max_iterations
                || (s.real_time_iteration && self.iterations >= 1)
            {
                return Ok(Status::MaxIterations);
            }
            self.check_time()?;
            let acceptable = res.dual() <= s.acceptable_tolerance
                && res.feasibility <= s.acceptable_tolerance.max(common.constraint_tolerance);
            acceptable_run = if acceptable { acceptable_run + 1 } else { 0 };
            if s.acceptable_iterations > 0 && acceptable_run >= s.acceptable_iterations {
                return Ok(Status::AlmostSolved);
            }
            let failed = if acceptable {
                Status::AlmostSolved
            } else {
                Status::NumericalError
            };
            stats = IterationStats::default();

            self.w.filter.start_iteration();
            // The step: the staged QP's exact one (in the trust region once
            // one has been set), else the augmented (or plain) model's, then,
            // each time a full step is refused, the next model's.
            let mut model = match &self.w.staged {
                Some(_) if self.trust_radius.is_finite() => Model::StagedTrust(0),
                Some(_) => Model::Staged,
                None => Model::Convexified,
            };
            let (step, found) = loop {
                let Some(step) = self.subproblem(&mut stats, model)? else {
                    return Ok(failed);
                };
                match self.line_search(&step, &mut stats, model)? {
                    Search::TryMirrored => {
                        self.check_time()?;
                        model = match (model.next(self.s.trust_region), &self.w.staged) {
                            (next @ Model::StagedTrust(_), Some(qp)) => {
                                // A step that hardly moves the controls
                                // leaves no radius to shrink to.
                                let radius = TRUST_SHRINK * qp.control_step(&self.w.v.d);
                                if radius >= MIN_TRUST_RADIUS {
                                    self.trust_radius = radius;
                                    next
                                } else {
                                    self.trust_radius = f64::INFINITY;
                                    Model::StagedShifted
                                }
                            }
                            (next, _) => next,
                        };
                    }
                    found => break (step, found),
                }
            };
            let Search::Accepted { objective, alpha } = found else {
                return Ok(if acceptable {
                    Status::AlmostSolved
                } else if stats.elastic && step.violation > common.constraint_tolerance {
                    Status::Infeasible
                } else {
                    Status::NumericalError
                });
            };
            if let (Model::StagedTrust(_), Some(qp)) = (model, &self.w.staged)
                && alpha == 1.0
                && qp.control_step(&self.w.v.d) >= TRUST_AT_RADIUS * self.trust_radius
            {
                self.trust_radius *= TRUST_GROW;
            }
            self.accept(objective, alpha, &mut stats, res)?;

            // An elastic step that leaves the violation where it is: the
            // linearisation is stationary for infeasibility at this penalty.
            if stats.elastic {
                let v = &self.w.v;
                let stalled = stats.step_norm <= 1e-10 * (1.0 + inf_norm(&v.z))
                    || step.violation - step.linear_violation <= 1e-12 * (1.0 + step.violation);
                let violation = self.data.max_violation(&v.z, &v.g);
                // Where the rules below find the point stationary for the
                // violation after a staged elastic step (whose dynamics are
                // held), Clarabel's elastic QP, which may relax them, takes
                // the rest of the solve before any verdict.
                let staged = self.w.last_staged && self.elastic_staged;
                if stalled && violation > common.constraint_tolerance {
                    if self.elastic_penalty < s.max_penalty {
                        self.elastic_penalty = (10.0 * self.elastic_penalty).min(s.max_penalty);
                    } else if staged {
                        self.elastic_staged = false;
                    } else {
                        return Ok(Status::Infeasible);
                    }
                }
                // At the largest penalty the steps may still move (they
                // lower f along the linearisation's infeasible stationary
                // set) while the violation does not: that too is a point
                // stationary for infeasibility.
                if self.elastic_penalty >= s.max_penalty && violation > common.constraint_tolerance
                {
                    let (run, start) = elastic_at_max.unwrap_or((0, violation));
                    if run + 1 >= ELASTIC_STALL_ITERATIONS {
                        if violation > (1.0 - ELASTIC_STALL_DECREASE) * start {
                            if !staged {
                                return Ok(Status::Infeasible);
                            }
                            self.elastic_staged = false;
                        }
                        elastic_at_max = Some((0, violation));
                    } else {
                        elastic_at_max = Some((run + 1, start));
                    }
                } else {
                    elastic_at_max = None;
                }
            } else {
                elastic_at_max = None;
            }
        }
    }

    /// Builds the Hessian model `model`, solves the QP
    /// (the elastic one when the linearisation is inconsistent), corrects
    /// the multipliers and updates the penalty. `None` when no QP could be
    /// solved.
    fn subproblem(
        &mut self,
        stats: &mut IterationStats,
        model: Model,
    ) -> Result<Option<Step>, Stop> {
        // The staged QP first; after a refused exact step the same QP with
        // the controls' steps in a trust region (near the quadratic
        // unicycle's origin the exact QP's minimiser is often a far-away
        // one, across the control boxes, and the boxed QP's is the step, at
        // a tenth of the cost of Clarabel's QP); then the staged QP made
        // convex by the least uniform shift, whose steps are short where the
        // shift is large next to the curvature along the horizon; after that,
        // Clarabel's models (measured: the paper's car from (0, 2, π), whose
        // S2 branch has no LICQ at the origin, in 11 iterations, where
        // mirrored blocks through the recursion converge only linearly; the
        // quadratic unicycle from (0.105, 0.079, −0.117) in 22, where
        // Clarabel's mirrored model straight after the exact one takes 99).
        let staged = match model {
            Model::Staged => Some(StagedModel::Exact),
            Model::StagedTrust(_) => Some(StagedModel::Trust(self.trust_radius)),
            Model::StagedShifted => Some(StagedModel::Shifted),
            Model::Convexified | Model::Mirrored => None,
        };
        if let Some(kind) = staged
            && let Some(step) = self.staged_subproblem(stats, kind)
        {
            return Ok(Some(step));
        }
        if self.w.staged.is_some() {
            stats.qp_fallback = true;
        }
        // This step is Clarabel's: so is its second-order correction.
        self.w.last_staged = false;
        stats.trust_radius = 0.0;
        let mirror = model == Model::Mirrored;
        let (s, data) = (self.s, self.data);
        let w = &mut *self.w;
        let v = &mut w.v;
        let mut augmentation = 0.0;
        match s.hessian {
            HessianModel::Exact | HessianModel::GaussNewton => {
                w.blocks.load(&v.hess);
                w.hessian
                    .estimate_active_set(data, &v.lambda, &v.lower, &v.upper);
                let c = w
                    .hessian
                    .convexify(&mut w.blocks, &v.jac, s.min_curvature, mirror);
                stats.modified_eigenvalues = c.modified_eigenvalues;
                stats.hessian_shift = c.shift;
                augmentation = c.rho;
            }
            HessianModel::DampedBfgs => w.hessian.assemble(&w.blocks, &v.jac, 0.0, 0.0),
        }
        stats.augmentation = augmentation;
        w.normal.set_matrices(&w.hessian, &v.grad, &v.jac, 0.0);
        w.normal.set_rhs(data, &v.z, &v.g);
        let mut status = w.normal.solve().map_err(Stop::Backend)?;
        stats.qp_iterations += w.normal.iterations;
        out_of_time(status)?;
        // A QP Clarabel cannot solve (not: proves infeasible) is usually one
        // with too little curvature for its scale: stiffen P by δ I,
        // δ = 1e-2, 1, 1e2 × max(1, |P|), and solve again.
        let mut stiffening = Stiffening::new(w.hessian.max_abs());
        while status == QpStatus::Failed && stiffening.next(&mut w.hessian) {
            w.normal.set_matrices(&w.hessian, &v.grad, &v.jac, 0.0);
            status = w.normal.solve().map_err(Stop::Backend)?;
            stats.qp_iterations += w.normal.iterations;
            out_of_time(status)?;
        }
        let mut linear_violation = 0.0;
        let qp = if status == QpStatus::Solved {
            &mut w.normal
        } else {
            stats.elastic = true;
            if w.elastic.is_none() {
                let mut qp = Qp::new(data, &w.hessian, true, s.qp_tolerance, s.qp_max_iterations)
                    .map_err(Stop::Backend)?;
                qp.set_deadline(self.deadline);
                w.elastic = Some(qp);
            }
            let Some(qp) = w.elastic.as_mut() else {
                return Ok(None);
            };
            let rho = elastic_penalty(self.penalty, self.elastic_penalty, &v.grad, s.max_penalty);
            self.elastic_penalty = rho;
            self.penalty = self.penalty.max(rho);
            qp.set_matrices(&w.hessian, &v.grad, &v.jac, rho);
            qp.set_rhs(data, &v.z, &v.g);
            let mut status = qp.solve().map_err(Stop::Backend)?;
            stats.qp_iterations += qp.iterations;
            out_of_time(status)?;
            while status == QpStatus::Failed && stiffening.next(&mut w.hessian) {
                qp.set_matrices(&w.hessian, &v.grad, &v.jac, rho);
                status = qp.solve().map_err(Stop::Backend)?;
                stats.qp_iterations += qp.iterations;
                out_of_time(status)?;
            }
            if status != QpStatus::Solved {
                stats.hessian_shift += stiffening.total;
                return Ok(None);
            }
            linear_violation = qp.elastic_violation();
            qp
        };
        stats.hessian_shift += stiffening.total;
        v.d.copy_from_slice(qp.step());
        qp.multipliers(&mut v.lambda_qp, &mut v.lower_qp, &mut v.upper_qp);
        // The merit's exactness is about the QP actually solved (with `P`),
        // so the penalty follows its multipliers, not the corrected ones
        // (those can be ρ‖c‖ larger).
        let qp_multiplier_norm = inf_norm(&v.lambda_qp);
        w.hessian.correct_multipliers(
            data,
            &v.jac,
            &v.d,
            augmentation,
            &mut v.lambda_qp,
            &mut v.lower_qp,
            &mut v.upper_qp,
        );
        // The penalty: above the multipliers (exactness), and large enough
        // that the QP model of the merit decreases by at least a tenth of the
        // linearised violation's reduction (Nocedal & Wright, 18.36), so the
        // step is a descent direction.
        let violation = l1_violation(data, &v.g);
        let reduction = violation - linear_violation;
        let slope = dot(&v.grad, &v.d);
        let model_penalty = if reduction > 1e-14 * (1.0 + violation) {
            (slope + 0.5 * w.hessian.quadratic_form(&v.d)) / (0.9 * reduction)
        } else {
            0.0
        };
        self.update_penalty(qp_multiplier_norm, model_penalty);
        Ok(Some(Step {
            violation,
            linear_violation,
            slope,
            augmented: augmentation > 0.0,
        }))
    }

    /// The l1 merit's penalty after a QP with multipliers of size
    /// `multiplier_norm` whose model needs at least `model_penalty`.
    fn update_penalty(&mut self, multiplier_norm: f64, model_penalty: f64) {
        let needed = (1.1 * multiplier_norm + 1e-8).max(model_penalty);
        // Non-monotone: a penalty far above what the current step needs makes
        // the merit see only feasibility, and the line search then cuts every
        // step that curvature moves off the constraints (measured on the
        // unicycle through multiple shooting: α ≈ 0.02 for hundreds of
        // iterations at ν = 720 when ν never decreased). Halving it, never
        // below what the step needs, keeps the step a descent direction.
        self.penalty = if self.penalty < needed {
            1.1 * needed
        } else {
            (0.5 * self.penalty).max(1.1 * needed)
        }
        .max(self.elastic_penalty)
        .min(self.s.max_penalty);
    }

    /// The step from the stage-form QP (Riccati), with the exact Hessian
    /// blocks unchanged (`shifted`: plus the least `δ I` that makes the QP
    /// convex on the dynamics' null space); when the recursion proves that
    /// QP infeasible (an inconsistent linearisation), the same QP with its
    /// stage rows soft at the elastic penalty. `None` when there is no
    /// staged QP or it did not solve this one (Clarabel takes it then).
    fn staged_subproblem(&mut self, stats: &mut IterationStats, kind: StagedModel) -> Option<Step> {
        let mut warm = std::mem::take(&mut self.warm_qp);
        let (s, data) = (self.s, self.data);
        let w = &mut *self.w;
        w.last_staged = false;
        let qp = w.staged.as_mut()?;
        let shifted = kind == StagedModel::Shifted;
        let trust = match kind {
            StagedModel::Trust(radius) => radius,
            StagedModel::Exact | StagedModel::Shifted => f64::INFINITY,
        };
        qp.set_radius(trust);
        qp.set_soft(f64::INFINITY);
        stats.trust_radius = if trust.is_finite() { trust } else { 0.0 };
        let v = &mut w.v;
        let exact = s.hessian.is_evaluated();
        if exact {
            w.blocks.load(&v.hess);
        }
        let mut shift = 0.0;
        let mut attempt = |qp: &mut StagedQp,
                           blocks: &BlockHessian,
                           stats: &mut IterationStats,
                           convexify: bool| {
            if !qp.set_matrices(blocks, &v.grad, &v.jac) {
                return None;
            }
            qp.set_rhs(data, &v.z, &v.g);
            if convexify {
                shift = qp.convexify()?;
                stats.hessian_shift = shift;
            }
            let status = qp.solve(std::mem::take(&mut warm)).ok();
            stats.qp_iterations += qp.iterations;
            status.map(|st| (st, qp.regularisation()))
        };
        let mut status = attempt(qp, &w.blocks, stats, shifted);
        // Proven infeasible: the elastic QP of the exact blocks, at the
        // penalty Clarabel's elastic QP would get. Not after the shifted
        // QP (the last staged model before Clarabel's): the shift's short
        // steps there left the car from (0, 0.5, π) infeasible on every
        // branch.
        let elastic_rho = (self.elastic_staged
            && kind != StagedModel::Shifted
            && matches!(status, Some((StagedStatus::Infeasible, _))))
        .then(|| elastic_penalty(self.penalty, self.elastic_penalty, &v.grad, s.max_penalty));
        let elastic = elastic_rho.is_some();
        if let Some(rho) = elastic_rho {
            // Without the trust region, as Clarabel's elastic QP would take
            // it (the box is what put the rows out of reach; inside it the
            // car's elastic steps shrank the radius until the solve ended
            // infeasible).
            qp.set_radius(f64::INFINITY);
            stats.trust_radius = 0.0;
            qp.set_soft(rho);
            status = attempt(qp, &w.blocks, stats, shifted);
        }
        // Not a strict local minimum of the QP (its last Newton system
        // needed a shift), or not solved for want of curvature: the blocks'
        // negative eigenvalues mirrored, as the Clarabel path does last, and
        // the recursion again.
        let retry = match status {
            Some((st, shift)) if st.is_success() => shift > 0.0,
            Some((StagedStatus::Infeasible, _)) | None => false,
            Some(_) => true,
        };
        let unmodified = exact && !shifted && !retry;
        if retry && exact && !shifted {
            let c = w.blocks.convexify(s.min_curvature);
            stats.modified_eigenvalues = c.modified_eigenvalues;
            status = attempt(qp, &w.blocks, stats, false);
        }
        if !status.is_some_and(|(st, shift)| st.is_success() && shift == 0.0) {
            stats.qp_fallback = true;
            stats.staged_failed = true;
            return None;
        }
        let linear_violation = match elastic_rho {
            Some(rho) => {
                stats.elastic = true;
                self.elastic_penalty = rho;
                self.penalty = self.penalty.max(rho);
                qp.soft_violation()
            }
            None => 0.0,
        };
        qp.read(&mut v.d, &mut v.lambda_qp, &mut v.lower_qp, &mut v.upper_qp);
        let violation = l1_violation(data, &v.g);
        let slope = dot(&v.grad, &v.d);
        // The model's curvature counts only when positive (Nocedal & Wright,
        // 18.36): the exact Hessian may be indefinite off the null space.
        let curvature = (w.blocks.quadratic_form(&v.d) + shift * dot(&v.d, &v.d)).max(0.0);
        let reduction = violation - linear_violation;
        let least = if elastic {
            1e-14 * (1.0 + violation)
        } else {
            1e-14
        };
        let model_penalty = if reduction > least {
            (slope + 0.5 * curvature) / (0.9 * reduction)
        } else {
            0.0
        };
        let multiplier_norm = inf_norm(&v.lambda_qp);
        w.last_staged = true;
        self.update_penalty(multiplier_norm, model_penalty);
        Some(Step {
            violation,
            linear_violation,
            slope,
            // An exact-Hessian step whose full length the line search refuses
            // is tried again on the shifted QP, then on Clarabel's models,
            // before it is cut (far from a solution, or where the
            // multipliers are not unique, a convex model's step is often the
            // better one).
            augmented: unmodified || shifted || trust.is_finite(),
        })
    }

    /// Backtracks along the step (filter or merit), with a second-order
    /// correction when the full step is refused.
    fn line_search(
        &mut self,
        step: &Step,
        stats: &mut IterationStats,
        model: Model,
    ) -> Result<Search, Stop> {
        let s = self.s;
        let line_search =
            s.globalisation != Globalisation::FullStep && !s.real_time_iteration && !self.full_step;
        let mut use_filter = s.globalisation == Globalisation::Filter;
        let (f0, violation, gd) = (self.objective, step.violation, step.slope);
        let merit = f0 + self.penalty * violation;
        let slope = gd - self.penalty * (violation - step.linear_violation);
        // Differences of the merit below round-off cannot decide.
        let noise = 1e2 * f64::EPSILON * merit.abs().max(1.0);
        let mut alpha = 1.0;
        let mut kind = StepKind::Newton;
        let mut tried_correction = false;
        loop {
            self.set_trial(alpha, kind);
            let Some((f_trial, viol_trial)) = self.evaluate_trial()? else {
                if !line_search {
                    return Err(Stop::Eval);
                }
                alpha *= 0.5;
                kind = StepKind::Newton;
                if alpha < MIN_STEP {
                    return Ok(Search::Failed);
                }
                self.check_time()?;
                continue;
            };
            let merit_trial = f_trial + self.penalty * viol_trial;
            let within_noise = -slope * alpha <= noise && merit_trial <= merit + noise;
            let step_alpha = if kind == StepKind::Corrected {
                1.0
            } else {
                alpha
            };
            // Ipopt's `obj_max_inc`: a trial whose objective grows by more
            // than five orders of magnitude is a jump across a singularity of
            // the model, whatever it does for the violation (seen: the car's
            // S2 terminal cost, 58 → 2e27 on a step of 0.09 that the filter
            // took for progress).
            let blown_up = f_trial - f0 > 1e5 * f0.abs().max(1.0);
            let verdict = if blown_up {
                Verdict::Rejected
            } else if use_filter {
                self.w
                    .filter
                    .judge(violation, f0, gd, step_alpha, viol_trial, f_trial)
            } else if merit_trial <= merit + ARMIJO * alpha * slope.min(0.0) {
                Verdict::Objective
            } else {
                Verdict::Rejected
            };
            if !line_search || (within_noise && !blown_up) || verdict.is_accepted() {
                if use_filter && verdict == Verdict::Violation {
                    self.w.filter.add(violation, f0);
                }
                stats.second_order_correction = kind == StepKind::Corrected;
                return Ok(Search::Accepted {
                    objective: f_trial,
                    alpha: step_alpha,
                });
            }
            if alpha == 1.0 && s.second_order_correction && !tried_correction {
                tried_correction = true;
                if let Some(corrected) = self.second_order_correction(stats.elastic)? {
                    stats.qp_iterations += corrected;
                    kind = StepKind::Corrected;
                    continue;
                }
            }
            // The augmented model's full step failed: before cutting it, try
            // the mirrored model's step (far from a solution it is often the
            // better one; near one the augmented step is accepted and keeps
            // the fast local rate).
            if step.augmented && model != Model::Mirrored {
                return Ok(Search::TryMirrored);
            }
            // Safeguarded quadratic interpolation of the merit along d.
            let curvature = merit_trial - merit - slope * alpha;
            alpha = if kind == StepKind::Corrected {
                0.5
            } else if curvature <= 0.0 {
                0.5 * alpha
            } else {
                (-slope * alpha * alpha / (2.0 * curvature)).clamp(0.1 * alpha, 0.5 * alpha)
            };
            kind = StepKind::Newton;
            if alpha < MIN_STEP {
                if !use_filter {
                    return Ok(Search::Failed);
                }
                // The filter refused every length: judge the same direction
                // by the merit function instead.
                use_filter = false;
                alpha = 1.0;
                tried_correction = false;
            }
            self.check_time()?;
        }
    }

    /// Moves to the accepted trial point: primal, duals, derivatives and
    /// (BFGS) curvature.
    fn accept(
        &mut self,
        objective: f64,
        alpha: f64,
        stats: &mut IterationStats,
        before: Residuals,
    ) -> Result<(), Stop> {
        let (s, data) = (self.s, self.data);
        self.take_step(objective);
        let v = &mut self.w.v;
        required(self.nlp.gradient(&v.z, &mut v.grad_new))?;
        required(self.nlp.jacobian(&v.z, &mut v.jac_new))?;
        let model = s.hessian;
        match model {
            HessianModel::Exact | HessianModel::GaussNewton => {
                // Gauss–Newton weighs the constraints' curvature by zero.
                let weights = if model == HessianModel::GaussNewton {
                    &v.no_multipliers
                } else {
                    &v.lambda
                };
                required(self.nlp.hessian(&v.z, weights, &mut v.hess))?
            }
            HessianModel::DampedBfgs => {
                lagrangian_gradient(data, &v.grad_new, &v.jac_new, &v.lambda, &mut v.y);
                lagrangian_gradient(data, &v.grad, &v.jac, &v.lambda, &mut v.work);
                for (y, old) in v.y.iter_mut().zip(&v.work) {
                    *y -= old;
                }
                stats.damped_blocks = self.w.blocks.bfgs_update(&v.s, &v.y);
            }
        }
        let v = &mut self.w.v;
        std::mem::swap(&mut v.grad, &mut v.grad_new);
        std::mem::swap(&mut v.jac, &mut v.jac_new);
        stats.step_norm = inf_norm(&v.s);
        stats.step_length = alpha;
        self.iterations += 1;
        // A quasi-Newton matrix that only allows negligible steps far from
        // stationarity has lost the curvature's scale: restart it.
        if s.hessian == HessianModel::DampedBfgs
            && stats.step_norm <= 1e-8 * (1.0 + inf_norm(&v.z))
            && before.dual() > 1e2 * s.common.tolerance
        {
            self.w.blocks.set_identity(1.0);
            stats.bfgs_reset = true;
        }
        Ok(())
    }

    /// Moves the primal point and the multipliers to the accepted trial
    /// (the step taken is left in `s`), without evaluating anything there.
    fn take_step(&mut self, objective: f64) {
        let v = &mut self.w.v;
        for ((s, t), z) in v.s.iter_mut().zip(&v.trial).zip(&v.z) {
            *s = t - z;
        }
        std::mem::swap(&mut v.z, &mut v.trial);
        std::mem::swap(&mut v.g, &mut v.g_trial);
        self.objective = objective;
        // The QP's multipliers are the new estimates whatever the primal
        // step length (a short step must not stall the duals).
        v.lambda.copy_from_slice(&v.lambda_qp);
        v.lower.copy_from_slice(&v.lower_qp);
        v.upper.copy_from_slice(&v.upper_qp);
    }

    /// Solves the staged QP at the prepared point, whose solution the
    /// feedback's QP starts from: the two differ by the measured initial
    /// state alone, so the feedback's interior point converges in two or
    /// three iterations instead of a cold start's dozen (measured on the
    /// quadratic unicycle, N = 20). Nothing to do without a staged QP or
    /// when this one does not solve (`false`): the feedback then starts
    /// cold.
    fn solve_prediction_qp(&mut self) -> bool {
        self.w.staged.is_some()
            && self
                .staged_subproblem(&mut IterationStats::default(), StagedModel::Exact)
                .is_some()
    }

    /// The feedback phase of a prepared real-time iteration: the
    /// constraints, their Jacobian and the gradient at the prepared point
    /// with the NLP as it is now, one QP with the prepared Hessian, its
    /// full step.
    fn feedback_step(&mut self) -> Result<Status, Stop> {
        {
            let v = &mut self.w.v;
            required(self.nlp.gradient(&v.z, &mut v.grad))?;
            required(self.nlp.jacobian(&v.z, &mut v.jac))?;
            required(self.nlp.constraints(&v.z, &mut v.g))?;
        }
        self.w.filter.reset(l1_violation(self.data, &self.w.v.g));
        self.w.filter.start_iteration();
        let mut stats = IterationStats::default();
        let model = if self.w.staged.is_some() {
            Model::Staged
        } else {
            Model::Convexified
        };
        let Some(step) = self.subproblem(&mut stats, model)? else {
            self.record(stats);
            return Ok(Status::NumericalError);
        };
        let Search::Accepted { objective, alpha } = self.line_search(&step, &mut stats, model)?
        else {
            self.record(stats);
            return Ok(Status::NumericalError);
        };
        self.take_step(objective);
        stats.objective = objective;
        stats.step_norm = inf_norm(&self.w.v.s);
        stats.step_length = alpha;
        stats.penalty = self.penalty;
        self.iterations = 1;
        self.record(stats);
        Ok(Status::MaxIterations)
    }

    /// Solves the last QP again with `g(z + d) − J d` in place of `g`, and
    /// stores `z + d̂`'s step in `s`. Returns the QP iterations, or `None`
    /// if the corrected QP failed.
    fn second_order_correction(&mut self, elastic: bool) -> Result<Option<u32>, Stop> {
        let data = self.data;
        let w = &mut *self.w;
        let v = &mut w.v;
        v.g_soc.copy_from_slice(&v.g_trial);
        for ((&r, &c), &j) in data.jac_rows.iter().zip(&data.jac_cols).zip(&v.jac) {
            v.g_soc[r] -= j * v.d[c];
        }
        if w.last_staged {
            // The staged QP as last solved (its stage rows soft if that
            // step was elastic).
            let Some(qp) = w.staged.as_mut() else {
                return Ok(None);
            };
            qp.set_rhs(data, &v.z, &v.g_soc);
            return Ok(match qp.solve(false) {
                Ok(st) if st.is_success() => {
                    qp.read_step(&mut v.s);
                    Some(qp.iterations)
                }
                _ => None,
            });
        }
        let qp = if elastic {
            match w.elastic.as_mut() {
                Some(q) => q,
                None => return Ok(None),
            }
        } else {
            &mut w.normal
        };
        qp.set_rhs(data, &v.z, &v.g_soc);
        let status = qp.solve().map_err(Stop::Backend)?;
        out_of_time(status)?;
        if status != QpStatus::Solved {
            return Ok(None);
        }
        v.s.copy_from_slice(qp.step());
        Ok(Some(qp.iterations))
    }
}

/// The elastic QP's penalty: at least the merit's, the last elastic one
/// and ten times the gradient's largest entry (so the l1 penalty can beat
/// the objective's pull), at most `max_penalty`.
fn elastic_penalty(merit: f64, last: f64, grad: &[f64], max_penalty: f64) -> f64 {
    merit
        .max(last)
        .max(10.0 * inf_norm(grad).max(1.0))
        .min(max_penalty)
}

/// The diagonal shifts tried when a QP fails.
struct Stiffening {
    scale: f64,
    total: f64,
    tries: usize,
}

impl Stiffening {
    fn new(p_max: f64) -> Self {
        Self {
            scale: p_max.max(1.0),
            total: 0.0,
            tries: 0,
        }
    }

    /// Adds the next shift to `P`; `false` when all were tried.
    fn next(&mut self, p: &mut QpHessian) -> bool {
        if self.tries == 3 {
            return false;
        }
        let target = self.scale * 1e-2 * 100f64.powi(self.tries as i32);
        p.add_to_diagonal(target - self.total);
        self.total = target;
        self.tries += 1;
        true
    }
}

/// The staged QPs a step is tried on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StagedModel {
    /// The exact Hessian blocks.
    Exact,
    /// The exact blocks, the controls' steps within this radius.
    Trust(f64),
    /// The blocks plus the least `δ I` that makes the QP convex.
    Shifted,
}

/// How many trust radii a refused exact staged step is tried with.
const TRUST_RADII: usize = 3;

/// Each trust radius, as a fraction of the control step last refused.
const TRUST_SHRINK: f64 = 0.25;

/// A step taken whole with its control step at this fraction of the
/// radius or more grows the radius by [`TRUST_GROW`].
const TRUST_AT_RADIUS: f64 = 0.9;

/// The growth of the trust radius after a whole step at the radius.
const TRUST_GROW: f64 = 2.0;

/// The smallest trust radius tried; below it the shifted QP comes next.
const MIN_TRUST_RADIUS: f64 = 1e-8;

/// The Hessian models a step is tried with, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Model {
    /// The staged QP with the exact Hessian blocks (Riccati).
    Staged,
    /// The same QP with its controls' steps in a box, the `k`-th radius
    /// tried, each a fraction of the last refused step (Riccati).
    StagedTrust(u8),
    /// The staged QP with the least `δ I` that makes it convex (Riccati).
    StagedShifted,
    /// Clarabel's QP with `W`, augmented or shifted as `QpHessian` finds.
    Convexified,
    /// Clarabel's QP with the blocks' negative eigenvalues mirrored.
    Mirrored,
}

impl Model {
    /// The model tried after this one's full step is refused.
    fn next(self, trust_region: bool) -> Self {
        match self {
            Model::Staged if trust_region => Model::StagedTrust(0),
            Model::Staged => Model::StagedShifted,
            Model::StagedTrust(k) if usize::from(k) + 1 < TRUST_RADII => Model::StagedTrust(k + 1),
            Model::StagedTrust(_) => Model::StagedShifted,
            Model::StagedShifted => Model::Convexified,
            Model::Convexified | Model::Mirrored => Model::Mirrored,
        }
    }
}

/// Which direction a trial point lies along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StepKind {
    /// `z + α d`.
    Newton,
    /// `z + d̂`, the second-order correction (stored in `s`).
    Corrected,
}

impl Solver for SqpSolver {
    fn name(&self) -> &'static str {
        match self.settings.qp_solver {
            QpSolverChoice::Auto => crate::NAME,
            QpSolverChoice::Clarabel => "sqp-clarabel",
            QpSolverChoice::Riccati => "sqp-riccati",
        }
    }

    fn settings(&self) -> &CommonSettings {
        &self.settings.common
    }

    fn settings_mut(&mut self) -> &mut CommonSettings {
        &mut self.settings.common
    }

    /// Pure Rust with no shared state: a fresh solver with the settings
    /// (the observer stays with this one).
    fn fork(&self) -> Option<Box<dyn Solver>> {
        Some(Box::new(Self {
            settings: self.settings.clone(),
            observer: None,
            history: Vec::new(),
            work: None,
            data: ProblemDataCache::default(),
            prepared: None,
        }))
    }

    fn solve_within(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
        limits: SolveLimits,
    ) -> Result<Solution, SolveError> {
        let mut out = Solution::default();
        self.solve_within_into(nlp, warm_start, limits, &mut out)?;
        Ok(out)
    }

    fn solve_within_into(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
        limits: SolveLimits,
        out: &mut Solution,
    ) -> Result<(), SolveError> {
        let start = Instant::now();
        self.prepared = None;
        let (data, work) = set_up(
            &self.settings,
            &mut self.data,
            &mut self.work,
            nlp,
            warm_start,
        )?;
        self.history.clear();
        let limits = RunLimits {
            deadline: limits.deadline(&self.settings.common, start),
            max_iterations: limits.max_iterations(&self.settings.common),
            full_step: false,
        };
        let observer = self.observer.as_mut();
        let mut run = Run::new(
            &self.settings,
            data,
            work,
            nlp,
            &mut self.history,
            observer,
            limits,
        );
        let outcome = run.iterate(warm_start);
        let (iterations, counts, objective) = (run.iterations, run.nlp.counts, run.objective);
        let status = self.status_of(outcome)?;
        self.write_solution(out, status, objective, iterations, counts, start)
    }

    fn splits_real_time_iteration(&self) -> bool {
        true
    }

    /// Evaluates `f`, `g`, `∇f`, the Jacobian and the Hessian model at
    /// `warm_start` (clamped into the bounds), as the first iteration of a
    /// solve does.
    fn prepare(&mut self, nlp: &mut dyn Nlp, warm_start: &WarmStart) -> Result<(), SolveError> {
        self.prepared = None;
        let (data, work) = set_up(
            &self.settings,
            &mut self.data,
            &mut self.work,
            nlp,
            Some(warm_start),
        )?;
        self.history.clear();
        let limits = RunLimits::REAL_TIME_PHASE;
        let observer = self.observer.as_mut();
        let mut run = Run::new(
            &self.settings,
            data,
            work,
            nlp,
            &mut self.history,
            observer,
            limits,
        );
        let outcome = run.start(Some(warm_start));
        let qp_solved = outcome.is_ok() && run.solve_prediction_qp();
        let objective = run.objective;
        self.prepared = Some(
            match self.status_of(outcome.map(|()| Status::MaxIterations))? {
                Status::EvaluationError => Preparation::Failed(Status::EvaluationError),
                _ => Preparation::Ready {
                    objective,
                    qp_solved,
                },
            },
        );
        Ok(())
    }

    /// One full step from the prepared point: `g`, its Jacobian and `∇f`
    /// evaluated again there (the measured initial state enters them; they
    /// cost about an eighth of the Hessian on the paper's unicycle), the
    /// prepared Hessian kept. The QP is the staged one where it solves,
    /// else Clarabel's convexified model, as in [`Solver::solve`].
    fn feedback(&mut self, nlp: &mut dyn Nlp) -> Result<Solution, SolveError> {
        let mut out = Solution::default();
        self.feedback_into(nlp, &mut out)?;
        Ok(out)
    }

    fn feedback_into(&mut self, nlp: &mut dyn Nlp, out: &mut Solution) -> Result<(), SolveError> {
        let start = Instant::now();
        let not_prepared = SolveError::NotPrepared {
            backend: crate::NAME,
        };
        let Some(preparation) = self.prepared.take() else {
            return Err(not_prepared);
        };
        let data = self.data.refresh(nlp)?;
        let Some(work) = self.work.as_mut().filter(|w| w.key.matches(data)) else {
            return Err(not_prepared);
        };
        let (objective, qp_solved) = match preparation {
            Preparation::Ready {
                objective,
                qp_solved,
            } => (objective, qp_solved),
            Preparation::Failed(status) => {
                let counts = Default::default();
                return self.write_solution(out, status, f64::NAN, 0, counts, start);
            }
        };
        self.history.clear();
        let limits = RunLimits::REAL_TIME_PHASE;
        let observer = self.observer.as_mut();
        let mut run = Run::new(
            &self.settings,
            data,
            work,
            nlp,
            &mut self.history,
            observer,
            limits,
        );
        run.objective = objective;
        run.warm_qp = qp_solved;
        let outcome = run.feedback_step();
        let (iterations, counts, objective) = (run.iterations, run.nlp.counts, run.objective);
        let status = self.status_of(outcome)?;
        self.write_solution(out, status, objective, iterations, counts, start)
    }
}

impl SqpSolver {
    /// The status of an iteration's outcome; a backend failure or a
    /// callback's panic is an error, and the workspace (possibly
    /// mid-update) is rebuilt next time.
    fn status_of(&mut self, outcome: Result<Status, Stop>) -> Result<Status, SolveError> {
        match outcome {
            Ok(status) => Ok(status),
            Err(Stop::Eval) => Ok(Status::EvaluationError),
            Err(Stop::TimeLimit) => Ok(Status::TimeLimit),
            Err(Stop::Backend(e)) => {
                self.work = None;
                Err(e)
            }
            Err(Stop::Panic(message)) => {
                self.work = None;
                Err(SolveError::CallbackPanicked {
                    backend: crate::NAME,
                    message,
                })
            }
        }
    }

    /// The solution at the workspace's current point, into `out` (its
    /// vectors reused).
    fn write_solution(
        &self,
        out: &mut Solution,
        status: Status,
        objective: f64,
        iterations: usize,
        evaluations: EvalCounts,
        start: Instant,
    ) -> Result<(), SolveError> {
        let (Some(v), Some(data)) = (work_vectors(&self.work), self.data.current()) else {
            return Err(SolveError::Backend {
                backend: crate::NAME,
                message: "workspace missing".to_string(),
            });
        };
        let copy = |to: &mut Vec<f64>, from: &[f64]| {
            to.clear();
            to.extend_from_slice(from);
        };
        out.status = status;
        copy(&mut out.z, &v.z);
        copy(&mut out.lambda, &v.lambda);
        copy(&mut out.z_lower_multipliers, &v.lower);
        copy(&mut out.z_upper_multipliers, &v.upper);
        out.objective = objective;
        out.max_violation = data.max_violation(&v.z, &v.g);
        out.stats = SolverStats {
            iterations,
            solve_time: start.elapsed(),
            evaluations,
        };
        Ok(())
    }
}

/// Reads `nlp`'s static data and checks the settings and the warm start;
/// keeps the workspace when the structure and QP choice match, else builds
/// it; resets the QPs so that each solve starts from the same state (one
/// symbolic factorisation per solve; the iterations update values in
/// place) and the convexifications (Clarabel's and the staged QP's shift)
/// forget their warm starts.
fn set_up<'a>(
    settings: &SqpSettings,
    cache: &'a mut ProblemDataCache,
    work: &'a mut Option<Workspace>,
    nlp: &mut dyn Nlp,
    warm_start: Option<&WarmStart>,
) -> Result<(&'a NlpProblemData, &'a mut Workspace), SolveError> {
    settings.validate()?;
    let data = cache.refresh(nlp)?;
    if let Some(ws) = warm_start {
        ws.validate(data.dims)?;
    }
    let choice = settings.qp_solver;
    if work
        .as_ref()
        .is_none_or(|w| !w.key.matches(data) || w.choice != choice)
    {
        *work = None;
        let key = StructureKey::of(data);
        let wants_stages = choice != QpSolverChoice::Clarabel;
        let stages = if wants_stages { nlp.stages() } else { None };
        *work = Some(Workspace::new(data, key, settings, stages.as_ref())?);
    }
    let Some(w) = work.as_mut() else {
        return Err(SolveError::Backend {
            backend: crate::NAME,
            message: "workspace missing".to_string(),
        });
    };
    w.normal.reset();
    if let Some(e) = w.elastic.as_mut() {
        e.reset();
    }
    w.hessian.reset();
    if let Some(q) = w.staged.as_mut() {
        q.reset();
    }
    Ok((data, w))
}

fn work_vectors(w: &Option<Workspace>) -> Option<&Vectors> {
    w.as_ref().map(|w| &w.v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use recede_nlp::examples::Hs071;

    #[test]
    fn a_structure_key_matches_its_own_data_and_no_other_layout() {
        let d = NlpProblemData::read(&Hs071::new()).expect("valid");
        let key = StructureKey::of(&d);
        assert!(key.matches(&d));
        let mut bounds = d.clone();
        bounds.zu[0] = f64::INFINITY; // a finite bound made infinite
        assert!(!key.matches(&bounds));
        let mut equality = d.clone();
        equality.gu[0] = equality.gl[0]; // the inequality made an equality
        assert!(!key.matches(&equality));
        let mut moved = d.clone();
        moved.zl[0] -= 0.5; // the same kinds of bounds elsewhere
        assert!(key.matches(&moved));
        let mut structure = d;
        structure.hess_rows[0] += 1;
        assert!(!key.matches(&structure));
    }
}
