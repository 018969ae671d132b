//! The closed-form terminal costs equal the cost-to-go of the auxiliary
//! strategy, computed by numerical quadrature of L along the simulated
//! auxiliary trajectory (Dormand–Prince, tolerance 1e-12), to 1e-6 relative.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::PI;

use rand::Rng;
use rand::SeedableRng;
use rand::rngs::StdRng;
use recede_models::design::{
    CarBranch, CarDesign, CarTerminalForm, Design, TerminalSet, UnicycleDesign, plan_cost,
};
use recede_models::integrate::DormandPrinceSettings;
use recede_models::{CarLike, ModelError, Unicycle};

fn tight() -> DormandPrinceSettings {
    DormandPrinceSettings {
        rtol: 1e-12,
        atol: 1e-12,
        ..DormandPrinceSettings::default()
    }
}

/// Asserts W(x) = ∫ L along the auxiliary plan from x, and that the plan
/// ends at the origin. Returns W.
fn assert_w_is_cost_to_go<D: Design>(d: &D, x: &[f64]) -> f64 {
    let plan = d.auxiliary_plan(x).unwrap();
    let (xf, cost) = plan_cost(d, 0.0, x, &plan, &tight()).unwrap();
    let w = d.terminal_cost_at(0.0, x);
    assert!(
        (w - cost).abs() <= 1e-6 * cost.abs().max(1e-3),
        "{}: W = {w}, quadrature = {cost} at {x:?}",
        d.describe()
    );
    let end = xf[0].hypot(xf[1]).hypot(recede_models::scalar::wrap(xf[2]));
    assert!(end < 1e-6, "plan from {x:?} ends at {xf:?}");
    w
}

#[test]
fn car_w_matches_quadrature_on_every_branch() {
    for car in [CarLike::unit(), CarLike::new(2.0, 0.5).unwrap()] {
        let d = CarDesign::new(car.clone());
        let r = car.r_min();
        let set = d.terminal_set();
        // Hand-picked points of each branch, including the extremes.
        let mut points = vec![
            (CarBranch::S1, vec![-2.5 * r, 0.0, 0.0]),
            (CarBranch::S3Upper, vec![1.7, 2.0 * r, PI]),
            (CarBranch::S3Upper, vec![3.0, 3.5 * r, PI]),
            (CarBranch::S3Lower, vec![0.4, -2.2 * r, PI]),
            (CarBranch::S3Lower, vec![0.0, -2.0 * r, PI]),
        ];
        for (rr, b) in [(r, 0.3f64), (r, PI), (1.7 * r, 2.0), (3.0 * r, 1e-3)] {
            points.push((
                CarBranch::S2Lower,
                vec![-rr * b.sin(), rr * (b.cos() - 1.0), b],
            ));
            points.push((
                CarBranch::S2Upper,
                vec![-rr * b.sin(), -rr * (b.cos() - 1.0), -b],
            ));
        }
        for (branch, x) in &points {
            assert!(
                set.branch_distance(branch.index(), x) < 1e-9,
                "{x:?} not on {branch:?}"
            );
            assert_w_is_cost_to_go(&d, x);
        }
        // And random points of S.
        let mut rng = StdRng::seed_from_u64(7);
        for _ in 0..200 {
            let x = set.sample(&mut rng, 6.0 * r);
            assert_w_is_cost_to_go(&d, &x);
        }
    }
}

/// The curvature form describes the same set with the same W: on samples
/// of S its branch holds with the parameters of the nearest arc, and W
/// agrees; the image of random parameters lies in S with the same W; off
/// S the distances agree.
#[test]
fn car_curvature_form_is_the_same_set_and_cost() {
    for car in [CarLike::unit(), CarLike::new(2.0, 0.5).unwrap()] {
        let paper = CarDesign::new(car.clone());
        let curv = CarDesign::new(car.clone()).with_terminal_form(CarTerminalForm::Curvature);
        let (sp, sc) = (paper.terminal_set(), curv.terminal_set());
        let r = car.r_min();
        let mut rng = StdRng::seed_from_u64(11);
        let mut arcs_seen = 0;
        for _ in 0..400 {
            let x = sp.sample(&mut rng, 6.0 * r);
            let (b, _) = sp.nearest_branch(&x);
            let b = CarBranch::from_index(b).unwrap();
            let bc = sc.branch_of(b);
            let mut p = vec![0.0; sc.branches()[bc].n_param];
            if bc == 0 {
                arcs_seen += 1;
                sc.parameters_at(bc, &x, &mut p);
            }
            assert!(sc.constraint_violation(bc, &x) < 1e-9, "{x:?} on {b:?}");
            let (wp, wc) = (
                paper.terminal_cost_at(0.0, &x),
                curv.terminal_cost(bc, 0.0, &x, &p),
            );
            assert!((wp - wc).abs() <= 1e-9 * wp.max(1.0), "{x:?}: {wp} vs {wc}");
            assert_eq!(curv.terminal_cost_at(0.0, &x), wc);
        }
        assert!(arcs_seen > 100, "{arcs_seen}");
        // From parameters: x = Γ(u = κ s, s) lies in S, W equal.
        for _ in 0..300 {
            let kappa = (2.0 * rng.random::<f64>() - 1.0) / r;
            let s_max = if kappa == 0.0 { 6.0 } else { PI / kappa.abs() };
            let s = s_max * rng.random::<f64>();
            let u = kappa * s;
            let x = if kappa == 0.0 {
                vec![-s, 0.0, 0.0]
            } else {
                vec![-u.sin() / kappa, (1.0 - u.cos()) / kappa, -u]
            };
            assert!(sp.distance(&x) < 1e-7, "Γ({kappa}, {s}) = {x:?}");
            let mut eq = [0.0; 3];
            let mut ineq = [0.0; 3];
            sc.branch_constraints(0, &x, &[u, s], &mut eq, &mut ineq);
            assert!(eq.iter().all(|e| e.abs() < 1e-12), "{eq:?}");
            assert!(ineq.iter().all(|&v| v <= 1e-12), "{ineq:?}");
            let wp = paper.terminal_cost_at(0.0, &x);
            let wc = curv.terminal_cost(0, 0.0, &x, &[u, s]);
            assert!((wp - wc).abs() <= 1e-6 * wp.max(1.0), "{x:?}: {wp} vs {wc}");
        }
        // Off S: the same distance.
        for _ in 0..100 {
            let x: Vec<f64> = (0..3).map(|_| 4.0 * rng.random::<f64>() - 2.0).collect();
            assert!((sp.distance(&x) - sc.distance(&x)).abs() < 1e-12);
        }
    }
}

#[test]
fn car_case_on_the_minimum_radius_semicircle() {
    // (0, 2 Rmin, π): the arc at full curvature, where an RK4 arc drifts.
    let d = CarDesign::new(CarLike::unit());
    let x = [0.0, 2.0, PI];
    let plan = d.auxiliary_plan(&x).unwrap();
    assert_eq!(plan.len(), 1);
    assert_eq!(plan[0].control, vec![1.0, 1.0]); // full speed, turn left at cmax
    let mut rest = [9.0; 2];
    d.rest_control(&plan[0].control, &mut rest);
    assert_eq!(rest, [0.0, 1.0]); // then rest, curvature kept
    let w = assert_w_is_cost_to_go(&d, &x);
    // r = 1, β = π: W = (6π + π³) / 3.
    assert!((w - (6.0 * PI + PI.powi(3)) / 3.0).abs() < 1e-12);
}

#[test]
fn car_states_outside_s_have_no_auxiliary_plan() {
    let d = CarDesign::new(CarLike::unit());
    // Too close to the origin for a semicircle of radius >= Rmin.
    for x in [[0.0, 0.5, PI], [1.0, 1.0, 0.0], [-1.0, 0.0, 0.5]] {
        assert!(
            matches!(d.auxiliary_plan(&x), Err(ModelError::OutOfDomain { .. })),
            "{x:?}"
        );
    }
}

/// The paper's formula (2), printed for S2.
fn paper_formula_2(v: f64, x: f64, y: f64, th: f64) -> f64 {
    let r = (x * x + y * y) / (2.0 * y.abs());
    r / (3.0 * v)
        * (6.0 * r * r * th + th.powi(3) - 6.0 * r * x
            + 3.0 * th * x * x
            + 3.0 * th * y * y
            + 6.0 * r * (x - th * y) * th.cos()
            + 6.0 * r * (-r + th * x + y) * th.sin())
}

#[test]
fn paper_formula_2_holds_on_the_lower_semicircles_only() {
    let d = CarDesign::new(CarLike::unit());
    for (r, b) in [(1.0, 0.4f64), (2.0, 2.5), (1.3, PI)] {
        let lower = [-r * b.sin(), r * (b.cos() - 1.0), b];
        let w = d.terminal_cost(CarBranch::S2Lower.index(), 0.0, &lower, &[]);
        assert!((paper_formula_2(1.0, lower[0], lower[1], lower[2]) - w).abs() < 1e-9 * w);
        // On the mirrored upper point (θ = −β < 0) the printed formula is wrong.
        let upper = [lower[0], -lower[1], -b];
        let wu = d.terminal_cost(CarBranch::S2Upper.index(), 0.0, &upper, &[]);
        assert!((wu - w).abs() < 1e-12 * w, "symmetry");
        assert!((paper_formula_2(1.0, upper[0], upper[1], upper[2]) - wu).abs() > 1e-3 * wu);
    }
}

#[test]
fn paper_s3_formula_is_wrong_as_printed() {
    let d = CarDesign::new(CarLike::unit());
    let (x0, y0) = (1.5, 2.5);
    let r = y0 / 2.0;
    let printed = r / 3.0 * (x0 * x0 + 3.0 * PI * PI * x0 + r * PI.powi(3) + 30.0 * PI * r * r);
    let w = assert_w_is_cost_to_go(&d, &[x0, y0, PI]);
    assert!(
        (printed - w).abs() > 0.1 * w,
        "printed {printed} vs cost-to-go {w}"
    );
}

#[test]
fn paper_s2_trajectory_needs_y0_where_x0_is_printed() {
    // y(t) = y0 − r cos θ0 + r cos(θ0 − v t / r) on the lower family.
    let car = CarLike::unit();
    let d = CarDesign::new(car.clone());
    let (r, b) = (1.5, 2.0f64);
    let x0 = [-r * b.sin(), r * (b.cos() - 1.0), b];
    let t = 0.7;
    let plan = recede_models::design::truncate_plan(&d.auxiliary_plan(&x0).unwrap(), t);
    let xt = recede_models::design::simulate_plan(&car, 0.0, &x0, &plan, &tight()).unwrap();
    let corrected = x0[1] - r * b.cos() + r * (b - t / r).cos();
    let printed = x0[0] - r * b.cos() + r * (b - t / r).cos();
    assert!((xt[1] - corrected).abs() < 1e-9);
    assert!((xt[1] - printed).abs() > 0.1);
    assert!((xt[0] - (x0[0] + r * b.sin() - r * (b - t / r).sin())).abs() < 1e-9);
}

#[test]
fn unicycle_full_state_w_matches_quadrature_on_s() {
    for umax in [1.0, 0.7] {
        let d = UnicycleDesign::full_state(Unicycle::new(umax).unwrap());
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..200 {
            let x = d.terminal_set().sample(&mut rng, 4.0);
            assert_w_is_cost_to_go(&d, &x);
        }
        // From the origin with a heading error only: rotate to θ = 0.
        assert_w_is_cost_to_go(&d, &[0.0, 0.0, -2.5]);
    }
}

/// The reachability test rules out only branches whose planar shadow is
/// farther than `vmax · T`: never one that contains the state.
#[test]
fn car_branch_reachability_is_a_necessary_condition() {
    for form in [CarTerminalForm::Branches, CarTerminalForm::Curvature] {
        let d = CarDesign::new(CarLike::unit()).with_terminal_form(form);
        let set = d.terminal_set();
        let t = d.horizon();
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..300 {
            let x = set.sample(&mut rng, 8.0);
            let (b, _) = set.nearest_branch(&x);
            assert!(d.branch_reachable(b, &x, 1e-9), "{form:?} {x:?} on {b}");
        }
        // Far to the north-east: only S3 upper is within 2π.
        let x = [10.0, 10.0, 0.0];
        let reachable: Vec<usize> = (0..set.branches().len())
            .filter(|&b| d.branch_reachable(b, &x, t))
            .collect();
        assert_eq!(
            reachable,
            vec![set.branch_of(CarBranch::S3Upper)],
            "{form:?}"
        );
        // Far west on the axis: S1 (the arcs) and no S3.
        let x = [-20.0, 0.0, 0.0];
        assert!(d.branch_reachable(set.branch_of(CarBranch::S1), &x, t));
        assert!(!d.branch_reachable(set.branch_of(CarBranch::S3Upper), &x, t));
        assert!(!d.branch_reachable(set.branch_of(CarBranch::S3Lower), &x, t));
    }
}
