//! Real-time iteration: the unicycle's closed loop (N = 20, δ = 0.1,
//! multiple shooting, no budget) with each warm solve capped at k
//! iterations (`MpcSettings::iterations_per_step`), for the SQP and Ipopt,
//! and the SQP's one iteration in two phases (`prepared_feedback`: its step
//! time is the feedback phase, the preparation's median beside it), from
//! two of the paper's states: time to the 0.05 ball, fallbacks, kept
//! candidates and step times (the first, cold step excluded), as Markdown.
//! `cargo run --release -p recede-mpc --example rti`

use std::f64::consts::PI;

use recede_clarabel::SqpSolver;
use recede_models::design::UnicycleDesign;
use recede_mpc::{Mpc, MpcSettings, PlanSource};
use recede_nlp::Solver;
use recede_ocp::{Ocp, Transcription, paper};
use recede_testkit::ipopt::IpoptSolver;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn row(
    label: &str,
    ocp: &Ocp<UnicycleDesign>,
    solver: Box<dyn Solver>,
    k: Option<usize>,
    prepared: bool,
    x0: &[f64],
) -> Result<(), Box<dyn std::error::Error>> {
    let settings = MpcSettings {
        duration: 8.0,
        stop_radius: Some(0.05),
        transcription: Transcription::MultipleShooting,
        budget_fraction: None,
        iterations_per_step: k,
        prepared_feedback: prepared,
        ..MpcSettings::default()
    };
    let name = solver.name();
    let mut mpc = Mpc::new(ocp, solver, settings)?;
    let run = mpc.run(x0)?;
    let mut ms: Vec<f64> = run.steps.iter().skip(1).map(|s| s.solve_ms).collect();
    let kept = run
        .steps
        .iter()
        .filter(|s| s.source == PlanSource::CandidateKept)
        .count();
    let its: usize = run.steps.iter().skip(1).map(|s| s.iterations).sum();
    let mut preparations: Vec<f64> = run.steps.iter().filter_map(|s| s.preparation_ms).collect();
    println!(
        "| {label} | {name} | {}{} | ({:.0}, {:.0}, {:.2}) | {} | {} | {} | {:.1} | {:.2} | {:.2} | {:.2} | {} |",
        k.map_or("full".to_string(), |k| k.to_string()),
        if prepared { ", prepared" } else { "" },
        x0[0],
        x0[1],
        x0[2],
        run.time_to_ball(0.05)
            .map_or("never".to_string(), |s| format!("{s:.1}")),
        run.fallbacks(),
        kept,
        its as f64 / ms.len().max(1) as f64,
        percentile(&mut ms, 0.5),
        percentile(&mut ms, 0.95),
        percentile(&mut ms, 1.0),
        if preparations.is_empty() {
            "–".to_string()
        } else {
            format!("{:.2}", percentile(&mut preparations, 0.5))
        },
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "| design | solver | iterations per step | x0 | time to 0.05 ball (s) | fallbacks | kept | iterations / step | ms median | p95 | max | preparation ms median |"
    );
    println!("|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (label, ocp) in [
        ("quadratic", paper::unicycle_quadratic(20)?),
        ("full-state", paper::unicycle(20)?),
    ] {
        for x0 in [[1.0, 1.0, 0.0], [2.0, -1.0, PI]] {
            for k in [None, Some(3), Some(2), Some(1)] {
                row(label, &ocp, Box::new(SqpSolver::default()), k, false, &x0)?;
                row(label, &ocp, Box::new(IpoptSolver::default()), k, false, &x0)?;
            }
            row(
                label,
                &ocp,
                Box::new(SqpSolver::default()),
                Some(1),
                true,
                &x0,
            )?;
        }
    }
    Ok(())
}
