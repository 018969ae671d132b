//! The linear-quadratic OCP (double integrator) through every
//! transcription: the SQP's first QP is the whole problem, so one iteration
//! reaches the discrete Riccati solution of the transcription's own
//! discretisation (reference in `recede-ocp/tests/support/lq_reference.rs`).

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_testkit::lq;

use recede_clarabel::{HessianModel, SqpSettings, SqpSolver};
use recede_nlp::CommonSettings;

#[test]
fn lq_ocp_is_solved_in_one_iteration_and_matches_riccati() {
    // With linear dynamics the constraints have no curvature: the
    // Gauss–Newton model is the exact Hessian, and as fast.
    for model in [HessianModel::Exact, HessianModel::GaussNewton] {
        let settings = SqpSettings::default()
            .hessian(model)
            .common(CommonSettings::default().with_tolerance(1e-10));
        let mut solver = SqpSolver::new(settings).unwrap();
        lq_in_one_iteration(&mut solver);
    }
}

fn lq_in_one_iteration(solver: &mut SqpSolver) {
    lq::assert_matches_riccati(solver, 1e-8, 1e-7, |t, sol, sqp| {
        assert_eq!(sol.stats.iterations, 1, "{}", t.name());
        // The Hessian is positive semidefinite: used as it is.
        let h = &sqp.history()[1];
        assert_eq!(
            (h.modified_eigenvalues, h.augmentation),
            (0, 0.0),
            "{}",
            t.name()
        );
    });
}
