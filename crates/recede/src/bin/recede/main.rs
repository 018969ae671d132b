//! The `recede` command-line program.
//!
//! `recede run` runs one closed loop of the paper's unicycle or car, from
//! flags or a TOML scenario (flags override the file), and writes the run as
//! JSON and CSV. Errors are one line on stderr and a non-zero exit code.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use recede::models::Dynamics;
use recede::models::design::Design;
use recede::mpc::{Mpc, MpcRun, MpcSettings};
use recede::ocp::{Ocp, Transcription};
use recede::scenario::{DesignName, ModelName, ResolvedScenario, Scenario, System};
use serde::Serialize;

mod paper;
mod plots;
mod report;
mod solve;
mod turning;

#[derive(Parser)]
#[command(
    name = "recede",
    version,
    about = "Model predictive control for nonholonomic systems"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one closed loop and write it as JSON, CSV and SVG plots.
    ///
    /// Example: recede run --model car --x0 0,0.5,3.14159 --duration 10 --out runs/car
    Run(RunArgs),
    /// Evaluate the MPC feedback k(x) = first control over a grid of
    /// positions at a fixed heading, and draw it.
    ///
    /// Example: recede feedback-map --model car --theta 3.14159 --x-min -0.5 --x-max 0.5 --y-min 0.1 --y-max 2.5 --n 9
    FeedbackMap(MapArgs),
    /// The paper in about a minute: Theorem 1 checked for the designs, the
    /// unicycle and the car in closed loop from the paper's states, a
    /// summary table, and an HTML report with the plots.
    ///
    /// Example: recede paper --out paper-report
    Paper(paper::PaperArgs),
    /// Locate, by bisection along (0, y, π), where the car's optimal first
    /// turn switches from right to left (every branch, every guess).
    ///
    /// Example: recede turning-point --lo 1.5 --hi 2 --intervals 20,50
    TurningPoint(turning::TurningArgs),
    /// Solve the open-loop problem P(t0, x0, T) once (every terminal
    /// branch, the best kept) and print the plan, or `--json` it.
    ///
    /// Example: recede solve --model unicycle --x0 1,1,0 --solver sqp
    Solve(solve::SolveArgs),
}

#[derive(Args)]
struct MapArgs {
    /// The system.
    #[arg(long, value_enum, default_value_t = ModelName::Car)]
    model: ModelName,
    /// The heading θ of every grid state.
    #[arg(long, default_value_t = std::f64::consts::PI, allow_hyphen_values = true)]
    theta: f64,
    /// Grid bounds.
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    x_min: f64,
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    x_max: f64,
    #[arg(long, default_value_t = -2.0, allow_hyphen_values = true)]
    y_min: f64,
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    y_max: f64,
    /// Grid points per axis.
    #[arg(long, default_value_t = 7)]
    n: usize,
    /// Design (as for `recede run`; the system's default when left out).
    #[arg(long, value_enum)]
    design: Option<DesignName>,
    /// Number of intervals N.
    #[arg(long, default_value_t = 20)]
    intervals: usize,
    /// `single-shooting`, `multiple-shooting`, `collocation`, ...
    #[arg(long, default_value = "multiple-shooting", value_parser = Transcription::from_name)]
    transcription: Transcription,
    /// Output directory: feedback_map.json and feedback_map.svg.
    #[arg(long, default_value = "recede-feedback-map")]
    out: PathBuf,
    /// Mark (x = 0, ±y) on the map: where `recede turning-point` located
    /// the switch of the first turn.
    #[arg(long, allow_hyphen_values = true)]
    turning_point: Option<f64>,
}

/// One evaluated grid state.
#[derive(Serialize)]
struct MapPoint {
    state: Vec<f64>,
    control: Vec<f64>,
    source: String,
    value: Option<f64>,
}

fn map_model<D: Design>(ocp: &Ocp<D>, a: &MapArgs) -> Result<Vec<MapPoint>> {
    let settings = MpcSettings {
        duration: 0.1,
        delta: 0.1,
        transcription: a.transcription,
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(
        ocp,
        recede::solver(recede::scenario::SolverName::default_available().name())?,
        settings,
    )?;
    let axis = |lo: f64, hi: f64, k: usize| {
        if a.n == 1 {
            lo
        } else {
            lo + (hi - lo) * k as f64 / (a.n - 1) as f64
        }
    };
    let mut points = Vec::with_capacity(a.n * a.n);
    let bar = progress_bar((a.n * a.n) as u64, "states")?;
    for i in 0..a.n {
        for j in 0..a.n {
            let x = [
                axis(a.x_min, a.x_max, j),
                axis(a.y_min, a.y_max, i),
                a.theta,
            ];
            let run = mpc.run(&x)?;
            let step = run
                .steps
                .first()
                .ok_or_else(|| anyhow!("no step at {x:?}"))?;
            points.push(MapPoint {
                state: x.to_vec(),
                control: step.control.clone(),
                source: format!("{:?}", step.source),
                value: step.value,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(points)
}

fn feedback_map(a: MapArgs) -> Result<()> {
    if a.n == 0 {
        bail!("n = 0: the grid needs at least one point per axis");
    }
    if let Some(y) = a.turning_point.filter(|y| !y.is_finite()) {
        bail!("turning_point = {y} is not finite");
    }
    for (name, v) in [
        ("theta", a.theta),
        ("x_min", a.x_min),
        ("x_max", a.x_max),
        ("y_min", a.y_min),
        ("y_max", a.y_max),
    ] {
        if !v.is_finite() {
            bail!("{name} = {v} is not finite");
        }
    }
    if a.x_min > a.x_max || a.y_min > a.y_max {
        bail!(
            "empty grid: x in [{}, {}], y in [{}, {}]",
            a.x_min,
            a.x_max,
            a.y_min,
            a.y_max
        );
    }
    // The OCP as a scenario builds it: one place maps design names.
    let resolved = Scenario {
        model: Some(a.model),
        design: a.design,
        intervals: Some(a.intervals),
        transcription: Some(a.transcription),
        ..Scenario::default()
    }
    .resolve()?;
    let (points, turn_index, label) = match &resolved.system {
        System::Car(ocp) => (map_model(ocp, &a)?, 1, "curvature c"),
        System::Unicycle(ocp) => (map_model(ocp, &a)?, 0, "u1 (u1 − u2 turns)"),
    };
    fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create output directory {}", a.out.display()))?;
    write_atomically(
        &a.out.join("feedback_map.json"),
        serde_json::to_string_pretty(&points)?.as_bytes(),
    )?;
    let turns: Vec<(f64, f64, f64)> = points
        .iter()
        .map(|p| {
            let turn = if a.model == ModelName::Unicycle {
                p.control[0] - p.control[1]
            } else {
                p.control[turn_index]
            };
            (p.state[0], p.state[1], turn)
        })
        .collect();
    plots::feedback_map(
        &a.out.join("feedback_map.svg"),
        &format!(
            "{} feedback at θ = {:.3}: sign of the turn ({label})",
            resolved.system.describe(),
            a.theta
        ),
        &turns,
        a.turning_point,
    )?;
    println!(
        "{} states evaluated; wrote {}",
        points.len(),
        a.out.display()
    );
    Ok(())
}

#[derive(Args)]
struct RunArgs {
    /// A TOML scenario with the same fields as the flags (snake_case).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output directory (created): run.json and run.csv are written there.
    #[arg(long, default_value = "recede-run")]
    out: PathBuf,
    #[command(flatten)]
    flags: Scenario,
}

fn write_atomically(path: &Path, contents: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    let mut f =
        fs::File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    f.write_all(contents)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

fn csv(run: &MpcRun, nx: usize, nu: usize) -> String {
    let mut out = String::from("t");
    (0..nx).for_each(|i| out.push_str(&format!(",x{i}")));
    (0..nu).for_each(|j| out.push_str(&format!(",u{j}")));
    out.push_str(",source,branch,status,iterations,solve_ms,value,running_cost,lyapunov_margin,preparation_ms\n");
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
    for s in &run.steps {
        out.push_str(&format!("{}", s.t));
        s.state
            .iter()
            .for_each(|v| out.push_str(&format!(",{v:e}")));
        s.control
            .iter()
            .for_each(|v| out.push_str(&format!(",{v:e}")));
        out.push_str(&format!(
            ",{:?},{},{},{},{:.3},{},{:e},{},{}\n",
            s.source,
            s.branch.map_or(String::new(), |b| b.to_string()),
            match (&s.status, &s.solver_error) {
                (Some(status), _) => format!("{status:?}"),
                (None, Some(e)) => format!("error: {e}").replace(',', ";"),
                (None, None) => String::new(),
            },
            s.iterations,
            s.solve_ms,
            opt(s.value),
            s.running_cost,
            opt(s.lyapunov_margin),
            s.preparation_ms
                .map_or(String::new(), |v| format!("{v:.3}"))
        ));
    }
    out
}

/// A progress bar on stderr over `len` items; hidden when stderr is not a
/// terminal (logs, tests), so errors stay one line.
fn progress_bar(len: u64, what: &str) -> Result<ProgressBar> {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {what} {{msg}}"
        ))?
        .progress_chars("=> "),
    );
    Ok(bar)
}

/// Where a run's files go: `run.json`, `run.csv` and the plots.
struct Output<'a> {
    dir: &'a Path,
    scenario: &'a Scenario,
    design: String,
    horizon: f64,
}

impl Output<'_> {
    /// Creates the directory and writes a first, empty `run.json`: an
    /// unwritable path fails here, before the loop runs.
    fn prepare(&self, empty: &MpcRun) -> Result<()> {
        fs::create_dir_all(self.dir)
            .with_context(|| format!("cannot create output directory {}", self.dir.display()))?;
        self.write_json("running", None, empty)
    }

    fn write_json(&self, status: &str, error: Option<String>, run: &MpcRun) -> Result<()> {
        let file = recede::scenario::RunFile {
            status,
            error,
            scenario: self.scenario,
            design: self.design.clone(),
            horizon: self.horizon,
            run,
        };
        write_atomically(
            &self.dir.join("run.json"),
            serde_json::to_string_pretty(&file)?.as_bytes(),
        )
    }
}

/// Runs the scenario's closed loop on `ocp`, writing its records as it goes.
fn execute<D: Design>(
    ocp: &Ocp<D>,
    sc: &Scenario,
    resolved: &ResolvedScenario,
    out: &Path,
) -> Result<MpcRun> {
    let solver = recede::solver(&resolved.solver)?;
    let settings = resolved.settings.clone();
    let x0 = resolved.x0.as_slice();
    let delta = settings.delta;
    let steps = (settings.duration / settings.delta).ceil() as u64;
    let output = Output {
        dir: out,
        scenario: sc,
        design: ocp.design().describe(),
        horizon: ocp.horizon(),
    };
    let model = ocp.model();
    let mut so_far = MpcRun {
        steps: Vec::new(),
        final_time: 0.0,
        final_state: x0.to_vec(),
        angle_states: model.angle_states().to_vec(),
    };
    output.prepare(&so_far)?;
    let mut mpc = Mpc::new(ocp, solver, settings)?;
    let bar = progress_bar(steps, "steps")?;
    let mut last_write = Instant::now();
    let mut write_error = None;
    let result = mpc.run_observed(x0, |r| {
        bar.set_message(format!(
            "t = {:.2} s, V = {}, {}",
            r.t,
            r.value.map_or("-".to_string(), |v| format!("{v:.4}")),
            r.source.name()
        ));
        bar.inc(1);
        so_far.steps.push(r.clone());
        so_far.final_time = r.t;
        so_far.final_state.clone_from(&r.state);
        if last_write.elapsed() >= CHECKPOINT_INTERVAL && write_error.is_none() {
            write_error = output.write_json("running", None, &so_far).err();
            last_write = Instant::now();
        }
    });
    bar.finish_and_clear();
    let (run, error) = match result {
        Ok(run) => (run, None),
        Err(e) => match e.partial_run() {
            Some(partial) => (partial.clone(), Some(e)),
            None => return Err(e.into()),
        },
    };
    let status = if error.is_some() {
        "aborted"
    } else {
        "complete"
    };
    output.write_json(status, error.as_ref().map(|e| e.to_string()), &run)?;
    let (nx, nu) = (x0.len(), model.input_bounds().len());
    write_atomically(&out.join("run.csv"), csv(&run, nx, nu).as_bytes())?;
    if let Some(e) = error {
        bail!(
            "{e} ({} steps recorded in {})",
            run.steps.len(),
            out.display()
        );
    }
    if let Some(e) = write_error {
        println!("note: a checkpoint of run.json failed ({e:#}); the final file was written");
    }
    let h = ocp.interval_length();
    let steps_per_delta = delta / h;
    if (steps_per_delta - steps_per_delta.round()).abs() > 1e-9 * steps_per_delta.max(1.0) {
        println!(
            "note: δ = {delta} is not a multiple of the grid step T/N = {h:.6}: the shifted \
             plan was resampled, so the proof's candidate (and V's decrease) was only approximate"
        );
    }
    let r_min = (model.name() == "car").then(|| 1.0 / model.input_bounds().upper()[1]);
    plots::write_all(
        &run,
        out,
        &ocp.design().describe(),
        model.state_names(),
        model.input_names(),
        r_min,
    )?;
    println!(
        "{}: {} steps, final ‖x‖ = {:.3e}, time to the 0.05 ball: {}, fallbacks: {}; wrote {}",
        ocp.design().describe(),
        run.steps.len(),
        run.final_norm(),
        run.time_to_ball(0.05)
            .map_or("never".to_string(), |t| format!("{t:.2} s")),
        run.fallbacks(),
        out.display()
    );
    Ok(run)
}

/// How often run.json is rewritten while the loop runs.
const CHECKPOINT_INTERVAL: Duration = Duration::from_millis(500);

fn run(args: RunArgs) -> Result<()> {
    let from_file = match &args.scenario {
        Some(path) => {
            let text = fs::read_to_string(path)
                .with_context(|| format!("cannot read scenario {}", path.display()))?;
            Scenario::from_toml(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?
        }
        None => Scenario::default(),
    };
    let sc = from_file.overridden_by(args.flags);
    let resolved = sc.resolve()?;
    run_resolved(&sc, &resolved, &args.out).map(|_| ())
}

/// [`execute`] on the scenario's system.
fn run_resolved(sc: &Scenario, resolved: &ResolvedScenario, out: &Path) -> Result<MpcRun> {
    match &resolved.system {
        System::Unicycle(ocp) => execute(ocp, sc, resolved, out),
        System::Car(ocp) => execute(ocp, sc, resolved, out),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(args),
        Command::FeedbackMap(args) => feedback_map(args),
        Command::Paper(args) => paper::run(args),
        Command::TurningPoint(args) => turning::run(args),
        Command::Solve(args) => solve::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("recede: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
