//! Fault injection: solver errors, skipped and stalled solves,
//! corrupt plans, and NaNs from a user model, at chosen steps and at random
//! rates, through every backend. Each run completes, records every step and
//! marks its fallbacks; a plant that fails stops the loop with the records
//! kept. With `RECEDE_RELIABILITY_REPORT` set, each run appends a JSON line
//! to that file (read by `cargo xtask reliability`).
#![cfg(feature = "ipopt-reference")]
#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use recede_argmin::AugLagSolver;
use recede_clarabel::SqpSolver;
use recede_models::design::QuadraticDesign;
use recede_models::{BoxBounds, Dynamics, Scalar, Unicycle};
use recede_mpc::faults::{Fault, at_rate, at_steps, unit_hash};
use recede_mpc::{Mpc, MpcError, MpcRun, MpcSettings, PlanSource};
use recede_nlp::Solver;
use recede_ocp::{Ocp, Transcription, paper};
use recede_testkit::ipopt::IpoptSolver;

/// Appends one run's outcome to the reliability report, when asked for.
fn report(case: &str, run: &MpcRun, expected_steps: usize) {
    let Ok(path) = std::env::var("RECEDE_RELIABILITY_REPORT") else {
        return;
    };
    let json = serde_json::to_string(run).unwrap();
    let line = serde_json::json!({
        "suite": "faults",
        "case": case,
        "steps": run.steps.len(),
        "expected_steps": expected_steps,
        "fallbacks": run.fallbacks(),
        "injected": run.steps.iter().map(|s| s.injected_faults).sum::<usize>(),
        "records_valid_json": serde_json::from_str::<serde_json::Value>(&json).is_ok(),
    });
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .unwrap();
    writeln!(f, "{line}").unwrap();
}

/// Every step recorded once, in order, with finite states and controls; the
/// records serialise to JSON with one entry per step.
fn check_complete(run: &MpcRun, steps: usize) {
    assert_eq!(run.steps.len(), steps);
    for (k, s) in run.steps.iter().enumerate() {
        assert_eq!(s.step, k);
        assert!(
            s.state.iter().chain(&s.control).all(|v| v.is_finite()),
            "{s:?}"
        );
    }
    let json = serde_json::to_string(run).unwrap();
    let back: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(back["steps"].as_array().unwrap().len(), steps);
}

fn settings(transcription: Transcription, duration: f64) -> MpcSettings {
    MpcSettings {
        duration,
        transcription,
        budget_fraction: None,
        ..MpcSettings::default()
    }
}

/// Each backend with the transcription it is tested through here.
fn backends() -> [(&'static str, Transcription); 3] {
    [
        ("ipopt", Transcription::MultipleShooting),
        ("sqp", Transcription::MultipleShooting),
        // The first-order backend through single shooting: its fastest.
        ("argmin-lbfgs", Transcription::SingleShooting),
    ]
}

/// Each fault kind on every solve of steps 3 to 6, through every backend:
/// exactly those steps fall back to the shifted plan, and the loop goes on
/// from the plan it kept.
#[test]
fn every_fault_kind_at_chosen_steps_through_every_backend() {
    let ocp = paper::unicycle(10).unwrap();
    assert_eq!(ocp.branch_count(), 1);
    for (name, transcription) in backends() {
        for fault in [Fault::Skip, Fault::Error, Fault::Corrupt] {
            let mut mpc = Mpc::new(&ocp, solver_named(name), settings(transcription, 1.0))
                .unwrap()
                .with_fault_injector(at_steps(3..=6, fault));
            let r = mpc.run(&[1.0, 1.0, 0.0]).unwrap();
            check_complete(&r, 10);
            for s in &r.steps {
                let faulty = (3..=6).contains(&s.step);
                assert_eq!(
                    s.injected_faults > 0,
                    faulty,
                    "{name} {fault:?} step {}",
                    s.step
                );
                if faulty {
                    assert_eq!(
                        s.source,
                        PlanSource::FallbackShifted,
                        "{name} {fault:?} {s:?}"
                    );
                } else {
                    assert!(!s.source.is_fallback(), "{name} {fault:?} {s:?}");
                }
            }
            report(&format!("{name}: {} at steps 3-6", fault.name()), &r, 10);
        }
    }
}

fn solver_named(name: &str) -> Box<dyn Solver> {
    match name {
        "ipopt" => Box::new(IpoptSolver::default()),
        "sqp" => Box::new(SqpSolver::default()),
        _ => Box::new(AugLagSolver::default()),
    }
}

/// Faults at a reproducible random 30 % of the solves, the first step's
/// included: a step falls back exactly when its (only) branch was hit. The
/// seeds give 7, 5 and 8 hits in 20 steps (seed 1 would give only 2).
#[test]
fn faults_at_a_random_rate_fall_back_exactly_where_they_hit() {
    let ocp = paper::unicycle(10).unwrap();
    for (seed, fault) in [(3, Fault::Skip), (5, Fault::Error), (6, Fault::Corrupt)] {
        let mut mpc = Mpc::new(
            &ocp,
            Box::new(IpoptSolver::default()),
            settings(Transcription::MultipleShooting, 2.0),
        )
        .unwrap()
        .with_fault_injector(at_rate(0.3, seed, fault));
        let r = mpc.run(&[2.0, -1.0, std::f64::consts::PI]).unwrap();
        check_complete(&r, 20);
        let mut hits = 0;
        for s in &r.steps {
            let hit = unit_hash(seed, s.step, 0) < 0.3;
            hits += usize::from(hit);
            assert_eq!(s.source.is_fallback(), hit, "{fault:?} {s:?}");
        }
        assert!(hits >= 5, "{fault:?}: {hits} hits");
        assert_eq!(r.fallbacks(), hits);
        report(&format!("ipopt: {} at a 30 % rate", fault.name()), &r, 20);
    }
}

/// A stalled solver under a budget: steps 2 and 5 stall for 60 ms with a
/// 50 ms budget, so no solve runs and the shifted plan is applied; the
/// stall shows in the recorded step time.
#[test]
fn a_stalled_solver_runs_out_of_its_budget_and_falls_back() {
    let ocp = paper::unicycle(10).unwrap();
    let settings = MpcSettings {
        budget_fraction: Some(0.5),
        warm_up: true,
        ..settings(Transcription::MultipleShooting, 1.0)
    };
    let mut mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings)
        .unwrap()
        .with_fault_injector(Box::new(|step, _| {
            (step == 2 || step == 5).then_some(Fault::Stall(Duration::from_millis(60)))
        }));
    let r = mpc.run(&[1.0, 1.0, 0.0]).unwrap();
    check_complete(&r, 10);
    for k in [2, 5] {
        let s = &r.steps[k];
        assert_eq!(s.source, PlanSource::FallbackShifted, "{s:?}");
        assert_eq!(s.iterations, 0, "{s:?}");
        // The stall runs to the solvers' deadline, 1 % of the 50 ms budget
        // before the step's end.
        assert!(s.step_ms >= 49.5, "{s:?}");
    }
    report("ipopt: 60 ms stall at steps 2 and 5, 50 ms budget", &r, 10);
}

/// A user model that misbehaves while `poisoned` says so of the step (a
/// counter the test's observer advances): NaN in its right-hand side, or a
/// panic; else the unicycle. `enabled: false` is the clean twin.
struct FlakyUnicycle {
    inner: Unicycle,
    step: Arc<AtomicUsize>,
    poisoned: fn(usize) -> bool,
    enabled: bool,
    panics: bool,
}

impl FlakyUnicycle {
    fn new(
        step: &Arc<AtomicUsize>,
        poisoned: fn(usize) -> bool,
        enabled: bool,
        panics: bool,
    ) -> Self {
        Self {
            inner: Unicycle::paper(),
            step: step.clone(),
            poisoned,
            enabled,
            panics,
        }
    }
}

impl Dynamics for FlakyUnicycle {
    fn name(&self) -> &'static str {
        "flaky-unicycle"
    }
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_names(&self) -> &'static [&'static str] {
        self.inner.state_names()
    }
    fn input_names(&self) -> &'static [&'static str] {
        self.inner.input_names()
    }
    fn angle_states(&self) -> &'static [usize] {
        &[2]
    }
    fn input_bounds(&self) -> &BoxBounds {
        self.inner.input_bounds()
    }
    fn rhs<S: Scalar>(&self, t: S, x: &[S], u: &[S], dx: &mut [S]) {
        self.inner.rhs(t, x, u, dx);
        if self.enabled && (self.poisoned)(self.step.load(Ordering::Relaxed)) {
            assert!(!self.panics, "the plant model broke");
            dx[1] = S::cst(f64::NAN);
        }
    }
}

fn quadratic(model: FlakyUnicycle) -> QuadraticDesign<FlakyUnicycle> {
    QuadraticDesign::new(
        model,
        vec![1.0, 1.0, 1.0],
        vec![0.1, 0.1],
        vec![10.0, 10.0, 10.0],
        2.0,
    )
    .unwrap()
}

fn flaky_ocp(
    step: &Arc<AtomicUsize>,
    poisoned: fn(usize) -> bool,
) -> Ocp<QuadraticDesign<FlakyUnicycle>> {
    Ocp::new(
        quadratic(FlakyUnicycle::new(step, poisoned, true, false)),
        10,
    )
    .unwrap()
}

/// NaNs from the user's model inside the OCP (the plant is the clean
/// model): at chosen steps and at a random 25 % of the steps, through every
/// backend. Every poisoned step after the first falls back to the shifted
/// plan; the others solve.
#[test]
fn nans_from_a_user_model_are_survived_through_every_backend() {
    fn chosen(step: usize) -> bool {
        (4..=5).contains(&step)
    }
    fn random(step: usize) -> bool {
        step > 0 && unit_hash(11, step, 0) < 0.25
    }
    for (schedule, poisoned) in [
        ("steps 4-5", chosen as fn(usize) -> bool),
        ("25 % of steps", random),
    ] {
        for (name, transcription) in backends() {
            let step = Arc::new(AtomicUsize::new(0));
            let ocp = flaky_ocp(&step, poisoned);
            let clean = FlakyUnicycle::new(&step, poisoned, false, false);
            let mut mpc = Mpc::new(&ocp, solver_named(name), settings(transcription, 1.2))
                .unwrap()
                .with_plant_model(clean)
                .unwrap();
            let counter = step.clone();
            let r = mpc
                .run_observed(&[1.0, 1.0, 0.0], |s| {
                    counter.store(s.step + 1, Ordering::Relaxed)
                })
                .unwrap();
            check_complete(&r, 12);
            let mut poisoned_steps = 0;
            for s in &r.steps {
                if poisoned(s.step) {
                    poisoned_steps += 1;
                    assert_eq!(
                        s.source,
                        PlanSource::FallbackShifted,
                        "{name} {schedule} {s:?}"
                    );
                } else {
                    assert!(!s.source.is_fallback(), "{name} {schedule} {s:?}");
                }
            }
            assert!(poisoned_steps >= 2, "{schedule}: {poisoned_steps}");
            report(&format!("{name}: NaN from the model at {schedule}"), &r, 12);
        }
    }
}

/// A plant that fails stops the loop with a typed error that keeps every
/// step recorded before it (nothing lost), by NaN and by panic.
#[test]
fn a_failing_plant_stops_the_loop_and_keeps_the_records() {
    for panics in [false, true] {
        fn from_step_3(step: usize) -> bool {
            step >= 3
        }
        let step = Arc::new(AtomicUsize::new(0));
        let make = |armed: bool| FlakyUnicycle::new(&step, from_step_3, armed, panics);
        let ocp = Ocp::new(quadratic(make(false)), 10).unwrap();
        let mut mpc = Mpc::new(
            &ocp,
            Box::new(IpoptSolver::default()),
            settings(Transcription::MultipleShooting, 2.0),
        )
        .unwrap()
        .with_plant_model(make(true))
        .unwrap();
        let counter = step.clone();
        let err = mpc
            .run_observed(&[1.0, 1.0, 0.0], |s| {
                counter.store(s.step + 1, Ordering::Relaxed)
            })
            .unwrap_err();
        let MpcError::Aborted { step, cause, run } = &err else {
            panic!("{err:?}");
        };
        assert_eq!(*step, 3);
        assert_eq!(run.steps.len(), 3);
        assert_eq!(err.partial_run().map(|r| r.steps.len()), Some(3));
        assert!(run.final_state.iter().all(|v| v.is_finite()));
        assert!((run.final_time - 0.3).abs() < 1e-12, "{}", run.final_time);
        let message = err.to_string();
        assert!(message.contains("step 3"), "{message}");
        if panics {
            assert!(
                matches!(**cause, MpcError::PlantPanicked(ref m) if m.contains("the plant model broke")),
                "{cause:?}"
            );
        } else {
            assert!(
                message.contains("NaN") || message.contains("finite"),
                "{message}"
            );
        }
        report(
            &format!(
                "ipopt: the plant fails at step 3 ({})",
                if panics { "panic" } else { "NaN" }
            ),
            run,
            3,
        );
    }
}

/// The two-phase real-time iteration under faults: a feedback that errs
/// (steps 3–5) or returns a corrupt plan (step 8) falls back on the shifted
/// plan and is recorded; every later step is prepared again, from the plan
/// the fallback kept. One iteration a step gets back into the 1e-2 slack
/// only slowly after them (measured: 17 more fallbacks), yet the quadratic
/// unicycle from (2, −1, π) reaches the 0.05 ball (at 3.8 s; no budget).
#[test]
fn faults_in_the_prepared_feedback_fall_back_and_the_next_steps_are_prepared_again() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let settings = MpcSettings {
        duration: 8.0,
        stop_radius: Some(0.05),
        budget_fraction: None,
        iterations_per_step: Some(1),
        prepared_feedback: true,
        ..MpcSettings::default()
    };
    let faults = {
        let mut errors = at_steps(3..6, Fault::Error);
        let mut corrupt = at_steps(8..9, Fault::Corrupt);
        Box::new(move |step, branch| errors(step, branch).or_else(|| corrupt(step, branch)))
    };
    let mut mpc = Mpc::new(&ocp, Box::new(SqpSolver::default()), settings)
        .unwrap()
        .with_fault_injector(faults);
    let run = mpc.run(&[2.0, -1.0, std::f64::consts::PI]).unwrap();
    let steps = run.steps.len();
    check_complete(&run, steps);
    assert!(
        run.time_to_ball(0.05).is_some(),
        "final {:?}",
        run.final_state
    );
    for s in &run.steps[1..] {
        let hit = (3..6).contains(&s.step) || s.step == 8;
        assert_eq!(s.injected_faults, usize::from(hit), "step {}", s.step);
        assert!(
            s.preparation_ms.is_some(),
            "step {} was not prepared",
            s.step
        );
        if hit {
            assert_eq!(s.source, PlanSource::FallbackShifted, "step {}", s.step);
        }
    }
    for k in 3..6 {
        let e = run.steps[k].solver_error.as_deref();
        assert!(e.is_some_and(|e| e.contains("injected")), "step {k}: {e:?}");
    }
    assert!(
        run.steps[9..]
            .iter()
            .any(|s| s.source == PlanSource::Solved)
    );
}
