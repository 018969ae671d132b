//! A linear-quadratic OCP (double integrator) solved by Ipopt through every
//! transcription matches the discrete Riccati solution of that
//! transcription's own discretisation to 1e-6 (reference in
//! `recede-ocp/tests/support/lq_reference.rs`).

#![allow(clippy::unwrap_used)] // tests fail by panicking

#[path = "../../recede-ocp/tests/support/lq_reference.rs"]
mod lq_reference;

use lq_reference::{X0, cases, riccati};
use recede_ipopt::{IpoptSettings, IpoptSolver};
use recede_nlp::{CommonSettings, Solver, Status};
use recede_ocp::OcpNlp;

#[test]
fn lq_ocp_matches_riccati_through_every_transcription() {
    let settings = IpoptSettings::default().common(CommonSettings::default().with_tolerance(1e-10));
    let mut solver = IpoptSolver::new(settings).unwrap();
    for substeps in [1, 3] {
        let (ocp, cases) = cases(substeps);
        for (t, step) in cases {
            let (value, controls) = riccati(step.as_ref());
            let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &X0).unwrap();
            let sol = solver.solve(&mut nlp, None).unwrap();
            assert_eq!(sol.status, Status::Solved, "{}", t.name());
            assert!(
                (sol.objective - value).abs() <= 1e-6 * value,
                "{}: {} vs Riccati {value}",
                t.name(),
                sol.objective
            );
            let got = nlp.controls(&sol.z);
            for (k, (a, b)) in got.iter().zip(&controls).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                    "{}: u[{k}] = {a} vs Riccati {b}",
                    t.name()
                );
            }
        }
    }
}
