//! Solves the linearised unicycle's QP (`recede_benches::riccati_qp`) many
//! times with the Riccati solver and prints iterations and mean time per
//! solve, cold and warm: a steady workload for `perf` or callgrind.
//!
//! `cargo run --release -p recede-benches --bin riccati_qp -- [N] [solves]`

use std::time::Instant;

use recede_benches::riccati_qp::unicycle_qp;
use recede_riccati::{RiccatiSettings, RiccatiSolver};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(20), |a| a.parse())?;
    let solves: usize = args.next().map_or(Ok(1000), |a| a.parse())?;
    let qp = unicycle_qp(n);
    let mut solver = RiccatiSolver::new(qp.dims(), RiccatiSettings::default())?;
    for warm in [false, true] {
        let start = Instant::now();
        let mut status = None;
        for _ in 0..solves {
            status = Some(if warm {
                solver.solve_warm(&qp)?
            } else {
                solver.solve(&qp)?
            });
        }
        let us = start.elapsed().as_secs_f64() * 1e6 / solves.max(1) as f64;
        println!(
            "N = {n} {}: {status:?} in {} iterations, {us:.1} µs per solve",
            if warm { "warm" } else { "cold" },
            solver.info().iterations
        );
    }
    Ok(())
}
