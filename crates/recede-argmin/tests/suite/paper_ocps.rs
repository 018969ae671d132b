//! The paper's unicycle and car OCPs: the augmented-Lagrangian backend
//! reaches the optimum Ipopt reaches from the same start (the comparison
//! in `recede-ocp/tests/support/paper_reference.rs`).
//!
//! Single and multiple shooting from four unicycle states; collocation from
//! one (it takes 37 000 L-BFGS iterations there, 12 s in a release build:
//! the other starts are in the `backends` bench, not in the test suite).
#![cfg(feature = "ipopt-reference")]
#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::{FRAC_PI_2, PI};

use recede_argmin::AugLagSolver;
use recede_nlp::Solver;
use recede_ocp::{Transcription, paper};

use recede_testkit::paper::compare;

const SHOOTING: [Transcription; 2] = [
    Transcription::SingleShooting,
    Transcription::MultipleShooting,
];

#[test]
fn unicycle_ocp_reaches_ipopts_optimum_by_shooting() {
    let ocp = paper::unicycle(20).unwrap();
    let mut solver = AugLagSolver::default();
    for x0 in [
        [1.0, 1.0, 0.0],
        [-1.0, 0.5, FRAC_PI_2],
        [2.0, -1.0, PI],
        [0.5, 0.0, PI],
    ] {
        let compared = compare(&ocp, &x0, &mut solver, "unicycle", &SHOOTING, 0..1, &[]);
        assert_eq!(compared, 2);
    }
}

#[test]
fn unicycle_ocp_reaches_ipopts_optimum_by_collocation() {
    let ocp = paper::unicycle(20).unwrap();
    let mut solver = AugLagSolver::default();
    let compared = compare(
        &ocp,
        &[1.0, 1.0, 0.0],
        &mut solver,
        "unicycle",
        &[Transcription::COLLOCATION],
        0..1,
        &[],
    );
    assert_eq!(compared, 1);
}

/// The car, branches S1, S2 upper and S2 lower, by shooting (collocation:
/// measured in the `backends` bench, not tested — tens of thousands of
/// iterations).
///
/// From (0, 2, π) the backend agrees with Ipopt on single shooting S1 and
/// S2 and does not converge on three pairs:
/// - single shooting S1 ends `Infeasible` at the starting plan (every
///   control at its bound, violation 5.8e-6): a stationary point of the
///   violation over the box, which a bound-feasible first-order method
///   cannot leave — Ipopt's interior point leaves it by moving off the
///   bounds and reaches a different plan (23.62); the SQP stops there too;
/// - multiple shooting S2 upper and lower end `Infeasible` with the
///   violation stalled at 2.6e-7 while the penalty grows to its limit: the
///   S2 heading equality has a gradient that vanishes at the origin where
///   the plans end (no LICQ), so the penalty term `ρ h ∇h` that should
///   pull the violation down vanishes with it.
///
/// Multiple shooting S1 is not compared: Ipopt stops at its iteration
/// limit there (this backend ends `Infeasible`, the violation stalled at
/// 2.2e-7; a 5 s limit bounds the test whatever happens). From (2, 3, π)
/// both shooting transcriptions agree with Ipopt on S1 (S2 upper is
/// feasible there too, but Ipopt stops at its iteration limit on it).
#[test]
fn car_ocp_reaches_ipopts_optimum_by_shooting() {
    let ocp = paper::car(20).unwrap();
    let mut solver = AugLagSolver::default();
    solver.settings_mut().time_limit = Some(std::time::Duration::from_secs(5));
    let known = [
        (Transcription::SingleShooting, 0),
        (Transcription::MultipleShooting, 1),
        (Transcription::MultipleShooting, 2),
    ];
    let compared = compare(
        &ocp,
        &[0.0, 2.0, PI],
        &mut solver,
        "car",
        &SHOOTING,
        0..3,
        &known,
    );
    assert_eq!(compared, 2);
    let compared = compare(
        &ocp,
        &[2.0, 3.0, PI],
        &mut solver,
        "car",
        &SHOOTING,
        0..1,
        &[],
    );
    assert_eq!(compared, 2);
}

/// argmin's Hager–Zhang has inner loops without an iteration limit; on the
/// car from (2, 3, π), single shooting, S2 upper (Ipopt ends there at its
/// iteration limit with a feasible plan at 39.96; this backend does not
/// converge), one of them ran for minutes before line searches were capped
/// at 80 evaluations. The solve must end, and without claiming a solution.
#[test]
fn hager_zhang_line_searches_end_on_the_cars_infeasible_branch() {
    let ocp = paper::car(20).unwrap();
    let mut solver = AugLagSolver::new(
        recede_argmin::AugLagSettings::default()
            .line_search(recede_argmin::LineSearchMethod::HagerZhang),
    )
    .unwrap();
    let mut nlp =
        recede_ocp::OcpNlp::new(&ocp, Transcription::SingleShooting, 1, 0.0, &[2.0, 3.0, PI])
            .unwrap();
    let sol = solver.solve(&mut nlp, None).unwrap();
    println!("{:?} after {} iterations", sol.status, sol.stats.iterations);
    assert!(!sol.status.is_success());
}
