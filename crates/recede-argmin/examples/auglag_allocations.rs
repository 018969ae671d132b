//! Heap allocations of the augmented-Lagrangian solver per L-BFGS
//! iteration, measured as the difference between solves stopped after 100
//! and after 50 iterations from the same start (the per-solve set-up
//! cancels): `cargo run --release -p recede-argmin --example auglag_allocations`.
//!
//! None of them is in the merit function or the two-loop recursion (unit
//! tests `evaluations_do_not_allocate`, `push_and_direction_do_not_allocate`);
//! they are the owned vectors argmin's interface takes and returns — an
//! owned `Vec` per gradient, a new point per line-search trial
//! (`scaled_add`, and ours in the slope search), the point, gradient and
//! direction handed to each line search's state — and argmin's executor:
//! the states' best-so-far clones, one executor per line search and its
//! function-count map keyed by `String`.

use recede_argmin::{AugLagSettings, AugLagSolver};
use recede_nlp::{CommonSettings, Solver};
use recede_ocp::{OcpNlp, Transcription, paper};
use recede_testkit::alloc::{CountingAllocator, allocations_during};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ocp = paper::unicycle(20)?;
    for t in Transcription::ALL {
        let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &[1.0, 1.0, 0.0])?;
        let mut runs = Vec::new();
        for k in [50, 100] {
            let settings =
                AugLagSettings::default().common(CommonSettings::default().with_max_iterations(k));
            let mut solver = AugLagSolver::new(settings)?;
            let mut result = None;
            let n = allocations_during(|| {
                result = Some(solver.solve(&mut nlp, None));
            });
            let sol = result.ok_or("no solve ran")??;
            let evaluations = sol.stats.evaluations.objective;
            runs.push((n, sol.stats.iterations, evaluations));
        }
        let (a, b) = (runs[0], runs[1]);
        let per_iteration = (b.0 - a.0) as f64 / (b.1 - a.1) as f64;
        let per_evaluation = (b.0 - a.0) as f64 / (b.2 - a.2) as f64;
        println!(
            "{}: {} allocations in {} iterations ({} evaluations), {} in {} ({}): \
             {per_iteration:.1} per iteration, {per_evaluation:.1} per evaluation",
            t.name(),
            a.0,
            a.1,
            a.2,
            b.0,
            b.1,
            b.2
        );
    }
    Ok(())
}
