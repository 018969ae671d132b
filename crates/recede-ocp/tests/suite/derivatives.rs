//! The derivative checker passes for all three transcriptions on the
//! paper's OCPs (every terminal branch) and on the extra models, at random
//! points, with no nonzero outside the declared sparsity; and it reports a
//! planted wrong entry.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use recede_models::design::{Design, QuadraticDesign};
use recede_models::{BrockettIntegrator, DoubleIntegrator, Dynamics, KinematicBicycle};
use recede_nlp::{
    CheckOptions, DerivativeReport, EvalError, Nlp, NlpDims, NlpProblemData, check_derivatives,
};
use recede_ocp::{Obstacle, Ocp, OcpNlp, Transcription, paper};

const TRANSCRIPTIONS: [Transcription; 4] = [
    Transcription::SingleShooting,
    Transcription::MultipleShooting,
    Transcription::COLLOCATION,
    Transcription::Collocation { degree: 2 },
];

/// A random point: controls inside their bounds, states near the guess.
fn random_point(nlp: &dyn Nlp, rng: &mut StdRng) -> (Vec<f64>, Vec<f64>) {
    let d = NlpProblemData::read(nlp).unwrap();
    let z =
        d.z0.iter()
            .zip(d.zl.iter().zip(&d.zu))
            .map(|(&g, (&l, &u))| {
                if l.is_finite() && u.is_finite() {
                    rng.random_range(l..=u)
                } else {
                    g + rng.random_range(-0.3..0.3)
                }
            })
            .collect();
    let lambda = (0..d.dims.m).map(|_| rng.random_range(-1.0..1.0)).collect();
    (z, lambda)
}

fn check_all<D: Design>(ocp: &Ocp<D>, x0: &[f64], points: usize) {
    let mut rng = StdRng::seed_from_u64(5);
    for t in TRANSCRIPTIONS {
        for branch in 0..ocp.branch_count() {
            let mut nlp = OcpNlp::new(ocp, t, branch, 0.3, x0).unwrap();
            for _ in 0..points {
                let (z, lambda) = random_point(&nlp, &mut rng);
                let r = check_derivatives(&mut nlp, &z, &lambda, &CheckOptions::default()).unwrap();
                assert!(
                    r.passed(),
                    "{} {}, branch {branch}:\n{r}",
                    ocp.design().describe(),
                    t.name()
                );
            }
        }
    }
}

#[test]
fn paper_unicycle_ocps() {
    check_all(&paper::unicycle(6).unwrap(), &[1.0, -0.5, 0.4], 3);
    check_all(
        &paper::unicycle_printed(6, 0.05).unwrap(),
        &[-1.0, 0.5, 2.0],
        3,
    );
    check_all(&paper::unicycle_quadratic(5).unwrap(), &[0.5, 1.0, -1.0], 2);
}

#[test]
fn paper_car_ocp_on_every_branch() {
    let ocp = paper::car(6).unwrap().with_substeps(2).unwrap();
    check_all(&ocp, &[0.3, -2.5, 2.8], 2);
    // The curvature form: terminal parameters (κ, s) as the last variables.
    let ocp = paper::car_curvature(6).unwrap().with_substeps(2).unwrap();
    check_all(&ocp, &[0.3, -2.5, 2.8], 2);
    check_all(&ocp, &[-0.2, 0.1, 0.05], 2);
}

#[test]
fn extra_models_and_obstacles() {
    let b = BrockettIntegrator::new(1.0).unwrap();
    let d = QuadraticDesign::new(b, vec![1.0; 3], vec![0.1; 2], vec![5.0; 3], 2.0).unwrap();
    check_all(&Ocp::new(d, 5).unwrap(), &[1.0, -1.0, 0.5], 2);

    let bike = KinematicBicycle::new(2.5, 3.0, 1.0, 0.6).unwrap();
    let d = QuadraticDesign::new(bike, vec![1.0; 3], vec![0.1; 2], vec![5.0; 3], 4.0).unwrap();
    let ocp = Ocp::new(d, 5)
        .unwrap()
        .with_obstacle(Obstacle {
            cx: 2.0,
            cy: 0.5,
            radius: 0.7,
        })
        .unwrap()
        .with_obstacle(Obstacle {
            cx: -1.0,
            cy: 1.0,
            radius: 0.3,
        })
        .unwrap();
    check_all(&ocp, &[4.0, 1.0, 0.2], 2);

    let di = DoubleIntegrator::new(2.0).unwrap();
    let d = QuadraticDesign::new(di, vec![1.0, 0.5], vec![0.2], vec![3.0, 3.0], 3.0).unwrap();
    check_all(&Ocp::new(d, 7).unwrap(), &[1.0, 0.0], 2);

    let car = paper::car(4)
        .unwrap()
        .with_obstacle(Obstacle {
            cx: 0.0,
            cy: 1.0,
            radius: 0.5,
        })
        .unwrap();
    check_all(&car, &[1.0, 3.0, 3.0], 1);
}

/// An OCP NLP with one Hessian value off by 1 %.
struct Planted<'a, D>(OcpNlp<'a, D>);

impl<D: Design> Nlp for Planted<'_, D> {
    fn dims(&self) -> NlpDims {
        self.0.dims()
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.0.variable_bounds(l, u)
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.0.constraint_bounds(l, u)
    }
    fn initial_point(&self, z: &mut [f64]) {
        self.0.initial_point(z)
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        self.0.jacobian_structure(r, c)
    }
    fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        self.0.hessian_structure(r, c)
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        self.0.objective(z)
    }
    fn gradient(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.0.gradient(z, g)
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.0.constraints(z, g)
    }
    fn jacobian_values(&mut self, z: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        self.0.jacobian_values(z, v)
    }
    fn hessian_values(
        &mut self,
        z: &[f64],
        s: f64,
        l: &[f64],
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        self.0.hessian_values(z, s, l, v)?;
        v[3] = v[3] * 1.01 + 0.01;
        Ok(())
    }
}

#[test]
fn a_planted_wrong_hessian_entry_is_reported() {
    let ocp = paper::unicycle(4).unwrap();
    let nlp = OcpNlp::new(
        &ocp,
        Transcription::MultipleShooting,
        0,
        0.0,
        &[1.0, 1.0, 0.0],
    )
    .unwrap();
    let mut planted = Planted(nlp);
    let z = planted.0.current_guess().to_vec();
    let lambda = vec![0.5; planted.dims().m];
    let r: DerivativeReport =
        check_derivatives(&mut planted, &z, &lambda, &CheckOptions::default()).unwrap();
    assert!(!r.passed(), "{r}");
    assert!(r.hessian.unwrap().error > 1e-3);
    assert!(
        r.jacobian.unwrap().error < 1e-6,
        "only the Hessian was planted"
    );
}

#[test]
fn nonzero_counts_grow_linearly_with_n_for_sparse_transcriptions() {
    let counts = |t: Transcription, n: usize| {
        let ocp = paper::car(n).unwrap();
        let nlp = OcpNlp::new(&ocp, t, 1, 0.0, &[0.0, 2.0, 3.0]).unwrap();
        let d = nlp.dims();
        (d.n, d.m, d.nnz_jacobian, d.nnz_hessian)
    };
    for t in [Transcription::MultipleShooting, Transcription::COLLOCATION] {
        let ns = [5, 10, 20, 40, 80];
        let c: Vec<_> = ns.iter().map(|&n| counts(t, n)).collect();
        // Equal increments per added interval: exactly affine in N.
        let per = |i: usize| {
            let dn = (ns[i + 1] - ns[i]) as f64;
            let (a, b) = (c[i], c[i + 1]);
            (
                (b.0 - a.0) as f64 / dn,
                (b.1 - a.1) as f64 / dn,
                (b.2 - a.2) as f64 / dn,
                (b.3 - a.3) as f64 / dn,
            )
        };
        for i in 1..ns.len() - 1 {
            assert_eq!(per(i), per(0), "{}: {c:?}", t.name());
        }
        let (_, _, jac, hess) = per(0);
        assert!(jac > 0.0 && hess > 0.0);
    }
    // Single shooting is dense: its Hessian grows quadratically.
    let (_, _, _, h10) = counts(Transcription::SingleShooting, 10);
    let (_, _, _, h20) = counts(Transcription::SingleShooting, 20);
    assert_eq!((h10, h20), (20 * 21 / 2, 40 * 41 / 2));
    let m = recede_models::CarLike::unit();
    assert_eq!(m.nu(), 2);
}

/// Everything one NLP object returns: f, g, ∇f and the Jacobian at `z`.
fn evaluations(nlp: &mut dyn Nlp, z: &[f64]) -> (f64, Vec<f64>, Vec<f64>, Vec<f64>) {
    let dims = nlp.dims();
    let (mut g, mut grad, mut jac) = (
        vec![0.0; dims.m],
        vec![0.0; dims.n],
        vec![0.0; dims.nnz_jacobian],
    );
    let f = nlp.objective(z).unwrap();
    nlp.constraints(z, &mut g).unwrap();
    nlp.gradient(z, &mut grad).unwrap();
    nlp.jacobian_values(z, &mut jac).unwrap();
    (f, g, grad, jac)
}

/// One NLP evaluated in every order, at points it has seen and points it
/// has not, and after a new measured state, answers as a fresh NLP at
/// each point does: what it keeps of the last point never goes stale.
#[test]
fn evaluations_at_a_point_do_not_depend_on_what_came_before() {
    let ocp = paper::unicycle(10).unwrap();
    let mut rng = StdRng::seed_from_u64(7);
    for t in TRANSCRIPTIONS {
        let x0 = [1.0, 1.0, 0.0];
        let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &x0).unwrap();
        let (z1, _) = random_point(&nlp, &mut rng);
        let (z2, _) = random_point(&nlp, &mut rng);
        let fresh_at = |t0: f64, x0: &[f64], z: &[f64]| {
            let mut nlp = OcpNlp::new(&ocp, t, 0, t0, x0).unwrap();
            evaluations(&mut nlp, z)
        };
        let fresh = |x0: &[f64], z: &[f64]| fresh_at(0.0, x0, z);
        let (e1, e2) = (fresh(&x0, &z1), fresh(&x0, &z2));
        // Values first, then derivatives; derivatives first, then values.
        assert_eq!(evaluations(&mut nlp, &z1), e1, "{t:?}");
        assert_eq!(evaluations(&mut nlp, &z2), e2, "{t:?}");
        let dims = nlp.dims();
        let mut jac = vec![0.0; dims.nnz_jacobian];
        nlp.jacobian_values(&z1, &mut jac).unwrap();
        assert_eq!(nlp.objective(&z1).unwrap(), e1.0, "{t:?}");
        assert_eq!(nlp.objective(&z2).unwrap(), e2.0, "{t:?}");
        assert_eq!(evaluations(&mut nlp, &z1), e1, "{t:?}");
        // A new measured state at the same point.
        let x0b = [0.5, -0.2, 1.0];
        nlp.set_initial_state(0.0, &x0b).unwrap();
        let moved = fresh(&x0b, &z1);
        assert_eq!(evaluations(&mut nlp, &z1), moved, "{t:?}");
        assert_ne!(moved, e1, "{t:?}: the state must matter to the test");
        // Another state, derivatives asked first (a real-time feedback's
        // order), then values.
        let x0c = [-0.3, 0.6, -2.0];
        nlp.set_initial_state(0.0, &x0c).unwrap();
        let again = fresh(&x0c, &z1);
        let mut grad = vec![0.0; dims.n];
        nlp.gradient(&z1, &mut grad).unwrap();
        nlp.jacobian_values(&z1, &mut jac).unwrap();
        assert_eq!((&grad, &jac), (&again.2, &again.3), "{t:?}");
        assert_eq!(evaluations(&mut nlp, &z1), again, "{t:?}");
        // A new state while only values are held, then another point.
        nlp.set_initial_state(0.0, &x0b).unwrap();
        assert_eq!(nlp.objective(&z1).unwrap(), moved.0, "{t:?}");
        nlp.set_initial_state(0.0, &x0c).unwrap();
        assert_eq!(nlp.objective(&z1).unwrap(), again.0, "{t:?}");
        assert_eq!(evaluations(&mut nlp, &z2), fresh(&x0c, &z2), "{t:?}");
        // The same state at another time.
        nlp.set_initial_state(0.4, &x0c).unwrap();
        assert_eq!(
            evaluations(&mut nlp, &z2),
            fresh_at(0.4, &x0c, &z2),
            "{t:?}"
        );
    }
}
