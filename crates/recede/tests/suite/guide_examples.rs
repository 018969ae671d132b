//! The examples the docs' library guide shows run and do what the guide
//! says: the quickstart reaches the 0.05 ball with no fallback, the custom
//! model's closed loop ends near the origin.

#![allow(clippy::unwrap_used)] // tests fail by panicking

#[allow(dead_code)]
#[path = "../../examples/quickstart.rs"]
mod quickstart;

#[allow(dead_code)]
#[path = "../../examples/custom_model.rs"]
mod custom_model;

#[allow(dead_code)]
#[path = "../../examples/own_loop.rs"]
mod own_loop;

/// `‖x‖` with the heading wrapped.
#[cfg(feature = "ipopt")]
fn wrapped_norm(x: &[f64]) -> f64 {
    x[0].hypot(x[1]).hypot(x[2].sin().atan2(x[2].cos()))
}

/// The controller in a loop it does not own (RK4 plant, noisy measurements,
/// controls one step late) brings the unicycle and the car into the 0.05
/// ball and keeps them there, with no fallback.
#[cfg(feature = "ipopt")]
#[test]
fn the_controller_in_a_loop_of_its_own_reaches_the_ball() {
    for (what, trace) in [
        ("unicycle", own_loop::unicycle("ipopt", 8.0).unwrap()),
        ("car", own_loop::car("ipopt", 8.0).unwrap()),
    ] {
        let entered = trace
            .states
            .iter()
            .position(|x| wrapped_norm(x) <= 0.05)
            .unwrap_or_else(|| panic!("{what}: final {:?}", trace.states.last()));
        println!(
            "{what}: ball at step {entered}, final {:?}",
            trace.states.last()
        );
        assert!(
            trace.states[entered..]
                .iter()
                .all(|x| wrapped_norm(x) <= 0.05),
            "{what}"
        );
        assert!(
            trace.sources.iter().all(|s| !s.is_fallback()),
            "{what}: {:?}",
            trace.sources
        );
    }
}

#[test]
fn quickstart_reaches_the_ball_with_every_backend_but_argmin() {
    // argmin's L-BFGS through multiple shooting takes about a minute a run
    // in release (docs: closed loop, every backend): left to the example.
    for name in recede::solver_names()
        .into_iter()
        .filter(|n| *n != "argmin-lbfgs")
    {
        let run = quickstart::run(name).unwrap();
        assert!(
            run.time_to_ball(0.05).is_some(),
            "{name}: {:?}",
            run.final_state
        );
        assert_eq!(run.fallbacks(), 0, "{name}");
    }
}

/// What the guide says of the custom model: the open loop solves, the
/// closed loop runs every step with no fallback and gets closer to the
/// origin — but a quadratic design parks the robot short of it (measured
/// 0.64 from ‖x0‖ = 1.41).
#[cfg(feature = "clarabel")]
#[test]
fn custom_model_solves_and_its_quadratic_design_stops_short() {
    let (status, run) = custom_model::run().unwrap();
    assert!(status.is_success(), "{status:?}");
    assert_eq!(run.steps.len(), 60);
    assert_eq!(run.fallbacks(), 0);
    let start = run.norm(&run.steps[0].state);
    let end = run.final_norm();
    println!("custom model: ‖x‖ {start:.3} → {end:.3}");
    assert!(end < start, "{end} vs {start}");
    assert!(
        end > 0.05,
        "the quadratic design reached the ball: update the guide ({end})"
    );
}
