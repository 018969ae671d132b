//! The car's closed loop (curvature form of the terminal set, multiple
//! shooting, N = 20, δ = T/N, Ipopt) from the paper's two states and a grid
//! of initial states: time to the 0.05 ball, final ‖x‖, the first
//! curvature, fallbacks, Lyapunov shortfalls and step times, as a Markdown
//! table. `cargo run --release -p recede-mpc --example car_grid [-- budget]`
//! (`budget` = 0.5 gives every step but the first 0.5 δ; default none).

use std::f64::consts::PI;

use recede_mpc::{Mpc, MpcSettings, PlanSource};
use recede_ocp::paper;
use recede_testkit::ipopt::IpoptSolver;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let budget: Option<f64> = std::env::args().nth(1).map(|a| a.parse()).transpose()?;
    let ocp = paper::car_curvature(20)?;
    let mut starts = vec![[0.0, 2.0, PI], [0.0, 0.5, PI]];
    for x in [-2.0, 0.0, 2.0] {
        for y in [-1.5, 1.5] {
            for th in [0.0, PI / 2.0, PI] {
                starts.push([x, y, th]);
            }
        }
    }
    println!(
        "| x0 | time to 0.05 ball (s) | final ‖x‖ | first c | fallbacks | kept | V shortfalls | step ms median | p95 | max (first) | max later |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for x0 in &starts {
        let settings = MpcSettings {
            delta: ocp.interval_length(),
            duration: 20.0,
            stop_radius: Some(0.05),
            budget_fraction: budget,
            warm_up: true,
            ..MpcSettings::default()
        };
        let mut mpc = Mpc::new(&ocp, Box::new(IpoptSolver::default()), settings)?;
        let run = mpc.run(x0)?;
        let count = |src: PlanSource| run.steps.iter().filter(|s| s.source == src).count();
        let fallbacks = run.steps.iter().filter(|s| s.source.is_fallback()).count();
        let shortfalls = run
            .steps
            .iter()
            .filter(|s| s.lyapunov_decrease == Some(false))
            .count();
        let first = run.steps.first().map_or(f64::NAN, |s| s.solve_ms);
        let mut later: Vec<f64> = run.steps.iter().skip(1).map(|s| s.solve_ms).collect();
        let mut all: Vec<f64> = run.steps.iter().map(|s| s.solve_ms).collect();
        let max_later = if later.is_empty() {
            f64::NAN
        } else {
            percentile(&mut later, 1.0)
        };
        println!(
            "| ({:.1}, {:.1}, {:.2}) | {} | {:.1e} | {:+.2} | {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} |",
            x0[0],
            x0[1],
            x0[2],
            run.time_to_ball(0.05)
                .map_or("never".to_string(), |s| format!("{s:.1}")),
            run.norm(&run.final_state),
            run.steps.first().map_or(f64::NAN, |s| s.control[1]),
            fallbacks,
            count(PlanSource::CandidateKept),
            shortfalls,
            percentile(&mut all, 0.5),
            percentile(&mut all, 0.95),
            first,
            max_later,
        );
    }
    Ok(())
}
