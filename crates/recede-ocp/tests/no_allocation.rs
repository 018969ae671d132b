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
