//! The linear-quadratic OCP (double integrator) through every
//! transcription reaches the discrete Riccati solution of the
//! transcription's own discretisation (reference in
//! `recede-ocp/tests/support/lq_reference.rs`).

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_testkit::lq;

use recede_argmin::AugLagSolver;

#[test]
fn lq_ocp_matches_riccati_through_every_transcription() {
    let mut solver = AugLagSolver::default();
    lq::assert_matches_riccati(&mut solver, 1e-7, 1e-5, |t, sol, s| {
        println!(
            "{}: {} iterations, {} outer",
            t.name(),
            sol.stats.iterations,
            s.history().len()
        );
        assert!(sol.max_violation <= 1e-8, "{}", t.name());
    });
}
