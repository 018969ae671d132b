//! Once set up for an NLP, the SQP's hot paths allocate nothing but the
//! `Solution` a call returns: a warm solve, the real-time preparation and
//! its feedback, on the quadratic unicycle through multiple shooting
//! (counted by the suite's global allocator, this thread only).

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_clarabel::{QpSolverChoice, SqpSettings, SqpSolver};
use recede_nlp::{Solution, Solver, WarmStart};
use recede_ocp::{OcpNlp, Transcription, paper};
use recede_testkit::alloc::allocations_during;

fn warm_start(sol: &Solution) -> WarmStart {
    WarmStart {
        z: sol.z.clone(),
        lambda: Some(sol.lambda.clone()),
        bound_multipliers: Some((
            sol.z_lower_multipliers.clone(),
            sol.z_upper_multipliers.clone(),
        )),
    }
}

/// Allocations of `prepare`, `feedback` and a warm `solve` from a new
/// measured state each round, after a first round that sets up.
fn counts(choice: QpSolverChoice) -> Vec<[usize; 3]> {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let x0 = [2.0, -1.0, 3.0];
    let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    let mut sqp = SqpSolver::new(SqpSettings::default().qp_solver(choice)).unwrap();
    let warm = warm_start(&sqp.solve(&mut nlp, None).unwrap());
    let mut rounds = Vec::new();
    for k in 0..4 {
        let moved = [x0[0], x0[1], x0[2] + 0.01 * k as f64];
        nlp.set_initial_state(0.0, &x0).unwrap();
        let prepare = allocations_during(|| sqp.prepare(&mut nlp, &warm).unwrap());
        nlp.set_initial_state(0.0, &moved).unwrap();
        let mut fed_back = None;
        let feedback = allocations_during(|| fed_back = Some(sqp.feedback(&mut nlp).unwrap()));
        assert!(fed_back.is_some_and(|s| s.stats.iterations == 1));
        let mut solved = None;
        let solve = allocations_during(|| solved = Some(sqp.solve(&mut nlp, Some(&warm)).unwrap()));
        assert!(solved.is_some_and(|s| s.status.is_success()));
        rounds.push([prepare, feedback, solve]);
    }
    rounds
}

#[test]
fn the_sqp_allocates_only_the_solutions_it_returns() {
    let sol = SqpSolver::default()
        .solve(
            &mut OcpNlp::new(
                &paper::unicycle_quadratic(20).unwrap(),
                Transcription::MultipleShooting,
                0,
                0.0,
                &[1.0, 1.0, 0.0],
            )
            .unwrap(),
            None,
        )
        .unwrap();
    // What returning a solution costs: its four vectors.
    let returned = allocations_during(|| drop(std::hint::black_box(sol.clone())));
    assert_eq!(returned, 4);
    let riccati = counts(QpSolverChoice::Riccati);
    // The first round sets the workspace up; the counter sees it.
    assert!(riccati[0][0] > 0, "{riccati:?}");
    for round in &riccati[1..] {
        assert_eq!(
            *round,
            [0, returned, returned],
            "prepare, feedback, solve: {riccati:?}"
        );
    }
}
