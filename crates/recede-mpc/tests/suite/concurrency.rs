//! Concurrency: every backend and the loop itself are `Send`;
//! closed loops run side by side in threads give bit-for-bit the records
//! they give one after the other (solve times aside) — no shared mutable
//! state between them. Ipopt's own solves are serialised by the backend
//! (its global lock), the SQP's and L-BFGS's run truly in parallel.
#![cfg(feature = "ipopt-reference")]
#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_argmin::AugLagSolver;
use recede_clarabel::SqpSolver;
use recede_models::design::UnicycleDesign;
use recede_mpc::{Mpc, MpcRun, MpcSettings};
use recede_nlp::Solver;
use recede_ocp::{Ocp, Transcription, paper};
use recede_testkit::ipopt::IpoptSolver;

fn assert_send<T: Send>() {}

#[test]
fn solvers_and_loops_are_send() {
    assert_send::<IpoptSolver>();
    assert_send::<SqpSolver>();
    assert_send::<AugLagSolver>();
    assert_send::<Box<dyn Solver>>();
    assert_send::<Mpc<'static, UnicycleDesign>>();
    assert_send::<MpcRun>();
}

/// The runs: (backend, transcription, start).
const RUNS: [(&str, Transcription, [f64; 3]); 5] = [
    ("ipopt", Transcription::MultipleShooting, [1.0, 1.0, 0.0]),
    (
        "ipopt",
        Transcription::MultipleShooting,
        [2.0, -1.0, std::f64::consts::PI],
    ),
    ("sqp", Transcription::MultipleShooting, [1.0, 1.0, 0.0]),
    (
        "sqp",
        Transcription::MultipleShooting,
        [-1.0, 0.5, std::f64::consts::FRAC_PI_2],
    ),
    (
        "argmin-lbfgs",
        Transcription::SingleShooting,
        [1.0, 1.0, 0.0],
    ),
];

fn closed_loop(ocp: &Ocp<UnicycleDesign>, k: usize) -> MpcRun {
    let (name, transcription, x0) = RUNS[k];
    let solver: Box<dyn Solver> = match name {
        "ipopt" => Box::new(IpoptSolver::default()),
        "sqp" => Box::new(SqpSolver::default()),
        _ => Box::new(AugLagSolver::default()),
    };
    // No time budget: a run must not depend on how fast the machine is.
    let settings = MpcSettings {
        duration: 1.5,
        transcription,
        budget_fraction: None,
        ..MpcSettings::default()
    };
    let mut run = Mpc::new(ocp, solver, settings).unwrap().run(&x0).unwrap();
    // Wall times are the only fields that may differ.
    for s in &mut run.steps {
        s.solve_ms = 0.0;
        s.step_ms = 0.0;
    }
    run
}

#[test]
fn parallel_closed_loops_match_sequential_ones_bit_for_bit() {
    let ocp = paper::unicycle(10).unwrap();
    let sequential: Vec<MpcRun> = (0..RUNS.len()).map(|k| closed_loop(&ocp, k)).collect();
    let parallel: Vec<MpcRun> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..RUNS.len())
            .map(|k| {
                let ocp = &ocp;
                s.spawn(move || closed_loop(ocp, k))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (k, (a, b)) in sequential.iter().zip(&parallel).enumerate() {
        assert_eq!(a.steps.len(), 15, "{:?}", RUNS[k]);
        // Bit for bit: the JSON of every number, in full precision.
        assert_eq!(
            serde_json::to_string(a).unwrap(),
            serde_json::to_string(b).unwrap(),
            "{:?}",
            RUNS[k]
        );
        assert_eq!(a, b);
    }
}
