//! Closed-loop runs of the paper's unicycle (full-state design) from the
//! paper's initial states with Ipopt, per transcription: time to the 0.05
//! ball, fallbacks, kept candidates, Lyapunov shortfalls and per-step solve
//! times. `cargo run --release -p recede-mpc --example closed_loop`.

use std::f64::consts::{FRAC_PI_2, PI};

use recede_mpc::{Mpc, MpcSettings, PlanSource};
use recede_ocp::{Transcription, paper};
use recede_testkit::ipopt::IpoptSolver;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ocp = paper::unicycle(20)?;
    let starts = [
        [1.0, 1.0, 0.0],
        [-1.0, 0.5, FRAC_PI_2],
        [0.0, 1.0, 0.0],
        [2.0, -1.0, PI],
        [0.5, 0.0, PI],
    ];
    println!(
        "| transcription | budget | x0 | time to 0.05 ball (s) | final ‖x‖ | fallbacks | candidate kept | step ms median | p95 | max | max / δ |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for t in Transcription::ALL {
        for budget in [None, Some(0.5)] {
            for x0 in &starts {
                let settings = MpcSettings {
                    duration: 8.0,
                    transcription: t,
                    budget_fraction: budget,
                    ..MpcSettings::default()
                };
                let mut mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings.clone())?;
                let run = mpc.run(x0)?;
                let mut ms: Vec<f64> = run.steps.iter().map(|s| s.solve_ms).collect();
                let kept = run
                    .steps
                    .iter()
                    .filter(|s| s.source == PlanSource::CandidateKept)
                    .count();
                let (med, p95, max) = (
                    percentile(&mut ms, 0.5),
                    percentile(&mut ms, 0.95),
                    percentile(&mut ms, 1.0),
                );
                println!(
                    "| {} | {} | ({:.2}, {:.2}, {:.2}) | {} | {:.1e} | {} | {} | {:.1} | {:.1} | {:.1} | {:.2} |",
                    t.name(),
                    budget.map_or("none".to_string(), |f| format!("{f} δ")),
                    x0[0],
                    x0[1],
                    x0[2],
                    run.time_to_ball(0.05)
                        .map_or("never".to_string(), |s| format!("{s:.1}")),
                    run.final_norm(),
                    run.fallbacks(),
                    kept,
                    med,
                    p95,
                    max,
                    max / (settings.delta * 1e3),
                );
            }
        }
    }
    Ok(())
}
