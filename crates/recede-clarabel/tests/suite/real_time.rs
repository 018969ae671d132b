//! Real-time iteration in two phases: `prepare` before the measurement,
//! `feedback` after it. On the linear-quadratic OCP the feedback from a
//! preparation at another initial state is the Riccati solution from the
//! measured one (its first derivatives are evaluated again, and the
//! Hessian does not depend on the state); on the paper's unicycle with
//! the measurement equal to the prediction it is the one-iteration solve.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_clarabel::{QpSolverChoice, SqpSettings, SqpSolver};
use recede_nlp::{Nlp, SolveError, Solver, Status, WarmStart};
use recede_ocp::{OcpNlp, Transcription, paper};
use recede_testkit::lq;

/// Prepared at x0 = (−0.7, 0.4) from the default guess there, fed back at
/// the Riccati reference's X0: the Riccati value and controls, in one
/// iteration, through every transcription.
#[test]
fn on_the_lq_ocp_the_feedback_is_the_riccati_solution_from_the_measured_state() {
    let predicted = [-0.7, 0.4];
    for substeps in [1, 3] {
        let (ocp, cases) = lq::cases(substeps);
        for (t, step) in cases {
            let (value, controls) = lq::riccati(step.as_ref());
            let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &predicted).unwrap();
            let mut sqp = SqpSolver::default();
            assert!(sqp.splits_real_time_iteration());
            let warm = WarmStart {
                z: nlp.default_guess().unwrap(),
                ..WarmStart::default()
            };
            sqp.prepare(&mut nlp, &warm).unwrap();
            nlp.set_initial_state(0.0, &lq::X0).unwrap();
            let sol = sqp.feedback(&mut nlp).unwrap();
            assert_eq!(sol.status, Status::MaxIterations, "{}", t.name());
            assert_eq!(sol.stats.iterations, 1, "{}", t.name());
            assert!(
                (sol.objective - value).abs() <= 1e-8 * value,
                "{}: {} vs Riccati {value}",
                t.name(),
                sol.objective
            );
            assert!(
                sol.max_violation <= 1e-9,
                "{}: {}",
                t.name(),
                sol.max_violation
            );
            for (k, (a, b)) in nlp.controls(&sol.z).iter().zip(&controls).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-7 * (1.0 + b.abs()),
                    "{}: u[{k}] = {a} vs Riccati {b}",
                    t.name()
                );
            }
        }
    }
}

/// With the measured state equal to the one prepared at, the split is the
/// one-iteration real-time solve (`real_time_iteration`): the same plan and
/// multipliers, through the staged (Riccati) QP and through Clarabel's.
#[test]
fn at_the_predicted_state_the_feedback_is_the_one_iteration_solve() {
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let x0 = [1.0, 1.0, 0.0];
    for choice in [QpSolverChoice::Riccati, QpSolverChoice::Clarabel] {
        let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
        // A start off the solution: a few iterations from the default guess.
        let mut full = SqpSolver::new(SqpSettings::default().qp_solver(choice)).unwrap();
        let early = full
            .solve_within(
                &mut nlp,
                None,
                recede_nlp::SolveLimits::default().with_max_iterations(2),
            )
            .unwrap();
        let warm = WarmStart::from_solution(&early);

        let settings = SqpSettings::default().qp_solver(choice);
        let mut one = SqpSolver::new(settings.clone().real_time_iteration(true)).unwrap();
        let reference = one.solve(&mut nlp, Some(&warm)).unwrap();
        assert_eq!(reference.stats.iterations, 1);

        let mut split = SqpSolver::new(settings).unwrap();
        split.prepare(&mut nlp, &warm).unwrap();
        let sol = split.feedback(&mut nlp).unwrap();
        assert_eq!(sol.status, Status::MaxIterations);
        let gap = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        };
        assert!(
            gap(&sol.z, &reference.z) <= 1e-12,
            "{choice:?}: {}",
            gap(&sol.z, &reference.z)
        );
        assert!(gap(&sol.lambda, &reference.lambda) <= 1e-10, "{choice:?}");
        assert!((sol.objective - reference.objective).abs() <= 1e-12 * (1.0 + reference.objective));
        assert!(
            gap(&sol.z, &warm.z) > 1e-6,
            "{choice:?}: the step moved the plan"
        );
        // Only first derivatives are evaluated in the feedback.
        assert_eq!(sol.stats.evaluations.hessian, 0);
        assert_eq!(sol.stats.evaluations.jacobian, 1);
        // The staged QP was solved in the preparation, and the feedback's
        // (the same QP here) starts from its solution.
        if choice == QpSolverChoice::Riccati {
            let qp_iterations =
                |s: &SqpSolver| -> u32 { s.history().iter().map(|h| h.qp_iterations).sum() };
            let (fed, cold) = (qp_iterations(&split), qp_iterations(&one));
            assert!(
                fed <= 3 && 3 * fed <= cold,
                "{fed} QP iterations, cold {cold}"
            );
        }
    }
}

/// A feedback needs a preparation of an NLP of the same structure, and
/// uses it once; a solve in between discards it.
#[test]
fn a_feedback_without_its_preparation_is_an_error() {
    let ocp = paper::unicycle_quadratic(10).unwrap();
    let x0 = [1.0, 1.0, 0.0];
    let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    let warm = WarmStart {
        z: nlp.default_guess().unwrap(),
        ..WarmStart::default()
    };
    let mut sqp = SqpSolver::default();
    let not_prepared = |r: Result<_, SolveError>| matches!(r, Err(SolveError::NotPrepared { .. }));

    assert!(not_prepared(sqp.feedback(&mut nlp)));
    sqp.prepare(&mut nlp, &warm).unwrap();
    assert!(sqp.feedback(&mut nlp).is_ok());
    assert!(
        not_prepared(sqp.feedback(&mut nlp)),
        "a preparation serves one feedback"
    );

    sqp.prepare(&mut nlp, &warm).unwrap();
    sqp.solve(&mut nlp, Some(&warm)).unwrap();
    assert!(
        not_prepared(sqp.feedback(&mut nlp)),
        "a solve discards the preparation"
    );

    sqp.prepare(&mut nlp, &warm).unwrap();
    let longer = paper::unicycle_quadratic(12).unwrap();
    let mut other = OcpNlp::new(&longer, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    assert!(not_prepared(sqp.feedback(&mut other)), "another structure");

    let short = WarmStart {
        z: vec![0.0; nlp.dims().n - 1],
        ..WarmStart::default()
    };
    assert!(matches!(
        sqp.prepare(&mut nlp, &short),
        Err(SolveError::InvalidProblem(_))
    ));
}

/// Off the prediction, with a Hessian model that does not depend on the
/// state (damped BFGS starts from the identity), the feedback is the
/// one-iteration solve from the measured state: the constraints, their
/// Jacobian (the unicycle's dynamics are nonlinear in the state) and the
/// gradient are those at the measurement. (The measurement is far from the
/// prediction here: the QP's warm start from the prediction's does not
/// converge in its few iterations, and the cold start after it gives the
/// step.)
#[test]
fn off_the_prediction_the_feedback_linearises_at_the_measured_state() {
    use recede_clarabel::HessianModel;
    let ocp = paper::unicycle_quadratic(20).unwrap();
    let (predicted, measured) = ([1.0, 1.0, 0.0], [1.05, 0.97, 0.02]);
    let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &predicted).unwrap();
    let warm = WarmStart {
        z: nlp.default_guess().unwrap(),
        ..WarmStart::default()
    };
    let settings = SqpSettings::default().hessian(HessianModel::DampedBfgs);
    let mut split = SqpSolver::new(settings.clone()).unwrap();
    split.prepare(&mut nlp, &warm).unwrap();
    nlp.set_initial_state(0.0, &measured).unwrap();
    let sol = split.feedback(&mut nlp).unwrap();

    let mut one = SqpSolver::new(settings.real_time_iteration(true)).unwrap();
    let reference = one.solve(&mut nlp, Some(&warm)).unwrap();
    let gap = sol
        .z
        .iter()
        .zip(&reference.z)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(gap <= 1e-12, "{gap}");
    assert!((sol.max_violation - reference.max_violation).abs() <= 1e-12);
}
