//! The controller in a loop of your own, with a plant it does not own: the
//! plant here is integrated by fixed-step RK4 (not the controller's
//! Dormand–Prince), its state is measured with noise, and the controls
//! reach it one sampling step late — the time the controller takes to
//! compute them. So at each instant the loop predicts where the plant will
//! be when the next controls apply and asks the controller for those.
//!
//! `cargo run --release -p recede --example own_loop` (or `-- sqp`)

use std::error::Error;

use recede::models::Dynamics;
use recede::models::design::{Design, Segment};
use recede::models::integrate::{rk4_scratch_len, rk4_steps};
use recede::mpc::{Controller, MpcSettings, PlanSource};
use recede::ocp::paper;

/// The plant's RK4 step, in seconds.
const PLANT_STEP: f64 = 1e-3;

/// What the loop saw.
pub struct Trace {
    /// The plant's true state at each sampling instant.
    pub states: Vec<Vec<f64>>,
    /// Where each applied control came from.
    pub sources: Vec<PlanSource>,
}

/// `model` from `x` under `segments` by RK4 at [`PLANT_STEP`].
pub fn rk4_over<M: Dynamics>(model: &M, x: &mut [f64], segments: &[Segment]) {
    let mut scratch = vec![0.0; rk4_scratch_len(x.len())];
    for s in segments {
        let steps = (s.duration / PLANT_STEP).ceil().max(1.0) as usize;
        let h = s.duration / steps as f64;
        rk4_steps(model, 0.0, h, steps, x, &s.control, &mut scratch);
    }
}

/// A reproducible measurement error in `[−noise, noise]` per state.
fn measure(x: &[f64], step: usize, noise: f64) -> Vec<f64> {
    x.iter()
        .enumerate()
        .map(|(j, v)| {
            let phase = (step * 7919 + j * 104_729) as f64;
            v + noise * (phase.sin() * 43_758.545_3).fract()
        })
        .collect()
}

// ANCHOR: drive
/// Drives the plant from `x0` for `duration` seconds with `controller`,
/// the controls one step late and the measurements noisy.
pub fn drive<D: Design>(
    controller: &mut Controller<'_, D>,
    x0: &[f64],
    duration: f64,
    noise: f64,
) -> Result<Trace, Box<dyn Error>> {
    let model = controller.ocp().design().model();
    let delta = controller.settings().delta;
    let mut x = x0.to_vec();
    // Start-up: the first controls are computed before the plant moves.
    let mut applying = controller.step(0.0, &measure(&x, 0, noise))?;
    let mut trace = Trace {
        states: vec![x.clone()],
        sources: Vec::new(),
    };
    let steps = (duration / delta).round() as usize;
    for i in 0..steps {
        // At t_i: measure, predict x(t_{i+1}) under the controls being
        // applied, and compute the controls for [t_{i+1}, t_{i+2}) while
        // the plant runs.
        let mut predicted = measure(&x, i, noise);
        rk4_over(model, &mut predicted, &applying.segments);
        let next = controller.step((i + 1) as f64 * delta, &predicted)?;
        rk4_over(model, &mut x, &applying.segments);
        trace.sources.push(applying.source());
        trace.states.push(x.clone());
        applying = next;
    }
    Ok(trace)
}
// ANCHOR_END: drive

/// The unicycle from `(1, 1, 0)` through the loop above, solved by the
/// backend `solver` (no wall-clock budget: the controls are a step late
/// anyway, and a test's outcome must not depend on the machine).
pub fn unicycle(solver: &str, duration: f64) -> Result<Trace, Box<dyn Error>> {
    let ocp = paper::unicycle(20)?;
    let settings = MpcSettings {
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut controller = Controller::new(&ocp, recede::solver(solver)?, settings)?;
    drive(&mut controller, &[1.0, 1.0, 0.0], duration, 1e-3)
}

/// The car (curvature form, δ = T/N) from `(−1, 0.3, 0)` through the loop.
pub fn car(solver: &str, duration: f64) -> Result<Trace, Box<dyn Error>> {
    let ocp = paper::car_curvature(20)?;
    let settings = MpcSettings {
        delta: ocp.interval_length(),
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut controller = Controller::new(&ocp, recede::solver(solver)?, settings)?;
    drive(&mut controller, &[-1.0, 0.3, 0.0], duration, 1e-3)
}

fn main() -> Result<(), Box<dyn Error>> {
    let name = std::env::args().nth(1).unwrap_or_else(|| "ipopt".into());
    let trace = unicycle(&name, 8.0)?;
    for (i, x) in trace.states.iter().enumerate().step_by(10) {
        println!("t = {:4.1}  x = {x:.4?}", i as f64 * 0.1);
    }
    let last = trace.states.last().map_or(f64::NAN, |x| x[0].hypot(x[1]));
    println!("final distance to the origin {last:.2e}");
    Ok(())
}
