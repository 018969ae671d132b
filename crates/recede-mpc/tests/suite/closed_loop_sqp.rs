//! The closed loop with the SQP backend: the unicycle from the five
//! paper states reaches the 0.05 ball through multiple shooting (no
//! fallback) and collocation (at most one), without a wall-clock budget
//! (results must not depend on the machine). Measured: at 2.7–4.9 s; about
//! 90 s for the five multiple-shooting runs in the test profile on this
//! 2-core machine; the car through the Riccati SQP about 130 s. Single
//! shooting reaches it too (60 s a run in release,
//! `examples/closed_loop_matrix.rs`): too slow for the test suite.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::{Arc, Mutex};

use crate::instrumented::Instrumented;
use recede_clarabel::SqpSolver;
use recede_mpc::{Mpc, MpcSettings};
use recede_ocp::{Transcription, paper};

/// One test per start and transcription, so that the harness runs them
/// side by side: multiple shooting with no fallback; collocation with at
/// most one (from (2, −1, π) and (0.5, 0, π) one step each falls back, the
/// shifted plan is applied, and the loop goes on to the ball).
macro_rules! reaches_the_ball {
    ($($name:ident: $transcription:expr, $max_fallbacks:expr, $x0:expr;)*) => {$(
        #[test]
        fn $name() {
            reaches_the_ball($transcription, $max_fallbacks, $x0);
        }
    )*};
}

reaches_the_ball! {
    sqp_ms_from_1_1_0: Transcription::MultipleShooting, 0, [1.0, 1.0, 0.0];
    sqp_ms_from_m1_05_half_pi: Transcription::MultipleShooting, 0, [-1.0, 0.5, FRAC_PI_2];
    sqp_ms_from_0_1_0: Transcription::MultipleShooting, 0, [0.0, 1.0, 0.0];
    sqp_ms_from_2_m1_pi: Transcription::MultipleShooting, 0, [2.0, -1.0, PI];
    sqp_ms_from_05_0_pi: Transcription::MultipleShooting, 0, [0.5, 0.0, PI];
    sqp_collocation_from_1_1_0: Transcription::COLLOCATION, 1, [1.0, 1.0, 0.0];
    sqp_collocation_from_m1_05_half_pi: Transcription::COLLOCATION, 1, [-1.0, 0.5, FRAC_PI_2];
    sqp_collocation_from_0_1_0: Transcription::COLLOCATION, 1, [0.0, 1.0, 0.0];
    sqp_collocation_from_2_m1_pi: Transcription::COLLOCATION, 1, [2.0, -1.0, PI];
    sqp_collocation_from_05_0_pi: Transcription::COLLOCATION, 1, [0.5, 0.0, PI];
}

fn reaches_the_ball(transcription: Transcription, max_fallbacks: usize, x0: [f64; 3]) {
    let ocp = paper::unicycle(20).unwrap();
    let settings = MpcSettings {
        duration: 8.0,
        stop_radius: Some(0.05),
        transcription,
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&ocp, Box::new(SqpSolver::default()), settings).unwrap();
    let r = mpc.run(&x0).unwrap();
    let t = r.time_to_ball(0.05);
    println!("from {x0:?}: ball at {t:?}, fallbacks {}", r.fallbacks());
    assert!(
        t.is_some_and(|t| t <= 8.0),
        "from {x0:?}: {:?}",
        r.final_state
    );
    assert!(
        r.fallbacks() <= max_fallbacks,
        "from {x0:?}: {}",
        r.fallbacks()
    );
}

/// Real-time iteration: with a candidate, each SQP solve is capped at three
/// iterations (`iterations_per_step`), the plan used when within the
/// candidate's feasibility slack and no worse. The quadratic unicycle still
/// reaches the ball with no fallback from (1, 1, 0) and (2, −1, π)
/// (measured 3.0 s and 4.7 s; `examples/rti.rs` has the step times).
#[test]
fn real_time_iteration_with_three_sqp_iterations_per_step() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    for x0 in [[1.0, 1.0, 0.0], [2.0, -1.0, PI]] {
        let settings = MpcSettings {
            duration: 8.0,
            stop_radius: Some(0.05),
            transcription: Transcription::MultipleShooting,
            budget_fraction: None,
            iterations_per_step: Some(3),
            ..MpcSettings::default()
        };
        let mut mpc = Mpc::new(&ocp, Box::new(SqpSolver::default()), settings).unwrap();
        let r = mpc.run(&x0).unwrap();
        let t = r.time_to_ball(0.05);
        println!(
            "RTI from {x0:?}: ball at {t:?}, fallbacks {}",
            r.fallbacks()
        );
        assert!(t.is_some(), "from {x0:?}: {:?}", r.final_state);
        assert_eq!(r.fallbacks(), 0, "from {x0:?}");
        assert!(r.steps[0].iterations > 3, "the cold step solves fully");
        for s in &r.steps[1..] {
            assert!(
                s.iterations <= 3,
                "step {}: {} iterations",
                s.step,
                s.iterations
            );
        }
    }
}

/// The car (curvature form of its terminal set, δ = T/N) in closed loop
/// through the SQP on the Riccati QP solver, from (0, 2 Rmin, π), where it
/// turns left along the auxiliary arc: it reaches the ball (at 3.1 s) with
/// no fallback and the value
/// decreases by the running cost step by step, as Theorem 1's proof says
/// (no budget: results must not depend on the machine).
#[test]
fn the_car_reaches_the_ball_through_the_riccati_sqp() {
    use recede_clarabel::{QpSolverChoice, SqpSettings};
    use recede_nlp::Solver;
    let ocp = paper::car_curvature(20).unwrap();
    let settings = MpcSettings {
        delta: ocp.interval_length(),
        duration: 4.0,
        stop_radius: Some(0.05),
        transcription: Transcription::MultipleShooting,
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let sqp = SqpSolver::new(SqpSettings::default().qp_solver(QpSolverChoice::Riccati)).unwrap();
    assert_eq!(sqp.name(), "sqp-riccati");
    let mut mpc = Mpc::new(&ocp, Box::new(sqp), settings).unwrap();
    let x0 = [0.0, 2.0, PI];
    let r = mpc.run(&x0).unwrap();
    let t = r.time_to_ball(0.05);
    println!(
        "car from {x0:?}: ball at {t:?}, fallbacks {}",
        r.fallbacks()
    );
    assert!(t.is_some(), "final {:?}", r.final_state);
    assert_eq!(r.fallbacks(), 0);
    for w in r.steps.windows(2) {
        if let (Some(v_prev), Some(v)) = (w[0].value, w[1].value) {
            let shortfall = v - (v_prev - w[0].running_cost);
            assert!(
                shortfall <= 1e-3 * v_prev + 1e-7,
                "at t = {}: V {v} vs {v_prev} − {}",
                w[1].t,
                w[0].running_cost
            );
        }
    }
}

/// One prepared iteration per step through multiple shooting, 8 s to the
/// 0.05 ball, no budget.
fn prepared_rti_settings() -> MpcSettings {
    MpcSettings {
        duration: 8.0,
        stop_radius: Some(0.05),
        transcription: Transcription::MultipleShooting,
        budget_fraction: None,
        iterations_per_step: Some(1),
        prepared_feedback: true,
        ..MpcSettings::default()
    }
}

/// Real-time iteration in two phases: between steps the controller
/// prepares the next one (the Hessian at the previous plan shifted to the
/// predicted state), and each warm step's solve is the feedback phase alone
/// (first derivatives at the measured state, one QP, its full step). The
/// quadratic unicycle from (2, −1, π) reaches the ball with no fallback
/// (measured at 4.7 s); the cold first step is a full solve, and every
/// warm step that solved was a prepared feedback of one iteration, or,
/// rarely, that feedback and the retry of the iterate it refused (one
/// step of 26 iterations, measured).
#[test]
fn real_time_iteration_in_two_phases_reaches_the_ball() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let (solver, calls, _) = Instrumented::new();
    let mut mpc = Mpc::new(&ocp, Box::new(solver), prepared_rti_settings()).unwrap();
    let x0 = [2.0, -1.0, PI];
    // The calls when the cold first step (every manoeuvre tried) and the
    // plant's move after it are done.
    let after_cold = Arc::new(Mutex::new([0; 3]));
    let (c, a) = (Arc::clone(&calls), Arc::clone(&after_cold));
    let r = mpc
        .run_observed(&x0, |s| {
            if s.step == 0 {
                *a.lock().unwrap() = *c.lock().unwrap();
            }
        })
        .unwrap();
    let t = r.time_to_ball(0.05);
    println!(
        "prepared RTI from {x0:?}: ball at {t:?}, fallbacks {}",
        r.fallbacks()
    );
    assert!(t.is_some(), "final {:?}", r.final_state);
    assert_eq!(r.fallbacks(), 0);
    assert!(
        r.steps[0].preparation_ms.is_none(),
        "the cold step is not prepared"
    );
    let solved: Vec<_> = r.steps[1..].iter().filter(|s| s.status.is_some()).collect();
    assert!(solved.len() >= 20, "{} warm steps solved", solved.len());
    for s in &solved {
        assert!(
            s.preparation_ms.is_some(),
            "step {} was not prepared",
            s.step
        );
    }
    let retried = solved.iter().filter(|s| s.iterations > 1).count();
    assert!(retried <= 2, "{retried} retried steps");
    let [solves, preparations, feedbacks] = *calls.lock().unwrap();
    let [cold_solves, cold_preparations, cold_feedbacks] = *after_cold.lock().unwrap();
    assert!(cold_solves >= 1);
    // The first step ends by preparing the second.
    assert_eq!((cold_preparations, cold_feedbacks), (1, 0));
    // A warm step solves only to retry its feedback's refused iterate.
    assert_eq!(solves - cold_solves, retried, "the warm steps' solves");
    assert_eq!(feedbacks, solved.len());
    // The last step prepares a next one that does not come.
    assert_eq!(preparations, feedbacks + 1);
}

/// From (1, 1, 0) the one-iteration feedback's full step often lands
/// farther from feasible than the acceptance rule allows (the plan turns
/// the other way along the horizon). Two remedies: the next step's
/// iteration continues from the refused iterate rather than linearising
/// again at the shifted plan it has left (measured: 16 steps falling back
/// without it, 6 with it), and a refused iterate is solved from, to
/// convergence, within the step (then none). Without a budget: the counts
/// do not depend on the machine.
#[test]
fn a_refused_real_time_iterate_is_retried_and_the_next_step_continues_from_it() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let x0 = [1.0, 1.0, 0.0];
    let run = |retry: bool| {
        let settings = MpcSettings {
            retry_refused_iterate: retry,
            ..prepared_rti_settings()
        };
        let (solver, calls, _) = Instrumented::new();
        let mut mpc = Mpc::new(&ocp, Box::new(solver), settings).unwrap();
        // The solves of the cold first step (every manoeuvre tried).
        let cold_solves = Arc::new(Mutex::new(0));
        let (c, a) = (Arc::clone(&calls), Arc::clone(&cold_solves));
        let r = mpc
            .run_observed(&x0, |s| {
                if s.step == 0 {
                    *a.lock().unwrap() = c.lock().unwrap()[0];
                }
            })
            .unwrap();
        let warm_solves = calls.lock().unwrap()[0] - *cold_solves.lock().unwrap();
        (r, warm_solves)
    };
    let (continued, none) = run(false);
    let (retried, retries) = run(true);
    assert_eq!(none, 0, "without retries the warm steps do not solve");
    println!(
        "prepared RTI from {x0:?}: fallbacks {} continuing, {} retrying",
        continued.fallbacks(),
        retried.fallbacks()
    );
    assert!(continued.time_to_ball(0.05).is_some());
    assert!(retried.time_to_ball(0.05).is_some());
    assert!(continued.fallbacks() <= 8, "{}", continued.fallbacks());
    assert_eq!(retried.fallbacks(), 0);
    // The retries are the warm steps' solves: one per step of more than
    // one iteration (its feedback, then the retry's).
    let more = retried.steps[1..]
        .iter()
        .filter(|s| s.iterations > 1)
        .count();
    assert!(more >= 1, "{more} retried steps");
    assert_eq!(retries, more);
}
