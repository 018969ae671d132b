//! The controller's steady state allocates nothing: warm steps into a
//! caller's `ControlStep` and the preparations between them, on the
//! bench's fastest configuration (the quadratic unicycle through multiple
//! shooting, the SQP's real-time iteration on the Riccati QP, in two phases
//! or capped at three iterations in one), counted by the global allocator.

use recede_clarabel::SqpSolver;
use recede_mpc::{ControlStep, Controller, MpcSettings, PlanSource};
use recede_ocp::paper;
use recede_testkit::alloc::allocations_during;

/// Runs 40 steps from `x0` with the plant as the controller's own
/// prediction; returns the allocations of each step with its preparation,
/// the sources and the final state.
fn steady_loop(x0: &[f64], settings: MpcSettings) -> (Vec<usize>, Vec<PlanSource>, Vec<f64>) {
    let ocp = paper::unicycle_quadratic(20).expect("the paper's OCP");
    let delta = settings.delta;
    let mut controller =
        Controller::new(&ocp, Box::new(SqpSolver::default()), settings).expect("a controller");
    let mut step = ControlStep::default();
    let mut x = x0.to_vec();
    let (mut counts, mut sources) = (Vec::new(), Vec::new());
    for i in 0..40 {
        let mut result = Ok(());
        let n = allocations_during(|| {
            result = controller.step_into(delta * i as f64, &x, &mut step);
            controller.prepare();
        });
        result.expect("a step");
        counts.push(n);
        sources.push(step.record.source);
        x.copy_from_slice(step.predicted_state.as_deref().expect("a prediction"));
    }
    (counts, sources, x)
}

#[test]
fn warm_real_time_iterations_allocate_nothing() {
    let prepared = MpcSettings {
        budget_fraction: None,
        iterations_per_step: Some(1),
        prepared_feedback: true,
        ..MpcSettings::default()
    };
    // Three iterations per warm step, in one phase.
    let capped = MpcSettings {
        iterations_per_step: Some(3),
        prepared_feedback: false,
        ..prepared.clone()
    };
    for (settings, x0) in [
        (&prepared, [1.0, 1.0, 0.0]),
        (&prepared, [2.0, -1.0, std::f64::consts::PI]),
        (&capped, [1.0, 1.0, 0.0]),
    ] {
        let (counts, sources, x) = steady_loop(&x0, settings.clone());
        // The cold first step builds the workspaces: the counter sees it.
        assert!(counts[0] > 0, "{counts:?}");
        // From the third step on every plan is solved or kept, and no step
        // or preparation allocates.
        assert!(
            sources[2..]
                .iter()
                .all(|s| matches!(s, PlanSource::Solved | PlanSource::CandidateKept)),
            "{x0:?}: {sources:?}"
        );
        assert_eq!(counts[2..], [0; 38], "{x0:?}: allocations per step");
        // And the loop still does its work: near the origin after 4 s.
        assert!(x[0].hypot(x[1]) < 0.1, "{x0:?}: ends at {x:?}");
    }
}
