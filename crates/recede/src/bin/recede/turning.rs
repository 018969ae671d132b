//! `recede turning-point`: where, along (0, y, π), the car's optimal first
//! turn switches from right to left, located by bisection on the sign of
//! the MPC's first curvature command.

use std::f64::consts::PI;

use anyhow::{Result, bail};
use clap::Args;
use recede::models::CarLike;
use recede::models::design::{CarDesign, CarTerminalForm};
use recede::mpc::{Mpc, MpcSettings};
use recede::ocp::Ocp;
use recede::scenario::SolverName;

#[derive(Args)]
pub struct TurningArgs {
    /// Lower end of the bracket in y (the car must turn right there).
    #[arg(long, default_value_t = 1.5, allow_hyphen_values = true)]
    pub lo: f64,
    /// Upper end of the bracket in y (the car must turn left there).
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub hi: f64,
    /// Half-width of the final bracket.
    #[arg(long, default_value_t = 0.02)]
    pub tolerance: f64,
    /// The horizons' interval counts N, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "20,50")]
    pub intervals: Vec<usize>,
    /// Solver backend.
    #[arg(long, value_enum, default_value_t = SolverName::default_available())]
    pub solver: SolverName,
}

/// The first step's plan from (0, y, π): its curvature command and value.
pub struct FirstTurn {
    pub curvature: f64,
    pub value: Option<f64>,
    branch: Option<usize>,
}

/// A loop that runs one cold step per state: every branch from every
/// guess, no budget, the best plan kept.
pub fn one_step_mpc<'a>(ocp: &'a Ocp<CarDesign>, solver: SolverName) -> Result<Mpc<'a, CarDesign>> {
    let settings = MpcSettings {
        delta: ocp.interval_length(),
        duration: ocp.interval_length(),
        budget_fraction: None,
        ..MpcSettings::default()
    };
    Ok(Mpc::new(ocp, recede::solver(solver.name())?, settings)?)
}

/// The car's curvature form at `n` intervals.
pub fn car_ocp(n: usize) -> Result<Ocp<CarDesign>> {
    let design = CarDesign::new(CarLike::unit()).with_terminal_form(CarTerminalForm::Curvature);
    Ok(Ocp::new(design, n)?)
}

pub fn first_turn(mpc: &mut Mpc<'_, CarDesign>, y: f64) -> Result<FirstTurn> {
    let run = mpc.run(&[0.0, y, PI])?;
    let Some(step) = run.steps.first() else {
        bail!("no step from (0, {y}, π)");
    };
    if step.source.is_fallback() {
        bail!(
            "from (0, {y}, π) every solve failed ({}): no optimal turn to compare",
            step.source.name()
        );
    }
    Ok(FirstTurn {
        curvature: step.control[1],
        value: step.value,
        branch: step.branch,
    })
}

fn show(y: f64, t: &FirstTurn) -> String {
    format!(
        "y = {y:.4}: c = {:+.3} ({}), V = {}, branch {}",
        t.curvature,
        if t.curvature > 0.0 { "left" } else { "right" },
        t.value.map_or("-".into(), |v| format!("{v:.4}")),
        t.branch.map_or("-".into(), |b| b.to_string())
    )
}

pub fn run(a: TurningArgs) -> Result<()> {
    if !(a.lo.is_finite() && a.hi.is_finite() && a.lo < a.hi) {
        bail!("the bracket [{}, {}] is empty or not finite", a.lo, a.hi);
    }
    if !(a.tolerance.is_finite() && a.tolerance > 0.0) {
        bail!("tolerance = {} must be finite and > 0", a.tolerance);
    }
    for &n in &a.intervals {
        let ocp = car_ocp(n)?;
        let mut mpc = one_step_mpc(&ocp, a.solver)?;
        println!("N = {n}, {}:", a.solver.name());
        let (mut lo, mut hi) = (a.lo, a.hi);
        let at_lo = first_turn(&mut mpc, lo)?;
        println!("  {}", show(lo, &at_lo));
        let at_hi = first_turn(&mut mpc, hi)?;
        println!("  {}", show(hi, &at_hi));
        if at_lo.curvature >= 0.0 || at_hi.curvature <= 0.0 {
            bail!(
                "N = {n}: the car does not turn right at y = {lo} and left at y = {hi}: no switch bracketed"
            );
        }
        while hi - lo > 2.0 * a.tolerance {
            let mid = 0.5 * (lo + hi);
            let t = first_turn(&mut mpc, mid)?;
            println!("  {}", show(mid, &t));
            if t.curvature > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        println!(
            "  the first turn switches from right to left at y = {:.3} ± {:.3} (bracket ({lo:.4}, {hi:.4}])",
            0.5 * (lo + hi),
            0.5 * (hi - lo)
        );
    }
    Ok(())
}
