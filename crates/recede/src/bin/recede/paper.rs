//! `recede paper`: the product in about a minute. Theorem 1's conditions
//! checked for the designs, the unicycle and the car in closed loop from
//! the paper's states (the car on both sides of its discontinuity), a
//! summary table on the terminal and an HTML report with every plot.

use std::f64::consts::PI;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use recede::models::check::{CheckReport, CheckSettings, check_design};
use recede::models::design::{CarDesign, UnicycleDesign};
use recede::models::{CarLike, Unicycle};
use recede::mpc::MpcRun;
use recede::scenario::{DesignName, ModelName, Scenario, SolverName};

use crate::report::{self, CaseReport};

#[derive(Args)]
pub struct PaperArgs {
    /// Output directory: index.html (the report) and one folder per run
    /// with its JSON, CSV and SVG plots.
    #[arg(long, default_value = "recede-paper")]
    pub out: PathBuf,
    /// Solver backend of the closed loops.
    #[arg(long, value_enum, default_value_t = SolverName::default_available())]
    pub solver: SolverName,
    /// Time budget per step as a fraction of δ; 0 (the default) solves
    /// every step to convergence, the feedback Theorem 1 is about.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub budget: f64,
    /// Stop each run after this many seconds at most (the runs stop at the
    /// 0.05 ball before that).
    #[arg(long, default_value_t = 20.0, allow_hyphen_values = true)]
    pub duration: f64,
    /// Number of intervals N of every OCP.
    #[arg(long, default_value_t = 20)]
    pub intervals: usize,
}

/// One closed loop of the report.
pub struct Case {
    /// Folder name and anchor.
    pub id: &'static str,
    /// What the run shows.
    pub title: &'static str,
    /// Why it is in the report.
    pub caption: &'static str,
    model: ModelName,
    design: DesignName,
    x0: [f64; 3],
}

/// The paper's runs: the unicycle from (1, 1, 0); the car from (0, y, π)
/// below and above its turning point.
const CASES: [Case; 3] = [
    Case {
        id: "unicycle",
        title: "Unicycle from (1, 1, 0), full-state design",
        caption: "Both wheels' speeds are bounded; the full-state L brings the heading to 0 as well.",
        model: ModelName::Unicycle,
        design: DesignName::FullState,
        x0: [1.0, 1.0, 0.0],
    },
    Case {
        id: "car-right",
        title: "Car from (0, 0.5, π): right first",
        caption: "Half a minimum radius above the axis, heading west: the optimal plan turns right, \
                  loops through the left half-plane and enters the origin along the lower semicircle.",
        model: ModelName::Car,
        design: DesignName::Curvature,
        x0: [0.0, 0.5, PI],
    },
    Case {
        id: "car-left",
        title: "Car from (0, 2, π): left along the semicircle",
        caption: "At two minimum radii the optimum is the auxiliary strategy itself: the upper \
                  unit semicircle into the origin.",
        model: ModelName::Car,
        design: DesignName::Curvature,
        x0: [0.0, 2.0, PI],
    },
];

impl Case {
    fn scenario(&self, a: &PaperArgs) -> Scenario {
        Scenario {
            model: Some(self.model),
            design: Some(self.design),
            x0: Some(self.x0.to_vec()),
            solver: Some(a.solver),
            duration: Some(a.duration),
            stop_radius: Some(0.05),
            budget: Some(a.budget),
            warm_up: Some(true),
            intervals: Some(a.intervals),
            ..Scenario::default()
        }
    }
}

/// The car's probe of its turning point: a state just below 2 Rmin.
const TURN_PROBE_Y: f64 = 1.96;

/// The designs whose Theorem 1 conditions the report shows.
fn theorem_checks() -> Result<Vec<CheckReport>> {
    let settings = CheckSettings::default();
    let uni = Unicycle::paper();
    Ok(vec![
        check_design(&UnicycleDesign::paper(uni.clone()), &settings)?,
        check_design(&UnicycleDesign::full_state(uni), &settings)?,
        // The checker samples implicit branches: the car's S and W in the
        // paper's branches, the same set the runs' curvature form
        // parametrises.
        check_design(&CarDesign::new(CarLike::unit()), &settings)?,
    ])
}

pub fn run(a: PaperArgs) -> Result<()> {
    let start = Instant::now();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create output directory {}", a.out.display()))?;
    println!("Theorem 1, checked on sampled points:");
    let checks = theorem_checks()?;
    for c in &checks {
        let verdicts: Vec<String> = c
            .conditions
            .iter()
            .map(|r| {
                format!(
                    "{} {}",
                    r.condition,
                    if r.passed() { "ok" } else { "VIOLATED" }
                )
            })
            .collect();
        println!("  {:<58} {}", c.design, verdicts.join(", "));
    }
    println!();
    let mut cases = Vec::with_capacity(CASES.len());
    for case in &CASES {
        // δ = T/N: the shifted plan is then exactly the proof's candidate,
        // so V's decrease is Theorem 1's and not a resampling's.
        let mut sc = case.scenario(&a);
        sc.delta = Some(sc.resolve()?.system.interval_length());
        let resolved = sc.resolve()?;
        let dir = a.out.join(case.id);
        let run = crate::run_resolved(&sc, &resolved, &dir)?;
        cases.push(CaseReport {
            id: case.id,
            title: case.title,
            caption: case.caption,
            design: resolved.system.describe(),
            delta: resolved.settings.delta,
            summary: Summary::of(&run),
            first_curvature: (case.model == ModelName::Car)
                .then(|| run.steps.first().map(|s| s.control[1]))
                .flatten(),
            dir,
        });
    }
    println!();
    println!("{}", Summary::table(&cases));
    // Just below 2 Rmin the car still turns right first: the switch to the
    // left semicircle lies in (TURN_PROBE_Y, 2].
    let ocp = crate::turning::car_ocp(a.intervals)?;
    let probe = crate::turning::first_turn(
        &mut crate::turning::one_step_mpc(&ocp, a.solver)?,
        TURN_PROBE_Y,
    )?;
    let left_at_two = cases
        .iter()
        .find(|c| c.id == "car-left")
        .and_then(|c| c.first_curvature);
    let turn = report::TurnProbe {
        y: TURN_PROBE_Y,
        curvature: probe.curvature,
        value: probe.value,
        curvature_at_two: left_at_two,
    };
    println!("turning point: {}", turn.sentence());
    let page = a.out.join("index.html");
    report::write(
        &page,
        &report::Page {
            checks: &checks,
            cases: &cases,
            solver: a.solver.name(),
            intervals: a.intervals,
            budget: a.budget,
            turn: &turn,
            seconds: start.elapsed().as_secs_f64(),
        },
    )?;
    println!("report: {}", page.display());
    Ok(())
}

/// What the summary table says about one run.
#[derive(Debug, Clone)]
pub struct Summary {
    pub steps: usize,
    pub time_to_ball: Option<f64>,
    pub final_norm: f64,
    /// Steps where V fell by at least the running cost, of those where the
    /// check applies (not the first step, not after a fallback).
    pub decreasing: (usize, usize),
    /// The largest shortfall of V's decrease, relative to V, on the steps
    /// where it fell short (0 when none did).
    pub worst_shortfall: f64,
    pub fallbacks: usize,
    /// Step times after the warm-up step, in ms: median, p95, max.
    pub step_ms: Option<(f64, f64, f64)>,
    /// The warm-up step's time in ms.
    pub warm_up_ms: Option<f64>,
}

impl Summary {
    pub fn of(run: &MpcRun) -> Summary {
        let checked: Vec<bool> = run
            .steps
            .iter()
            .filter_map(|s| s.lyapunov_decrease)
            .collect();
        let mut ms: Vec<f64> = run.steps.iter().skip(1).map(|s| s.step_ms).collect();
        ms.sort_by(f64::total_cmp);
        let pick = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
        Summary {
            steps: run.steps.len(),
            time_to_ball: run.time_to_ball(0.05),
            final_norm: run.final_norm(),
            decreasing: (checked.iter().filter(|&&d| d).count(), checked.len()),
            worst_shortfall: run
                .steps
                .iter()
                .filter_map(|s| match (s.lyapunov_margin, s.value) {
                    (Some(m), Some(v)) if m < 0.0 && v > 0.0 => Some(-m / v),
                    _ => None,
                })
                .fold(0.0, f64::max),
            fallbacks: run.fallbacks(),
            step_ms: (!ms.is_empty()).then(|| (pick(0.5), pick(0.95), ms[ms.len() - 1])),
            warm_up_ms: run.steps.first().map(|s| s.step_ms),
        }
    }

    /// The rows of the summary: one per run.
    pub fn rows(cases: &[CaseReport]) -> Vec<[String; 8]> {
        cases
            .iter()
            .map(|c| {
                let s = &c.summary;
                [
                    c.title.to_string(),
                    s.time_to_ball
                        .map_or("never".into(), |t| format!("{t:.2} s")),
                    format!("{:.1e}", s.final_norm),
                    format!("{} of {}", s.decreasing.0, s.decreasing.1),
                    format!("{:.2} %", 100.0 * s.worst_shortfall),
                    s.step_ms.map_or("–".into(), |(m, p, x)| {
                        format!("{m:.1} / {p:.1} / {x:.1}")
                    }),
                    s.warm_up_ms.map_or("–".into(), |w| format!("{w:.0}")),
                    format!("{} of {}", s.fallbacks, s.steps),
                ]
            })
            .collect()
    }

    pub const HEADER: [&'static str; 8] = [
        "run",
        "time to the 0.05 ball",
        "final ‖x‖",
        "V decreasing (steps)",
        "worst shortfall of V",
        "step ms: median / p95 / max",
        "warm-up ms",
        "fallbacks",
    ];

    /// The summary as a text table for the terminal.
    pub fn table(cases: &[CaseReport]) -> String {
        let rows = Summary::rows(cases);
        let mut width = Summary::HEADER.map(|h| h.chars().count());
        for r in &rows {
            for (w, cell) in width.iter_mut().zip(r) {
                *w = (*w).max(cell.chars().count());
            }
        }
        let line = |cells: &[String]| {
            cells
                .iter()
                .zip(&width)
                .map(|(c, &w)| format!("{c}{}", " ".repeat(w - c.chars().count())))
                .collect::<Vec<_>>()
                .join("  ")
        };
        let mut out = line(&Summary::HEADER.map(String::from));
        for r in &rows {
            out.push('\n');
            out.push_str(&line(r));
        }
        out
    }
}
