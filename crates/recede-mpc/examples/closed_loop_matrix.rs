//! The unicycle's closed loop (full-state design, N = 20, δ = 0.1) from the
//! paper's five states with every backend and transcription, no real-time
//! budget (each step capped at 50 δ = 5 s of solving so that a slow backend
//! ends): time to the 0.05 ball within 8 s, fallbacks, and the wall time of
//! the run, as a Markdown table.
//! `cargo run --release -p recede-mpc --example closed_loop_matrix [-- backends]`
//! with `backends` a comma-separated subset of `ipopt,sqp,argmin-lbfgs`.

use std::f64::consts::{FRAC_PI_2, PI};
use std::time::Instant;

use recede_argmin::AugLagSolver;
use recede_clarabel::SqpSolver;
use recede_mpc::{Mpc, MpcSettings};
use recede_nlp::Solver;
use recede_ocp::{Transcription, paper};
use recede_testkit::ipopt::IpoptSolver;

fn backend(name: &str) -> Option<Box<dyn Solver>> {
    match name {
        "ipopt" => Some(Box::new(IpoptSolver::default())),
        "sqp" => Some(Box::new(SqpSolver::default())),
        "argmin-lbfgs" => Some(Box::new(AugLagSolver::default())),
        _ => None,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let backends = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "ipopt,sqp,argmin-lbfgs".to_string());
    let ocp = paper::unicycle(20)?;
    let starts = [
        [1.0, 1.0, 0.0],
        [-1.0, 0.5, FRAC_PI_2],
        [0.0, 1.0, 0.0],
        [2.0, -1.0, PI],
        [0.5, 0.0, PI],
    ];
    println!(
        "| backend | transcription | x0 | time to 0.05 ball (s) | final ‖x‖ | fallbacks | run wall time (s) |"
    );
    println!("|---|---|---|---:|---:|---:|---:|");
    for name in backends.split(',') {
        for t in Transcription::ALL {
            for x0 in &starts {
                let Some(solver) = backend(name) else {
                    return Err(format!("unknown backend {name}").into());
                };
                let settings = MpcSettings {
                    duration: 8.0,
                    stop_radius: Some(0.05),
                    transcription: t,
                    budget_fraction: Some(50.0),
                    ..MpcSettings::default()
                };
                let mut mpc = Mpc::new(&ocp, solver, settings)?;
                let clock = Instant::now();
                let run = mpc.run(x0)?;
                println!(
                    "| {name} | {} | ({:.2}, {:.2}, {:.2}) | {} | {:.1e} | {} | {:.1} |",
                    t.name(),
                    x0[0],
                    x0[1],
                    x0[2],
                    run.time_to_ball(0.05)
                        .map_or("never".to_string(), |s| format!("{s:.1}")),
                    run.norm(&run.final_state),
                    run.fallbacks(),
                    clock.elapsed().as_secs_f64()
                );
            }
        }
    }
    Ok(())
}
