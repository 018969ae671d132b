//! `results.json` rendered for the docs: Markdown tables and SVG plots.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use plotters::coord::CoordTranslate;
use plotters::prelude::*;

use crate::results::{Record, Results};

type Error = Box<dyn std::error::Error>;

const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn x0(r: &Record) -> String {
    let v: Vec<String> = r.x0.iter().map(|v| format!("{v:.3}")).collect();
    format!("({})", v.join(", "))
}

fn ms(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "–".to_string()
    }
}

/// The least-squares slope of `log t` against `log N`: solve time grows
/// like `N^p`.
pub fn growth_exponent(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(n, t)| *n > 0.0 && *t > 0.0 && t.is_finite())
        .map(|(n, t)| (n.ln(), t.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let k = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / k,
        pts.iter().map(|p| p.1).sum::<f64>() / k,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

fn open_table(out: &mut String, results: &Results) -> std::fmt::Result {
    writeln!(out, "## Open loop, N = 20\n")?;
    writeln!(
        out,
        "Cold: from the NLP's default guess. Warm: one interval later along the cold plan, the plan shifted and its multipliers passed (only after a successful cold solve). Times are medians (p95 in brackets) over `repeats` solves.\n"
    )?;
    writeln!(
        out,
        "| model | start | transcription | branch | solver | status | objective | iterations | cold ms | warm ms | warm iterations |"
    )?;
    writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|")?;
    let warm: BTreeMap<String, &Record> = results
        .records
        .iter()
        .filter(|r| r.start == "warm")
        .map(|r| (key(r), r))
        .collect();
    for r in results
        .records
        .iter()
        .filter(|r| r.start == "cold" && r.n_intervals == 20)
    {
        let Some(o) = &r.ocp else { continue };
        let w = warm.get(&key(r)).and_then(|w| w.ocp.as_ref());
        writeln!(
            out,
            "| {}/{} | {} | {} | {} | {} | {} | {:.8} | {} | {} ({}) | {} | {} |",
            r.model,
            r.variant,
            x0(r),
            r.transcription,
            r.branch.as_deref().unwrap_or("–"),
            r.solver,
            o.status,
            o.objective,
            o.iterations,
            ms(o.solve_ms_median),
            ms(o.solve_ms_p95),
            w.map_or("–".to_string(), |w| format!(
                "{} ({}){}",
                ms(w.solve_ms_median),
                ms(w.solve_ms_p95),
                if w.status == "Solved" { "" } else { " *" }
            )),
            w.map_or("–".to_string(), |w| w.iterations.to_string()),
        )?;
    }
    writeln!(out, "\n`*`: the warm solve did not end `Solved`.\n")
}

fn key(r: &Record) -> String {
    format!(
        "{}|{}|{}|{}|{}|{:?}|{:?}",
        r.model, r.variant, r.transcription, r.solver, r.n_intervals, r.x0, r.branch
    )
}

/// `(N, cold median ms, status)`.
type GrowthPoint = (usize, f64, String);
/// `(transcription, solver) →` its growth points.
type Growth = BTreeMap<(String, String), Vec<GrowthPoint>>;

/// The growth points of the full-state unicycle from (1, 1, 0).
fn growth(results: &Results) -> Growth {
    let mut g = Growth::new();
    for r in &results.records {
        if r.start != "cold" || r.variant != "full-state" || r.x0 != [1.0, 1.0, 0.0] {
            continue;
        }
        if let Some(o) = &r.ocp {
            g.entry((r.transcription.clone(), r.solver.clone()))
                .or_default()
                .push((r.n_intervals, o.solve_ms_median, o.status.clone()));
        }
    }
    for v in g.values_mut() {
        v.sort_by_key(|p| p.0);
    }
    g
}

fn growth_table(out: &mut String, results: &Results) -> std::fmt::Result {
    let g = growth(results);
    let mut ns: Vec<usize> = g.values().flatten().map(|p| p.0).collect();
    ns.sort_unstable();
    ns.dedup();
    if ns.len() < 2 {
        return Ok(());
    }
    writeln!(out, "## Growth with N\n")?;
    writeln!(
        out,
        "Full-state unicycle from (1, 1, 0), cold solve, median ms; `p` is the least-squares slope of log time against log N over the `Solved` points (time ∝ N^p; 1 is linear). A status other than `Solved` is shown beside the time.\n"
    )?;
    let head: Vec<String> = ns.iter().map(|n| format!("N = {n}")).collect();
    writeln!(out, "| transcription | solver | {} | p |", head.join(" | "))?;
    writeln!(out, "|---|---|{}---|", "---|".repeat(ns.len()))?;
    for ((t, s), pts) in &g {
        let cells: Vec<String> = ns
            .iter()
            .map(|n| match pts.iter().find(|p| p.0 == *n) {
                Some((_, v, st)) if st == "Solved" => ms(*v),
                Some((_, v, st)) => format!("{} ({st})", ms(*v)),
                None => "–".to_string(),
            })
            .collect();
        let solved: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.2 == "Solved")
            .map(|p| (p.0 as f64, p.1))
            .collect();
        let p = growth_exponent(&solved).map_or("–".to_string(), |p| format!("{p:.2}"));
        writeln!(out, "| {t} | {s} | {} | {p} |", cells.join(" | "))?;
    }
    writeln!(out)
}

fn closed_table(out: &mut String, results: &Results) -> std::fmt::Result {
    let s = &results.settings;
    writeln!(out, "## Closed loop\n")?;
    writeln!(
        out,
        "δ = {} s for the unicycle, T/N for the car (each row's δ is in its own column), {} s simulated (the car 20 s, 25 s from its unseen states), solve budget {} δ per step (a step over budget or failed applies the fallback and counts in `failed`; `over budget` counts the steps after the car's warm-up whose solves took longer than the budget, with the longest of those steps in brackets: each solver stops at its deadline, 1 % of the budget before the step's end); step times are the wall time of a step's solves. `real-time factor` = step time / the row's δ. `in the ball` is the median wall time of a whole step (candidate, solves, decision) from the first step in the 0.05 ball on, and the fallbacks there. `sqp-serial` is `sqp` with the car's branches solved one after the other (the default solves them side by side, one backend each). `sqp-rti3` caps each warm solve at three SQP iterations; `sqp-rti1-prepared` is real-time iteration in two phases: its step time is the feedback phase (first derivatives at the measured state and one QP, warm-started from the prediction's), and `preparation` the median of the phase before the measurement (the Hessian and the QP at the shifted plan). In both, a refused iterate is solved from within the budget before the step falls back.\n",
        s.delta, s.duration_s, s.budget_fraction
    )?;
    writeln!(
        out,
        "| model | start | transcription | solver | δ (s) | converged | ball at (s) | final ‖x‖ | step ms median / p95 / max | real-time factor median / max | failed | over budget | in the ball: step ms / fallbacks | total cost | preparation ms median |"
    )?;
    writeln!(
        out,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )?;
    for r in &results.records {
        let Some(c) = &r.closed_loop else { continue };
        // Files from before delta_s was kept: the settings' δ (wrong for
        // the car, which samples at T/N — said with a mark).
        let (delta, mark) = match c.delta_s {
            Some(d) => (d, ""),
            None => (s.delta, " (?)"),
        };
        writeln!(
            out,
            "| {}/{} | {} | {} | {} | {:.3}{mark} | {} | {} | {:.1e} | {} / {} / {} | {:.2} / {:.2} | {} / {} | {} | {} | {:.4} | {} |",
            r.model,
            r.variant,
            x0(r),
            r.transcription,
            r.solver,
            delta,
            if c.converged { "yes" } else { "no" },
            c.time_to_ball_s
                .map_or("never".to_string(), |t| format!("{t:.1}")),
            c.final_state_norm,
            ms(c.step_ms_median),
            ms(c.step_ms_p95),
            ms(c.step_ms_max),
            c.step_ms_median / (1e3 * delta),
            c.step_ms_max / (1e3 * delta),
            c.failed_solves,
            c.steps,
            match (c.over_budget, c.step_ms_max_after_warm_up) {
                (Some(n), Some(worst)) => format!("{n} ({})", ms(worst)),
                _ => "–".to_string(),
            },
            match (c.in_ball_step_ms_median, c.in_ball_fallbacks) {
                (Some(m), Some(f)) => format!("{} / {f}", ms(m)),
                _ => "–".to_string(),
            },
            c.total_cost,
            c.preparation_ms_median.map_or("–".to_string(), ms),
        )?;
    }
    writeln!(out)
}

/// The results page's generated part.
pub fn markdown(results: &Results) -> Result<String, std::fmt::Error> {
    let mut out = String::new();
    let m = &results.machine;
    writeln!(
        out,
        "Generated by `cargo xtask bench{}` from `results.json`: commit `{}`, started {}, on {} ({} logical cores, {}{}). Tolerance {:e}; open-loop solves limited to {} s. {}\n",
        if results.settings.quick {
            " --quick"
        } else {
            ""
        },
        results.commit,
        results.started,
        m.cpu,
        m.cores,
        m.os,
        m.ipopt
            .as_ref()
            .map_or_else(String::new, |v| format!(", Ipopt {v}")),
        results.settings.tolerance,
        results.settings.solve_time_limit_s,
        results.settings.isolation
    )?;
    open_table(&mut out, results)?;
    growth_table(&mut out, results)?;
    closed_table(&mut out, results)?;
    Ok(out)
}

fn err<E: std::fmt::Display>(e: E) -> Error {
    format!("plotting failed: {e}").into()
}

/// The series legend, top left on a translucent box.
fn draw_legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>) -> Result<(), Error>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// The `Solved` points of a growth series, as plot coordinates.
fn solved_points(v: &[GrowthPoint]) -> Vec<(f64, f64)> {
    v.iter()
        .filter(|p| p.2 == "Solved" && p.1 > 0.0 && p.1.is_finite())
        .map(|p| (p.0 as f64, p.1))
        .collect()
}

/// `growth.svg`: cold solve time against N, log–log, one line per
/// transcription and solver, `Solved` points only (a time limit is not a
/// time).
pub fn growth_plot(results: &Results, path: &Path) -> Result<(), Error> {
    let g = growth(results);
    let pts: Vec<(f64, f64)> = g.values().flat_map(|v| solved_points(v)).collect();
    if pts.len() < 2 {
        return Ok(());
    }
    let (n0, n1) = pts.iter().fold((f64::INFINITY, 0.0_f64), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
    let (t0, t1) = pts.iter().fold((f64::INFINITY, 0.0_f64), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    let root = SVGBackend::new(path, (800, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Cold solve time against N, unicycle from (1, 1, 0), Solved only",
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (n0 * 0.9..n1 * 1.1).log_scale(),
            // Headroom above the data for the legend.
            (t0 * 0.8..t1 * 30.0).log_scale(),
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v}"))
        .x_desc("N (intervals)")
        .y_desc("solve time (ms)")
        .draw()
        .map_err(err)?;
    for (k, ((t, s), v)) in g.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let style = color.stroke_width(2);
        let line = solved_points(v);
        if line.is_empty() {
            continue;
        }
        chart
            .draw_series(LineSeries::new(line.clone(), style))
            .map_err(err)?
            .label(format!("{t} / {s}"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
        chart
            .draw_series(line.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(err)?;
    }
    draw_legend(&mut chart)?;
    root.present().map_err(err)
}

/// A closed-loop record with its median, p95 and worst step (ms).
type RunTimes<'a> = (&'a Record, f64, f64, f64);

/// `closed-loop-steps.svg`: median, p95 and worst step time of every
/// closed-loop run, as bars per run, against the budget.
pub fn closed_loop_plot(results: &Results, path: &Path) -> Result<(), Error> {
    // (record, median, p95, max)
    let runs: Vec<RunTimes<'_>> = results
        .records
        .iter()
        .filter_map(|r| {
            r.closed_loop
                .as_ref()
                .map(|c| (r, c.step_ms_median, c.step_ms_p95, c.step_ms_max))
        })
        .collect();
    if runs.is_empty() {
        return Ok(());
    }
    let top = runs
        .iter()
        .map(|r| r.3)
        .fold(1e3 * results.settings.delta, f64::max)
        * 1.1;
    let root = SVGBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Closed-loop step time per run: median, p95, worst",
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..runs.len() as f64, 0.0..top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .x_desc("run (see the closed-loop table, in order)")
        .y_desc("ms")
        .draw()
        .map_err(err)?;
    let budget = 1e3 * results.settings.delta * results.settings.budget_fraction;
    chart
        .draw_series(LineSeries::new(
            [(0.0, budget), (runs.len() as f64, budget)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label(format!(
            "budget {budget:.0} ms (δ = {} s; the car's: {} T/N)",
            results.settings.delta, results.settings.budget_fraction
        ))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK));
    let solvers: Vec<&str> = {
        let mut s: Vec<&str> = runs.iter().map(|r| r.0.solver.as_str()).collect();
        s.sort_unstable();
        s.dedup();
        s
    };
    for (k, name) in solvers.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let mine: Vec<(usize, &RunTimes<'_>)> = runs
            .iter()
            .enumerate()
            .filter(|(_, r)| r.0.solver == *name)
            .collect();
        chart
            .draw_series(mine.iter().map(|(i, r)| {
                let x = *i as f64;
                Rectangle::new([(x + 0.2, 0.0), (x + 0.8, r.1)], color.filled())
            }))
            .map_err(err)?
            .label(name.to_string())
            .legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 12, y + 4)], color.filled()));
        chart
            .draw_series(mine.iter().map(|(i, r)| {
                let x = *i as f64 + 0.5;
                PathElement::new([(x, r.2), (x, r.3)], color.stroke_width(2))
            }))
            .map_err(err)?;
    }
    draw_legend(&mut chart)?;
    root.present().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn growth_exponent_of_power_laws() {
        let linear: Vec<(f64, f64)> = [10.0, 20.0, 50.0].iter().map(|&n| (n, 3.0 * n)).collect();
        assert!((growth_exponent(&linear).unwrap_or(0.0) - 1.0).abs() < 1e-12);
        let cubic: Vec<(f64, f64)> = [10.0, 100.0].iter().map(|&n| (n, n * n * n)).collect();
        assert!((growth_exponent(&cubic).unwrap_or(0.0) - 3.0).abs() < 1e-12);
        assert!(growth_exponent(&[(10.0, 1.0)]).is_none());
    }
}
