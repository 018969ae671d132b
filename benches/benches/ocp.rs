//! One stage's derivatives (the RK4 step map of the unicycle and of the
//! car: Jacobian and weighted Hessian, by vector duals and by scalar
//! sweeps), derivative evaluation per transcription and its growth with N,
//! single shooting's first derivatives (the work of one first-order
//! iteration) and their growth with N, one
//! unicycle OCP solve with Ipopt (multiple shooting, N = 10 to 200, cold
//! and warm started), the backends side by side on the unicycle from
//! (1, 1, 0), N = 20 (the augmented-Lagrangian one by shooting only: on
//! collocation one solve takes seconds, see `--bin backends`), and one
//! closed-loop step per backend and its growth with N.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use recede::mpc::{Mpc, MpcSettings};
use recede_argmin::AugLagSolver;
use recede_benches::EvalBuffers;
use recede_clarabel::SqpSolver;
use recede_ipopt::IpoptSolver;
use recede_models::ad::{AdWorkspace, Rk4StepFn};
use recede_models::{CarLike, Unicycle};
use recede_nlp::{Solver, WarmStart};
use recede_ocp::{OcpNlp, Transcription, paper};

const X0: [f64; 3] = [1.0, 1.0, 0.0];

/// One derivative evaluation of a stage into `(values, derivatives)`.
type StageEval<'a> = &'a dyn Fn(&mut AdWorkspace, &mut [f64], &mut [f64]);

/// The Jacobian and the weighted Hessian of one multiple-shooting stage
/// (`x ↦` RK4 over `T/N` with 2 substeps, `z = (x, u)`), by one sweep of
/// vector duals and by the scalar sweeps.
fn stage_derivatives(c: &mut Criterion) {
    let mut group = c.benchmark_group("derivatives/stage");
    let (unicycle, car) = (Unicycle::paper(), CarLike::unit());
    let z = [0.4, -0.3, 0.7, 0.5, -0.2];
    let w = [0.3, -1.1, 0.8];
    let mut run = |name: &str, f: StageEval<'_>| {
        let mut ws = AdWorkspace::default();
        let (mut out, mut buf) = ([0.0; 3], [0.0; 15]);
        group.bench_function(name, |b| {
            b.iter(|| f(&mut ws, black_box(&mut out), black_box(&mut buf)));
        });
    };
    macro_rules! stage {
        ($model:expr, $label:literal) => {{
            let step = Rk4StepFn {
                model: &$model,
                t: 0.0,
                h: 0.04,
                substeps: 2,
            };
            run(concat!($label, "/jacobian"), &|ws, out, jac| {
                ws.jacobian(&step, &z, out, jac)
            });
            run(concat!($label, "/jacobian-by-sweeps"), &|ws, out, jac| {
                ws.jacobian_by_sweeps(&step, &z, out, jac)
            });
            run(concat!($label, "/hessian"), &|ws, _, h| {
                ws.weighted_hessian(&step, &z, &w, h)
            });
            run(concat!($label, "/hessian-by-sweeps"), &|ws, _, h| {
                ws.weighted_hessian_by_sweeps(&step, &z, &w, h)
            });
        }};
    }
    stage!(unicycle, "unicycle");
    stage!(car, "car");
    group.finish();
}

fn derivatives(c: &mut Criterion) {
    let mut group = c.benchmark_group("derivatives/unicycle");
    for n in [10, 20, 50, 100, 200] {
        let ocp = paper::unicycle(n).expect("valid OCP");
        for t in Transcription::ALL {
            let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &X0).expect("valid NLP");
            let mut bufs = EvalBuffers::new(&nlp);
            group.bench_with_input(BenchmarkId::new(t.name(), n), &n, |b, _| {
                b.iter(|| black_box(bufs.evaluate_all(&mut nlp)));
            });
        }
    }
    group.finish();
}

/// First derivatives (f, ∇f, g, J at a new point) of the quadratic
/// unicycle's and the curvature car's single shooting, N = 10 to 200: what
/// each iteration of the first-order backend evaluates.
fn first_order_single_shooting(c: &mut Criterion) {
    let mut group = c.benchmark_group("derivatives/single-shooting-first-order");
    for n in [10, 20, 50, 100, 200] {
        let unicycle = paper::unicycle_quadratic(n).expect("valid OCP");
        let mut nlp =
            OcpNlp::new(&unicycle, Transcription::SingleShooting, 0, 0.0, &X0).expect("valid NLP");
        let mut bufs = EvalBuffers::new(&nlp);
        group.bench_with_input(BenchmarkId::new("unicycle", n), &n, |b, _| {
            b.iter(|| black_box(bufs.evaluate_first_order(&mut nlp)));
        });
        let car = paper::car_curvature(n).expect("valid OCP");
        let x0 = [0.0, 2.0, std::f64::consts::PI];
        let mut nlp =
            OcpNlp::new(&car, Transcription::SingleShooting, 0, 0.0, &x0).expect("valid NLP");
        let mut bufs = EvalBuffers::new(&nlp);
        group.bench_with_input(BenchmarkId::new("car", n), &n, |b, _| {
            b.iter(|| black_box(bufs.evaluate_first_order(&mut nlp)));
        });
    }
    group.finish();
}

fn ipopt_solve(c: &mut Criterion) {
    let mut group = c.benchmark_group("ipopt/unicycle/multiple-shooting");
    group.sample_size(20);
    for n in [10, 20, 50, 100, 200] {
        let ocp = paper::unicycle(n).expect("valid OCP");
        let mut nlp =
            OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &X0).expect("valid NLP");
        let mut solver = IpoptSolver::default();
        let first = solver.solve(&mut nlp, None).expect("solve runs");
        let warm = WarmStart::from_solution(&first);
        group.bench_with_input(BenchmarkId::new("cold", n), &n, |b, _| {
            b.iter(|| black_box(solver.solve(&mut nlp, None).map(|s| s.objective)));
        });
        group.bench_with_input(BenchmarkId::new("warm", n), &n, |b, _| {
            b.iter(|| black_box(solver.solve(&mut nlp, Some(&warm)).map(|s| s.objective)));
        });
    }
    group.finish();
}

fn backends(c: &mut Criterion) {
    let ocp = paper::unicycle(20).expect("valid OCP");
    for t in Transcription::ALL {
        let mut group = c.benchmark_group(format!("backends/unicycle/{}", t.name()));
        group.sample_size(10);
        let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &X0).expect("valid NLP");
        let mut ipopt = IpoptSolver::default();
        group.bench_function("ipopt", |b| {
            b.iter(|| black_box(ipopt.solve(&mut nlp, None).map(|s| s.objective)));
        });
        let mut sqp = SqpSolver::default();
        group.bench_function("sqp", |b| {
            b.iter(|| black_box(sqp.solve(&mut nlp, None).map(|s| s.objective)));
        });
        if t != Transcription::COLLOCATION {
            let mut lbfgs = AugLagSolver::default();
            group.bench_function("argmin-lbfgs", |b| {
                b.iter(|| black_box(lbfgs.solve(&mut nlp, None).map(|s| s.objective)));
            });
        }
        group.finish();
    }
}

/// One closed-loop step (every terminal branch, from the auxiliary guess:
/// `Mpc::run` forgets the previous plan) of the unicycle from (1, 1, 0),
/// multiple shooting, no time budget, for N = 10 to 100 (the L-BFGS backend
/// at N = 20 only: one step takes over a second there); the NLPs are built
/// outside the timing.
fn closed_loop_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed-loop-step/unicycle/multiple-shooting");
    group.sample_size(10);
    for n in [10, 20, 50, 100] {
        let ocp = paper::unicycle(n).expect("valid OCP");
        for name in ["ipopt", "sqp", "argmin-lbfgs"] {
            if name == "argmin-lbfgs" && n != 20 {
                continue;
            }
            let settings = MpcSettings {
                duration: 0.1,
                budget_fraction: None,
                ..MpcSettings::default()
            };
            let solver = recede::solver(name).expect("compiled-in backend");
            let mut mpc = Mpc::new(&ocp, solver, settings).expect("valid loop");
            group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| black_box(mpc.run(&X0).map(|r| r.steps.len())));
            });
        }
    }
    group.finish();
}

criterion_group!(
    benches,
    stage_derivatives,
    derivatives,
    first_order_single_shooting,
    ipopt_solve,
    backends,
    closed_loop_step
);
criterion_main!(benches);
