//! Heap allocations of one SQP iteration, measured as the difference
//! between solves stopped after k + 1 and after k iterations from the same
//! start (the per-solve set-up cancels):
//! `cargo run --release -p recede-clarabel --example sqp_allocations`.

use recede_clarabel::{SqpSettings, SqpSolver};
use recede_nlp::{CommonSettings, Solver};
use recede_ocp::{OcpNlp, Transcription, paper};
use recede_testkit::alloc::{CountingAllocator, allocations_during};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ocp = paper::unicycle(20)?;
    for t in Transcription::ALL {
        let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &[1.0, 1.0, 0.0])?;
        let mut counts = Vec::new();
        for k in [2, 3, 4] {
            let settings =
                SqpSettings::default().common(CommonSettings::default().with_max_iterations(k));
            let mut solver = SqpSolver::new(settings)?;
            // Warm-up: the workspace for this structure is built here.
            solver.solve(&mut nlp, None)?;
            let mut result = Ok(());
            let n = allocations_during(|| {
                result = solver.solve(&mut nlp, None).map(|_| ());
            });
            result?;
            counts.push(n);
        }
        println!(
            "{}: allocations per solve stopped after 2, 3, 4 iterations: {:?}; per iteration: {}, {}",
            t.name(),
            counts,
            counts[1] as i64 - counts[0] as i64,
            counts[2] as i64 - counts[1] as i64
        );
    }
    Ok(())
}
