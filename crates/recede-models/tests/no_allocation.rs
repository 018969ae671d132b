//! After the first call, derivative evaluations and integrations allocate
//! nothing: the workspaces own every buffer (counted by a global allocator).

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_models::ad::{AdWorkspace, DynamicsFn, Rk4StepFn};
use recede_models::integrate::{DormandPrince, DormandPrinceSettings};
use recede_models::{CarLike, Dynamics};
use recede_testkit::alloc::{CountingAllocator, allocations_during};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_during(|| drop(std::hint::black_box(vec![0u8; 16])));
    assert_eq!(n, 1);
}

#[test]
fn hot_paths_do_not_allocate() {
    let car = CarLike::unit();
    let step = Rk4StepFn {
        model: &car,
        t: 0.0,
        h: 0.05,
        substeps: 2,
    };
    let rhs = DynamicsFn {
        model: &car,
        t: 0.0,
    };
    let mut ws = AdWorkspace::for_function(&step);
    let z = [0.3, -0.2, 0.5, 0.8, 0.4];
    let (mut val, mut jac, mut hess) = ([0.0; 3], [0.0; 15], [0.0; 15]);
    let w = [1.0, -0.5, 2.0];
    ws.jacobian(&step, &z, &mut val, &mut jac); // warm-up sizes the buffers
    let n = allocations_during(|| {
        for _ in 0..100 {
            ws.jacobian(&step, &z, &mut val, &mut jac);
            ws.weighted_hessian(&step, &z, &w, &mut hess);
            ws.directional(&step, &z, &z, &mut val, &mut jac[..3]);
            ws.value(&step, &z, &mut val);
        }
    });
    assert_eq!(n, 0, "AdWorkspace allocated {n} times");
    let mut ws2 = AdWorkspace::for_function(&rhs);
    let n = allocations_during(|| ws2.jacobian(&rhs, &z, &mut val, &mut jac));
    assert_eq!(n, 0, "a workspace made for its function never allocates");

    let mut ode = DormandPrince::new(3, DormandPrinceSettings::default()).unwrap();
    let mut x = [0.0, 0.0, 0.0];
    let n = allocations_during(|| {
        ode.integrate(|t, x, dx| car.rhs(t, x, &[1.0, 0.5], dx), 0.0, 5.0, &mut x)
            .unwrap();
    });
    assert_eq!(n, 0, "Dormand–Prince allocated {n} times");
}
