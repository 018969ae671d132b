//! Prints the outer iterations of the augmented-Lagrangian solver on a
//! named problem: `cargo run -p recede-argmin --example trace -- hs071`
//! (names: `recede-ocp/tests/support/named_problem.rs`, e.g. `hs010`,
//! `unicycle-ms` with `X0=0,1,0`). `HZ=1` selects Hager–Zhang, `MEM=k`
//! the L-BFGS memory.

use recede_argmin::{AugLagSettings, AugLagSolver, LineSearchMethod};
use recede_nlp::Solver;

use recede_testkit::named;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "hs071".to_string());
    let mut settings = AugLagSettings::default();
    settings.common.verbosity = 1;
    if std::env::var_os("HZ").is_some() {
        settings = settings.line_search(LineSearchMethod::HagerZhang);
    }
    // MEM=k sets the L-BFGS memory.
    if let Ok(m) = std::env::var("MEM") {
        settings = settings.memory(m.parse()?);
    }
    // ITERS=k sets the iteration budget.
    if let Ok(k) = std::env::var("ITERS") {
        settings.common.max_iterations = k.parse()?;
    }
    let mut solver = AugLagSolver::new(settings)?;
    let sol = named::with_named_problem(&name, |nlp| solver.solve(nlp, None))??;
    println!(
        "{name}: {:?} f = {:.12}, violation {:.2e}, {} iterations, {} outer, {:?}, {:?}",
        sol.status,
        sol.objective,
        sol.max_violation,
        sol.stats.iterations,
        solver.history().len(),
        sol.stats.evaluations,
        sol.stats.solve_time
    );
    Ok(())
}
