//! Exact derivatives (forward-mode AD) of every model, of the RK4 step map,
//! of the design costs and of the terminal-set constraints agree with
//! central finite differences at random points.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use proptest::prelude::*;
use recede_models::ad::{AdFunction, AdWorkspace, DynamicsFn, Rk4StepFn};
use recede_models::design::{
    CarBranch, CarDesign, CarTerminalForm, Design, TerminalSet, UnicycleDesign,
};
use recede_models::{BrockettIntegrator, CarLike, Dynamics, KinematicBicycle, Scalar, Unicycle};

/// Checks the Jacobian of `f` against central differences of its values,
/// and the weighted Hessian against central differences of the (already
/// checked) AD gradient of `w · F`.
fn assert_derivatives<F: AdFunction>(f: &F, z: &[f64], w: &[f64]) {
    let (n, m) = (f.n_in(), f.n_out());
    let mut ws = AdWorkspace::for_function(f);
    let mut val = vec![0.0; m];
    let mut jac = vec![0.0; m * n];
    ws.jacobian(f, z, &mut val, &mut jac);
    let (mut vp, mut vm) = (vec![0.0; m], vec![0.0; m]);
    let mut zp = z.to_vec();
    for j in 0..n {
        let h = 1e-6 * z[j].abs().max(1.0);
        zp[j] = z[j] + h;
        ws.value(f, &zp, &mut vp);
        zp[j] = z[j] - h;
        ws.value(f, &zp, &mut vm);
        zp[j] = z[j];
        for i in 0..m {
            let fd = (vp[i] - vm[i]) / (2.0 * h);
            let ad = jac[i * n + j];
            assert!(
                (fd - ad).abs() <= 1e-6 * (1.0 + ad.abs()),
                "dF{i}/dz{j}: AD {ad} vs FD {fd} at {z:?}"
            );
        }
    }
    let mut hess = vec![0.0; n * (n + 1) / 2];
    ws.weighted_hessian(f, z, w, &mut hess);
    let weighted_grad = |ws: &mut AdWorkspace, z: &[f64]| -> Vec<f64> {
        let mut val = vec![0.0; m];
        let mut jac = vec![0.0; m * n];
        ws.jacobian(f, z, &mut val, &mut jac);
        (0..n)
            .map(|j| (0..m).map(|i| w[i] * jac[i * n + j]).sum())
            .collect()
    };
    for j in 0..n {
        let h = 1e-6 * z[j].abs().max(1.0);
        zp[j] = z[j] + h;
        let gp = weighted_grad(&mut ws, &zp);
        zp[j] = z[j] - h;
        let gm = weighted_grad(&mut ws, &zp);
        zp[j] = z[j];
        for i in j..n {
            let fd = (gp[i] - gm[i]) / (2.0 * h);
            let ad = hess[i * (i + 1) / 2 + j];
            assert!(
                (fd - ad).abs() <= 1e-5 * (1.0 + ad.abs()),
                "H[{i},{j}]: AD {ad} vs FD {fd} at {z:?}"
            );
        }
    }
    assert_sweeps_agree(&mut ws, f, z, w, &jac, &hess);
}

/// The scalar sweeps (one direction, or one pair of directions, at a
/// time) give the vector sweeps' Jacobian and Hessian to round-off.
fn assert_sweeps_agree<F: AdFunction>(
    ws: &mut AdWorkspace,
    f: &F,
    z: &[f64],
    w: &[f64],
    jac: &[f64],
    hess: &[f64],
) {
    let (n, m) = (f.n_in(), f.n_out());
    let mut val = vec![0.0; m];
    let mut jac_s = vec![0.0; m * n];
    ws.jacobian_by_sweeps(f, z, &mut val, &mut jac_s);
    let mut hess_s = vec![0.0; n * (n + 1) / 2];
    ws.weighted_hessian_by_sweeps(f, z, w, &mut hess_s);
    for (what, a, b) in [
        ("Jacobian", jac, &jac_s[..]),
        ("Hessian", hess, &hess_s[..]),
    ] {
        for (k, (p, q)) in a.iter().zip(b).enumerate() {
            assert!(
                (p - q).abs() <= 1e-12 * (1.0 + q.abs()),
                "{what}[{k}]: vector sweep {p} vs scalar sweeps {q} at {z:?}"
            );
        }
    }
}

/// `z ↦ (Σ_i sin(z_i) z_{i+1}, Π_i (1 + z_i²/10), atan(z_0 z_{n-1}))` on
/// `n` inputs, cyclically: every input couples to its neighbours and the
/// product to all, so every block of the Hessian is non-zero.
struct Wide(usize);

impl AdFunction for Wide {
    fn n_in(&self) -> usize {
        self.0
    }
    fn n_out(&self) -> usize {
        3
    }
    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], _scratch: &mut [S]) {
        let n = self.0;
        let mut sum = S::cst(0.0);
        let mut product = S::cst(1.0);
        for i in 0..n {
            sum += z[i].sin() * z[(i + 1) % n];
            product *= S::cst(1.0) + z[i] * z[i] * 0.1;
        }
        out[0] = sum;
        out[1] = product;
        out[2] = (z[0] * z[n - 1]).atan();
    }
}

/// Wider than the vector sweeps: one block and a remainder, whole blocks,
/// three blocks and a remainder of one.
#[test]
fn a_function_wider_than_the_vector_sweeps_has_exact_derivatives() {
    use recede_models::ad::{BLOCK_INPUTS, MAX_VECTOR_INPUTS};
    for n in [
        MAX_VECTOR_INPUTS + 2,
        2 * BLOCK_INPUTS,
        3 * BLOCK_INPUTS + 1,
    ] {
        assert!(n > MAX_VECTOR_INPUTS);
        let z: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 1.2).collect();
        assert_derivatives(&Wide(n), &z, &[0.7, -1.3, 0.4]);
    }
}

/// A point `(x, u)` with `x` in `[-3, 3]^nx` and `u` inside the input box.
fn point<D: Dynamics>(model: &D, xs: &[f64], us: &[f64]) -> Vec<f64> {
    let b = model.input_bounds();
    let mut z: Vec<f64> = xs[..model.nx()].to_vec();
    z.extend(
        us[..model.nu()]
            .iter()
            .enumerate()
            .map(|(i, &s)| b.lower()[i] + s * (b.upper()[i] - b.lower()[i])),
    );
    z
}

fn check_model<D: Dynamics>(model: &D, xs: &[f64], us: &[f64], w: &[f64]) {
    let z = point(model, xs, us);
    assert_derivatives(&DynamicsFn { model, t: 0.3 }, &z, &w[..model.nx()]);
    let step = Rk4StepFn {
        model,
        t: 0.3,
        h: 0.05,
        substeps: 4,
    };
    assert_derivatives(&step, &z, &w[..model.nx()]);
}

struct RunningCostFn<'a, D>(&'a D);
impl<D: Design> AdFunction for RunningCostFn<'_, D> {
    fn n_in(&self) -> usize {
        self.0.model().nx() + self.0.model().nu()
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], _: &mut [S]) {
        let nx = self.0.model().nx();
        out[0] = self.0.running_cost(S::cst(0.0), &z[..nx], &z[nx..]);
    }
}

/// `(x, p) ↦ (W, eq, ineq)` of one branch, `p` its terminal parameters.
struct TerminalFn<'a, D>(&'a D, usize);
impl<D: Design> AdFunction for TerminalFn<'_, D> {
    fn n_in(&self) -> usize {
        self.0.model().nx() + self.0.terminal_set().branches()[self.1].n_param
    }
    fn n_out(&self) -> usize {
        let b = self.0.terminal_set().branches()[self.1];
        1 + b.n_eq + b.n_ineq
    }
    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], _: &mut [S]) {
        let b = self.0.terminal_set().branches()[self.1];
        let (x, p) = z.split_at(self.0.model().nx());
        out[0] = self.0.terminal_cost(self.1, S::cst(0.0), x, p);
        let (eq, ineq) = out[1..].split_at_mut(b.n_eq);
        self.0
            .terminal_set()
            .branch_constraints(self.1, x, p, eq, ineq);
    }
}

fn state() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-3.0..3.0f64, 3)
}
fn unit2() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.0..1.0f64, 2)
}
fn weights() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-2.0..2.0f64, 8)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn unicycle_derivatives(x in state(), u in unit2(), w in weights()) {
        check_model(&Unicycle::new(1.5).unwrap(), &x, &u, &w);
    }

    #[test]
    fn car_derivatives(x in state(), u in unit2(), w in weights()) {
        check_model(&CarLike::new(2.0, 0.5).unwrap(), &x, &u, &w);
    }

    #[test]
    fn brockett_derivatives(x in state(), u in unit2(), w in weights()) {
        check_model(&BrockettIntegrator::new(1.0).unwrap(), &x, &u, &w);
    }

    #[test]
    fn bicycle_derivatives(x in state(), u in unit2(), w in weights()) {
        check_model(&KinematicBicycle::new(2.5, 3.0, 1.0, 0.6).unwrap(), &x, &u, &w);
    }

    #[test]
    fn unicycle_design_derivatives(x in state(), u in unit2(), w in weights()) {
        let m = Unicycle::paper();
        let z = point(&m, &x, &u);
        for d in [
            UnicycleDesign::paper(m.clone()).with_smoothing(0.1).unwrap(),
            UnicycleDesign::full_state(m.clone()),
        ] {
            assert_derivatives(&RunningCostFn(&d), &z, &w[..1]);
            assert_derivatives(&TerminalFn(&d, 0), &x, &w[..3]);
        }
    }

    #[test]
    fn car_design_derivatives(x in state(), w in weights()) {
        let d = CarDesign::new(CarLike::unit());
        // Each branch's W is smooth where its formula applies: S2 below (or,
        // mirrored, above) the x axis, S3 beyond |y| = 2 Rmin.
        let mut x = x;
        x[1] = x[1].abs().max(0.1);
        for b in CarBranch::ALL {
            let mut xb = x.clone();
            if matches!(b, CarBranch::S2Lower | CarBranch::S3Lower) {
                xb[1] = -xb[1];
            }
            if matches!(b, CarBranch::S1) {
                xb[0] = -xb[0].abs() - 0.1;
            }
            assert_derivatives(&TerminalFn(&d, b.index()), &xb, &w[..6]);
        }
    }

    #[test]
    fn car_curvature_branch_derivatives(
        x in state(),
        u in -3.1..3.1f64,
        s in 0.0..3.0f64,
        tiny in any::<bool>(),
        w in weights(),
    ) {
        // Through u = 0 (S1) and across the Taylor switches at |u| = 0.1 and
        // |u / 2| = 0.1.
        let d = CarDesign::new(CarLike::unit()).with_terminal_form(CarTerminalForm::Curvature);
        let u = if tiny { u * 0.1 } else { u };
        let mut z = x.clone();
        z.extend([u, s]);
        assert_derivatives(&TerminalFn(&d, 0), &z, &w[..7]);
    }
}
