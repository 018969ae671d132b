//! SVG plots of a closed-loop run (plotters' SVG backend: no system fonts).

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;
use recede::mpc::MpcRun;

const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// Padded range of `v`.
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

/// A white canvas with a captioned, labelled cartesian chart on it.
fn chart<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    title: &str,
    font: u32,
    x: (f64, f64),
    y: (f64, f64),
    labels: (&str, &str),
) -> Result<
    ChartContext<
        'a,
        SVGBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
> {
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", font))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// The path in the plane with headings every few steps, the origin, and
/// (for the car) the minimum-radius semicircles and the S3 lines.
pub fn trajectory(run: &MpcRun, path: &Path, title: &str, r_min: Option<f64>) -> Result<()> {
    let pts: Vec<(f64, f64, f64)> = run
        .steps
        .iter()
        .map(|s| (s.state[0], s.state[1], s.state[2]))
        .chain(std::iter::once((
            run.final_state[0],
            run.final_state[1],
            run.final_state[2],
        )))
        .collect();
    let (mut x0, mut x1) = range(pts.iter().map(|p| p.0).chain([0.0]));
    let (mut y0, mut y1) = range(pts.iter().map(|p| p.1).chain([0.0]));
    // Equal scales on both axes.
    let (w, h) = (x1 - x0, y1 - y0);
    if w > h {
        let c = 0.5 * (y0 + y1);
        (y0, y1) = (c - 0.5 * w, c + 0.5 * w);
    } else {
        let c = 0.5 * (x0 + x1);
        (x0, x1) = (c - 0.5 * h, c + 0.5 * h);
    }
    let root = SVGBackend::new(path, (640, 640)).into_drawing_area();
    let mut chart = chart(&root, title, 18, (x0, x1), (y0, y1), ("x", "y"))?;
    if let Some(r) = r_min {
        for sign in [1.0, -1.0] {
            let arc: Vec<(f64, f64)> = (0..=100)
                .map(|k| std::f64::consts::PI * k as f64 / 100.0)
                .map(|b| (-r * b.sin(), sign * r * (1.0 - b.cos())))
                .collect();
            chart
                .draw_series(LineSeries::new(
                    arc,
                    RGBColor(180, 180, 180).stroke_width(1),
                ))
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    [(0.0, sign * 2.0 * r), (x1, sign * 2.0 * r)],
                    RGBColor(180, 180, 180).stroke_width(1),
                ))
                .map_err(err)?;
        }
    }
    chart
        .draw_series(LineSeries::new(
            pts.iter().map(|p| (p.0, p.1)),
            COLORS[0].stroke_width(2),
        ))
        .map_err(err)?;
    let arrow = 0.04 * (x1 - x0);
    let every = (pts.len() / 15).max(1);
    for p in pts.iter().step_by(every) {
        let tip = (p.0 + arrow * p.2.cos(), p.1 + arrow * p.2.sin());
        chart
            .draw_series(LineSeries::new(
                [(p.0, p.1), tip],
                COLORS[1].stroke_width(2),
            ))
            .map_err(err)?;
    }
    chart
        .draw_series(std::iter::once(Circle::new((0.0, 0.0), 4, BLACK.filled())))
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(Circle::new(
            (pts[0].0, pts[0].1),
            4,
            COLORS[2].filled(),
        )))
        .map_err(err)?;
    root.present().map_err(err)
}

/// One panel of named series over time.
pub fn series(
    path: &Path,
    title: &str,
    y_label: &str,
    t: &[f64],
    data: &[(&str, Vec<f64>)],
) -> Result<()> {
    let (t0, t1) = range(t.iter().copied());
    let (v0, v1) = range(data.iter().flat_map(|(_, v)| v.iter().copied()));
    let root = SVGBackend::new(path, (720, 360)).into_drawing_area();
    let mut chart = chart(&root, title, 18, (t0, t1), (v0, v1), ("t (s)", y_label))?;
    for (k, (name, v)) in data.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                t.iter()
                    .copied()
                    .zip(v.iter().copied())
                    .filter(|p| p.1.is_finite()),
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// All plots of a run into `out`.
pub fn write_all(
    run: &MpcRun,
    out: &Path,
    title: &str,
    states: &[&str],
    inputs: &[&str],
    r_min: Option<f64>,
) -> Result<()> {
    trajectory(run, &out.join("trajectory.svg"), title, r_min)?;
    let t: Vec<f64> = run.steps.iter().map(|s| s.t).collect();
    let wrap = |v: f64| v.sin().atan2(v.cos());
    let state_series: Vec<(&str, Vec<f64>)> = states
        .iter()
        .enumerate()
        .map(|(i, n)| {
            (
                *n,
                run.steps
                    .iter()
                    .map(|s| {
                        if run.angle_states.contains(&i) {
                            wrap(s.state[i])
                        } else {
                            s.state[i]
                        }
                    })
                    .collect(),
            )
        })
        .collect();
    series(
        &out.join("states.svg"),
        "states",
        "state",
        &t,
        &state_series,
    )?;
    // The applied control is held over each step: draw it as a staircase.
    let ends: Vec<f64> = t.iter().skip(1).copied().chain([run.final_time]).collect();
    let t_stairs: Vec<f64> = t.iter().zip(&ends).flat_map(|(&a, &b)| [a, b]).collect();
    let control_series: Vec<(&str, Vec<f64>)> = inputs
        .iter()
        .enumerate()
        .map(|(j, n)| {
            (
                *n,
                run.steps
                    .iter()
                    .flat_map(|s| {
                        let u = s.control.get(j).copied().unwrap_or(f64::NAN);
                        [u, u]
                    })
                    .collect(),
            )
        })
        .collect();
    series(
        &out.join("controls.svg"),
        "control applied on each step (first control of each plan)",
        "input",
        &t_stairs,
        &control_series,
    )?;
    let value: Vec<f64> = run
        .steps
        .iter()
        .map(|s| s.value.unwrap_or(f64::NAN))
        .collect();
    series(
        &out.join("value.svg"),
        "value function V(t_i)",
        "V",
        &t,
        &[("V", value)],
    )?;
    let ms: Vec<f64> = run.steps.iter().map(|s| s.solve_ms).collect();
    series(
        &out.join("solve_times.svg"),
        "solve time per step",
        "ms",
        &t,
        &[("solve", ms)],
    )
}

/// Grid states coloured by the sign of the turn they command: blue left
/// (positive), red right (negative), grey straight; black crosses at
/// (0, ±y) for a turning point `y`.
pub fn feedback_map(
    path: &Path,
    title: &str,
    points: &[(f64, f64, f64)],
    turning_point: Option<f64>,
) -> Result<()> {
    let (x0, x1) = range(points.iter().map(|p| p.0));
    let (y0, y1) = range(points.iter().map(|p| p.1));
    let root = SVGBackend::new(path, (640, 640)).into_drawing_area();
    let mut chart = chart(&root, title, 15, (x0, x1), (y0, y1), ("x", "y"))?;
    chart
        .draw_series(points.iter().map(|&(x, y, turn)| {
            let color = if turn > 1e-6 {
                COLORS[0]
            } else if turn < -1e-6 {
                COLORS[1]
            } else {
                RGBColor(150, 150, 150)
            };
            Circle::new((x, y), 6, color.filled())
        }))
        .map_err(err)?;
    if let Some(y) = turning_point {
        chart
            .draw_series(
                [y, -y]
                    .into_iter()
                    .map(|y| Cross::new((0.0, y), 7, BLACK.stroke_width(2))),
            )
            .map_err(err)?;
    }
    root.present().map_err(err)
}
