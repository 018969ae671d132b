//! A controller's warm solves: the single-shooting unicycle OCP re-solved
//! from the states along its own plan an interval apart, each from the
//! last solution shifted by that interval and its multipliers. L-BFGS's
//! pairs carried between a warm solve's subproblems
//! ([`AugLagSettings::warm_memory`]) save iterations and reach the same
//! optima; a cold solve is unchanged by the setting.
#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_argmin::{AugLagSettings, AugLagSolver};
use recede_nlp::{Solution, Solver, Status, WarmStart};
use recede_ocp::{OcpNlp, Transcription, paper};

/// The cold solve from (1, 1, 0), then warm solves from the plan's next
/// node state (a nominal closed loop with δ = T/N): each solution in turn.
fn receding(settings: AugLagSettings, steps: usize) -> Vec<Solution> {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let delta = ocp.interval_length();
    let mut nlp = OcpNlp::new(
        &ocp,
        Transcription::SingleShooting,
        0,
        0.0,
        &[1.0, 1.0, 0.0],
    )
    .unwrap();
    let mut solver = AugLagSolver::new(settings).unwrap();
    let mut solutions = vec![solver.solve(&mut nlp, None).unwrap()];
    for i in 1..=steps {
        let last = solutions.last().unwrap();
        let next = nlp.trajectory(&last.z).unwrap().states[1].clone();
        nlp.set_initial_state(i as f64 * delta, &next).unwrap();
        let warm = WarmStart {
            z: nlp.shifted_guess(&last.z, delta, None).unwrap(),
            lambda: Some(last.lambda.clone()),
            bound_multipliers: None,
        };
        solutions.push(solver.solve(&mut nlp, Some(&warm)).unwrap());
    }
    solutions
}

#[test]
fn warm_solves_keep_their_pairs_and_reach_the_same_optima() {
    let steps = 8;
    let kept = receding(AugLagSettings::default(), steps);
    let cleared = receding(AugLagSettings::default().warm_memory(false), steps);
    // The cold solve does not read the setting.
    assert_eq!(kept[0].stats.iterations, cleared[0].stats.iterations);
    assert_eq!(kept[0].z, cleared[0].z);
    let (mut with, mut without) = (0, 0);
    for (i, (a, b)) in kept.iter().zip(&cleared).enumerate().skip(1) {
        assert_eq!(a.status, Status::Solved, "step {i}");
        assert_eq!(b.status, Status::Solved, "step {i}");
        assert!(
            (a.objective - b.objective).abs() <= 1e-6 * b.objective.abs().max(1.0),
            "step {i}: {} against {}",
            a.objective,
            b.objective
        );
        with += a.stats.iterations;
        without += b.stats.iterations;
    }
    println!(
        "{steps} warm solves: {with} L-BFGS iterations with the pairs kept, {without} without"
    );
    assert!(with < without, "{with} against {without}");
}
