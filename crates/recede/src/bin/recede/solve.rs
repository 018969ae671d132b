//! `recede solve`: one open-loop solve of P(t0, x0, T) from a scenario's
//! system, start, transcription and backend; the plan as a table or JSON.

use anyhow::{Context, Result};
use clap::Args;
use recede::ocp::solve_ocp;
use recede::scenario::{Scenario, System};
use serde::Serialize;

#[derive(Args)]
pub struct SolveArgs {
    /// A TOML scenario with the same fields as the flags (snake_case).
    #[arg(long)]
    scenario: Option<std::path::PathBuf>,
    /// The initial time t0 of the problem.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    t0: f64,
    /// Print the solution as JSON (value, status, times, states, controls).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    flags: Scenario,
}

/// A solve as `--json` prints it.
#[derive(Serialize)]
struct SolveOutput {
    design: String,
    solver: String,
    transcription: String,
    branch: usize,
    status: String,
    value: f64,
    max_violation: f64,
    iterations: usize,
    solve_ms: f64,
    times: Vec<f64>,
    states: Vec<Vec<f64>>,
    controls: Vec<Vec<f64>>,
}

pub fn run(a: SolveArgs) -> Result<()> {
    let from_file = match &a.scenario {
        Some(path) => Scenario::from_toml(
            &std::fs::read_to_string(path)
                .with_context(|| format!("cannot read scenario {}", path.display()))?,
        )?,
        None => Scenario::default(),
    };
    let resolved = from_file.overridden_by(a.flags).resolve()?;
    anyhow::ensure!(a.t0.is_finite(), "--t0 {}: must be finite", a.t0);
    let mut solver = recede::solver(&resolved.solver)?;
    let t = resolved.settings.transcription;
    let sol = match &resolved.system {
        System::Unicycle(o) => solve_ocp(o, t, a.t0, &resolved.x0, solver.as_mut()),
        System::Car(o) => solve_ocp(o, t, a.t0, &resolved.x0, solver.as_mut()),
    }?;
    let out = SolveOutput {
        design: resolved.system.describe(),
        solver: resolved.solver.clone(),
        transcription: t.name(),
        branch: sol.branch,
        status: format!("{:?}", sol.solution.status),
        value: sol.solution.objective,
        max_violation: sol.solution.max_violation,
        iterations: sol.solution.stats.iterations,
        solve_ms: sol.solution.stats.solve_time.as_secs_f64() * 1e3,
        times: sol.trajectory.times,
        states: sol.trajectory.states,
        controls: sol.trajectory.controls,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("{} from {:?}", out.design, resolved.x0);
    println!(
        "{} through {}: {} after {} iterations ({:.1} ms), branch {}, V = {:.6}, violation {:.1e}",
        out.solver,
        out.transcription,
        out.status,
        out.iterations,
        out.solve_ms,
        out.branch,
        out.value,
        out.max_violation
    );
    println!("{:>8}  state  |  control", "t");
    for (k, (t, x)) in out.times.iter().zip(&out.states).enumerate() {
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|c| format!("{c:>9.4}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let u = out.controls.get(k).map_or(String::new(), |u| fmt(u));
        println!("{t:>8.3}  {}  |  {u}", fmt(x));
    }
    Ok(())
}
