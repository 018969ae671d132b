//! The controller on its own: failing solves once the state is in the
//! ball, a stalling backend under the step's deadline, the step at rest,
//! bad measurements. (Driven from a plant loop it does not own:
//! `crates/recede/tests/suite/guide_examples.rs`.)
#![cfg(feature = "ipopt-reference")]
#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use recede_models::design::Design;
use recede_mpc::{Controller, Fault, Mpc, MpcRun, MpcSettings, PlanSource};
use recede_nlp::{
    CommonSettings, Nlp, Solution, SolveError, SolveLimits, Solver, SolverStats, Status, WarmStart,
};
use recede_ocp::{Ocp, paper};
use recede_testkit::ipopt::IpoptSolver;

const BALL: f64 = 0.05;

fn untimed() -> MpcSettings {
    MpcSettings {
        budget_fraction: None,
        ..MpcSettings::default()
    }
}

fn norm(x: &[f64]) -> f64 {
    x[0].hypot(x[1]).hypot(x[2].sin().atan2(x[2].cos()))
}

/// Runs `ocp` from `x0` with every solve failing from the step after the
/// state first enters the ball; returns the run and the step it entered.
/// The solves fail to start (`Fault::Skip`): the step then falls back as
/// it does after a solver that runs and reports an error (the fault suite
/// checks that path through every backend), without running the solves
/// of the candidate and of every manoeuvre guess, whose results would be
/// thrown away.
fn failing_after_the_ball<D: Design>(
    ocp: &Ocp<D>,
    solver: Box<dyn Solver>,
    settings: MpcSettings,
    x0: &[f64],
) -> (MpcRun, usize) {
    let inside = Arc::new(AtomicBool::new(false));
    let flag = inside.clone();
    let mut mpc = Mpc::new(ocp, solver, settings)
        .unwrap()
        .with_fault_injector(Box::new(move |_, _| {
            flag.load(Ordering::Relaxed).then_some(Fault::Skip)
        }));
    let run = mpc
        .run_observed(x0, |r| {
            if norm(&r.state) <= BALL {
                inside.store(true, Ordering::Relaxed);
            }
        })
        .unwrap();
    let entered = run
        .steps
        .iter()
        .position(|s| norm(&s.state) <= BALL)
        .expect("the ball is reached before the faults");
    (run, entered)
}

fn assert_stays(run: &MpcRun, entered: usize, what: &str) {
    let failing = &run.steps[entered + 1..];
    assert!(
        failing.len() >= 20,
        "{what}: {} failing steps",
        failing.len()
    );
    for s in failing {
        // At rest the candidate needs no solve; otherwise every step falls
        // back.
        assert!(
            s.source.is_fallback() || s.source == PlanSource::CandidateOptimal,
            "{what}: step {} {:?}",
            s.step,
            s.source
        );
        assert!(
            norm(&s.state) <= BALL,
            "{what}: left the ball at step {}: {:?}",
            s.step,
            s.state
        );
    }
    assert!(
        run.final_norm() <= BALL,
        "{what}: final {:?}",
        run.final_state
    );
}

#[test]
fn failing_solves_never_take_the_unicycle_out_of_the_ball() {
    let ocp = paper::unicycle(20).unwrap();
    let settings = MpcSettings {
        duration: 7.0,
        ..untimed()
    };
    let (run, entered) = failing_after_the_ball(
        &ocp,
        Box::new(IpoptSolver::default()),
        settings,
        &[0.3, -0.4, 0.5],
    );
    println!(
        "unicycle: ball at step {entered}, final {:?}",
        run.final_state
    );
    assert_stays(&run, entered, "unicycle");
}

#[test]
fn failing_solves_never_take_the_car_out_of_the_ball() {
    let ocp = paper::car_curvature(20).unwrap();
    let settings = MpcSettings {
        delta: ocp.interval_length(),
        duration: 8.0,
        ..untimed()
    };
    let (run, entered) = failing_after_the_ball(
        &ocp,
        Box::new(IpoptSolver::default()),
        settings,
        &[-0.5, 0.0, 0.0],
    );
    println!("car: ball at step {entered}, final {:?}", run.final_state);
    assert_stays(&run, entered, "car");
}

/// Without a rest radius the fallback chain still ends in the auxiliary
/// strategy, which the proof says keeps the state in S and brings it to
/// the origin: the shifted plan is applied only while its solved part
/// lasts.
#[test]
fn without_a_rest_radius_the_shifted_plan_ends_and_the_auxiliary_strategy_follows() {
    let ocp = paper::unicycle(20).unwrap();
    let settings = MpcSettings {
        duration: 8.0,
        rest_radius: None,
        ..untimed()
    };
    let (run, entered) = failing_after_the_ball(
        &ocp,
        Box::new(IpoptSolver::default()),
        settings,
        &[0.3, -0.4, 0.5],
    );
    let failing = &run.steps[entered + 1..];
    let horizon_steps = (ocp.horizon() / 0.1).round() as usize;
    let shifted = failing
        .iter()
        .filter(|s| s.source == PlanSource::FallbackShifted)
        .count();
    assert!(shifted < horizon_steps, "{shifted} shifted steps");
    // The shifted plan, then the auxiliary strategy to the origin, then at
    // rest there no solve at all.
    let sources: Vec<PlanSource> = failing.iter().map(|s| s.source).collect();
    let aux = sources
        .iter()
        .skip(shifted)
        .take_while(|&&s| s == PlanSource::FallbackAuxiliary)
        .count();
    assert!(
        sources[..shifted]
            .iter()
            .all(|&s| s == PlanSource::FallbackShifted)
            && aux > 0
            && sources[shifted + aux..]
                .iter()
                .all(|&s| s == PlanSource::CandidateOptimal),
        "{sources:?}"
    );
    println!("no rest radius: final {:?}", run.final_state);
    assert!(run.final_norm() <= BALL, "final {:?}", run.final_state);
}

/// A backend whose first solve is Ipopt's and whose later solves stall
/// until the caller's deadline (or for ten seconds without one).
struct StallingAfterFirst {
    inner: IpoptSolver,
    calls: usize,
}

impl Solver for StallingAfterFirst {
    fn name(&self) -> &'static str {
        "stalling"
    }
    fn settings(&self) -> &CommonSettings {
        self.inner.settings()
    }
    fn settings_mut(&mut self) -> &mut CommonSettings {
        self.inner.settings_mut()
    }
    fn solve_within(
        &mut self,
        nlp: &mut dyn Nlp,
        warm: Option<&WarmStart>,
        limits: SolveLimits,
    ) -> Result<Solution, SolveError> {
        self.calls += 1;
        if self.calls == 1 {
            return self.inner.solve_within(nlp, warm, limits);
        }
        let end = limits
            .deadline
            .unwrap_or_else(|| Instant::now() + Duration::from_secs(10));
        std::thread::sleep(end.saturating_duration_since(Instant::now()));
        let z = warm.map(|w| w.z.clone()).unwrap_or_default();
        Ok(Solution {
            status: Status::TimeLimit,
            objective: f64::NAN,
            max_violation: f64::INFINITY,
            lambda: Vec::new(),
            z_lower_multipliers: Vec::new(),
            z_upper_multipliers: Vec::new(),
            z,
            stats: SolverStats::default(),
        })
    }
}

#[test]
fn a_step_returns_within_its_budget_with_the_best_plan_so_far() {
    let ocp = paper::unicycle(20).unwrap();
    let settings = MpcSettings {
        delta: 0.1,
        // 0.2 s from the call: the first (Ipopt) solve, then stalls on the
        // manoeuvres a cold step tries.
        budget_fraction: Some(2.0),
        ..MpcSettings::default()
    };
    let solver = StallingAfterFirst {
        inner: IpoptSolver::default(),
        calls: 0,
    };
    let mut controller = Controller::new(&ocp, Box::new(solver), settings).unwrap();
    let start = Instant::now();
    let step = controller.step(0.0, &[1.0, 1.0, 0.0]).unwrap();
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "step in {elapsed:.3} s: {:?} {:?}, solve {:.1} ms, step {:.1} ms",
        step.source(),
        step.record.status,
        step.record.solve_ms,
        step.record.step_ms
    );
    assert_eq!(step.source(), PlanSource::Solved);
    assert!(step.record.value.is_some_and(f64::is_finite));
    // The budget the step enforces, with what the decision after it takes.
    assert!(elapsed < 0.2 + 0.1, "{elapsed} s");
}

#[test]
fn at_rest_at_the_origin_a_step_needs_no_solve() {
    let ocp = paper::car_curvature(20).unwrap();
    let mut controller =
        Controller::new(&ocp, Box::new(IpoptSolver::default()), untimed()).unwrap();
    for i in 0..5 {
        let step = controller.step(0.1 * i as f64, &[0.0, 0.0, 0.0]).unwrap();
        assert_eq!(step.source(), PlanSource::CandidateOptimal, "step {i}");
        assert_eq!(step.record.iterations, 0);
        assert_eq!(step.record.status, None);
        assert!(step.record.value.is_some_and(|v| v.abs() < 1e-9));
        assert!(step.control()[0].abs() < 1e-12, "{:?}", step.control());
        assert!(step.predicted_state.is_some_and(|x| norm(&x) < 1e-12));
    }
}

/// At rest there is nothing to prepare: the next step keeps the candidate
/// without a solve. Away from it the preparation runs.
#[test]
fn a_candidate_at_rest_is_not_prepared() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let settings = MpcSettings {
        iterations_per_step: Some(1),
        prepared_feedback: true,
        ..untimed()
    };
    let mut controller = Controller::new(
        &ocp,
        Box::new(recede_clarabel::SqpSolver::default()),
        settings,
    )
    .unwrap();
    for i in 0..3 {
        let step = controller.step(0.1 * i as f64, &[0.0, 0.0, 0.0]).unwrap();
        assert_eq!(step.source(), PlanSource::CandidateOptimal, "step {i}");
        assert_eq!(controller.prepare(), None, "step {i}");
    }
    let step = controller.step(0.3, &[0.5, 0.2, 0.1]).unwrap();
    assert_ne!(step.source(), PlanSource::CandidateOptimal);
    assert!(controller.prepare().is_some());
}

#[test]
fn bad_measurements_are_errors() {
    let ocp = paper::unicycle(20).unwrap();
    let mut controller =
        Controller::new(&ocp, Box::new(IpoptSolver::default()), untimed()).unwrap();
    assert!(controller.step(0.0, &[1.0, f64::NAN, 0.0]).is_err());
    assert!(controller.step(0.0, &[1.0, 1.0]).is_err());
    assert!(controller.step(f64::INFINITY, &[1.0, 1.0, 0.0]).is_err());
    // And the controller goes on.
    assert!(controller.step(0.0, &[1.0, 1.0, 0.0]).is_ok());
}

/// From the origin the OCP is not infeasible: its optimum is to stay
/// (value 0, speed 0), on the branches that contain the origin.
#[test]
fn from_the_origin_the_optimum_is_to_stay() {
    let origin = [0.0, 0.0, 0.0];
    let ms = recede_ocp::Transcription::MultipleShooting;
    let check = |what: &str, solution: Result<recede_ocp::OcpSolution, recede_ocp::OcpError>| {
        let s = solution.unwrap_or_else(|e| panic!("{what}: {e}"));
        println!("{what}: {:?} {:e}", s.solution.status, s.solution.objective);
        assert_eq!(s.solution.status, Status::Solved, "{what}");
        assert!(
            s.solution.objective.abs() < 1e-8,
            "{what}: {}",
            s.solution.objective
        );
        // A value within Ipopt's 1e-8 of 0 bounds the states to about its
        // square root (the unicycle's plan drifts to 2e-4 at the end).
        assert!(
            s.trajectory.states.iter().all(|x| norm(x) < 1e-3),
            "{what}: {:?}",
            s.trajectory.states
        );
    };
    for (what, ocp) in [
        ("car (curvature)", paper::car_curvature(20).unwrap()),
        ("car (paper)", paper::car(20).unwrap()),
    ] {
        check(
            what,
            recede_ocp::solve_ocp(&ocp, ms, 0.0, &origin, &mut IpoptSolver::default()),
        );
    }
    let ocp = paper::unicycle(20).unwrap();
    check(
        "unicycle",
        recede_ocp::solve_ocp(&ocp, ms, 0.0, &origin, &mut IpoptSolver::default()),
    );
}

/// The argmin backend, its solves cut short (at 30 inner iterations, so
/// the run does not depend on the machine's speed as a time budget would):
/// from (−0.8, −1.2, −2.5) the loop reaches the ball and stays in it.
#[test]
fn a_backend_that_keeps_failing_still_ends_in_the_ball_and_stays() {
    let ocp = paper::unicycle(20).unwrap();
    let settings = MpcSettings {
        duration: 8.0,
        ..untimed()
    };
    let mut solver = recede_argmin::AugLagSolver::default();
    solver.settings_mut().max_iterations = 30;
    let run = Mpc::new(&ocp, Box::new(solver), settings)
        .unwrap()
        .run(&[-0.8, -1.2, -2.5])
        .unwrap();
    let entered = run
        .steps
        .iter()
        .position(|s| norm(&s.state) <= BALL)
        .unwrap_or_else(|| panic!("final {:?}", run.final_state));
    println!(
        "argmin, 30 iterations: ball at step {entered}, {} fallbacks, final {:?}",
        run.fallbacks(),
        run.final_state
    );
    assert!(run.fallbacks() > 0);
    assert!(run.steps[entered..].iter().all(|s| norm(&s.state) <= BALL));
    assert!(run.final_norm() <= BALL);
}

/// The two-phase real-time iteration needs one iteration per step; with a
/// backend that does not split it the steps are the capped solves.
#[test]
fn prepared_feedback_needs_one_iteration_per_step_and_a_backend_that_splits() {
    let ocp = paper::unicycle_quadratic(10).unwrap();
    let settings = MpcSettings {
        budget_fraction: None,
        iterations_per_step: Some(2),
        prepared_feedback: true,
        ..MpcSettings::default()
    };
    let e = Controller::new(
        &ocp,
        Box::new(recede_clarabel::SqpSolver::default()),
        settings.clone(),
    );
    assert!(matches!(
        e,
        Err(recede_mpc::MpcError::InvalidSetting {
            name: "prepared_feedback",
            ..
        })
    ));
    let settings = MpcSettings {
        iterations_per_step: Some(1),
        duration: 0.3,
        ..settings
    };
    let solver = recede_argmin::AugLagSolver::default();
    assert!(!solver.splits_real_time_iteration());
    let mut mpc = Mpc::new(&ocp, Box::new(solver), settings).unwrap();
    let r = mpc.run(&[1.0, 1.0, 0.0]).unwrap();
    assert_eq!(r.steps.len(), 3);
    assert!(r.steps.iter().all(|s| s.preparation_ms.is_none()));
}

/// A solve to convergence starts from the previous plan shifted with its
/// last control repeated beyond the old horizon; an iteration-capped solve
/// starts from the candidate, whose tail is the auxiliary strategy's (the
/// proof's candidate). With δ = 0.1 and T/N = π/40 the last two intervals
/// of the shift lie past the old plan's end.
#[test]
fn a_solve_to_convergence_starts_from_the_plain_shift_a_capped_one_from_the_candidate() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let nlp = recede_ocp::OcpNlp::new(
        &ocp,
        recede_ocp::Transcription::MultipleShooting,
        0,
        0.0,
        &[1.0, 1.0, 0.0],
    )
    .unwrap();
    let nu = 2;
    let last = |z: &[f64]| {
        let u = nlp.controls(z);
        u[u.len() - nu..].to_vec()
    };
    // Per warm step whose previous step solved once: (the start's last
    // two controls equal the previous plan's last control).
    let run = |iterations_per_step: Option<usize>| {
        let (solver, _, solves) = crate::instrumented::Instrumented::new();
        let settings = MpcSettings {
            transcription: recede_ocp::Transcription::MultipleShooting,
            iterations_per_step,
            ..untimed()
        };
        let mut c = Controller::new(&ocp, Box::new(solver), settings).unwrap();
        let mut x = vec![1.0, 1.0, 0.0];
        let mut plain = Vec::new();
        let mut previous: Option<Vec<f64>> = None;
        for i in 0..25 {
            let before = solves.lock().unwrap().len();
            let step = c.step(0.1 * i as f64, &x).unwrap();
            let s = solves.lock().unwrap();
            let mine = &s[before..];
            if let (Some(prev), Some((start, _))) = (&previous, mine.first()) {
                let u = nlp.controls(start);
                let n = u.len();
                let tail = [&u[n - 2 * nu..n - nu], &u[n - nu..]];
                plain.push(tail.iter().all(|t| *t == last(prev).as_slice()));
            }
            previous =
                (mine.len() == 1 && step.source() == PlanSource::Solved).then(|| mine[0].1.clone());
            x = step.predicted_state.clone().unwrap();
        }
        plain
    };
    let full = run(None);
    assert!(full.len() >= 15, "{} warm steps compared", full.len());
    assert!(full.iter().all(|&p| p), "{full:?}");
    let capped = run(Some(3));
    assert!(capped.len() >= 15, "{} warm steps compared", capped.len());
    assert!(capped.iter().any(|&p| !p), "{capped:?}");
}
