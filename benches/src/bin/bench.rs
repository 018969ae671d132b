//! `cargo xtask bench [--quick] [--models …] [--solvers …]
//! [--transcriptions …] [--out DIR]`: the bench matrix (see
//! `recede_benches::measure::plan`), written as `results.json` (the schema
//! of DESIGN.md), `results.md` (tables) and SVG plots into `DIR` (default
//! `docs/src/results`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use recede::ocp::Transcription;
use recede_benches::measure::{self, Filters};
use recede_benches::render;
use recede_benches::results::{BenchSettings, Machine, Results};

#[derive(Parser)]
#[command(about = "Run the bench matrix and write results.json, results.md and SVG plots")]
struct Args {
    /// The representative subset (well under a minute).
    #[arg(long)]
    quick: bool,
    /// Models to keep (`unicycle`, `car`), comma-separated; all if absent.
    #[arg(long, value_delimiter = ',')]
    models: Vec<String>,
    /// Backends to keep, comma-separated; every compiled-in one if absent.
    #[arg(long, value_delimiter = ',')]
    solvers: Vec<String>,
    /// Transcriptions to keep, comma-separated; all if absent.
    #[arg(long, value_delimiter = ',')]
    transcriptions: Vec<String>,
    /// Output directory.
    #[arg(long, default_value = "docs/src/results")]
    out: PathBuf,
    /// Most solves per open-loop configuration.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// Render the tables and plots from this `results.json` instead of
    /// running anything.
    #[arg(long)]
    render: Option<PathBuf>,
}

fn machine() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".to_string());
    Machine {
        cpu,
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        os: format!("{}/{}", std::env::consts::OS, std::env::consts::ARCH),
        ipopt: Some(recede_ipopt::IPOPT_VERSION.to_string()),
    }
}

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn commit() -> String {
    let head = git(&["rev-parse", "--short", "HEAD"]).unwrap_or_else(|| "unknown".to_string());
    match git(&["status", "--porcelain", "--untracked-files=no"]) {
        Some(s) if !s.is_empty() => format!("{head}-dirty"),
        _ => head,
    }
}

/// UTC now, RFC 3339 (from `date`, to keep a time crate out).
fn now() -> String {
    Command::new("date")
        .args(["-u", "+%Y-%m-%dT%H:%M:%SZ"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or_else(
            || "unknown".to_string(),
            |o| String::from_utf8_lossy(&o.stdout).trim().to_string(),
        )
}

/// Writes `results.json`, `results.md` and the plots into `out`, each
/// whole or not at all (a temporary file renamed into place).
fn write_outputs(
    results: &Results,
    out: &std::path::Path,
    json: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out)?;
    let write = |name: &str, text: &str| -> Result<(), Box<dyn std::error::Error>> {
        let tmp = out.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, out.join(name))?;
        Ok(())
    };
    if json {
        write("results.json", &serde_json::to_string_pretty(results)?)?;
    }
    write("results.md", &render::markdown(results)?)?;
    render::growth_plot(results, &out.join("growth.svg"))?;
    render::closed_loop_plot(results, &out.join("closed-loop-steps.svg"))?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    if let Some(path) = &args.render {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let results: Results =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        write_outputs(&results, &args.out, false)?;
        eprintln!("rendered {} into {}", path.display(), args.out.display());
        return Ok(());
    }
    if args.repeat == 0 {
        return Err("--repeat must be at least 1".into());
    }
    let available = recede::solver_names();
    for s in &args.solvers {
        if !available.contains(&s.as_str()) {
            return Err(
                format!("unknown solver `{s}` (available: {})", available.join(", ")).into(),
            );
        }
    }
    for m in &args.models {
        if m != "unicycle" && m != "car" {
            return Err(format!("unknown model `{m}` (unicycle, car)").into());
        }
    }
    let transcriptions = args
        .transcriptions
        .iter()
        .map(|t| Transcription::from_name(t))
        .collect::<Result<Vec<_>, _>>()?;
    let filters = Filters {
        models: args.models.clone(),
        solvers: args.solvers.clone(),
        transcriptions,
    };
    let settings = BenchSettings {
        quick: args.quick,
        max_repeats: args.repeat,
        tolerance: 1e-8,
        solve_time_limit_s: 10.0,
        delta: 0.1,
        duration_s: 8.0,
        budget_fraction: 0.5,
        ball_radius: 0.05,
        isolation: "Configurations run one at a time in one process (no two timed solves share the two cores); every NLP is built afresh.".to_string(),
    };
    let jobs = measure::plan(args.quick, &available, &filters);
    if jobs.is_empty() {
        return Err("the filters leave nothing to run".into());
    }
    // The commit is read before the run: the run is of this tree.
    let (started, commit) = (now(), commit());
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")?
            .progress_chars("=> "),
    );
    // Without a terminal (CI logs) the bar is hidden: print a line a job.
    let lines = !std::io::stderr().is_terminal();
    let clock = Instant::now();
    let mut records = Vec::new();
    for (k, job) in jobs.iter().enumerate() {
        bar.set_message(job.label());
        if lines {
            eprintln!(
                "[{:>4.0} s] {}/{} {}",
                clock.elapsed().as_secs_f64(),
                k + 1,
                jobs.len(),
                job.label()
            );
        }
        records.extend(measure::run(job, &settings).map_err(|e| format!("{}: {e}", job.label()))?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let results = Results {
        machine: machine(),
        commit,
        started,
        settings,
        records,
    };
    write_outputs(&results, &args.out, true)?;
    eprintln!(
        "{} configurations, {} records in {:.1} s; wrote {}/results.json, results.md, growth.svg, closed-loop-steps.svg",
        jobs.len(),
        results.records.len(),
        clock.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
