//! The linear-quadratic OCP (double integrator) through every
//! transcription: the SQP's first QP is the whole problem, so one iteration
//! reaches the discrete Riccati solution of the transcription's own
//! discretisation (reference in `recede-ocp/tests/support/lq_reference.rs`).

#![allow(clippy::unwrap_used)] // tests fail by panicking

#[path = "../../recede-ocp/tests/support/lq_reference.rs"]
mod lq_reference;

use lq_reference::{X0, cases, riccati};
use recede_clarabel::{SqpSettings, SqpSolver};
use recede_nlp::{CommonSettings, Solver, Status};
use recede_ocp::OcpNlp;

#[test]
fn lq_ocp_is_solved_in_one_iteration_and_matches_riccati() {
    let settings = SqpSettings::default().common(CommonSettings::default().with_tolerance(1e-10));
    let mut solver = SqpSolver::new(settings).unwrap();
    for substeps in [1, 3] {
        let (ocp, cases) = cases(substeps);
        for (t, step) in cases {
            let (value, controls) = riccati(step.as_ref());
            let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &X0).unwrap();
            let sol = solver.solve(&mut nlp, None).unwrap();
            assert_eq!(sol.status, Status::Solved, "{}", t.name());
            assert_eq!(sol.stats.iterations, 1, "{}", t.name());
            // The Hessian is positive semidefinite: used as it is.
            let h = &solver.history()[1];
            assert_eq!(
                (h.modified_eigenvalues, h.augmentation),
                (0, 0.0),
                "{}",
                t.name()
            );
            assert!(
                (sol.objective - value).abs() <= 1e-8 * value,
                "{}: {} vs Riccati {value}",
                t.name(),
                sol.objective
            );
            let got = nlp.controls(&sol.z);
            for (k, (a, b)) in got.iter().zip(&controls).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-7 * (1.0 + b.abs()),
                    "{}: u[{k}] = {a} vs Riccati {b}",
                    t.name()
                );
            }
        }
    }
}
