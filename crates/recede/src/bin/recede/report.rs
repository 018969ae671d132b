//! The main job's report: one self-contained HTML page (the SVG plots
//! embedded as data URIs, so the page can be mailed or moved alone).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use base64::Engine as _;
use recede::models::check::CheckReport;

use crate::paper::Summary;

/// One closed loop in the report.
pub struct CaseReport {
    pub id: &'static str,
    pub title: &'static str,
    pub caption: &'static str,
    pub design: String,
    pub delta: f64,
    pub summary: Summary,
    /// The car's first curvature command.
    pub first_curvature: Option<f64>,
    /// Where `recede run`'s files for it were written.
    pub dir: PathBuf,
}

/// Everything the page shows.
pub struct Page<'a> {
    pub checks: &'a [CheckReport],
    pub cases: &'a [CaseReport],
    pub solver: &'a str,
    pub intervals: usize,
    pub budget: f64,
    pub turn: &'a TurnProbe,
    pub seconds: f64,
}

/// The car's first turn at (0, y, π) just below 2 Rmin, against the run
/// from (0, 2, π).
pub struct TurnProbe {
    pub y: f64,
    pub curvature: f64,
    pub value: Option<f64>,
    pub curvature_at_two: Option<f64>,
}

impl TurnProbe {
    fn side(c: f64) -> &'static str {
        if c > 0.0 { "left" } else { "right" }
    }

    /// What the probe found, in one sentence.
    pub fn sentence(&self) -> String {
        let at_two = self.curvature_at_two.map_or(String::new(), |c| {
            format!(
                "; from (0, 2, π) it turns {} (c = {c:+.3})",
                TurnProbe::side(c)
            )
        });
        format!(
            "from (0, {}, π) the car's first turn is {} (c = {:+.3}, V = {}){at_two}",
            self.y,
            TurnProbe::side(self.curvature),
            self.curvature,
            self.value.map_or("-".into(), |v| format!("{v:.3}")),
        )
    }
}

/// The plots of a run, in the order shown, with their captions.
const PLOTS: [(&str, &str); 5] = [
    ("trajectory", "Path in the plane (red strokes: heading)"),
    ("controls", "Control applied on each step"),
    ("states", "States"),
    ("value", "Value function V at each sampling instant"),
    ("solve_times", "Solve time per step"),
];

/// `s` with the characters HTML gives meaning to escaped.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An SVG file as an `<img>` data URI.
fn embedded_svg(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(format!(
        "data:image/svg+xml;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    ))
}

const STYLE: &str = "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;\
padding:0 1em;color:#222;line-height:1.45}table{border-collapse:collapse;margin:1em 0}\
th,td{border:1px solid #ccc;padding:4px 8px;text-align:left}th{background:#f3f3f3}\
td.ok{color:#1a7f37}td.bad{color:#b42318;font-weight:600}\
.plots{display:flex;flex-wrap:wrap;gap:12px}figure{margin:0}figcaption{font-size:90%;color:#555}\
img{max-width:100%;border:1px solid #eee}code{background:#f6f6f6;padding:1px 4px}";

/// Writes the page to `path`.
pub fn write(path: &Path, page: &Page<'_>) -> Result<()> {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html>\n<html lang=en><head><meta charset=utf-8>\
         <title>recede: the paper's examples in closed loop</title><style>{STYLE}</style></head><body>\n\
         <h1>The paper's examples in closed loop</h1>\n\
         <p>Sampling-feedback MPC (Fontes 2001) of a unicycle and a car-like vehicle: at each \
         sampling instant an optimal-control problem is solved from the measured state and its \
         first δ seconds are applied. Neither system can be stabilised by a continuous feedback; \
         Theorem 1's terminal cost and set make this one stable. Solver <code>{}</code>, multiple \
         shooting, N = {}, {}; each run stops in the 0.05 ball. Made by <code>recede paper</code> in {:.0} s.</p>\n",
        escape(page.solver),
        page.intervals,
        if page.budget > 0.0 {
            format!(
                "a time budget of {} δ per step after the first (the warm-up, solved without it)",
                page.budget
            )
        } else {
            "every step solved to convergence (no time budget)".to_string()
        },
        page.seconds
    );
    h.push_str("<h2>Summary</h2>\n<table><tr>");
    for head in Summary::HEADER {
        let _ = write!(h, "<th>{}</th>", escape(head));
    }
    h.push_str("</tr>\n");
    for (row, case) in Summary::rows(page.cases).iter().zip(page.cases) {
        let _ = write!(
            h,
            "<tr><td><a href=\"#{}\">{}</a></td>",
            case.id,
            escape(&row[0])
        );
        for cell in &row[1..] {
            let _ = write!(h, "<td>{}</td>", escape(cell));
        }
        h.push_str("</tr>\n");
    }
    h.push_str(
        "</table>\n<p>V decreasing counts the steps where the value fell by at least the \
         running cost over the previous step, as Theorem 1's proof requires (within the value \
         tolerance); the first step and steps after a fallback have nothing to compare with. The \
         worst shortfall is the largest miss relative to V; the closed-loop tests find it below 1 % \
         and trace it to the auxiliary tail, whose switches inside an interval the grid averages.</p>\n",
    );
    h.push_str(
        "<h2>Theorem 1's conditions</h2>\n<p>Each condition sampled at random points (SC5 on the \
         terminal set); the worst margin is the smallest slack found, negative where the \
         condition fails. The paper's printed unicycle cost is not positive definite in the \
         heading (SC2), which is why the runs use the full-state design. The car's S and W are \
         checked in the paper's implicit branches; the runs use the same set parametrised by \
         turning angle and arc length (the curvature form).</p>\n\
         <table><tr><th>design</th><th>condition</th><th>points</th><th>worst margin</th>\
         <th>verdict</th></tr>\n",
    );
    for c in page.checks {
        for (k, r) in c.conditions.iter().enumerate() {
            h.push_str("<tr>");
            if k == 0 {
                let _ = write!(
                    h,
                    "<td rowspan={}>{}</td>",
                    c.conditions.len(),
                    escape(&c.design)
                );
            }
            let (class, verdict) = if r.passed() {
                ("ok", "holds")
            } else {
                ("bad", "violated")
            };
            let _ = writeln!(
                h,
                "<td>{}</td><td>{}</td><td>{:.3e}</td><td class={class}>{verdict}</td></tr>",
                r.condition, r.points, r.worst_margin
            );
        }
    }
    h.push_str("</table>\n");
    let _ = write!(
        h,
        "<h2>The car's turning point</h2>\n<p>The paper says the car at (0, y, π) turns left when \
         y ≥ Rmin, because a semicircle then leads to the origin. The semicircle from (0, y) \
         through the origin with its centre on the y axis has radius y/2, not y: it is admissible \
         only for y ≥ 2 Rmin; below it the left turn at full curvature passes below the origin. \
         Probed here at N = {}: {}. <code>recede turning-point</code> bisects the switch (every \
         branch, every guess); the docs' closed-loop page has its brackets at N = 20 and 50.</p>\n",
        page.intervals,
        escape(&page.turn.sentence())
    );
    for case in page.cases {
        let _ = write!(
            h,
            "<h2 id=\"{}\">{}</h2>\n<p>{} Design: {}; δ = {:.3} s. Files: <code>{}</code>.</p>\n\
             <div class=plots>\n",
            case.id,
            escape(case.title),
            escape(case.caption),
            escape(&case.design),
            case.delta,
            escape(&case.dir.display().to_string())
        );
        for (file, caption) in PLOTS {
            let uri = embedded_svg(&case.dir.join(format!("{file}.svg")))?;
            let _ = writeln!(
                h,
                "<figure><img alt=\"{caption}\" src=\"{uri}\"><figcaption>{caption}</figcaption></figure>"
            );
        }
        h.push_str("</div>\n");
    }
    h.push_str("</body></html>\n");
    std::fs::write(path, h).with_context(|| format!("cannot write {}", path.display()))
}
