//! The closed loop with the SQP backend: the unicycle from the five
//! paper states reaches the 0.05 ball through multiple shooting with no
//! fallback, without a wall-clock budget (results must not depend on the
//! machine). Measured: at 2.7–4.9 s; about 90 s for the five runs in the
//! test profile on this 2-core machine.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::{FRAC_PI_2, PI};

use recede_clarabel::SqpSolver;
use recede_mpc::{Mpc, MpcSettings};
use recede_ocp::{Transcription, paper};

#[test]
fn unicycle_reaches_the_ball_with_the_sqp_backend() {
    let ocp = paper::unicycle(20).unwrap();
    for x0 in [
        [1.0, 1.0, 0.0],
        [-1.0, 0.5, FRAC_PI_2],
        [0.0, 1.0, 0.0],
        [2.0, -1.0, PI],
        [0.5, 0.0, PI],
    ] {
        let settings = MpcSettings {
            duration: 8.0,
            stop_radius: Some(0.05),
            transcription: Transcription::MultipleShooting,
            budget_fraction: None,
            ..MpcSettings::default()
        };
        let mut mpc = Mpc::new(&ocp, Box::new(SqpSolver::default()), settings).unwrap();
        let r = mpc.run(&x0).unwrap();
        let t = r.time_to_ball(0.05);
        println!("from {x0:?}: ball at {t:?}, fallbacks {}", r.fallbacks());
        assert!(
            t.is_some_and(|t| t <= 8.0),
            "from {x0:?}: {:?}",
            r.final_state
        );
        assert_eq!(r.fallbacks(), 0, "from {x0:?}");
    }
}
