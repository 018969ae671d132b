//! Your own model: a unicycle that can only turn right (`ω ∈ [−2, 0]`) and
//! drive forward, written once over a generic scalar so that exact
//! derivatives come from automatic differentiation; a quadratic design;
//! the OCP through collocation with the SQP backend; then the closed loop.
//! A quadratic design has no stability guarantee for a nonholonomic system:
//! the loop brings the robot from ‖x‖ = 1.41 to about 0.64 and parks it
//! there — the reason the paper's terminal costs and sets exist.
//! `cargo run --release -p recede --example custom_model`
//! (also run by `tests/suite/guide_examples.rs`).

use recede::models::design::QuadraticDesign;
use recede::models::{BoxBounds, Dynamics, ModelError, Scalar};
use recede::mpc::{Mpc, MpcRun, MpcSettings};
use recede::nlp::Status;
use recede::ocp::{Ocp, Transcription, solve_ocp};

/// `ẋ = v cos θ`, `ẏ = v sin θ`, `θ̇ = ω`, `v ∈ [0, 1]`, `ω ∈ [−2, 0]`.
pub struct RightTurner {
    bounds: BoxBounds,
}

impl RightTurner {
    /// The model with its input box.
    pub fn new() -> Result<Self, ModelError> {
        Ok(Self {
            bounds: BoxBounds::new(vec![0.0, -2.0], vec![1.0, 0.0])?,
        })
    }
}

impl Dynamics for RightTurner {
    fn name(&self) -> &'static str {
        "right-turner"
    }
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["x", "y", "theta"]
    }
    fn input_names(&self) -> &'static [&'static str] {
        &["v", "omega"]
    }
    /// θ is an angle: costs and distances wrap it to [−π, π].
    fn angle_states(&self) -> &'static [usize] {
        &[2]
    }
    fn input_bounds(&self) -> &BoxBounds {
        &self.bounds
    }
    fn rhs<S: Scalar>(&self, _t: S, x: &[S], u: &[S], dx: &mut [S]) {
        let (s, c) = x[2].sin_cos();
        dx[0] = u[0] * c;
        dx[1] = u[0] * s;
        dx[2] = u[1];
    }
}

/// The OCP solved once, then the closed loop from (−1, 1, 0); returns the
/// open-loop solution's status and the run.
pub fn run() -> Result<(Status, MpcRun), Box<dyn std::error::Error>> {
    // L = x² + y² + θ² + 0.1 |u|², W = 10 |x|², T = 3 s, no terminal set.
    let design = QuadraticDesign::new(
        RightTurner::new()?,
        vec![1.0, 1.0, 1.0],
        vec![0.1, 0.1],
        vec![10.0, 10.0, 10.0],
        3.0,
    )?;
    let ocp = Ocp::new(design, 30)?;
    let x0 = [-1.0, 1.0, 0.0];
    let mut sqp = recede::solver("sqp")?;
    let sol = solve_ocp(&ocp, Transcription::COLLOCATION, 0.0, &x0, sqp.as_mut())?;
    println!(
        "open loop: {:?}, value {:.4}, first control {:?}",
        sol.solution.status, sol.solution.objective, sol.trajectory.controls[0]
    );
    let settings = MpcSettings {
        duration: 6.0,
        transcription: Transcription::COLLOCATION,
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&ocp, sqp, settings)?;
    Ok((sol.solution.status, mpc.run(&x0)?))
}

/// Runs the example and prints where the robot ends.
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (_, run) = run()?;
    println!(
        "closed loop: final state {:+.3?}, ‖x‖ = {:.3}, {} fallbacks",
        run.final_state,
        run.final_norm(),
        run.fallbacks()
    );
    Ok(())
}
