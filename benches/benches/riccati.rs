//! The Riccati interior point alone on the QP of a linearised unicycle
//! (`nx = 3`, `nu = 2`, control boxes, two terminal rows), cold (from the
//! default starting point, the plain one for this QP, and from
//! Mehrotra's) and warm started, N = 10 to 200.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use recede_benches::riccati_qp::unicycle_qp;
use recede_riccati::{ColdStart, QpStatus, RiccatiSettings, RiccatiSolver};

fn riccati(c: &mut Criterion) {
    let mut group = c.benchmark_group("riccati/unicycle-qp");
    for n in [10, 20, 50, 100, 200] {
        let qp = unicycle_qp(n);
        let mut solver = RiccatiSolver::new(qp.dims(), RiccatiSettings::default()).expect("solver");
        assert_eq!(
            solver.solve(&qp).expect("valid"),
            QpStatus::Solved,
            "N = {n}: {:?}",
            solver.info()
        );
        group.bench_with_input(BenchmarkId::new("cold", n), &n, |b, _| {
            b.iter(|| black_box(solver.solve(black_box(&qp))))
        });
        group.bench_with_input(BenchmarkId::new("warm", n), &n, |b, _| {
            b.iter(|| black_box(solver.solve_warm(black_box(&qp))))
        });
        let settings = RiccatiSettings::default().cold_start(ColdStart::Mehrotra);
        let mut mehrotra = RiccatiSolver::new(qp.dims(), settings).expect("solver");
        assert_eq!(mehrotra.solve(&qp).expect("valid"), QpStatus::Solved);
        group.bench_with_input(BenchmarkId::new("cold-mehrotra", n), &n, |b, _| {
            b.iter(|| black_box(mehrotra.solve(black_box(&qp))))
        });
    }
    group.finish();
}

criterion_group!(benches, riccati);
criterion_main!(benches);
