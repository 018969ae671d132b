//! Solves the linearised unicycle's QP (`recede_benches::riccati_qp`) many
//! times with the Riccati solver and prints iterations and mean time per
//! solve, cold and warm: a steady workload for `perf` or callgrind, and
//! our side of the HPIPM comparison (`cargo xtask bench`), which reads
//! the QP and our solution from `--write-qp` and the times from `--tsv`.
//!
//! `cargo run --release -p recede-benches --bin riccati_qp -- [N] [solves] [--batches B] [--tolerance T] [--write-qp FILE] [--tsv]`

use std::io::Write;
use std::time::Instant;

use clap::Parser;
use recede_benches::riccati_qp::{unicycle_qp, write_text};
use recede_riccati::{OcpQp, QpStatus, RiccatiSettings, RiccatiSolver};

#[derive(Parser)]
#[command(about = "The Riccati solver on the linearised unicycle's QP, cold and warm")]
struct Args {
    /// The horizon.
    #[arg(default_value_t = 20)]
    n: usize,
    /// Solves per batch.
    #[arg(default_value_t = 1000)]
    solves: usize,
    /// Batches: the fastest batch's mean is the time reported.
    #[arg(long, default_value_t = 1)]
    batches: usize,
    /// The solver's tolerance (its default without).
    #[arg(long)]
    tolerance: Option<f64>,
    /// Writes the QP and its solution (a cold solve to 1e-12) to FILE as
    /// text (`recede_benches::riccati_qp::write_text`).
    #[arg(long, value_name = "FILE")]
    write_qp: Option<std::path::PathBuf>,
    /// One tab-separated line per start (`recede`, N, cold|warm, status,
    /// iterations, µs per solve, the largest |v − v*| against a solve to
    /// 1e-12) instead of sentences.
    #[arg(long)]
    tsv: bool,
}

/// The tolerance of the reference solution (`--write-qp`, the error in
/// `--tsv`): this QP's controls move by about 1e3 times the residuals
/// (their cost weight is 0.01 h), so the default 1e-10 leaves them 2e-6
/// from the optimum; at 1e-12 HPIPM's robust mode and this solver agree to
/// 2e-9.
const REFERENCE_TOLERANCE: f64 = 1e-12;

/// Every stage's `v` from a cold solve with `settings`.
fn solution(
    qp: &OcpQp,
    settings: RiccatiSettings,
) -> Result<Vec<Vec<f64>>, Box<dyn std::error::Error>> {
    let mut solver = RiccatiSolver::new(qp.dims(), settings)?;
    let status = solver.solve(qp)?;
    if status != QpStatus::Solved {
        return Err(format!("the reference solve ended {status:?}").into());
    }
    Ok((0..=qp.dims().horizon())
        .map(|k| solver.solution(k).v.clone())
        .collect())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let n = args.n;
    let qp = unicycle_qp(n);
    let mut settings = RiccatiSettings::default();
    if let Some(tolerance) = args.tolerance {
        settings = settings.tolerance(tolerance);
    }
    let mut solver = RiccatiSolver::new(qp.dims(), settings.clone())?;
    // Solved only when asked for: a profile of the plain workload stays
    // the timed solves alone.
    let reference = if args.tsv || args.write_qp.is_some() {
        solution(&qp, settings.clone().tolerance(REFERENCE_TOLERANCE))?
    } else {
        Vec::new()
    };
    if let Some(path) = &args.write_qp {
        let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
        write_text(&qp, Some(&reference), &mut file)?;
    }
    // Written with `?`: a closed pipe (`| head`) ends the program with an
    // error instead of a panic.
    let mut out = std::io::stdout().lock();
    for warm in [false, true] {
        let mut best = f64::INFINITY;
        let mut status = None;
        for _ in 0..args.batches.max(1) {
            let start = Instant::now();
            for _ in 0..args.solves {
                status = Some(if warm {
                    solver.solve_warm(&qp)?
                } else {
                    solver.solve(&qp)?
                });
            }
            let us = start.elapsed().as_secs_f64() * 1e6 / args.solves.max(1) as f64;
            best = best.min(us);
        }
        let start = if warm { "warm" } else { "cold" };
        let iterations = solver.info().iterations;
        if args.tsv {
            let status = status.map_or_else(|| "none".to_string(), |s| format!("{s:?}"));
            let error = (0..=n)
                .flat_map(|k| solver.solution(k).v.iter().zip(&reference[k]))
                .fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
            writeln!(
                out,
                "recede\t{n}\t{start}\t{status}\t{iterations}\t{best:.3}\t{error:.3e}"
            )?;
        } else {
            writeln!(
                out,
                "N = {n} {start}: {status:?} in {iterations} iterations, {best:.1} µs per solve"
            )?;
        }
    }
    Ok(())
}
