//! The paper's unicycle and car OCPs through every transcription: the SQP
//! reaches the optimum Ipopt reaches from the same start.
//!
//! Same start means the NLP's default guess (the auxiliary plan where it
//! exists) for both backends; the same local minimum is checked on the
//! objective (1e-6 relative, both solved to 1e-8) and on the plan.
#![cfg(feature = "ipopt-reference")]
#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::{FRAC_PI_2, PI};

use recede_clarabel::{HessianModel, SqpSettings, SqpSolver};
use recede_nlp::{Solver, Status, WarmStart};
use recede_testkit::ipopt::IpoptSolver;

use recede_ocp::{OcpNlp, Transcription, paper};
use recede_testkit::paper::compare;

#[test]
fn unicycle_ocp_reaches_ipopts_optimum_through_every_transcription() {
    let ocp = paper::unicycle(20).unwrap();
    for model in [HessianModel::Exact] {
        let mut sqp = SqpSolver::new(SqpSettings::default().hessian(model)).unwrap();
        for x0 in [
            [1.0, 1.0, 0.0],
            [-1.0, 0.5, FRAC_PI_2],
            [2.0, -1.0, PI],
            [0.5, 0.0, PI],
        ] {
            let compared = compare(
                &ocp,
                &x0,
                &mut sqp,
                &format!("unicycle {model:?}"),
                &Transcription::ALL,
                0..1,
                &[],
            );
            assert_eq!(compared, 3);
        }
    }
}

/// From (0, 1, 0) the two backends end in different local minima (SQP
/// 1.60042, Ipopt 1.59526 through single shooting): each solver, started at
/// the other's solution, stays there, so both points are KKT points and
/// the difference is the path, not a wrong answer.
#[test]
fn unicycle_from_0_1_0_has_two_local_minima_and_each_backend_accepts_both() {
    let ocp = paper::unicycle(20).unwrap();
    let x0 = [0.0, 1.0, 0.0];
    let t = Transcription::SingleShooting;
    let mut ipopt = IpoptSolver::default();
    let mut sqp = SqpSolver::default();
    let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &x0).unwrap();
    let by_ipopt = ipopt.solve(&mut nlp, None).unwrap();
    let by_sqp = sqp.solve(&mut nlp, None).unwrap();
    assert_eq!(by_ipopt.status, Status::Solved);
    assert_eq!(by_sqp.status, Status::Solved);
    println!("Ipopt {} SQP {}", by_ipopt.objective, by_sqp.objective);
    assert!(by_sqp.objective - by_ipopt.objective > 1e-3);
    let sqp_at_ipopts = sqp
        .solve(&mut nlp, Some(&WarmStart::from_solution(&by_ipopt)))
        .unwrap();
    assert_eq!(sqp_at_ipopts.status, Status::Solved);
    assert!((sqp_at_ipopts.objective - by_ipopt.objective).abs() < 1e-6 * by_ipopt.objective);
    let ipopt_at_sqps = ipopt
        .solve(&mut nlp, Some(&WarmStart::from_solution(&by_sqp)))
        .unwrap();
    assert_eq!(ipopt_at_sqps.status, Status::Solved);
    assert!((ipopt_at_sqps.objective - by_sqp.objective).abs() < 1e-6 * by_sqp.objective);
}

/// The branches S1, S2 upper and S2 lower (Ipopt finds the S3 branches
/// infeasible from both starts). From (0, 2, π) the optimum is the
/// auxiliary arc into the origin, where the branches meet, and the SQP
/// does not converge on three of the eight pairs Ipopt solves: single
/// shooting S1 ends `Infeasible` at the starting plan (every control at its
/// bound, violation 5.8e-6 that no linearisation reduces: a first-order
/// stationary point of the violation, which the interior-point method
/// leaves by moving off the bounds, in 176 iterations), single shooting S2
/// lower ends `Infeasible` after 2 iterations, multiple shooting S2 upper
/// ends in a numerical error. The S2 heading equality has a vanishing
/// gradient at the origin (no LICQ), which an SQP needs and an
/// interior-point method tolerates; the κ-parametrised terminal set
/// proposed in the docs removes it. From (2, 3, π) Ipopt solves only S1,
/// and the SQP agrees with it through every transcription.
#[test]
fn car_ocp_reaches_ipopts_optimum_through_every_transcription() {
    let ocp = paper::car(20).unwrap();
    // To the full tolerance (single shooting's branch 1 converges linearly
    // and gets there).
    let mut sqp = SqpSolver::new(SqpSettings::default().acceptable_iterations(0)).unwrap();
    let known = [
        (Transcription::SingleShooting, 0),
        (Transcription::SingleShooting, 2),
        (Transcription::MultipleShooting, 1),
    ];
    let compared = compare(
        &ocp,
        &[0.0, 2.0, PI],
        &mut sqp,
        "car",
        &Transcription::ALL,
        0..3,
        &known,
    );
    assert_eq!(compared, 5);
    let compared = compare(
        &ocp,
        &[2.0, 3.0, PI],
        &mut sqp,
        "car",
        &Transcription::ALL,
        0..1,
        &[],
    );
    assert_eq!(compared, 3);
}

#[test]
fn damped_bfgs_reaches_the_same_optimum_through_multiple_shooting() {
    let ocp = paper::unicycle(20).unwrap();
    let bfgs = SqpSettings::default().hessian(HessianModel::DampedBfgs);
    let mut ipopt = IpoptSolver::default();
    let x0 = [1.0, 1.0, 0.0];
    let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    let reference = ipopt.solve(&mut nlp, None).unwrap();
    // To the full tolerance: BFGS converges linearly, and gets there.
    let mut sqp = SqpSolver::new(bfgs.clone().acceptable_iterations(0)).unwrap();
    let sol = sqp.solve(&mut nlp, None).unwrap();
    println!("BFGS: {} in {} it", sol.objective, sol.stats.iterations);
    assert_eq!(sol.status, Status::Solved);
    assert_eq!(sol.stats.evaluations.hessian, 0);
    assert!((sol.objective - reference.objective).abs() <= 1e-6 * reference.objective);
    // Ipopt's rule (the default: 15 successive acceptable iterates) ends a
    // linear tail that does not reach the tolerance, at the same optimum.
    // Whether a tail at 1e-8 lasts 15 iterates depends on the path (BFGS
    // over ~300 iterations moves with the last bits of the derivatives),
    // so the tolerance here is one it cannot reach.
    let common = bfgs.common.clone().with_tolerance(1e-14);
    let mut sqp = SqpSolver::new(bfgs.common(common)).unwrap();
    let early = sqp.solve(&mut nlp, None).unwrap();
    println!(
        "BFGS, acceptable stop: {} in {} it",
        early.objective, early.stats.iterations
    );
    assert_eq!(early.status, Status::AlmostSolved);
    assert!((early.objective - reference.objective).abs() <= 1e-6 * reference.objective);
    let tail = &sqp.history()[sqp.history().len() - 15..];
    assert!(
        tail.iter()
            .all(|s| s.stationarity.max(s.complementarity) <= 1e-6 && s.infeasibility <= 1e-6)
    );
}

/// The Gauss–Newton model (the objective's Hessian alone) reaches the exact
/// model's optimum, in more iterations: the dynamics' curvature it leaves
/// out makes its rate linear. (Were the multipliers' terms kept, it would
/// take the exact model's iterations.)
#[test]
fn gauss_newton_reaches_the_exact_models_optimum_in_more_iterations() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let x0 = [1.0, 1.0, 0.0];
    let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    let mut exact = SqpSolver::new(SqpSettings::default()).unwrap();
    let reference = exact.solve(&mut nlp, None).unwrap();
    assert!(reference.status.is_success(), "{:?}", reference.status);
    let gn = SqpSettings::default().hessian(HessianModel::GaussNewton);
    let mut sqp = SqpSolver::new(gn).unwrap();
    let sol = sqp.solve(&mut nlp, None).unwrap();
    println!(
        "exact: {} in {} it; Gauss-Newton: {} in {} it",
        reference.objective, reference.stats.iterations, sol.objective, sol.stats.iterations
    );
    assert!(sol.status.is_success(), "{:?}", sol.status);
    assert!(sol.stats.evaluations.hessian > 0);
    assert!((sol.objective - reference.objective).abs() <= 1e-6 * reference.objective);
    for (a, b) in sol.z.iter().zip(&reference.z) {
        assert!((a - b).abs() <= 1e-3, "{a} vs {b}");
    }
    assert!(sol.stats.iterations > 2 * reference.stats.iterations);
    // Positive semidefinite throughout: the staged QP took every step as
    // it was, without a shift or a fallback.
    for h in &sqp.history()[1..] {
        assert_eq!((h.modified_eigenvalues, h.hessian_shift), (0, 0.0));
        assert!(!h.qp_fallback, "{h:?}");
    }
}
