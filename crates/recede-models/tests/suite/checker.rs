//! The Theorem 1 checker accepts the car's design and the full-state
//! unicycle design, and refutes the designs that are wrong.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_models::check::{CheckReport, CheckSettings, Condition, check_design};
use recede_models::design::{CarDesign, Design, Segment, UnicycleDesign};
use recede_models::scalar::wrap;
use recede_models::{CarLike, ModelError, Scalar, Unicycle};

fn settings() -> CheckSettings {
    CheckSettings {
        samples: 1500,
        ..CheckSettings::default()
    }
}

fn margin(r: &CheckReport, c: Condition) -> f64 {
    r.get(c).unwrap().worst_margin
}

#[test]
fn car_design_satisfies_every_checked_condition() {
    for car in [CarLike::unit(), CarLike::new(2.0, 0.5).unwrap()] {
        let r = check_design(&CarDesign::new(car), &settings()).unwrap();
        assert!(r.all_passed(), "{r}");
        for c in &r.conditions {
            assert!(c.points >= 1500, "{}", c.condition);
        }
    }
}

#[test]
fn full_state_unicycle_design_satisfies_every_checked_condition() {
    let r = check_design(&UnicycleDesign::full_state(Unicycle::paper()), &settings()).unwrap();
    assert!(r.all_passed(), "{r}");
    // SC5a holds with equality: W is the auxiliary cost-to-go.
    assert!(margin(&r, Condition::Sc5a).abs() < 1e-9, "{r}");
}

#[test]
fn printed_unicycle_l_fails_sc2_near_the_origin_with_a_heading_error() {
    let r = check_design(&UnicycleDesign::paper(Unicycle::paper()), &settings()).unwrap();
    let sc2 = r.get(Condition::Sc2).unwrap();
    assert!(!sc2.passed(), "{r}");
    let x = &sc2.worst_state;
    // The counterexample: close to the origin in the plane, far from θ = 0.
    assert!(x[0].hypot(x[1]) < 0.05 && wrap(x[2]).abs() > 0.5, "{x:?}");
    assert!(sc2.worst_margin < -0.01);
    // Its W jumps at (0, 0, θ ≠ 0): not C¹ (SC3); SC5a itself holds.
    assert!(!r.get(Condition::Sc3).unwrap().passed(), "{r}");
    assert!(r.get(Condition::Sc5a).unwrap().passed(), "{r}");
    // Smoothing does not repair SC2.
    let smooth = UnicycleDesign::paper(Unicycle::paper())
        .with_smoothing(0.01)
        .unwrap();
    let rs = check_design(&smooth, &settings()).unwrap();
    assert!(!rs.get(Condition::Sc2).unwrap().passed(), "{rs}");
    assert!(rs.design.contains("eps = 0.01"));
}

#[test]
fn quadratic_unicycle_design_fails_sc5a() {
    let r = check_design(&UnicycleDesign::quadratic(Unicycle::paper()), &settings()).unwrap();
    assert!(r.get(Condition::Sc2).unwrap().passed());
    assert!(!r.get(Condition::Sc5a).unwrap().passed(), "{r}");
}

/// A design whose terminal cost is scaled by `factor`.
struct ScaledW<D> {
    inner: D,
    factor: f64,
}

impl<D: Design> Design for ScaledW<D> {
    type Model = D::Model;
    type Set = D::Set;
    fn describe(&self) -> String {
        format!("{} with W × {}", self.inner.describe(), self.factor)
    }
    fn model(&self) -> &D::Model {
        self.inner.model()
    }
    fn horizon(&self) -> f64 {
        self.inner.horizon()
    }
    fn terminal_set(&self) -> &D::Set {
        self.inner.terminal_set()
    }
    fn running_cost<S: Scalar>(&self, t: S, x: &[S], u: &[S]) -> S {
        self.inner.running_cost(t, x, u)
    }
    fn terminal_cost<S: Scalar>(&self, b: usize, t: S, x: &[S], p: &[S]) -> S {
        self.inner.terminal_cost(b, t, x, p) * self.factor
    }
    fn auxiliary_plan(&self, x: &[f64]) -> Result<Vec<Segment>, ModelError> {
        self.inner.auxiliary_plan(x)
    }
}

#[test]
fn deliberately_wrong_w_gets_a_negative_sc5a_margin() {
    let car = CarDesign::new(CarLike::unit());
    let half = check_design(
        &ScaledW {
            inner: car.clone(),
            factor: 0.5,
        },
        &settings(),
    )
    .unwrap();
    assert!(margin(&half, Condition::Sc5a) < -0.1, "{half}");
    // Twice the cost-to-go decreases faster than L: SC5a holds.
    let double = check_design(
        &ScaledW {
            inner: car,
            factor: 2.0,
        },
        &settings(),
    )
    .unwrap();
    assert!(double.get(Condition::Sc5a).unwrap().passed(), "{double}");
    let uni = UnicycleDesign::full_state(Unicycle::paper());
    let r = check_design(
        &ScaledW {
            inner: uni,
            factor: 0.9,
        },
        &settings(),
    )
    .unwrap();
    assert!(margin(&r, Condition::Sc5a) < -0.01, "{r}");
}

#[test]
fn reports_are_reproducible_and_invalid_settings_rejected() {
    let d = CarDesign::new(CarLike::unit());
    let s = CheckSettings {
        samples: 200,
        ..CheckSettings::default()
    };
    assert_eq!(check_design(&d, &s).unwrap(), check_design(&d, &s).unwrap());
    for bad in [
        CheckSettings {
            samples: 0,
            ..s.clone()
        },
        CheckSettings {
            radius: -1.0,
            ..s.clone()
        },
        CheckSettings {
            delta: f64::NAN,
            ..s.clone()
        },
        CheckSettings {
            tolerance: 0.0,
            ..s.clone()
        },
    ] {
        assert!(matches!(
            check_design(&d, &bad),
            Err(ModelError::InvalidParameter { .. })
        ));
    }
}

#[test]
fn designs_with_terminal_parameters_are_refused_with_the_alternative_named() {
    use recede_models::design::CarTerminalForm;
    let d = CarDesign::new(CarLike::unit()).with_terminal_form(CarTerminalForm::Curvature);
    let err = check_design(&d, &CheckSettings::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("terminal parameters") && msg.contains("Branches"),
        "{msg}"
    );
}
