//! A linear-quadratic OCP (double integrator) solved by Ipopt through every
//! transcription matches the discrete Riccati solution of that
//! transcription's own discretisation to 1e-6 (reference in
//! `recede-ocp/tests/support/lq_reference.rs`).

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_testkit::lq;

use recede_ipopt::{IpoptSettings, IpoptSolver};
use recede_nlp::CommonSettings;

#[test]
fn lq_ocp_matches_riccati_through_every_transcription() {
    let settings = IpoptSettings::default().common(CommonSettings::default().with_tolerance(1e-10));
    let mut solver = IpoptSolver::new(settings).unwrap();
    lq::assert_matches_riccati(&mut solver, 1e-6, 1e-6, |_, _, _| {});
}
