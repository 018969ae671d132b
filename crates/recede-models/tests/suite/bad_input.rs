//! Bad input gives a typed error naming the offending field and value,
//! never a panic or a silent wrong answer.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_models::design::{
    CarDesign, CarTerminalSet, Design, Segment, UnicycleDesign, simulate_plan,
};
use recede_models::integrate::DormandPrinceSettings;
use recede_models::{
    BoxBounds, BrockettIntegrator, CarLike, Dynamics, KinematicBicycle, ModelError, Scalar,
    Unicycle,
};

fn check_evaluate_rejects_bad_input<D: Dynamics>(m: &D) {
    let (nx, nu) = (m.nx(), m.nu());
    let x = vec![0.1; nx];
    let u = vec![0.0; nu];
    let mut dx = vec![0.0; nx];
    assert!(m.evaluate(0.0, &x, &u, &mut dx).is_ok());
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut xb = x.clone();
        xb[nx - 1] = bad;
        let e = m.evaluate(0.0, &xb, &u, &mut dx).unwrap_err();
        assert!(
            matches!(e, ModelError::NonFinite { what: "state", index, .. } if index == nx - 1),
            "{e}"
        );
        let mut ub = u.clone();
        ub[0] = bad;
        let e = m.evaluate(0.0, &x, &ub, &mut dx).unwrap_err();
        assert!(
            matches!(
                e,
                ModelError::NonFinite {
                    what: "input",
                    index: 0,
                    ..
                }
            ),
            "{e}"
        );
        assert!(m.evaluate(bad, &x, &u, &mut dx).is_err());
    }
    let e = m.evaluate(0.0, &x[..nx - 1], &u, &mut dx).unwrap_err();
    assert_eq!(
        e,
        ModelError::DimensionMismatch {
            what: "state",
            expected: nx,
            got: nx - 1
        }
    );
    assert!(e.to_string().contains("state") && e.to_string().contains(&format!("{nx}")));
    let long_u = vec![0.0; nu + 1];
    assert!(matches!(
        m.evaluate(0.0, &x, &long_u, &mut dx),
        Err(ModelError::DimensionMismatch { what: "input", .. })
    ));
    let mut short_dx = vec![0.0; nx - 1];
    assert!(m.evaluate(0.0, &x, &u, &mut short_dx).is_err());
    // Out-of-box inputs are rejected by the bounds' own check.
    let mut far = u.clone();
    far[0] = 1e6;
    assert!(m.input_bounds().check("input", &far).is_err());
}

#[test]
fn every_model_rejects_non_finite_and_misshaped_arguments() {
    check_evaluate_rejects_bad_input(&Unicycle::paper());
    check_evaluate_rejects_bad_input(&CarLike::unit());
    check_evaluate_rejects_bad_input(&BrockettIntegrator::new(1.0).unwrap());
    check_evaluate_rejects_bad_input(&KinematicBicycle::new(2.5, 3.0, 0.0, 0.5).unwrap());
}

/// A user model with a singularity: 1 / x.
struct Singular(BoxBounds);
impl Dynamics for Singular {
    fn name(&self) -> &'static str {
        "singular"
    }
    fn nx(&self) -> usize {
        1
    }
    fn nu(&self) -> usize {
        1
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["x"]
    }
    fn input_names(&self) -> &'static [&'static str] {
        &["u"]
    }
    fn input_bounds(&self) -> &BoxBounds {
        &self.0
    }
    fn rhs<S: Scalar>(&self, _t: S, x: &[S], u: &[S], dx: &mut [S]) {
        dx[0] = u[0] / x[0];
    }
}

#[test]
fn a_model_that_produces_nan_is_reported() {
    let m = Singular(BoxBounds::symmetric(1, 1.0).unwrap());
    let mut dx = [0.0];
    let e = m.evaluate(0.0, &[0.0], &[0.0], &mut dx).unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::NonFinite {
                what: "model output",
                ..
            }
        ),
        "{e}"
    );
    // The adaptive integrator stops with an error rather than returning NaN.
    // ẋ = −1/x from 0.5 reaches the singularity at t = 0.125.
    let plan = [Segment {
        duration: 1.0,
        control: vec![-1.0],
    }];
    let r = simulate_plan(&m, 0.0, &[0.5], &plan, &DormandPrinceSettings::default());
    assert!(matches!(r, Err(ModelError::Integration { .. })), "{r:?}");
}

#[test]
fn non_positive_or_non_finite_parameters_are_rejected_by_name() {
    for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = Unicycle::new(v).unwrap_err();
        assert!(
            matches!(e, ModelError::InvalidParameter { name: "umax", .. }),
            "{e}"
        );
        assert!(e.to_string().contains("umax"));
        assert!(matches!(
            CarLike::new(v, 1.0),
            Err(ModelError::InvalidParameter { name: "vmax", .. })
        ));
        assert!(matches!(
            CarLike::new(1.0, v),
            Err(ModelError::InvalidParameter { name: "cmax", .. })
        ));
        assert!(BrockettIntegrator::new(v).is_err());
        assert!(matches!(
            KinematicBicycle::new(v, 1.0, 0.0, 0.5),
            Err(ModelError::InvalidParameter {
                name: "wheelbase",
                ..
            })
        ));
        assert!(CarTerminalSet::new(v).is_err());
        assert!(matches!(
            UnicycleDesign::paper(Unicycle::paper()).with_horizon(v),
            Err(ModelError::InvalidParameter {
                name: "horizon",
                ..
            })
        ));
        assert!(CarDesign::new(CarLike::unit()).with_horizon(v).is_err());
        assert!(
            CarDesign::new(CarLike::unit())
                .with_membership_tolerance(v)
                .is_err()
        );
    }
    assert!(KinematicBicycle::new(1.0, 1.0, -0.5, 0.5).is_err());
    assert!(matches!(
        KinematicBicycle::new(1.0, 1.0, 0.0, 1.6),
        Err(ModelError::InvalidParameter {
            name: "max_steer",
            ..
        })
    ));
    assert!(
        UnicycleDesign::paper(Unicycle::paper())
            .with_smoothing(-0.1)
            .is_err()
    );
    assert!(
        UnicycleDesign::paper(Unicycle::paper())
            .with_smoothing(f64::NAN)
            .is_err()
    );
}

#[test]
fn empty_inverted_or_nan_bounds_are_rejected() {
    assert!(BoxBounds::new(vec![1.0], vec![0.0]).is_err());
    assert!(BoxBounds::new(vec![f64::NAN], vec![0.0]).is_err());
    assert!(BoxBounds::new(vec![0.0, 0.0], vec![1.0]).is_err());
    assert!(BoxBounds::new(vec![f64::INFINITY], vec![f64::INFINITY]).is_err());
    let b = BoxBounds::new(vec![f64::NEG_INFINITY], vec![f64::INFINITY]).unwrap();
    assert!(b.contains(&[1e300]) && !b.contains(&[f64::NAN]));
}

#[test]
fn auxiliary_plans_reject_bad_states() {
    let uni = UnicycleDesign::full_state(Unicycle::paper());
    let car = CarDesign::new(CarLike::unit());
    for x in [
        vec![f64::NAN, 0.0, 0.0],
        vec![0.0, f64::INFINITY, 0.0],
        vec![0.0, 0.0],
    ] {
        assert!(uni.auxiliary_plan(&x).is_err(), "{x:?}");
        assert!(car.auxiliary_plan(&x).is_err(), "{x:?}");
    }
    let plan = [Segment {
        duration: 1.0,
        control: vec![5.0, 0.0],
    }];
    let e = simulate_plan(
        &CarLike::unit(),
        0.0,
        &[0.0; 3],
        &plan,
        &DormandPrinceSettings::default(),
    );
    assert!(
        matches!(
            e,
            Err(ModelError::InvalidParameter {
                name: "plan control",
                ..
            })
        ),
        "{e:?}"
    );
}
