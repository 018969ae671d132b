//! Derivative evaluation per transcription and its growth with N, one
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
use recede_nlp::{Solver, WarmStart};
use recede_ocp::{OcpNlp, Transcription, paper};

const X0: [f64; 3] = [1.0, 1.0, 0.0];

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
    derivatives,
    ipopt_solve,
    backends,
    closed_loop_step
);
criterion_main!(benches);
