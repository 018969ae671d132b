//! The bench matrix and how one configuration is measured.
//!
//! Open loop: one OCP per terminal branch, solved cold from the NLP's
//! default guess and warm (re-targeted one interval along the cold plan,
//! the cold plan shifted, its multipliers passed), each repeated up to
//! `max_repeats` times but no longer than 2 s. Closed loop: one
//! [`recede::mpc::Mpc`] run with the real-time budget.
//!
//! Timing runs are isolated by running one configuration at a time in one
//! process (no two timed solves share the machine's two cores), building
//! every NLP afresh, and keeping the solver objects of one configuration
//! only.

use std::time::{Duration, Instant};

use recede::models::design::{Design, TerminalSet};
use recede::mpc::{Mpc, MpcSettings};
use recede::nlp::{Solution, Solver, WarmStart};
use recede::ocp::{Ocp, OcpNlp, Transcription, paper};

use crate::results::{BenchSettings, ClosedLoopRecord, OcpRecord, Record, median_p95};

type Error = Box<dyn std::error::Error>;

/// A model and its design variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// The unicycle with the project's full-state design.
    UnicycleFullState,
    /// The unicycle with `L = W = x² + y² + θ²` and the paper's terminal set.
    UnicycleQuadratic,
    /// The car-like vehicle, the paper's design in its five branches.
    Car,
    /// The car with S1 ∪ S2 parametrised by turning angle and arc length
    /// (the same set and W; the closed loop's form).
    CarCurvature,
}

impl Model {
    /// `unicycle` or `car`.
    pub fn name(self) -> &'static str {
        match self {
            Model::UnicycleFullState | Model::UnicycleQuadratic => "unicycle",
            Model::Car | Model::CarCurvature => "car",
        }
    }

    /// The `variant` field.
    pub fn variant(self) -> &'static str {
        match self {
            Model::UnicycleFullState => "full-state",
            Model::UnicycleQuadratic => "quadratic",
            Model::Car => "paper",
            Model::CarCurvature => "curvature",
        }
    }
}

/// Open or closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// One OCP per branch, cold and warm.
    OpenLoop,
    /// One closed-loop run.
    ClosedLoop,
}

/// One configuration of the matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Open or closed loop.
    pub kind: Kind,
    /// Model and variant.
    pub model: Model,
    /// Transcription.
    pub transcription: Transcription,
    /// Backend name.
    pub solver: &'static str,
    /// Intervals N.
    pub n: usize,
    /// Initial state.
    pub x0: [f64; 3],
}

impl Job {
    /// A one-line description for the progress bar.
    pub fn label(&self) -> String {
        format!(
            "{:?} {}/{} {} {} N={} x0={:?}",
            self.kind,
            self.model.name(),
            self.model.variant(),
            self.transcription.name(),
            self.solver,
            self.n,
            self.x0
        )
    }
}

/// Which parts of the matrix to run.
#[derive(Debug, Clone, Default)]
pub struct Filters {
    /// Model names (`unicycle`, `car`); all if empty.
    pub models: Vec<String>,
    /// Backend names; all compiled-in if empty.
    pub solvers: Vec<String>,
    /// Transcriptions; all if empty.
    pub transcriptions: Vec<Transcription>,
}

impl Filters {
    fn keep(&self, job: &Job) -> bool {
        (self.models.is_empty() || self.models.iter().any(|m| m == job.model.name()))
            && (self.solvers.is_empty()
                || self
                    .solvers
                    .iter()
                    .any(|s| s == job.solver || s == backend_of(job.solver).name))
            && (self.transcriptions.is_empty() || self.transcriptions.contains(&job.transcription))
    }
}

use std::f64::consts::{FRAC_PI_2, PI};

/// The paper's unicycle states.
pub const UNICYCLE_STARTS: [[f64; 3]; 5] = [
    [1.0, 1.0, 0.0],
    [-1.0, 0.5, FRAC_PI_2],
    [0.0, 1.0, 0.0],
    [2.0, -1.0, PI],
    [0.5, 0.0, PI],
];
/// The paper's two car cases (`y ≥ Rmin` turns left, `y < Rmin` right).
pub const CAR_STARTS: [[f64; 3]; 2] = [[0.0, 2.0, PI], [0.0, 0.5, PI]];
/// Car states no test or tuning used, run for 25 s: what the car costs a
/// step once it is at rest at the origin.
pub const CAR_UNSEEN_STARTS: [[f64; 3]; 3] =
    [[-1.5, 2.5, -FRAC_PI_2], [2.5, -0.5, 0.3], [-0.3, -0.2, 2.0]];
/// The N of the growth study.
pub const GROWTH_N: [usize; 5] = [10, 20, 50, 100, 200];

/// The configurations of a run: the `--quick` subset or the full matrix.
///
/// Full: open loop at N = 20 for every model, start, transcription and
/// backend; open loop from (1, 1, 0) for N in [`GROWTH_N`]; closed loop at
/// N = 20 for the quadratic unicycle from (1, 1, 0) and (2, −1, π) through
/// every transcription, for the full-state unicycle from every start and
/// the car from its two cases through multiple shooting; every backend.
/// Quick: open loop of the full-state unicycle from (1, 1, 0) at N = 20
/// and the growth study to N = 50 through multiple shooting; closed loop of
/// the quadratic unicycle from (1, 1, 0) and (2, −1, π) (and, for the
/// augmented-Lagrangian backend, through single shooting too); every
/// backend.
/// Every closed-loop SQP job has a real-time-iteration twin, [`SQP_RTI`];
/// the car's open loop runs in both terminal-set forms, its closed loop in
/// the curvature form at δ = T/N over 20 s; the full run adds the car from
/// [`CAR_UNSEEN_STARTS`] over 25 s (Ipopt and the SQP) and the SQP with
/// the car's branches in turn ([`SQP_SERIAL`]) from its two cases.
pub fn plan(quick: bool, solvers: &[&'static str], filters: &Filters) -> Vec<Job> {
    let mut jobs = Vec::new();
    let open = |model, transcription, solver, n, x0| Job {
        kind: Kind::OpenLoop,
        model,
        transcription,
        solver,
        n,
        x0,
    };
    let ms = Transcription::MultipleShooting;
    if quick {
        for &s in solvers {
            for t in Transcription::ALL {
                jobs.push(open(Model::UnicycleFullState, t, s, 20, UNICYCLE_STARTS[0]));
            }
            for n in [10, 50] {
                jobs.push(open(Model::UnicycleFullState, ms, s, n, UNICYCLE_STARTS[0]));
            }
            for x0 in [UNICYCLE_STARTS[0], UNICYCLE_STARTS[3]] {
                jobs.push(Job {
                    kind: Kind::ClosedLoop,
                    ..open(Model::UnicycleQuadratic, ms, s, 20, x0)
                });
                // The first-order backend's own ground.
                if s == "argmin-lbfgs" {
                    jobs.push(Job {
                        kind: Kind::ClosedLoop,
                        ..open(
                            Model::UnicycleQuadratic,
                            Transcription::SingleShooting,
                            s,
                            20,
                            x0,
                        )
                    });
                }
            }
        }
    } else {
        for &s in solvers {
            for t in Transcription::ALL {
                for model in [Model::UnicycleFullState, Model::UnicycleQuadratic] {
                    for x0 in UNICYCLE_STARTS {
                        jobs.push(open(model, t, s, 20, x0));
                    }
                }
                for x0 in CAR_STARTS {
                    jobs.push(open(Model::Car, t, s, 20, x0));
                    jobs.push(open(Model::CarCurvature, t, s, 20, x0));
                }
                for n in GROWTH_N.into_iter().filter(|&n| n != 20) {
                    jobs.push(open(Model::UnicycleFullState, t, s, n, UNICYCLE_STARTS[0]));
                }
            }
            for t in Transcription::ALL {
                for x0 in [UNICYCLE_STARTS[0], UNICYCLE_STARTS[3]] {
                    jobs.push(Job {
                        kind: Kind::ClosedLoop,
                        ..open(Model::UnicycleQuadratic, t, s, 20, x0)
                    });
                }
            }
            for x0 in UNICYCLE_STARTS {
                jobs.push(Job {
                    kind: Kind::ClosedLoop,
                    ..open(Model::UnicycleFullState, ms, s, 20, x0)
                });
            }
            for x0 in CAR_STARTS {
                jobs.push(Job {
                    kind: Kind::ClosedLoop,
                    ..open(Model::CarCurvature, ms, s, 20, x0)
                });
            }
            if ["ipopt", "sqp"].contains(&s) {
                for x0 in CAR_UNSEEN_STARTS {
                    jobs.push(Job {
                        kind: Kind::ClosedLoop,
                        ..open(Model::CarCurvature, ms, s, 20, x0)
                    });
                }
            }
        }
        // The car's three branches in turn from the paper's states, beside
        // the default (side by side where the backend forks).
        let serial: Vec<Job> = jobs
            .iter()
            .filter(|j| {
                j.kind == Kind::ClosedLoop && j.solver == "sqp" && CAR_STARTS.contains(&j.x0)
            })
            .map(|j| Job {
                solver: SQP_SERIAL,
                ..j.clone()
            })
            .collect();
        jobs.extend(serial);
    }
    // Real-time iteration where the backend offers it: the SQP at three
    // iterations per warm step, beside its full solves.
    let rti: Vec<Job> = jobs
        .iter()
        .filter(|j| j.kind == Kind::ClosedLoop && j.solver == "sqp")
        .map(|j| Job {
            solver: SQP_RTI,
            ..j.clone()
        })
        .collect();
    jobs.extend(rti);
    // Real-time iteration in two phases (one prepared QP per warm step) on
    // the like-for-like rows: the quadratic unicycle by multiple shooting.
    let prepared: Vec<Job> = jobs
        .iter()
        .filter(|j| {
            j.kind == Kind::ClosedLoop
                && j.solver == "sqp"
                && j.model == Model::UnicycleQuadratic
                && j.transcription == Transcription::MultipleShooting
        })
        .map(|j| Job {
            solver: SQP_RTI_PREPARED,
            ..j.clone()
        })
        .collect();
    jobs.extend(prepared);
    // The Riccati QP solver needs stages: multiple shooting only.
    jobs.retain(|j| {
        filters.keep(j)
            && (j.solver != "sqp-riccati" || j.transcription == Transcription::MultipleShooting)
    });
    jobs
}

/// The SQP with real-time iteration (three iterations per warm step), a
/// closed-loop-only pseudo-backend of the bench.
pub const SQP_RTI: &str = "sqp-rti3";

/// The SQP's real-time iteration in two phases (one QP per warm step, the
/// Hessian prepared between steps), a closed-loop-only pseudo-backend.
pub const SQP_RTI_PREPARED: &str = "sqp-rti1-prepared";

/// The SQP solving the car's branches one after the other (the default
/// solves them side by side), a closed-loop-only pseudo-backend.
pub const SQP_SERIAL: &str = "sqp-serial";

/// How a bench solver name runs: the backend, its iterations per warm
/// step, whether it solves the branches side by side and whether its
/// real-time iteration is prepared between steps.
struct BenchBackend<'a> {
    name: &'a str,
    iterations_per_step: Option<usize>,
    parallel_branches: bool,
    prepared_feedback: bool,
}

fn backend_of(name: &str) -> BenchBackend<'_> {
    let plain = BenchBackend {
        name,
        iterations_per_step: None,
        parallel_branches: true,
        prepared_feedback: false,
    };
    match name {
        SQP_RTI => BenchBackend {
            name: "sqp",
            iterations_per_step: Some(3),
            ..plain
        },
        SQP_RTI_PREPARED => BenchBackend {
            name: "sqp",
            iterations_per_step: Some(1),
            prepared_feedback: true,
            ..plain
        },
        SQP_SERIAL => BenchBackend {
            name: "sqp",
            parallel_branches: false,
            ..plain
        },
        _ => plain,
    }
}

fn solver(
    name: &str,
    settings: &BenchSettings,
    limit: Option<f64>,
) -> Result<Box<dyn Solver>, Error> {
    let mut s = recede::solver(backend_of(name).name)?;
    let common = s.settings_mut();
    common.tolerance = settings.tolerance;
    common.constraint_tolerance = settings.tolerance;
    common.time_limit = limit.map(Duration::from_secs_f64);
    Ok(s)
}

/// Solves up to `settings.max_repeats` times (fewer once 2 s are spent);
/// the last solution and the record.
fn repeated(
    solver: &mut dyn Solver,
    settings: &BenchSettings,
    mut solve: impl FnMut(&mut dyn Solver) -> Result<Solution, Error>,
) -> Result<(Solution, OcpRecord), Error> {
    let (mut times, mut spent, mut last) = (Vec::new(), Duration::ZERO, None);
    while times.len() < settings.max_repeats && spent < Duration::from_secs(2) {
        let start = Instant::now();
        let sol = solve(solver)?;
        spent += start.elapsed();
        times.push(sol.stats.solve_time.as_secs_f64() * 1e3);
        last = Some(sol);
    }
    let sol = last.ok_or("no solve ran")?;
    let repeats = times.len();
    let (median, p95) = median_p95(&mut times);
    let record = OcpRecord {
        status: format!("{:?}", sol.status),
        objective: sol.objective,
        max_violation: sol.max_violation,
        iterations: sol.stats.iterations,
        solve_ms_median: median,
        solve_ms_p95: p95,
        repeats,
    };
    Ok((sol, record))
}

fn open_loop<D: Design>(
    job: &Job,
    ocp: &Ocp<D>,
    settings: &BenchSettings,
) -> Result<Vec<Record>, Error> {
    let mut records = Vec::new();
    let mut s = solver(job.solver, settings, Some(settings.solve_time_limit_s))?;
    let h = ocp.interval_length();
    for branch in 0..ocp.branch_count() {
        let record = |start: &str, ocp_record| Record {
            model: job.model.name().to_string(),
            variant: job.model.variant().to_string(),
            transcription: job.transcription.name(),
            solver: job.solver.to_string(),
            n_intervals: job.n,
            x0: job.x0.to_vec(),
            branch: Some(
                ocp.design().terminal_set().branches()[branch]
                    .name
                    .to_string(),
            ),
            start: start.to_string(),
            ocp: Some(ocp_record),
            closed_loop: None,
        };
        let (cold, cold_record) = repeated(s.as_mut(), settings, |s| {
            let mut nlp = OcpNlp::new(ocp, job.transcription, branch, 0.0, &job.x0)?;
            Ok(s.solve(&mut nlp, None)?)
        })?;
        records.push(record("cold", cold_record));
        // Warm: one interval later along the cold plan, as the closed loop
        // would see it (only from a plan worth following).
        if !cold.status.is_success() {
            continue;
        }
        let probe = OcpNlp::new(ocp, job.transcription, branch, 0.0, &job.x0)?;
        let x1 = probe.trajectory(&cold.z)?.states[1].clone();
        let (_, warm_record) = repeated(s.as_mut(), settings, |s| {
            let mut nlp = OcpNlp::new(ocp, job.transcription, branch, h, &x1)?;
            let ws = WarmStart {
                z: nlp.shifted_guess(&cold.z, h, None)?,
                lambda: Some(cold.lambda.clone()),
                bound_multipliers: Some((
                    cold.z_lower_multipliers.clone(),
                    cold.z_upper_multipliers.clone(),
                )),
            };
            Ok(s.solve(&mut nlp, Some(&ws))?)
        })?;
        records.push(record("warm", warm_record));
    }
    Ok(records)
}

fn closed_loop<D: Design>(
    job: &Job,
    ocp: &Ocp<D>,
    settings: &BenchSettings,
) -> Result<Vec<Record>, Error> {
    // The car samples at δ = T/N (the shifted plan is then the proof's
    // candidate) and computes its first plan before it starts.
    let car = job.model.name() == "car";
    let mpc_settings = MpcSettings {
        delta: if car {
            ocp.interval_length()
        } else {
            settings.delta
        },
        duration: match car {
            true if CAR_UNSEEN_STARTS.contains(&job.x0) => 25.0,
            true => 20.0,
            false => settings.duration_s,
        },
        transcription: job.transcription,
        budget_fraction: Some(settings.budget_fraction),
        warm_up: car,
        iterations_per_step: backend_of(job.solver).iterations_per_step,
        parallel_branches: backend_of(job.solver).parallel_branches,
        prepared_feedback: backend_of(job.solver).prepared_feedback,
        ..MpcSettings::default()
    };
    let delta = mpc_settings.delta;
    let mut mpc = Mpc::new(ocp, solver(job.solver, settings, None)?, mpc_settings)?;
    let run = mpc.run(&job.x0)?;
    let mut times: Vec<f64> = run.steps.iter().map(|s| s.solve_ms).collect();
    let mut preparations: Vec<f64> = run.steps.iter().filter_map(|s| s.preparation_ms).collect();
    let preparation_ms_median = (!preparations.is_empty()).then(|| median_p95(&mut preparations).0);
    // The car's first step is its warm-up, with a limit of its own.
    let budget_ms = 1e3 * settings.budget_fraction * delta;
    let over_budget = times
        .iter()
        .skip(usize::from(car))
        .filter(|&&t| t > budget_ms)
        .count();
    let step_ms_max_after_warm_up = times
        .iter()
        .skip(usize::from(car))
        .copied()
        .fold(0.0, f64::max);
    let max = times.iter().copied().fold(0.0, f64::max);
    let (median, p95) = median_p95(&mut times);
    // Whole steps (candidate, solves, decision) once in the ball.
    let entered = run
        .steps
        .iter()
        .position(|s| run.norm(&s.state) <= settings.ball_radius);
    let mut at_rest: Vec<f64> = entered
        .map(|e| run.steps[e..].iter().map(|s| s.step_ms).collect())
        .unwrap_or_default();
    let in_ball_step_ms_median = (!at_rest.is_empty()).then(|| median_p95(&mut at_rest).0);
    let in_ball_fallbacks = entered.map(|e| {
        run.steps[e..]
            .iter()
            .filter(|s| s.source.is_fallback())
            .count()
    });
    let final_state_norm = run.final_norm();
    Ok(vec![Record {
        model: job.model.name().to_string(),
        variant: job.model.variant().to_string(),
        transcription: job.transcription.name(),
        solver: job.solver.to_string(),
        n_intervals: job.n,
        x0: job.x0.to_vec(),
        branch: None,
        start: "closed-loop".to_string(),
        ocp: None,
        closed_loop: Some(ClosedLoopRecord {
            converged: final_state_norm <= settings.ball_radius,
            final_state_norm,
            time_to_ball_s: run.time_to_ball(settings.ball_radius),
            total_cost: run.total_cost(),
            steps: run.steps.len(),
            step_ms_median: median,
            step_ms_p95: p95,
            step_ms_max: max,
            failed_solves: run.fallbacks(),
            delta_s: Some(delta),
            in_ball_step_ms_median,
            in_ball_fallbacks,
            preparation_ms_median,
            over_budget: Some(over_budget),
            step_ms_max_after_warm_up: Some(step_ms_max_after_warm_up),
        }),
    }])
}

/// Runs one configuration.
pub fn run(job: &Job, settings: &BenchSettings) -> Result<Vec<Record>, Error> {
    fn dispatch<D: Design>(
        job: &Job,
        ocp: &Ocp<D>,
        settings: &BenchSettings,
    ) -> Result<Vec<Record>, Error> {
        match job.kind {
            Kind::OpenLoop => open_loop(job, ocp, settings),
            Kind::ClosedLoop => closed_loop(job, ocp, settings),
        }
    }
    match job.model {
        Model::UnicycleFullState => dispatch(job, &paper::unicycle(job.n)?, settings),
        Model::UnicycleQuadratic => dispatch(job, &paper::unicycle_quadratic(job.n)?, settings),
        Model::Car => dispatch(job, &paper::car(job.n)?, settings),
        Model::CarCurvature => dispatch(job, &paper::car_curvature(job.n)?, settings),
    }
}
