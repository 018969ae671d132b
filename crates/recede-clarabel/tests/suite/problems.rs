//! The SQP on problems with known answers: HS071, a Hock–Schittkowski set,
//! infeasible problems, and failures of the NLP's callbacks.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_clarabel::{Globalisation, HessianModel, SqpSettings, SqpSolver};
use recede_nlp::examples::{Hs071, hock_schittkowski};

use backend::{Infeasible, assert_hock_schittkowski_solution, stationarity};
use recede_nlp::{CommonSettings, SolveError, Solver, Status, WarmStart};
use recede_testkit::backend;

fn sqp(model: HessianModel) -> SqpSolver {
    SqpSolver::new(SqpSettings::default().hessian(model)).unwrap()
}

#[test]
fn hs071_reaches_the_known_optimum_with_both_hessian_models() {
    for model in [HessianModel::Exact, HessianModel::DampedBfgs] {
        let mut nlp = Hs071::new();
        let mut solver = sqp(model);
        let sol = solver.solve(&mut nlp, None).unwrap();
        assert_eq!(sol.status, Status::Solved, "{model:?}");
        assert!(
            (sol.objective - Hs071::OPTIMAL_VALUE).abs() < 1e-7,
            "{model:?}: {}",
            sol.objective
        );
        for (a, b) in sol.z.iter().zip(Hs071::MINIMISER) {
            assert!((a - b).abs() < 1e-6, "{model:?}: {:?}", sol.z);
        }
        assert!(sol.max_violation < 1e-8);
        assert!(stationarity(&mut nlp, &sol) < 1e-6, "{model:?}");
        // x1 = 1 is at its lower bound with a positive multiplier.
        assert!(
            sol.z_lower_multipliers[0] > 0.1,
            "{:?}",
            sol.z_lower_multipliers
        );
        let history = solver.history();
        assert_eq!(history.len(), sol.stats.iterations + 1);
        assert!(
            history
                .windows(2)
                .all(|w| w[1].iteration == w[0].iteration + 1)
        );
        let last = history.last().unwrap();
        assert!(last.stationarity <= 1e-8 && last.infeasibility <= 1e-8);
        if model == HessianModel::DampedBfgs {
            assert_eq!(sol.stats.evaluations.hessian, 0);
        }
    }
}

#[test]
fn hock_schittkowski_set_reaches_the_known_optima() {
    for model in [HessianModel::Exact, HessianModel::DampedBfgs] {
        for mut p in hock_schittkowski() {
            let mut solver = sqp(model);
            let sol = solver.solve(&mut p, None).unwrap();
            assert_hock_schittkowski_solution(&mut p, &sol, &format!("{model:?}"), 1e-5);
            eprintln!(
                "{} {model:?}: {} iterations, {} QP iterations",
                p.name,
                sol.stats.iterations,
                solver
                    .history()
                    .iter()
                    .map(|h| h.qp_iterations)
                    .sum::<u32>()
            );
        }
    }
}

#[test]
fn indefinite_hessians_are_convexified_not_followed() {
    // HS010 has a linear objective and a concave-in-parts constraint: the
    // Lagrangian Hessian is indefinite at the start.
    let mut p = hock_schittkowski()
        .into_iter()
        .find(|p| p.name == "hs010")
        .unwrap();
    let mut solver = sqp(HessianModel::Exact);
    let sol = solver.solve(&mut p, None).unwrap();
    assert_eq!(sol.status, Status::Solved);
    assert!(
        solver.history().iter().any(|h| h.modified_eigenvalues > 0),
        "{:?}",
        solver.history()
    );
}

#[test]
fn infeasible_problems_end_infeasible() {
    for nonlinear in [false, true] {
        for model in [HessianModel::Exact, HessianModel::DampedBfgs] {
            let mut solver = sqp(model);
            let sol = solver.solve(&mut Infeasible { nonlinear }, None).unwrap();
            assert_eq!(
                sol.status,
                Status::Infeasible,
                "nonlinear {nonlinear} {model:?}"
            );
            assert!(sol.max_violation > 0.1);
            assert!(solver.history().iter().any(|h| h.elastic));
        }
    }
}

#[test]
fn warm_start_from_the_solution_converges_at_once() {
    let mut solver = sqp(HessianModel::Exact);
    let cold = solver.solve(&mut Hs071::new(), None).unwrap();
    let warm = solver
        .solve(&mut Hs071::new(), Some(&WarmStart::from_solution(&cold)))
        .unwrap();
    assert_eq!(warm.status, Status::Solved);
    assert!(warm.stats.iterations <= 1, "{}", warm.stats.iterations);
    // Primal-only warm start near the optimum: fewer iterations than cold.
    let near = WarmStart {
        z: cold.z.iter().map(|v| v + 1e-3).collect(),
        ..Default::default()
    };
    let primal = solver.solve(&mut Hs071::new(), Some(&near)).unwrap();
    assert_eq!(primal.status, Status::Solved);
    assert!(primal.stats.iterations < cold.stats.iterations);
    for bad in [
        WarmStart {
            z: vec![1.0; 3],
            ..Default::default()
        },
        WarmStart {
            z: vec![f64::NAN; 4],
            ..Default::default()
        },
        WarmStart {
            z: vec![1.0; 4],
            lambda: Some(vec![0.0; 5]),
            ..Default::default()
        },
    ] {
        assert!(matches!(
            solver.solve(&mut Hs071::new(), Some(&bad)),
            Err(SolveError::InvalidProblem(_))
        ));
    }
}

#[test]
fn real_time_iterations_converge_to_the_solution() {
    // From a perturbed point, repeated single full steps (each a warm start
    // from the last) reach the SQP's solution: one QP per call, and the
    // last call finds the KKT conditions already met.
    let mut full = sqp(HessianModel::Exact);
    let reference = full.solve(&mut Hs071::new(), None).unwrap();
    let mut rti = SqpSolver::new(SqpSettings::default().real_time_iteration(true)).unwrap();
    let mut warm = WarmStart {
        z: reference.z.iter().map(|v| v + 0.02).collect(),
        lambda: Some(reference.lambda.iter().map(|v| v * 0.9).collect()),
        bound_multipliers: None,
    };
    let mut errors = Vec::new();
    let mut last = None;
    for _ in 0..8 {
        let sol = rti.solve(&mut Hs071::new(), Some(&warm)).unwrap();
        assert!(sol.stats.iterations <= 1);
        assert_eq!(rti.history().len(), sol.stats.iterations + 1);
        let e = sol
            .z
            .iter()
            .zip(&reference.z)
            .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        errors.push(e);
        warm = WarmStart::from_solution(&sol);
        last = Some(sol);
    }
    let last = last.unwrap();
    assert_eq!(last.status, Status::Solved, "{errors:?}");
    assert_eq!(last.stats.iterations, 0, "{errors:?}");
    assert!(errors[7] < 1e-7, "{errors:?}");
    // Before it converged, a call stops after its one step.
    let first = SqpSolver::new(SqpSettings::default().real_time_iteration(true))
        .unwrap()
        .solve(&mut Hs071::new(), None)
        .unwrap();
    assert_eq!(
        (first.status, first.stats.iterations),
        (Status::MaxIterations, 1)
    );
}

#[test]
fn full_steps_without_line_search_still_solve_a_convex_problem() {
    let mut p = hock_schittkowski()
        .into_iter()
        .find(|p| p.name == "hs035")
        .unwrap();
    let mut solver =
        SqpSolver::new(SqpSettings::default().globalisation(Globalisation::FullStep)).unwrap();
    let sol = solver.solve(&mut p, None).unwrap();
    assert_eq!(sol.status, Status::Solved);
    assert!((sol.objective - p.optimal_value).abs() < 1e-8);
}

#[test]
fn callback_errors_and_panics_are_reported_not_propagated() {
    backend::assert_callback_failures_are_reported(&mut sqp(HessianModel::Exact));
}

#[test]
fn limits_and_settings() {
    let mut solver = SqpSolver::new(
        SqpSettings::default().common(CommonSettings::default().with_max_iterations(2)),
    )
    .unwrap();
    let sol = solver.solve(&mut Hs071::new(), None).unwrap();
    assert_eq!(sol.status, Status::MaxIterations);
    assert_eq!(sol.stats.iterations, 2);
    assert!(SqpSolver::new(SqpSettings::default().qp_tolerance(f64::NAN)).is_err());
    assert!(SqpSolver::new(SqpSettings::default().acceptable_tolerance(1e-12)).is_err());
    // A setting made bad through the trait is caught at the next solve.
    solver.settings_mut().tolerance = -1.0;
    assert!(matches!(
        solver.solve(&mut Hs071::new(), None),
        Err(SolveError::InvalidSetting { .. })
    ));
}

/// `min √(1 + z²)` on `|z| ≤ 100` from `z = 2`: the Newton step (to
/// `z = −10`) raises `f`, so the line search backtracks. Every objective
/// evaluation after the first takes `pause`.
struct SlowPseudoHuber {
    pause: std::time::Duration,
    objective_calls: usize,
}

impl recede_nlp::Nlp for SlowPseudoHuber {
    fn dims(&self) -> recede_nlp::NlpDims {
        recede_nlp::NlpDims {
            n: 1,
            m: 0,
            nnz_jacobian: 0,
            nnz_hessian: 1,
        }
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower[0] = -100.0;
        upper[0] = 100.0;
    }
    fn constraint_bounds(&self, _: &mut [f64], _: &mut [f64]) {}
    fn initial_point(&self, z: &mut [f64]) {
        z[0] = 2.0;
    }
    fn jacobian_structure(&self, _: &mut [usize], _: &mut [usize]) {}
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows[0] = 0;
        cols[0] = 0;
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, recede_nlp::EvalError> {
        self.objective_calls += 1;
        if self.objective_calls > 1 {
            std::thread::sleep(self.pause);
        }
        Ok((1.0 + z[0] * z[0]).sqrt())
    }
    fn gradient(&mut self, z: &[f64], grad: &mut [f64]) -> Result<(), recede_nlp::EvalError> {
        grad[0] = z[0] / (1.0 + z[0] * z[0]).sqrt();
        Ok(())
    }
    fn constraints(&mut self, _: &[f64], _: &mut [f64]) -> Result<(), recede_nlp::EvalError> {
        Ok(())
    }
    fn jacobian_values(&mut self, _: &[f64], _: &mut [f64]) -> Result<(), recede_nlp::EvalError> {
        Ok(())
    }
    fn hessian_values(
        &mut self,
        z: &[f64],
        sigma: f64,
        _: &[f64],
        values: &mut [f64],
    ) -> Result<(), recede_nlp::EvalError> {
        values[0] = sigma * (1.0 + z[0] * z[0]).powf(-1.5);
        Ok(())
    }
}

#[test]
fn a_deadline_inside_a_line_search_ends_the_solve_at_the_last_iterate() {
    use std::time::{Duration, Instant};
    // Without a deadline the first iteration backtracks.
    let mut nlp = SlowPseudoHuber {
        pause: Duration::ZERO,
        objective_calls: 0,
    };
    let mut solver = sqp(HessianModel::Exact);
    let sol = solver.solve(&mut nlp, None).unwrap();
    assert_eq!(sol.status, Status::Solved);
    assert!(sol.z[0].abs() < 1e-6, "{:?}", sol.z);
    let first = solver.history()[1];
    assert!(first.step_length < 1.0, "{first:?}");
    // With every trial slower than the budget the solve stops after the
    // first trial, at the starting point, instead of finishing the search.
    let mut nlp = SlowPseudoHuber {
        pause: Duration::from_millis(30),
        objective_calls: 0,
    };
    let limits =
        recede_nlp::SolveLimits::default().with_deadline(Instant::now() + Duration::from_millis(5));
    let sol = solver.solve_within(&mut nlp, None, limits).unwrap();
    assert_eq!(sol.status, Status::TimeLimit);
    assert_eq!(sol.stats.iterations, 0);
    assert!(
        nlp.objective_calls <= 2,
        "{} objective calls",
        nlp.objective_calls
    );
    assert_eq!(sol.z, vec![2.0]);
    assert!((sol.objective - 5f64.sqrt()).abs() < 1e-15);
}
