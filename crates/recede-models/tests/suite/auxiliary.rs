//! The auxiliary strategies drive their systems to the origin, simulated
//! with the adaptive integrator.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::PI;

use rand::SeedableRng;
use rand::rngs::StdRng;
use recede_models::design::{CarDesign, Design, TerminalSet, UnicycleDesign, simulate_plan};
use recede_models::integrate::DormandPrinceSettings;
use recede_models::scalar::wrap;
use recede_models::{CarLike, Dynamics, Unicycle};

fn end_norm<D: Design>(d: &D, x0: &[f64]) -> (f64, f64) {
    let plan = d.auxiliary_plan(x0).unwrap();
    for seg in &plan {
        assert!(d.model().input_bounds().contains(&seg.control), "{seg:?}");
        assert!(seg.duration >= 0.0);
    }
    let duration: f64 = plan.iter().map(|s| s.duration).sum();
    let xf = simulate_plan(d.model(), 0.0, x0, &plan, &DormandPrinceSettings::default()).unwrap();
    (xf[0].hypot(xf[1]).hypot(wrap(xf[2])), duration)
}

#[test]
fn unicycle_strategy_reaches_the_origin_from_anywhere() {
    let d = UnicycleDesign::full_state(Unicycle::paper());
    let mut n = 0;
    for x in [-2.0, -0.3, 0.0, 1.5] {
        for y in [-1.0, 0.0, 2.0] {
            for th in [-3.0, -1.0, 0.0, 0.5, PI] {
                let (end, duration) = end_norm(&d, &[x, y, th]);
                assert!(end < 1e-8, "from ({x}, {y}, {th}): {end}");
                // Two turns of at most π at rate 2 plus the drive at speed 2.
                assert!(duration <= PI + (x * x + y * y).sqrt() / 2.0 + 1e-12);
                n += 1;
            }
        }
    }
    assert_eq!(n, 60);
}

#[test]
fn car_strategy_reaches_the_origin_from_the_terminal_set() {
    for car in [CarLike::unit(), CarLike::new(1.5, 0.25).unwrap()] {
        let d = CarDesign::new(car.clone());
        let mut rng = StdRng::seed_from_u64(11);
        for _ in 0..300 {
            let x0 = d.terminal_set().sample(&mut rng, 8.0 * car.r_min());
            let (end, _) = end_norm(&d, &x0);
            assert!(end < 1e-6, "from {x0:?}: {end}");
        }
    }
}

#[test]
fn car_strategy_turns_by_the_family_not_by_the_sign_of_theta() {
    // At (0, y, π) on the upper S3/S2 boundary θ = π > 0, yet the car must
    // turn left (c > 0) along the upper semicircle; on the lower one, right.
    let d = CarDesign::new(CarLike::unit());
    let mut u = [0.0; 2];
    d.auxiliary_control(&[0.0, 3.0, PI], &mut u).unwrap();
    assert!(u[1] > 0.0);
    d.auxiliary_control(&[0.0, -3.0, PI], &mut u).unwrap();
    assert!(u[1] < 0.0);
    assert_eq!(d.model().nu(), 2);
}
