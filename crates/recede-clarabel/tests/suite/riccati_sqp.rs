//! The SQP on the Riccati QP solver: the paper's OCPs through multiple
//! shooting reach Ipopt's optima with every QP solved by the recursion.
#![cfg(feature = "ipopt-reference")]
#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::{FRAC_PI_2, PI};

use recede_clarabel::{IterationStats, QpSolverChoice, SqpSettings, SqpSolver};
use recede_models::design::Design;
use recede_nlp::{Nlp, SolveError, Solver, Status};
use recede_ocp::{Ocp, OcpNlp, Transcription, paper, solve_ocp};
use recede_testkit::ipopt::IpoptSolver;

fn riccati() -> SqpSolver {
    SqpSolver::new(SqpSettings::default().qp_solver(QpSolverChoice::Riccati)).unwrap()
}

/// Solves branch `branch` from `x0` with Ipopt and the Riccati SQP; both
/// must solve it to the same objective (1e-6 relative). Returns the
/// iterations whose staged QP the recursion did not solve.
fn agree<D: Design>(ocp: &Ocp<D>, branch: usize, x0: &[f64], label: &str) -> usize {
    let t = Transcription::MultipleShooting;
    let mut nlp = OcpNlp::new(ocp, t, branch, 0.0, x0).unwrap();
    let reference = IpoptSolver::default().solve(&mut nlp, None).unwrap();
    let mut sqp = riccati();
    assert_eq!(sqp.name(), "sqp-riccati");
    let mut nlp = OcpNlp::new(ocp, t, branch, 0.0, x0).unwrap();
    let sol = sqp.solve(&mut nlp, None).unwrap();
    let fallbacks = sqp.history().iter().filter(|s| s.qp_fallback).count();
    let mirrored = sqp
        .history()
        .iter()
        .filter(|s| s.modified_eigenvalues > 0)
        .count();
    println!(
        "{label} from {x0:?}: {:.10} {:?} in {} it ({fallbacks} QPs to Clarabel, {mirrored} on mirrored blocks); Ipopt {:.10} {:?}",
        sol.objective, sol.status, sol.stats.iterations, reference.objective, reference.status
    );
    assert_eq!(reference.status, Status::Solved, "{label}: Ipopt");
    assert_eq!(sol.status, Status::Solved, "{label} from {x0:?}");
    assert!(
        (sol.objective - reference.objective).abs() <= 1e-6 * reference.objective.abs().max(1.0),
        "{label} from {x0:?}: {} vs Ipopt {}",
        sol.objective,
        reference.objective
    );
    assert!(sol.max_violation <= 1e-8);
    sqp.history().iter().filter(|s| s.staged_failed).count()
}

#[test]
fn the_paper_unicycle_reaches_ipopts_optima() {
    let starts = [
        [1.0, 1.0, 0.0],
        [-1.0, 0.5, FRAC_PI_2],
        [2.0, -1.0, PI],
        [0.5, 0.0, PI],
    ];
    for (label, ocp) in [
        ("full-state unicycle", paper::unicycle(20).unwrap()),
        ("quadratic unicycle", paper::unicycle_quadratic(20).unwrap()),
    ] {
        // The recursion solves every QP it is given; Clarabel only takes
        // the models tried after a refused exact step.
        for x0 in &starts {
            let failed = agree(&ocp, 0, x0, label);
            assert_eq!(failed, 0, "{label} from {x0:?}: staged QPs not solved");
        }
    }
}

#[test]
fn near_the_origin_refused_exact_steps_are_taken_in_a_trust_region() {
    // From here the exact QP's minimiser is, at most iterations, one across
    // the control boxes that the filter refuses. With the trust region the
    // staged QP with the controls' steps boxed gives the steps; without it
    // the QP shifted to convexity does, in short steps (the shift is large
    // next to the curvature along the horizon), and both stay on the
    // recursion (a QP to Clarabel costs ten times as much).
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let x0 = [-0.0851, 0.0682, 0.0616];
    let t = Transcription::MultipleShooting;
    let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &x0).unwrap();
    let reference = IpoptSolver::default().solve(&mut nlp, None).unwrap();
    assert_eq!(reference.status, Status::Solved);
    let mut iterations = Vec::new();
    for trust_region in [true, false] {
        let settings = SqpSettings::default()
            .qp_solver(QpSolverChoice::Riccati)
            .trust_region(trust_region);
        let mut sqp = SqpSolver::new(settings).unwrap();
        let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &x0).unwrap();
        let sol = sqp.solve(&mut nlp, None).unwrap();
        let h = sqp.history();
        let staged = |s: &&IterationStats| !s.qp_fallback;
        let trust = h
            .iter()
            .filter(staged)
            .filter(|s| s.trust_radius > 0.0)
            .count();
        let shifted = h
            .iter()
            .filter(staged)
            .filter(|s| s.hessian_shift > 0.0)
            .count();
        let clarabel = h.iter().filter(|s| s.qp_fallback).count();
        println!(
            "quadratic unicycle from {x0:?}, trust region {trust_region}: {:.10} {:?} in {} it ({trust} in the trust region, {shifted} shifted, {clarabel} to Clarabel); Ipopt {:.10}",
            sol.objective, sol.status, sol.stats.iterations, reference.objective
        );
        assert_eq!(sol.status, Status::Solved);
        // Ipopt's interior point ends O(μ) inside the active control
        // bounds: absolute 1e-6 below an objective of 1, as `agree`
        // compares.
        assert!((sol.objective - reference.objective).abs() <= 1e-6 * reference.objective.max(1.0));
        assert!(sol.max_violation <= 1e-8);
        if trust_region {
            assert!(
                trust > 0 && clarabel == 0,
                "{trust} in the trust region, {clarabel} to Clarabel"
            );
        } else {
            assert_eq!(trust, 0);
            assert!(
                shifted > 0 && 10 * clarabel <= shifted,
                "{shifted} shifted, {clarabel} to Clarabel"
            );
        }
        iterations.push(sol.stats.iterations);
    }
    // Measured: 30 iterations against 122.
    assert!(2 * iterations[0] <= iterations[1], "{iterations:?}");
}

#[test]
fn a_solve_does_not_depend_on_the_solves_before_it() {
    // Near the origin without the trust region most steps come from the
    // shifted staged QP, whose shift search starts from the last shift:
    // one solver solving other OCPs first must still give a fresh solver's
    // answer, bit for bit.
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let t = Transcription::MultipleShooting;
    let settings = || {
        SqpSettings::default()
            .qp_solver(QpSolverChoice::Riccati)
            .trust_region(false)
    };
    let x0 = [-0.0851, 0.0682, 0.0616];
    let solve = |sqp: &mut SqpSolver, x0: &[f64]| {
        let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, x0).unwrap();
        sqp.solve(&mut nlp, None).unwrap()
    };
    let fresh = solve(&mut SqpSolver::new(settings()).unwrap(), &x0);
    let mut reused = SqpSolver::new(settings()).unwrap();
    solve(&mut reused, &[0.093, -0.1023, -0.075]);
    let again = solve(&mut reused, &x0);
    let shifted = reused
        .history()
        .iter()
        .filter(|s| s.hessian_shift > 0.0 && !s.qp_fallback)
        .count();
    assert!(shifted > 0, "the shifted QP was not used");
    assert_eq!(
        (again.status, again.stats.iterations),
        (fresh.status, fresh.stats.iterations)
    );
    assert_eq!(again.objective.to_bits(), fresh.objective.to_bits());
    assert_eq!(again.z, fresh.z);
}

#[test]
fn the_car_in_the_curvature_form_reaches_ipopts_optima() {
    let ocp = paper::car_curvature(20).unwrap();
    for x0 in [[0.0, 0.5, PI], [2.0, 3.0, PI]] {
        // Every branch from its default and manoeuvre guesses, the best kept.
        let t = Transcription::MultipleShooting;
        let reference = solve_ocp(&ocp, t, 0.0, &x0, &mut IpoptSolver::default()).unwrap();
        let sol = solve_ocp(&ocp, t, 0.0, &x0, &mut riccati()).unwrap();
        println!(
            "car from {x0:?}: sqp-riccati {:.10} (branch {}), Ipopt {:.10} (branch {})",
            sol.solution.objective, sol.branch, reference.solution.objective, reference.branch
        );
        assert!(sol.solution.status.is_success());
        let f = reference.solution.objective;
        assert!(
            (sol.solution.objective - f).abs() <= 1e-6 * f.abs().max(1.0),
            "car from {x0:?}"
        );
    }
}

#[test]
fn the_riccati_choice_needs_stages_and_auto_falls_back_to_clarabel() {
    let ocp = paper::unicycle(10).unwrap();
    let mut nlp = OcpNlp::new(
        &ocp,
        Transcription::SingleShooting,
        0,
        0.0,
        &[1.0, 1.0, 0.0],
    )
    .unwrap();
    assert!(nlp.stages().is_none());
    match riccati().solve(&mut nlp, None) {
        Err(SolveError::InvalidProblem(e)) => assert!(e.to_string().contains("stages"), "{e}"),
        other => panic!("expected an error, got {other:?}"),
    }
    // `sqp` (automatic) solves it with Clarabel.
    let sol = SqpSolver::default().solve(&mut nlp, None).unwrap();
    assert_eq!(sol.status, Status::Solved);
    let clarabel =
        SqpSolver::new(SqpSettings::default().qp_solver(QpSolverChoice::Clarabel)).unwrap();
    assert_eq!(clarabel.name(), "sqp-clarabel");
}

/// One of the controller's manoeuvre guesses for the full-state unicycle
/// at (2, −1, π): a full turn backwards for an eighth of the horizon, then
/// forwards on the same turn. Its linearisations are inconsistent.
fn manoeuvre_start(
    ocp: &Ocp<recede_models::design::UnicycleDesign>,
) -> (
    OcpNlp<'_, recede_models::design::UnicycleDesign>,
    recede_nlp::WarmStart,
) {
    use recede_models::design::Segment;
    let x0 = [2.0, -1.0, PI];
    let nlp = OcpNlp::new(ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    let horizon = ocp.horizon();
    let plan = [
        Segment {
            duration: 0.125 * horizon,
            control: vec![-1.0, -1.0],
        },
        Segment {
            duration: 0.875 * horizon,
            control: vec![1.0, -1.0],
        },
    ];
    let z = nlp.guess_from_plan(&plan).unwrap();
    let start = recede_nlp::WarmStart {
        z,
        ..recede_nlp::WarmStart::default()
    };
    (nlp, start)
}

/// From the manoeuvre guess, Clarabel's elastic QP (every row relaxed)
/// drives the SQP to its largest penalty, where it lowers f at a violation
/// that stays at 1.0: the solve must end `Infeasible` by the elastic-stall
/// rule (38 iterations), not crawl to its iteration limit (500, 37 s here
/// without the rule).
#[test]
fn a_crawl_at_the_largest_elastic_penalty_ends_infeasible() {
    let ocp = paper::unicycle(20).unwrap();
    let (mut nlp, start) = manoeuvre_start(&ocp);
    let mut sqp = SqpSolver::new(SqpSettings::default().elastic_staged(false)).unwrap();
    let sol = sqp.solve(&mut nlp, Some(&start)).unwrap();
    let history = sqp.history();
    let last = history.last().unwrap();
    println!(
        "{:?} after {} iterations, violation {:.3e}, f {:.6}",
        sol.status, sol.stats.iterations, sol.max_violation, sol.objective
    );
    assert_eq!(sol.status, Status::Infeasible);
    assert!(sol.stats.iterations < 200, "{}", sol.stats.iterations);
    assert!(sol.max_violation > 0.5);
    // It ended in the elastic QP at the largest penalty.
    assert!(last.elastic || history[history.len() - 2].elastic);
}

/// From the same guess, the staged elastic QP (the stage rows soft, the
/// dynamics held) takes the inconsistent linearisations, and the SQP
/// finds a feasible point and converges to Ipopt's optimum (16 iterations,
/// 6 elastic steps, 2 of them Clarabel's after refused staged steps).
#[test]
fn inconsistent_linearisations_are_solved_by_the_staged_elastic_qp() {
    let ocp = paper::unicycle(20).unwrap();
    let (mut nlp, start) = manoeuvre_start(&ocp);
    let mut sqp = SqpSolver::default();
    let sol = sqp.solve(&mut nlp, Some(&start)).unwrap();
    let history = sqp.history();
    let elastic = history.iter().filter(|s| s.elastic).count();
    let to_clarabel = history
        .iter()
        .filter(|s| s.elastic && s.qp_fallback)
        .count();
    println!(
        "{:?} after {} iterations, violation {:.3e}, f {:.10}, {elastic} elastic steps, {to_clarabel} of them Clarabel's",
        sol.status, sol.stats.iterations, sol.max_violation, sol.objective
    );
    assert_eq!(sol.status, Status::Solved);
    assert!(sol.max_violation <= 1e-8);
    assert!(elastic > 0, "no elastic step");
    // The starting point's inconsistent linearisation: the recursion's
    // elastic QP, not Clarabel's.
    let first = history.iter().find(|s| s.elastic).unwrap();
    assert!(!first.qp_fallback);
    let t = Transcription::MultipleShooting;
    let reference = solve_ocp(&ocp, t, 0.0, &[2.0, -1.0, PI], &mut IpoptSolver::default()).unwrap();
    println!("Ipopt {:.10}", reference.solution.objective);
    let f = reference.solution.objective;
    assert!((sol.objective - f).abs() <= 1e-6 * f.abs().max(1.0));
}
