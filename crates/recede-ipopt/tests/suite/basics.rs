//! HS071 and the Hock–Schittkowski sets, statuses, warm starts, options
//! and failures at the FFI boundary.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::time::Duration;

use recede_ipopt::{HessianMode, IpoptSettings, IpoptSolver, OptionValue};
use recede_nlp::examples::{Hs071, hock_schittkowski, more_hock_schittkowski};
use recede_nlp::{CommonSettings, Nlp, NlpProblemData, SolveError, Solver, Status, WarmStart};
use recede_testkit::backend::assert_hock_schittkowski_solution;

#[test]
fn hock_schittkowski_sets_reach_the_known_optima() {
    let mut solver = IpoptSolver::default();
    for mut p in hock_schittkowski()
        .into_iter()
        .chain(more_hock_schittkowski())
    {
        let sol = solver.solve(&mut p, None).unwrap();
        assert_hock_schittkowski_solution(&mut p, &sol, "ipopt", 1e-5);
    }
}

#[test]
fn hs071_reaches_the_known_optimum_with_consistent_multipliers() {
    let mut nlp = Hs071::new();
    let sol = IpoptSolver::default().solve(&mut nlp, None).unwrap();
    assert_eq!(sol.status, Status::Solved);
    assert!(
        (sol.objective - Hs071::OPTIMAL_VALUE).abs() < 1e-7,
        "{} {:?}",
        sol.objective,
        sol.z
    );
    for (a, b) in sol.z.iter().zip(Hs071::MINIMISER) {
        assert!((a - b).abs() < 1e-7, "{:?}", sol.z);
    }
    assert!(
        sol.max_violation < 1e-8,
        "{} at {:?}",
        sol.max_violation,
        sol.z
    );
    assert!(sol.stats.iterations > 3 && sol.stats.evaluations.hessian > 0);
    // Stationarity of the Lagrangian f + λᵀg − z_Lᵀ(x − xl) + z_Uᵀ(x − xu).
    let d = NlpProblemData::read(&nlp).unwrap();
    let mut grad = [0.0; 4];
    nlp.gradient(&sol.z, &mut grad).unwrap();
    let mut jac = [0.0; 8];
    nlp.jacobian_values(&sol.z, &mut jac).unwrap();
    for (j, &gj) in grad.iter().enumerate() {
        let mut r = gj - sol.z_lower_multipliers[j] + sol.z_upper_multipliers[j];
        for (k, (&row, &col)) in d.jac_rows.iter().zip(&d.jac_cols).enumerate() {
            if col == j {
                r += sol.lambda[row] * jac[k];
            }
        }
        assert!(r.abs() < 1e-6, "stationarity residual {r} in x{j}");
    }
}

#[test]
fn limited_memory_mode_and_warm_start() {
    let lm =
        IpoptSolver::new(IpoptSettings::default().hessian(HessianMode::LimitedMemory)).unwrap();
    let sol = lm.clone().solve(&mut Hs071::new(), None).unwrap();
    assert!(sol.status.is_success());
    assert!((sol.objective - Hs071::OPTIMAL_VALUE).abs() < 1e-6);
    assert_eq!(sol.stats.evaluations.hessian, 0);

    let mut solver = IpoptSolver::default();
    let cold = solver.solve(&mut Hs071::new(), None).unwrap();
    let warm = solver
        .solve(&mut Hs071::new(), Some(&WarmStart::from_solution(&cold)))
        .unwrap();
    assert_eq!(warm.status, Status::Solved);
    assert!(
        warm.stats.iterations < cold.stats.iterations,
        "{} vs {}",
        warm.stats.iterations,
        cold.stats.iterations
    );
    let bad = WarmStart {
        z: vec![1.0; 3],
        ..Default::default()
    };
    assert!(matches!(
        solver.solve(&mut Hs071::new(), Some(&bad)),
        Err(SolveError::InvalidProblem(_))
    ));
}

#[test]
fn unknown_options_and_bad_values_are_rejected_by_name() {
    for (name, value) in [
        ("no_such_option", OptionValue::Int(3)),
        ("mu_strategy", OptionValue::Str("sideways".into())),
    ] {
        let mut s = IpoptSolver::new(IpoptSettings::default().option(name, value)).unwrap();
        let e = s.solve(&mut Hs071::new(), None).unwrap_err();
        assert!(
            matches!(&e, SolveError::InvalidSetting { name: n, .. } if n == name),
            "{e}"
        );
    }
    assert!(
        IpoptSolver::new(
            IpoptSettings::default().common(CommonSettings::default().with_tolerance(0.0))
        )
        .is_err()
    );
    // A valid pass-through option is applied: one iteration only.
    let mut s =
        IpoptSolver::new(IpoptSettings::default().option("max_iter", OptionValue::Int(1))).unwrap();
    assert_eq!(
        s.solve(&mut Hs071::new(), None).unwrap().status,
        Status::MaxIterations
    );
}

/// The failing-on-demand problem of `examples/every_path.rs`.
#[path = "../../examples/every_path.rs"]
mod every_path;
use every_path::Flaky as Tiny;

#[test]
fn an_infeasible_problem_returns_the_infeasible_status() {
    let sol = IpoptSolver::default()
        .solve(
            &mut Tiny {
                infeasible: true,
                ..Default::default()
            },
            None,
        )
        .unwrap();
    assert_eq!(sol.status, Status::Infeasible);
    assert!(sol.max_violation > 0.1);
    let ok = IpoptSolver::default()
        .solve(&mut Tiny::default(), None)
        .unwrap();
    assert!(ok.status.is_success(), "{:?}", ok.status);
}

#[test]
fn a_nan_in_a_callback_stops_the_solve_with_a_clear_status() {
    let sol = IpoptSolver::default()
        .solve(
            &mut Tiny {
                nan_after: Some(3),
                ..Default::default()
            },
            None,
        )
        .unwrap();
    assert_eq!(sol.status, Status::EvaluationError);
    let sol = IpoptSolver::default()
        .solve(
            &mut Tiny {
                nan_after: Some(0),
                ..Default::default()
            },
            None,
        )
        .unwrap();
    assert_eq!(sol.status, Status::EvaluationError);
}

#[test]
fn a_panicking_callback_does_not_cross_the_ffi_boundary() {
    let mut nlp = Tiny {
        panic_after: Some(2),
        ..Default::default()
    };
    let e = IpoptSolver::default().solve(&mut nlp, None).unwrap_err();
    assert!(
        matches!(&e, SolveError::CallbackPanicked { message, .. } if message.contains("blew up")),
        "{e}"
    );
    // The solver is still usable afterwards.
    assert!(
        IpoptSolver::default()
            .solve(&mut Hs071::new(), None)
            .unwrap()
            .status
            .is_success()
    );
}

#[test]
fn time_limit_and_cancellation_stop_the_solve() {
    let settings = IpoptSettings::default()
        .common(CommonSettings::default().with_time_limit(Duration::from_nanos(1)));
    let sol = IpoptSolver::new(settings)
        .unwrap()
        .solve(&mut Hs071::new(), None)
        .unwrap();
    assert_eq!(sol.status, Status::TimeLimit);

    let mut solver = IpoptSolver::default();
    let flag = solver.cancel_handle();
    let mut nlp = Tiny {
        cancel_after: Some((2, flag)),
        ..Default::default()
    };
    assert_eq!(
        solver.solve(&mut nlp, None).unwrap().status,
        Status::Interrupted
    );
    // The flag is cleared at the next solve.
    assert!(
        solver
            .solve(&mut Hs071::new(), None)
            .unwrap()
            .status
            .is_success()
    );
}

#[test]
fn solver_is_send_and_named() {
    fn is_send<T: Send>(_: &T) {}
    let s = IpoptSolver::default();
    is_send(&s);
    assert_eq!(s.name(), "ipopt");
}

/// One solver, its Ipopt problem kept between solves: a cold solve after a
/// warm one is the fresh solver's cold solve (the warm start's options do
/// not linger), and NLPs of other sizes or bounds get problems of their own.
#[test]
fn a_kept_problem_solves_as_a_fresh_one() {
    let fresh = |nlp: &mut dyn Nlp, warm: Option<&WarmStart>| {
        IpoptSolver::default().solve(nlp, warm).unwrap()
    };
    let mut kept = IpoptSolver::default();
    let cold = kept.solve(&mut Hs071::new(), None).unwrap();
    let warm = WarmStart {
        z: cold.z.clone(),
        lambda: Some(cold.lambda.clone()),
        bound_multipliers: Some((
            cold.z_lower_multipliers.clone(),
            cold.z_upper_multipliers.clone(),
        )),
    };
    let kept_warm = kept.solve(&mut Hs071::new(), Some(&warm)).unwrap();
    let fresh_warm = fresh(&mut Hs071::new(), Some(&warm));
    assert_eq!(kept_warm.stats.iterations, fresh_warm.stats.iterations);
    assert_eq!(kept_warm.z, fresh_warm.z);
    assert!(kept_warm.stats.iterations < cold.stats.iterations);
    let again = kept.solve(&mut Hs071::new(), None).unwrap();
    let fresh_cold = fresh(&mut Hs071::new(), None);
    assert_eq!(again.stats.iterations, cold.stats.iterations);
    assert_eq!(again.stats.iterations, fresh_cold.stats.iterations);
    assert_eq!(again.z, fresh_cold.z);
    assert_eq!(again.lambda, fresh_cold.lambda);
    // Other NLPs in turn through the same solver: each as a fresh solver
    // solves it (the HS set has other sizes and bounds).
    for mut p in hock_schittkowski().into_iter().take(6) {
        let a = kept.solve(&mut p, None).unwrap();
        let b = fresh(&mut p, None);
        assert_eq!(
            (a.status, a.stats.iterations),
            (b.status, b.stats.iterations)
        );
        assert_eq!(a.z, b.z);
    }
    // A time limit set for one solve does not stay for the next.
    kept.settings_mut().time_limit = Some(Duration::from_nanos(1));
    let limited = kept.solve(&mut Hs071::new(), None).unwrap();
    assert_eq!(limited.status, Status::TimeLimit);
    kept.settings_mut().time_limit = None;
    let unlimited = kept.solve(&mut Hs071::new(), None).unwrap();
    assert_eq!(unlimited.status, Status::Solved);
    assert_eq!(unlimited.z, fresh_cold.z);
}
