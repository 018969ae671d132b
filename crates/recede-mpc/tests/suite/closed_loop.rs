//! The closed loop stabilises the unicycle (full state) and the car, and
//! reproduces the car's discontinuous feedback; V decreases by the running cost; injected
//! solver failures are survived and recorded; bad settings are errors.
#![cfg(feature = "ipopt-reference")]
#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::{FRAC_PI_2, PI};

use recede_models::KinematicBicycle;
use recede_models::design::{CarDesign, QuadraticDesign};
use recede_mpc::faults::{Fault, at_steps};
use recede_mpc::{Mpc, MpcError, MpcRun, MpcSettings, PlanSource};
use recede_ocp::{Ocp, Transcription, paper};
use recede_testkit::ipopt::IpoptSolver;

fn run<D: recede_models::design::Design>(
    ocp: &Ocp<D>,
    settings: MpcSettings,
    x0: &[f64],
) -> MpcRun {
    let mut mpc = Mpc::new(ocp, Box::new(IpoptSolver::default()), settings).unwrap();
    mpc.run(x0).unwrap()
}

fn untimed(transcription: Transcription) -> MpcSettings {
    // No wall-clock budget in tests: results must not depend on the machine.
    MpcSettings {
        duration: 8.0,
        transcription,
        budget_fraction: None,
        ..MpcSettings::default()
    }
}

const STARTS: [[f64; 3]; 5] = [
    [1.0, 1.0, 0.0],
    [-1.0, 0.5, FRAC_PI_2],
    [0.0, 1.0, 0.0],
    [2.0, -1.0, PI],
    [0.5, 0.0, PI],
];

/// Every transcription with Ipopt, from each paper state (the SQP in
/// `closed_loop_sqp.rs`; every backend in `examples/closed_loop_matrix.rs`),
/// one test per transcription and start so that the harness runs them side
/// by side.
macro_rules! unicycle_reaches_the_ball {
    ($($name:ident: $transcription:expr, $start:expr;)*) => {$(
        #[test]
        fn $name() {
            unicycle_reaches_the_ball($transcription, STARTS[$start]);
        }
    )*};
}

unicycle_reaches_the_ball! {
    unicycle_ss_from_start_0: Transcription::SingleShooting, 0;
    unicycle_ss_from_start_1: Transcription::SingleShooting, 1;
    unicycle_ss_from_start_2: Transcription::SingleShooting, 2;
    unicycle_ss_from_start_3: Transcription::SingleShooting, 3;
    unicycle_ss_from_start_4: Transcription::SingleShooting, 4;
    unicycle_ms_from_start_0: Transcription::MultipleShooting, 0;
    unicycle_ms_from_start_1: Transcription::MultipleShooting, 1;
    unicycle_ms_from_start_2: Transcription::MultipleShooting, 2;
    unicycle_ms_from_start_3: Transcription::MultipleShooting, 3;
    unicycle_ms_from_start_4: Transcription::MultipleShooting, 4;
    unicycle_collocation_from_start_0: Transcription::COLLOCATION, 0;
    unicycle_collocation_from_start_1: Transcription::COLLOCATION, 1;
    unicycle_collocation_from_start_2: Transcription::COLLOCATION, 2;
    unicycle_collocation_from_start_3: Transcription::COLLOCATION, 3;
    unicycle_collocation_from_start_4: Transcription::COLLOCATION, 4;
}

fn unicycle_reaches_the_ball(t: Transcription, x0: [f64; 3]) {
    let ocp = paper::unicycle(20).unwrap();
    let r = run(
        &ocp,
        MpcSettings {
            stop_radius: Some(0.05),
            ..untimed(t)
        },
        &x0,
    );
    let ball = r.time_to_ball(0.05);
    assert!(
        ball.is_some_and(|s| s <= 8.0),
        "{} from {x0:?}: final state {:?}",
        t.name(),
        r.final_state
    );
    assert_eq!(r.fallbacks(), 0, "{} from {x0:?}", t.name());
    // Full state: θ goes to 0 as well, not only (x, y).
    assert!(r.final_state[2].sin().atan2(r.final_state[2].cos()).abs() <= 0.05);
}

/// With δ equal to the grid step the shifted plan is exactly representable,
/// and V decreases by at least the running-cost integral up to 1 % of V
/// (observed: 0.4 %; the residue comes from the auxiliary tail, whose
/// switches inside an interval are averaged, and the candidate acceptance
/// threshold), on every non-fallback step.
#[test]
fn value_decreases_by_the_running_cost() {
    let ocp = paper::unicycle(20).unwrap();
    let delta = ocp.interval_length();
    for x0 in [STARTS[0], STARTS[3]] {
        let r = run(
            &ocp,
            MpcSettings {
                delta,
                duration: 4.0,
                ..untimed(Transcription::MultipleShooting)
            },
            &x0,
        );
        let mut checked = 0;
        for w in r.steps.windows(2) {
            let (prev, cur) = (&w[0], &w[1]);
            if let (Some(v_prev), Some(v), false) =
                (prev.value, cur.value, cur.source.is_fallback())
            {
                let shortfall = v - (v_prev - prev.running_cost);
                assert!(
                    shortfall <= 0.01 * v_prev + 1e-7,
                    "from {x0:?} at t = {}: V {v} vs {v_prev} − {}",
                    cur.t,
                    prev.running_cost
                );
                assert_eq!(
                    cur.lyapunov_margin.map(|m| (m + shortfall).abs() < 1e-12),
                    Some(true)
                );
                checked += 1;
            }
        }
        assert!(checked > 40, "{checked}");
    }
}

#[test]
fn injected_failures_are_survived_and_recorded() {
    let ocp = paper::unicycle(20).unwrap();
    let settings = MpcSettings {
        duration: 4.0,
        ..untimed(Transcription::MultipleShooting)
    };
    // Every solve of steps 3 to 6 fails.
    let mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings.clone()).unwrap();
    let mut mpc = mpc.with_fault_injector(at_steps(3..=6, Fault::Skip));
    let r = mpc.run(&[1.0, 1.0, 0.0]).unwrap();
    assert_eq!(r.steps.len(), 40);
    for s in &r.steps {
        let faulty = (3..=6).contains(&s.step);
        assert_eq!(
            s.source == PlanSource::FallbackShifted,
            faulty,
            "step {}",
            s.step
        );
        // Every attempt of a faulty step is skipped: the first pass and each
        // manoeuvre pass tried because nothing was feasible.
        assert_eq!(s.injected_faults > 0, faulty, "step {}", s.step);
    }
    assert!(r.final_norm() < 0.1, "{:?}", r.final_state);
    // Every solve fails at a pseudo-random 30 % of the steps (hashing the
    // step index), the very first step included.
    let mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings).unwrap();
    let mut mpc = mpc.with_fault_injector(Box::new(move |step, _| {
        let h = (step as u64 + 1)
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (step == 0 || (h >> 33) % 10 < 3).then_some(Fault::Skip)
    }));
    let r = mpc.run(&[2.0, -1.0, PI]).unwrap();
    assert_eq!(r.steps.len(), 40);
    assert!(r.fallbacks() >= 5, "{}", r.fallbacks());
    assert_eq!(r.steps[0].source, PlanSource::FallbackAuxiliary);
    assert!(
        r.steps
            .iter()
            .all(|s| s.state.iter().all(|v| v.is_finite()))
    );
    // The records serialise completely.
    let json = serde_json::to_string(&r).unwrap();
    assert_eq!(json.matches("\"step\":").count(), 40);
}

#[test]
fn with_every_solve_failing_the_auxiliary_fallback_still_stabilises() {
    let ocp = paper::unicycle(20).unwrap();
    // No rest radius: the auxiliary strategy all the way.
    let settings = MpcSettings {
        rest_radius: None,
        ..untimed(Transcription::MultipleShooting)
    };
    let mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings).unwrap();
    let mut mpc = mpc.with_fault_injector(Box::new(|_, _| Some(Fault::Skip)));
    let r = mpc.run(&[1.0, 1.0, 0.0]).unwrap();
    // The auxiliary strategy to the origin; there the default guess (rest)
    // has value 0 and is applied without a solve.
    let moving = r
        .steps
        .iter()
        .take_while(|s| s.source == PlanSource::FallbackAuxiliary)
        .count();
    assert!(moving > 10, "{moving}");
    assert_eq!(r.fallbacks(), moving);
    assert!(
        r.steps[moving..]
            .iter()
            .all(|s| s.source == PlanSource::CandidateOptimal && s.iterations == 0),
        "{:?}",
        r.steps.iter().map(|s| s.source).collect::<Vec<_>>()
    );
    // At a round-off-sized offset from the origin the strategy must not
    // turn to face it and back, forever.
    assert!(r.final_norm() < 1e-6, "{:?}", r.final_state);

    // From inside the ball, (0.03, 0, 0): the auxiliary strategy turns to
    // face the origin (θ to π) and back, out of the ball and in again; with
    // the rest radius the state stays where it is.
    let x0 = [0.03, 0.0, 0.0];
    let run_from = |rest_radius: Option<f64>| {
        let settings = MpcSettings {
            rest_radius,
            // Half a turn and back at 2 rad/s, with room to spare.
            duration: 7.0,
            ..untimed(Transcription::MultipleShooting)
        };
        let mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings).unwrap();
        let mut mpc = mpc.with_fault_injector(Box::new(|_, _| Some(Fault::Skip)));
        mpc.run(&x0).unwrap()
    };
    let wandering = run_from(None);
    let widest = wandering
        .steps
        .iter()
        .map(|s| wandering.norm(&s.state))
        .fold(0.0, f64::max);
    assert!(widest > 1.0, "{widest}");
    assert!(
        wandering.final_norm() < 1e-6,
        "{:?}",
        wandering
            .steps
            .iter()
            .map(|s| (s.source, s.state.clone()))
            .collect::<Vec<_>>()
    );
    let resting = run_from(Some(0.05));
    assert!(
        resting
            .steps
            .iter()
            .all(|s| s.source == PlanSource::FallbackRest && s.state == x0),
        "{:?}",
        resting.steps.iter().map(|s| s.source).collect::<Vec<_>>()
    );
    assert_eq!(resting.final_state, x0);
}

/// The car's settings: the curvature form of the terminal set, δ = T/N (the
/// shifted plan is then exactly the proof's candidate; with δ = 0.1 the
/// resampled candidate lets the car postpone its manoeuvre step after
/// step), no budget.
fn car_settings(ocp: &Ocp<CarDesign>, duration: f64) -> MpcSettings {
    MpcSettings {
        delta: ocp.interval_length(),
        duration,
        stop_radius: Some(0.05),
        ..untimed(Transcription::MultipleShooting)
    }
}

/// The paper's discontinuity (Section 2): from (0, 2 Rmin, π) the car turns
/// left along the upper semicircle (the auxiliary arc, value (6π + π³)/3 —
/// kept as the candidate: Ipopt, pushed off it into the interior, ends at
/// 20.37), from (0, 0.5, π), y < Rmin, it turns right first (value 46.30,
/// then a left loop onto the lower unit arc).
#[test]
fn car_turns_left_above_rmin_and_right_below() {
    let ocp = paper::car_curvature(20).unwrap();
    let one_step = car_settings(&ocp, 0.1);
    let left = run(&ocp, one_step.clone(), &[0.0, 2.0, PI]);
    let right = run(&ocp, one_step, &[0.0, 0.5, PI]);
    assert!(left.steps[0].control[1] > 0.5, "{:?}", left.steps[0]);
    let v_left = left.steps[0].value.unwrap();
    assert!(
        (v_left - (6.0 * PI + PI.powi(3)) / 3.0).abs() < 1e-2,
        "{v_left}"
    );
    assert!(right.steps[0].control[1] < -0.5, "{:?}", right.steps[0]);
    let v_right = right.steps[0].value.unwrap();
    assert!((v_right - 46.30).abs() < 0.1, "{v_right}");
}

/// The car reaches the 0.05 ball from the paper's two states and from a
/// few states of the grid of `examples/car_grid.rs`, with no fallback, and
/// V decreases by the running cost on every step up to 1e-3 of V (observed
/// shortfalls up to 1.7e-4 V, where the auxiliary tail's switch inside an
/// interval is averaged).
macro_rules! car_reaches_the_origin {
    ($($name:ident: $x0:expr;)*) => {$(
        #[test]
        fn $name() {
            car_reaches_the_origin($x0);
        }
    )*};
}

car_reaches_the_origin! {
    car_from_0_2_pi: [0.0, 2.0, PI];
    car_from_0_05_pi: [0.0, 0.5, PI];
    car_from_m2_m15_0: [-2.0, -1.5, 0.0];
    car_from_2_15_half_pi: [2.0, 1.5, FRAC_PI_2];
}

fn car_reaches_the_origin(x0: [f64; 3]) {
    let ocp = paper::car_curvature(20).unwrap();
    let r = run(&ocp, car_settings(&ocp, 20.0), &x0);
    let t = r.time_to_ball(0.05);
    println!("car from {x0:?}: ball at {t:?}, final {:?}", r.final_state);
    assert!(t.is_some(), "from {x0:?}: final {:?}", r.final_state);
    assert_eq!(r.fallbacks(), 0, "from {x0:?}");
    let mut checked = 0;
    for w in r.steps.windows(2) {
        let (prev, cur) = (&w[0], &w[1]);
        if let (Some(v_prev), Some(v)) = (prev.value, cur.value) {
            let shortfall = v - (v_prev - prev.running_cost);
            assert!(
                shortfall <= 1e-3 * v_prev + 1e-7,
                "from {x0:?} at t = {}: V {v} vs {v_prev} − {}",
                cur.t,
                prev.running_cost
            );
            checked += 1;
        }
    }
    assert!(
        checked + 1 == r.steps.len(),
        "{checked} of {}",
        r.steps.len()
    );
}

/// Hopeless branches are not solved: from (10, 10, 0) only S3 upper is
/// within vmax·T = 2π in the plane; from the paper's states every branch is.
#[test]
fn car_branches_out_of_reach_are_pruned_and_counted() {
    let ocp = paper::car_curvature(20).unwrap();
    let far = run(&ocp, car_settings(&ocp, 0.1), &[10.0, 10.0, 0.0]);
    assert_eq!(far.steps[0].pruned_branches, 2, "{:?}", far.steps[0]);
    assert_ne!(far.steps[0].branch, Some(0));
    let near = run(&ocp, car_settings(&ocp, 0.1), &[0.0, 2.0, PI]);
    assert_eq!(near.steps[0].pruned_branches, 0);
}

/// Model mismatch and disturbances: a kinematic bicycle planned with a
/// 2.5 m wheelbase is driven as one of 2.8 m, and its state is pushed by
/// ±0.01 in x after every step. The run completes, each step records the
/// disturbance, and the loop stays in control: ‖x‖ falls from 2.24 to a
/// tenth of it (measured 0.15: the quadratic design, with no terminal set,
/// keeps a lateral offset of 0.15 rather than manoeuvre it away).
#[test]
fn model_mismatch_and_disturbances_are_survived_and_recorded() {
    let bicycle = |wheelbase| KinematicBicycle::new(wheelbase, 2.0, 1.0, 0.6).unwrap();
    let design = QuadraticDesign::new(
        bicycle(2.5),
        vec![1.0, 1.0, 1.0],
        vec![0.1, 0.1],
        vec![10.0, 10.0, 10.0],
        4.0,
    )
    .unwrap();
    let ocp = Ocp::new(design, 20).unwrap();
    let settings = MpcSettings {
        duration: 10.0,
        ..untimed(Transcription::MultipleShooting)
    };
    let mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings)
        .unwrap()
        .with_plant_model(bicycle(2.8))
        .unwrap()
        .with_disturbance(Box::new(|step, _t, x| {
            x[0] += if step % 2 == 0 { 0.01 } else { -0.01 };
        }));
    let mut mpc = mpc;
    let r = mpc.run(&[2.0, 1.0, 0.0]).unwrap();
    assert_eq!(r.steps.len(), 100);
    for s in &r.steps {
        let expected = if s.step % 2 == 0 { 0.01 } else { -0.01 };
        assert_eq!(s.disturbance.len(), 3, "step {}", s.step);
        assert!(
            (s.disturbance[0] - expected).abs() < 1e-15,
            "{:?}",
            s.disturbance
        );
        assert_eq!(&s.disturbance[1..], &[0.0, 0.0]);
    }
    println!("mismatch + disturbance: final {:?}", r.final_state);
    let start = r.norm(&r.steps[0].state);
    assert!(r.final_norm() < 0.1 * start, "{:?}", r.final_state);
}

/// A warm-up limit bounds the first step: one of a microsecond has run out
/// before the first solve could start (the cold step evaluates its guesses
/// first), so no solve runs and the auxiliary strategy applies; the steps
/// after it have no budget and solve.
#[test]
fn a_warm_up_limit_bounds_the_first_step() {
    let ocp = paper::unicycle(20).unwrap();
    let settings = MpcSettings {
        duration: 0.5,
        warm_up: true,
        warm_up_limit: Some(1e-6),
        ..untimed(Transcription::MultipleShooting)
    };
    let r = run(&ocp, settings, &[1.0, 1.0, 0.0]);
    assert_eq!(r.steps[0].iterations, 0, "{:?}", r.steps[0]);
    assert_eq!(r.steps[0].source, PlanSource::FallbackAuxiliary);
    assert!(
        r.steps[1..]
            .iter()
            .all(|s| !s.source.is_fallback() && s.iterations > 0)
    );
}

#[test]
fn bad_settings_and_states_are_errors() {
    let ocp = paper::unicycle(20).unwrap();
    let make = |s: MpcSettings| Mpc::new(&ocp, Box::new(IpoptSolver::default()), s).err();
    for (s, name) in [
        (
            MpcSettings {
                delta: 0.0,
                ..MpcSettings::default()
            },
            "delta",
        ),
        (
            MpcSettings {
                delta: 2.0,
                ..MpcSettings::default()
            },
            "delta",
        ),
        (
            MpcSettings {
                duration: f64::NAN,
                ..MpcSettings::default()
            },
            "duration",
        ),
        (
            MpcSettings {
                budget_fraction: Some(-1.0),
                ..MpcSettings::default()
            },
            "budget_fraction",
        ),
        (
            MpcSettings {
                iterations_per_step: Some(0),
                ..MpcSettings::default()
            },
            "iterations_per_step",
        ),
    ] {
        let e = make(s).unwrap();
        assert!(
            matches!(e, MpcError::InvalidSetting { name: n, .. } if n == name),
            "{e}"
        );
    }
    let mut mpc = Mpc::new(
        &ocp,
        Box::new(IpoptSolver::default()),
        MpcSettings::default(),
    )
    .unwrap();
    assert!(mpc.run(&[1.0, f64::NAN, 0.0]).is_err());
    assert!(mpc.run(&[1.0, 1.0]).is_err());
}
