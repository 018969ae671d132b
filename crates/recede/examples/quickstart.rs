//! The shortest closed loop: the paper's unicycle from (1, 1, 0), the
//! solver picked by name. `cargo run --release -p recede --example quickstart [-- sqp]`
//! (also run by `tests/suite/guide_examples.rs`, and shown in the docs' library
//! guide, so it cannot drift).

use recede::mpc::{Mpc, MpcRun, MpcSettings};
use recede::ocp::{Transcription, paper};

/// Runs the loop with the backend `solver` (`"ipopt"`, `"sqp"`,
/// `"argmin-lbfgs"`).
pub fn run(solver: &str) -> Result<MpcRun, Box<dyn std::error::Error>> {
    // The OCP: the paper's unicycle with the full-state design, N = 20.
    let ocp = paper::unicycle(20)?;
    // The backend, in one line.
    let solver = recede::solver(solver)?;
    // δ = 0.1, multiple shooting, stop in the 0.05 ball, no wall-clock
    // budget (the default budget is 0.5 δ per step).
    let settings = MpcSettings {
        delta: 0.1,
        duration: 8.0,
        stop_radius: Some(0.05),
        transcription: Transcription::MultipleShooting,
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&ocp, solver, settings)?;
    let run = mpc.run(&[1.0, 1.0, 0.0])?;
    for step in run.steps.iter().step_by(10) {
        println!(
            "t = {:.1} s  x = {:+.3?}  u = {:+.3?}  V = {:.4}",
            step.t,
            step.state,
            step.control,
            step.value.unwrap_or(f64::NAN)
        );
    }
    Ok(run)
}

/// Runs the loop with the backend named on the command line (Ipopt by default).
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "ipopt".to_string());
    let run = run(&name)?;
    match run.time_to_ball(0.05) {
        Some(t) => println!(
            "in the 0.05 ball at t = {t:.1} s, {} fallbacks",
            run.fallbacks()
        ),
        None => println!("not in the ball; final state {:?}", run.final_state),
    }
    Ok(())
}
