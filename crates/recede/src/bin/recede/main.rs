//! The `recede` command-line program.
//!
//! `recede run` runs one closed loop of the paper's unicycle or car, from
//! flags or a TOML scenario (flags override the file), and writes the run as
//! JSON and CSV. Errors are one line on stderr and a non-zero exit code.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use recede::models::design::{CarDesign, CarTerminalForm, Design, UnicycleDesign};
use recede::models::{CarLike, Dynamics, Unicycle};
use recede::mpc::{Mpc, MpcRun, MpcSettings};
use recede::ocp::{Ocp, Transcription};
use serde::{Deserialize, Serialize};

mod plots;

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
}

#[derive(Args)]
struct MapArgs {
    /// `unicycle` or `car`.
    #[arg(long, default_value = "car")]
    model: String,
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
    /// Car design: `curvature` (default) or `paper` (see `recede run --help`).
    #[arg(long, default_value = "curvature")]
    design: String,
    /// Number of intervals N.
    #[arg(long, default_value_t = 20)]
    intervals: usize,
    /// `single-shooting`, `multiple-shooting`, `collocation`, ...
    #[arg(long, default_value = "multiple-shooting")]
    transcription: String,
    /// Output directory: feedback_map.json and feedback_map.svg.
    #[arg(long, default_value = "recede-feedback-map")]
    out: PathBuf,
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
    let transcription = Transcription::from_name(&a.transcription)?;
    let settings = MpcSettings {
        duration: 0.1,
        delta: 0.1,
        transcription,
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(ocp, recede::solver("ipopt")?, settings)?;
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
    let (points, turn_index, label) = match a.model.as_str() {
        "car" => (
            map_model(
                &Ocp::new(
                    CarDesign::new(CarLike::unit()).with_terminal_form(car_form(&a.design)?),
                    a.intervals,
                )?,
                &a,
            )?,
            1,
            "curvature c",
        ),
        "unicycle" => (
            map_model(
                &Ocp::new(UnicycleDesign::full_state(Unicycle::paper()), a.intervals)?,
                &a,
            )?,
            0,
            "u1 (u1 − u2 turns)",
        ),
        other => bail!("unknown model `{other}` (expected unicycle, car)"),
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
            let turn = if a.model == "unicycle" {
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
            a.model, a.theta
        ),
        &turns,
    )?;
    println!(
        "{} states evaluated; wrote {}",
        points.len(),
        a.out.display()
    );
    Ok(())
}

/// A scenario: every field optional, flags override the file.
#[derive(Args, Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Scenario {
    /// `unicycle` or `car`.
    #[arg(long)]
    model: Option<String>,
    /// Unicycle design: `full-state` (default), `paper` or `quadratic`; car:
    /// `curvature` (default: S1 ∪ S2 as one branch parametrised by turning
    /// angle and arc length) or `paper` (the five implicit branches, whose
    /// S2 heading equality degenerates at the origin).
    #[arg(long)]
    design: Option<String>,
    /// Smoothing parameter of the paper's unicycle costs (0 = exact).
    #[arg(long)]
    smoothing: Option<f64>,
    /// Initial state, comma-separated (`x,y,theta`).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    x0: Option<Vec<f64>>,
    /// `single-shooting`, `multiple-shooting`, `collocation`, `collocation-radau<d>`.
    #[arg(long)]
    transcription: Option<String>,
    /// Solver backend: `ipopt` (default), `sqp`, `argmin-lbfgs`.
    #[arg(long)]
    solver: Option<String>,
    /// Number of intervals N.
    #[arg(long)]
    intervals: Option<usize>,
    /// Sampling interval δ in seconds (default 0.1 for the unicycle, the
    /// grid step T/N for the car).
    #[arg(long)]
    delta: Option<f64>,
    /// Duration of the run in seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// Stop once ‖x‖ (angles wrapped) is at most this.
    #[arg(long)]
    stop_radius: Option<f64>,
    /// Time budget per step as a fraction of δ; 0 for none.
    #[arg(long)]
    budget: Option<f64>,
    /// Solve the first step without the budget (the initialisation a
    /// controller computes before it starts).
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    warm_up: Option<bool>,
    /// Real-time iteration: cap each solve after the first at this many
    /// iterations (3 with `--solver sqp`: three QPs per step).
    #[arg(long)]
    iterations_per_step: Option<usize>,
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

impl Scenario {
    /// `self` with the fields `over` sets replaced.
    fn overridden_by(self, over: Scenario) -> Scenario {
        Scenario {
            model: over.model.or(self.model),
            design: over.design.or(self.design),
            smoothing: over.smoothing.or(self.smoothing),
            x0: over.x0.or(self.x0),
            transcription: over.transcription.or(self.transcription),
            warm_up: over.warm_up.or(self.warm_up),
            iterations_per_step: over.iterations_per_step.or(self.iterations_per_step),
            solver: over.solver.or(self.solver),
            intervals: over.intervals.or(self.intervals),
            delta: over.delta.or(self.delta),
            duration: over.duration.or(self.duration),
            stop_radius: over.stop_radius.or(self.stop_radius),
            budget: over.budget.or(self.budget),
        }
    }
}

/// What run.json holds: the settings used and every step.
#[derive(Serialize)]
struct RunFile<'a> {
    scenario: &'a Scenario,
    design: String,
    horizon: f64,
    run: &'a MpcRun,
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
    out.push_str(",source,branch,status,iterations,solve_ms,value,running_cost,lyapunov_margin\n");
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
            ",{:?},{},{},{},{:.3},{},{:e},{}\n",
            s.source,
            s.branch.map_or(String::new(), |b| b.to_string()),
            s.status.clone().unwrap_or_default().replace(',', ";"),
            s.iterations,
            s.solve_ms,
            opt(s.value),
            s.running_cost,
            opt(s.lyapunov_margin)
        ));
    }
    out
}

/// The car's terminal-set form from its design name.
fn car_form(name: &str) -> Result<CarTerminalForm> {
    Ok(match name {
        "paper" => CarTerminalForm::Branches,
        "curvature" => CarTerminalForm::Curvature,
        other => bail!("unknown design `{other}` for the car (expected curvature, paper)"),
    })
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

/// Runs the scenario's closed loop; `default_delta` applies when the
/// scenario sets no δ.
fn execute<D: Design>(
    ocp: &Ocp<D>,
    sc: &Scenario,
    default_delta: f64,
    x0: &[f64],
    out: &Path,
) -> Result<()> {
    let solver_name = sc.solver.as_deref().unwrap_or("ipopt");
    let solver = recede::solver(solver_name)?;
    let transcription =
        Transcription::from_name(sc.transcription.as_deref().unwrap_or("multiple-shooting"))?;
    let delta = sc.delta.unwrap_or(default_delta);
    let settings = MpcSettings {
        delta,
        duration: sc.duration.unwrap_or(8.0),
        stop_radius: sc.stop_radius,
        transcription,
        budget_fraction: match sc.budget {
            Some(0.0) => None,
            Some(b) => Some(b),
            None => Some(0.5),
        },
        warm_up: sc.warm_up.unwrap_or(false),
        iterations_per_step: sc.iterations_per_step,
        ..MpcSettings::default()
    };
    let steps = (settings.duration / settings.delta).ceil() as u64;
    let mut mpc = Mpc::new(ocp, solver, settings)?;
    let bar = progress_bar(steps, "steps")?;
    let run = mpc.run_observed(x0, |r| {
        bar.set_message(format!(
            "t = {:.2} s, V = {}, {}",
            r.t,
            r.value.map_or("-".to_string(), |v| format!("{v:.4}")),
            r.source.name()
        ));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    let h = ocp.interval_length();
    let steps_per_delta = delta / h;
    if (steps_per_delta - steps_per_delta.round()).abs() > 1e-9 * steps_per_delta.max(1.0) {
        println!(
            "note: δ = {delta} is not a multiple of the grid step T/N = {h:.6}: the shifted \
             plan was resampled, so the proof's candidate (and V's decrease) was only approximate"
        );
    }
    fs::create_dir_all(out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;
    let file = RunFile {
        scenario: sc,
        design: ocp.design().describe(),
        horizon: ocp.horizon(),
        run: &run,
    };
    write_atomically(
        &out.join("run.json"),
        serde_json::to_string_pretty(&file)?.as_bytes(),
    )?;
    let (nx, nu) = (x0.len(), ocp.model().input_bounds().len());
    write_atomically(&out.join("run.csv"), csv(&run, nx, nu).as_bytes())?;
    let model = ocp.model();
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
    Ok(())
}

fn run(args: RunArgs) -> Result<()> {
    let from_file = match &args.scenario {
        Some(path) => {
            let text = fs::read_to_string(path)
                .with_context(|| format!("cannot read scenario {}", path.display()))?;
            toml::from_str::<Scenario>(&text).map_err(|e| {
                let line = e
                    .span()
                    .map(|s| text[..s.start.min(text.len())].lines().count().max(1));
                let message = e.message().trim().replace('\n', "; ");
                match line {
                    Some(l) => anyhow!("scenario {} line {l}: {message}", path.display()),
                    None => anyhow!("scenario {}: {message}", path.display()),
                }
            })?
        }
        None => Scenario::default(),
    };
    let sc = from_file.overridden_by(args.flags);
    let x0 = sc.x0.clone().unwrap_or_else(|| vec![1.0, 1.0, 0.0]);
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        bail!("x0[{i}] = {} is not finite", x0[i]);
    }
    let n = sc.intervals.unwrap_or(20);
    match sc.model.as_deref().unwrap_or("unicycle") {
        "unicycle" => {
            let m = Unicycle::paper();
            let d = match sc.design.as_deref().unwrap_or("full-state") {
                "full-state" => UnicycleDesign::full_state(m),
                "paper" => UnicycleDesign::paper(m).with_smoothing(sc.smoothing.unwrap_or(0.0))?,
                "quadratic" => UnicycleDesign::quadratic(m),
                other => bail!("unknown design `{other}` (expected full-state, paper, quadratic)"),
            };
            execute(&Ocp::new(d, n)?, &sc, 0.1, &x0, &args.out)
        }
        "car" => {
            let form = car_form(sc.design.as_deref().unwrap_or("curvature"))?;
            let d = CarDesign::new(CarLike::unit()).with_terminal_form(form);
            // δ = T/N by default: the shifted plan is then exactly the
            // proof's candidate (with δ = 0.1 the resampled candidate lets
            // the car postpone its manoeuvre at every step).
            let ocp = Ocp::new(d, n)?;
            let h = ocp.interval_length();
            execute(&ocp, &sc, h, &x0, &args.out)
        }
        other => bail!("unknown model `{other}` (expected unicycle, car)"),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(args),
        Command::FeedbackMap(args) => feedback_map(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("recede: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
