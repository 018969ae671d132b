//! NLP evaluations allocate nothing after construction (counted by a
//! global allocator), for every transcription.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_nlp::{Nlp, NlpProblemData};
use recede_ocp::{Obstacle, OcpNlp, Transcription, paper};
use recede_testkit::alloc::{CountingAllocator, allocations_during};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_during(|| drop(std::hint::black_box(vec![0u8; 16])));
    assert_eq!(n, 1);
}

#[test]
fn evaluations_do_not_allocate() {
    let ocp = paper::car(12)
        .unwrap()
        .with_obstacle(Obstacle {
            cx: 1.0,
            cy: 1.0,
            radius: 0.5,
        })
        .unwrap();
    for t in [
        Transcription::SingleShooting,
        Transcription::MultipleShooting,
        Transcription::COLLOCATION,
    ] {
        let mut nlp = OcpNlp::new(&ocp, t, 2, 0.0, &[-1.0, -2.0, 1.0]).unwrap();
        let d = NlpProblemData::read(&nlp).unwrap();
        let z = d.z0.clone();
        let lambda = vec![0.3; d.dims.m];
        let (mut grad, mut g) = (vec![0.0; d.dims.n], vec![0.0; d.dims.m]);
        let (mut jac, mut hess) = (
            vec![0.0; d.dims.nnz_jacobian],
            vec![0.0; d.dims.nnz_hessian],
        );
        let count = |f: &mut dyn FnMut()| {
            allocations_during(|| {
                for _ in 0..5 {
                    f();
                }
            })
        };
        let counts = [
            count(&mut || {
                nlp.objective(&z).unwrap();
            }),
            count(&mut || nlp.gradient(&z, &mut grad).unwrap()),
            count(&mut || nlp.constraints(&z, &mut g).unwrap()),
            count(&mut || nlp.jacobian_values(&z, &mut jac).unwrap()),
            count(&mut || nlp.hessian_values(&z, 1.0, &lambda, &mut hess).unwrap()),
            count(&mut || nlp.set_initial_state(0.1, &[-1.1, -2.0, 1.0]).unwrap()),
            // Re-targeted, then evaluated again: the closed loop's pattern.
            count(&mut || {
                nlp.set_initial_state(0.2, &[-1.2, -2.0, 1.0]).unwrap();
                nlp.objective(&z).unwrap();
                nlp.gradient(&z, &mut grad).unwrap();
                nlp.constraints(&z, &mut g).unwrap();
                nlp.jacobian_values(&z, &mut jac).unwrap();
                nlp.hessian_values(&z, 1.0, &lambda, &mut hess).unwrap();
            }),
        ];
        assert_eq!(
            counts,
            [0; 7],
            "{}: allocations per call (f, ∇f, g, J, H, x0)",
            t.name()
        );
    }
}

#[test]
fn point_building_into_a_workspace_does_not_allocate_and_matches_the_owned_forms() {
    let ocp = paper::car(12).unwrap();
    for t in [
        Transcription::SingleShooting,
        Transcription::MultipleShooting,
        Transcription::COLLOCATION,
    ] {
        // Branch 2 has terminal parameters: moving a point to it sets them.
        let mut nlp = OcpNlp::new(&ocp, t, 2, 0.0, &[-1.0, -2.0, 1.0]).unwrap();
        let sibling = OcpNlp::new(&ocp, t, 0, 0.0, &[-1.0, -2.0, 1.0]).unwrap();
        let prev = nlp.current_guess().to_vec();
        nlp.set_initial_state(0.1, &[-0.9, -2.0, 1.0]).unwrap();
        let mut ws = nlp.guess_workspace();
        let n = prev.len();
        let (mut shifted, mut moved) = (vec![0.0; n], vec![0.0; n]);
        let mut tail = |_t: f64, x: &[f64], u: &mut [f64]| {
            u[0] = 1.0;
            u[1] = -x[2].sin();
        };
        let mut states_end = [0.0; 3];
        let count = allocations_during(|| {
            nlp.shifted_guess_into(&prev, 0.35, Some(&mut tail), &mut ws, &mut shifted)
                .unwrap();
            nlp.from_sibling_into(sibling.current_guess(), &mut ws, &mut moved)
                .unwrap();
            let states = nlp.states_into(&shifted, &mut ws).unwrap();
            states_end.copy_from_slice(&states[states.len() - 3..]);
        });
        assert_eq!(count, 0, "{}", t.name());
        let mut tail = |_t: f64, x: &[f64], u: &mut [f64]| {
            u[0] = 1.0;
            u[1] = -x[2].sin();
        };
        assert_eq!(
            shifted,
            nlp.shifted_guess(&prev, 0.35, Some(&mut tail)).unwrap(),
            "{}",
            t.name()
        );
        assert_eq!(moved, nlp.from_sibling(sibling.current_guess()).unwrap());
        let traj = nlp.trajectory(&shifted).unwrap();
        assert_eq!(traj.states.last().unwrap().as_slice(), states_end);
        // The shift is a different point with the tail's controls at its end.
        assert_ne!(shifted, prev, "{}", t.name());
    }
}
