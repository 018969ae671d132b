//! The augmented-Lagrangian backend on problems with known answers: HS071
//! and the Hock–Schittkowski set with both line searches, infeasible
//! problems, warm starts, bounds kept exactly, failing callbacks, limits.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_argmin::{AugLagSettings, AugLagSolver, LineSearchMethod};
use recede_nlp::examples::{Hs071, hock_schittkowski, more_hock_schittkowski};
use recede_nlp::{CommonSettings, SolveError, Solver, Status, WarmStart};

use backend::{Hooked, Infeasible, assert_hock_schittkowski_solution, stationarity};
use recede_testkit::backend;

const METHODS: [LineSearchMethod; 2] =
    [LineSearchMethod::MoreThuente, LineSearchMethod::HagerZhang];

fn solver(method: LineSearchMethod) -> AugLagSolver {
    AugLagSolver::new(AugLagSettings::default().line_search(method)).unwrap()
}

#[test]
fn hs071_reaches_the_known_optimum_with_both_line_searches() {
    for method in METHODS {
        let mut nlp = Hs071::new();
        let mut s = solver(method);
        let sol = s.solve(&mut nlp, None).unwrap();
        println!(
            "{method:?}: {} in {} it",
            sol.objective, sol.stats.iterations
        );
        assert_eq!(sol.status, Status::Solved, "{method:?}");
        assert!((sol.objective - Hs071::OPTIMAL_VALUE).abs() <= 1e-7 * Hs071::OPTIMAL_VALUE);
        for (a, b) in sol.z.iter().zip(&Hs071::MINIMISER) {
            assert!((a - b).abs() < 1e-5, "{method:?}: {:?}", sol.z);
        }
        assert!(sol.max_violation <= 1e-8);
        assert!(stationarity(&mut nlp, &sol) <= 1e-7, "{method:?}");
        assert_eq!(sol.stats.evaluations.hessian, 0);
        // The history ends with the iteration whose residuals passed.
        let last = s.history().last().unwrap();
        assert!(last.residuals.dual() <= 1e-8 && last.residuals.feasibility <= 1e-8);
    }
}

#[test]
fn hock_schittkowski_set_reaches_the_known_optima() {
    for method in METHODS {
        for mut p in hock_schittkowski()
            .into_iter()
            .chain(more_hock_schittkowski())
        {
            let sol = solver(method).solve(&mut p, None).unwrap();
            assert_hock_schittkowski_solution(&mut p, &sol, &format!("{method:?}"), 1e-4);
        }
    }
    // Without the penalty's curvature in L-BFGS's initial matrix too.
    for mut p in hock_schittkowski()
        .into_iter()
        .chain(more_hock_schittkowski())
    {
        let settings = AugLagSettings::default().precondition(false);
        let sol = AugLagSolver::new(settings)
            .unwrap()
            .solve(&mut p, None)
            .unwrap();
        assert_hock_schittkowski_solution(&mut p, &sol, "without preconditioning", 1e-4);
    }
}

#[test]
fn infeasible_problems_end_infeasible() {
    for nonlinear in [false, true] {
        let mut s = solver(LineSearchMethod::MoreThuente);
        let sol = s.solve(&mut Infeasible { nonlinear }, None).unwrap();
        assert_eq!(sol.status, Status::Infeasible, "nonlinear {nonlinear}");
        assert!(sol.max_violation > 0.1);
        // Declared only at the largest penalty.
        let last = s.history().last().unwrap();
        assert_eq!(last.penalty, s.auglag_settings().max_penalty);
    }
}

#[test]
fn warm_start_from_the_solution_converges_at_once() {
    let mut s = solver(LineSearchMethod::MoreThuente);
    let cold = s.solve(&mut Hs071::new(), None).unwrap();
    let warm = s
        .solve(&mut Hs071::new(), Some(&WarmStart::from_solution(&cold)))
        .unwrap();
    println!(
        "cold {} it, warm {} it",
        cold.stats.iterations, warm.stats.iterations
    );
    assert_eq!(warm.status, Status::Solved);
    assert!(warm.stats.iterations * 4 < cold.stats.iterations);
    assert!((warm.objective - cold.objective).abs() < 1e-8 * cold.objective);
    // Without the multipliers the penalty method must find them again.
    let primal_only = WarmStart {
        z: cold.z.clone(),
        ..WarmStart::default()
    };
    let warm_primal = s.solve(&mut Hs071::new(), Some(&primal_only)).unwrap();
    assert_eq!(warm_primal.status, Status::Solved);
    assert!(warm_primal.stats.iterations > warm.stats.iterations);
    // Wrong lengths are rejected, naming the vector.
    let bad = WarmStart {
        z: vec![1.0; 3],
        ..WarmStart::default()
    };
    let err = s.solve(&mut Hs071::new(), Some(&bad)).unwrap_err();
    assert!(err.to_string().contains("warm start z"), "{err}");
}

#[test]
fn bounds_are_kept_exactly_at_every_evaluation() {
    for method in METHODS {
        // Every point the NLP sees, against HS071's box [1, 5], from a start
        // outside it that the solver must project.
        let mut worst = f64::NEG_INFINITY;
        let mut nlp = Hooked {
            inner: Hs071::new(),
            start: Some([0.0, 6.0, 5.0, 1.0]),
            hook: |_: &'static str, z: &[f64]| {
                for &v in z {
                    worst = worst.max(1.0 - v).max(v - 5.0);
                }
                Ok(())
            },
        };
        let sol = solver(method).solve(&mut nlp, None).unwrap();
        assert_eq!(sol.status, Status::Solved, "{method:?}");
        assert!(worst <= 0.0, "{method:?}: evaluated {worst} outside");
        // x1 sits on its lower bound exactly, with a positive multiplier.
        assert_eq!(sol.z[0], 1.0);
        assert!(sol.z_lower_multipliers[0] > 0.1);
    }
}

#[test]
fn callback_errors_and_panics_are_reported_not_propagated() {
    backend::assert_callback_failures_are_reported(&mut solver(LineSearchMethod::MoreThuente));
}

#[test]
fn limits_and_settings() {
    let mut s = AugLagSolver::new(
        AugLagSettings::default().common(CommonSettings::default().with_max_iterations(5)),
    )
    .unwrap();
    let sol = s.solve(&mut Hs071::new(), None).unwrap();
    assert_eq!(sol.status, Status::MaxIterations);
    assert!(sol.stats.iterations <= 5);
    let mut s = AugLagSolver::new(AugLagSettings::default().max_outer_iterations(1)).unwrap();
    let sol = s.solve(&mut Hs071::new(), None).unwrap();
    assert_eq!(sol.status, Status::MaxIterations);
    assert_eq!(s.history().len(), 1);
    assert!(AugLagSolver::new(AugLagSettings::default().memory(0)).is_err());
    assert!(AugLagSolver::new(AugLagSettings::default().required_reduction(1.5)).is_err());
    assert!(AugLagSolver::new(AugLagSettings::default().initial_penalty(f64::NAN)).is_err());
    assert!(AugLagSolver::new(AugLagSettings::default().acceptable_tolerance(1e-12)).is_err());
    s.settings_mut().tolerance = -1.0;
    assert!(matches!(
        s.solve(&mut Hs071::new(), None),
        Err(SolveError::InvalidSetting { .. })
    ));
}
