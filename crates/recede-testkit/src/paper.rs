//! The comparison of a backend with Ipopt on the paper's OCPs, shared by
//! the backends' tests.
//!
//! Same start means the NLP's default guess (the auxiliary plan where it
//! exists) for both backends; the same local minimum is checked on the
//! objective (1e-6 relative, both solved to 1e-8) and on the path.

use recede_ipopt::IpoptSolver;
use recede_models::design::Design;
use recede_nlp::{Solver, Status};
use recede_ocp::{Ocp, OcpNlp, Transcription};

/// For each of `transcriptions` and every terminal-set branch Ipopt solves,
/// `solver` from the same start reaches the same optimum; returns how many
/// (transcription, branch) pairs were compared.
///
/// `known` lists the `(transcription, branch)` pairs where `solver` is known
/// not to converge (see the car test): there it must not claim a solution
/// other than Ipopt's, and it is not counted.
pub fn compare<D: Design>(
    ocp: &Ocp<D>,
    x0: &[f64],
    solver: &mut dyn Solver,
    label: &str,
    transcriptions: &[Transcription],
    branches: std::ops::Range<usize>,
    known: &[(Transcription, usize)],
) -> usize {
    let mut ipopt = IpoptSolver::default();
    let mut compared = 0;
    for &t in transcriptions {
        for branch in branches.clone() {
            let mut nlp = OcpNlp::new(ocp, t, branch, 0.0, x0).unwrap();
            let reference = ipopt.solve(&mut nlp, None).unwrap();
            let mut nlp = OcpNlp::new(ocp, t, branch, 0.0, x0).unwrap();
            let sol = solver.solve(&mut nlp, None).unwrap();
            println!(
                "{label} {} branch {branch} from {x0:?}: {} {:.10} {:?} in {} it, {:?}; \
                 Ipopt {:.10} {:?} in {} it, {:?}",
                t.name(),
                solver.name(),
                sol.objective,
                sol.status,
                sol.stats.iterations,
                sol.stats.solve_time,
                reference.objective,
                reference.status,
                reference.stats.iterations,
                reference.stats.solve_time,
            );
            if reference.status != Status::Solved {
                continue;
            }
            let what = format!("{label} {} branch {branch} from {x0:?}", t.name());
            let same =
                (sol.objective - reference.objective).abs() <= 1e-6 * reference.objective.abs();
            if known.contains(&(t, branch)) {
                assert!(
                    sol.status != Status::Solved || same,
                    "{what}: a different solution claimed"
                );
                continue;
            }
            compared += 1;
            assert_eq!(sol.status, Status::Solved, "{what}");
            assert!(sol.max_violation < 1e-8, "{what}");
            assert!(
                (sol.objective - reference.objective).abs() <= 1e-6 * reference.objective.abs(),
                "{what}: {} {} vs Ipopt {}",
                solver.name(),
                sol.objective,
                reference.objective
            );
            // The same path: states at the nodes. (Controls need not be
            // unique: the car's curvature does not matter where it stands.)
            let a = nlp.trajectory(&sol.z).unwrap().states;
            let b = nlp.trajectory(&reference.z).unwrap().states;
            let gap = a
                .iter()
                .flatten()
                .zip(b.iter().flatten())
                .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(gap < 1e-3, "{what}: paths differ by {gap}");
        }
    }
    compared
}
