//! The Riccati interior point against references: the textbook discrete
//! Riccati recursion (LQ), Clarabel (random constrained QPs), a dense KKT
//! solve (indefinite Hessians), Farkas (infeasible QPs), bad input.

#![allow(clippy::needless_range_loop)]

mod support;

use recede_riccati::{
    ColdStart, FractionRule, OcpQp, OcpQpDims, QpError, QpStatus, RiccatiSettings, RiccatiSolver,
    WarmStartSettings,
};
use support::{
    clarabel_reference, equality_qp_solution, objective, offsets, positive_definite, random_qp,
    reduced_hessian,
};

fn solve(qp: &OcpQp) -> (QpStatus, RiccatiSolver) {
    solve_from(qp, ColdStart::default())
}

fn solve_from(qp: &OcpQp, start: ColdStart) -> (QpStatus, RiccatiSolver) {
    solve_with(qp, RiccatiSettings::default().cold_start(start))
}

fn solve_with(qp: &OcpQp, settings: RiccatiSettings) -> (QpStatus, RiccatiSolver) {
    let mut s = RiccatiSolver::new(qp.dims(), settings).expect("solver");
    let status = s.solve(qp).expect("valid QP");
    (status, s)
}

fn stacked(s: &RiccatiSolver) -> Vec<f64> {
    (0..=s.dims().horizon())
        .flat_map(|k| s.solution(k).v.clone())
        .collect()
}

/// `max_i |a_i − b_i|`.
fn max_gap(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
}

fn per_stage(s: &RiccatiSolver) -> Vec<Vec<f64>> {
    (0..=s.dims().horizon())
        .map(|k| s.solution(k).v.clone())
        .collect()
}

/// `A`, `B`, `Q`, `R` of a time-invariant LQ problem (2 states, 1 input).
const A: [f64; 4] = [1.0, 0.1, -0.05, 0.98];
const B: [f64; 2] = [0.0, 0.1];
const Q: [f64; 4] = [1.0, 0.2, 0.2, 0.5];
const R: f64 = 0.3;
const QN: [f64; 4] = [5.0, 0.0, 0.0, 5.0];

/// The LQ problem from `x0` as an OCP-QP with `x_0` eliminated.
fn lq_qp(n: usize, x0: [f64; 2]) -> OcpQp {
    let dims = OcpQpDims::uniform(n, 2, 1, 0).expect("dims");
    let mut qp = OcpQp::new(dims);
    for k in 0..=n {
        let s = qp.stage_mut(k);
        if k == 0 {
            s.b.copy_from_slice(&B);
            s.c[0] = A[0] * x0[0] + A[1] * x0[1];
            s.c[1] = A[2] * x0[0] + A[3] * x0[1];
            s.h[0] = R;
            // The cost ½ x0ᵀQx0 is a constant; the cross terms vanish (S = 0).
        } else if k < n {
            s.a.copy_from_slice(&A);
            s.b.copy_from_slice(&B);
            // v = (u, x1, x2).
            s.h.copy_from_slice(&[R, 0.0, 0.0, 0.0, Q[0], Q[1], 0.0, Q[2], Q[3]]);
        } else {
            s.h.copy_from_slice(&QN);
        }
    }
    qp
}

/// The textbook recursion `P_k = Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA`,
/// `u_k = −(R + BᵀPB)⁻¹ BᵀPA x_k`, rolled out from `x0`.
fn textbook_lq(n: usize, x0: [f64; 2]) -> (Vec<f64>, Vec<[f64; 2]>) {
    let mm = |a: &[f64; 4], b: &[f64; 4]| {
        [
            a[0] * b[0] + a[1] * b[2],
            a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2],
            a[2] * b[1] + a[3] * b[3],
        ]
    };
    let tr = |a: &[f64; 4]| [a[0], a[2], a[1], a[3]];
    let mut p = QN;
    let mut gains = vec![[0.0; 2]; n];
    for k in (0..n).rev() {
        let pb = [p[0] * B[0] + p[1] * B[1], p[2] * B[0] + p[3] * B[1]];
        let s = R + B[0] * pb[0] + B[1] * pb[1];
        // BᵀPA (1×2).
        let bpa = [pb[0] * A[0] + pb[1] * A[2], pb[0] * A[1] + pb[1] * A[3]];
        gains[k] = [bpa[0] / s, bpa[1] / s];
        let apa = mm(&tr(&A), &mm(&p, &A));
        let cost = if k == 0 { [0.0; 4] } else { Q };
        p = [
            cost[0] + apa[0] - bpa[0] * bpa[0] / s,
            cost[1] + apa[1] - bpa[0] * bpa[1] / s,
            cost[2] + apa[2] - bpa[1] * bpa[0] / s,
            cost[3] + apa[3] - bpa[1] * bpa[1] / s,
        ];
    }
    let mut x = x0;
    let mut us = vec![];
    let mut xs = vec![];
    for g in &gains {
        let u = -(g[0] * x[0] + g[1] * x[1]);
        us.push(u);
        x = [
            A[0] * x[0] + A[1] * x[1] + B[0] * u,
            A[2] * x[0] + A[3] * x[1] + B[1] * u,
        ];
        xs.push(x);
    }
    (us, xs)
}

#[test]
fn lq_equals_the_discrete_riccati_recursion() {
    for (n, x0) in [(1, [1.0, 0.0]), (10, [1.0, -2.0]), (50, [-0.3, 0.7])] {
        let qp = lq_qp(n, x0);
        let (status, s) = solve(&qp);
        assert_eq!(status, QpStatus::Solved);
        // No inequality: one Newton step solves it exactly.
        assert_eq!(s.info().iterations, 1);
        let (us, xs) = textbook_lq(n, x0);
        for k in 0..n {
            let v = &s.solution(k).v;
            assert!((v[0] - us[k]).abs() < 1e-10, "u_{k}: {} vs {}", v[0], us[k]);
            let x1 = &s.solution(k + 1).v[s.dims().nu(k + 1)..];
            for i in 0..2 {
                assert!((x1[i] - xs[k][i]).abs() < 1e-10, "x_{}[{i}]", k + 1);
            }
        }
    }
}

#[test]
fn random_constrained_qps_match_clarabel() {
    // From either starting point (the default is the plain one here: no
    // soft rows), with the default steps (separate primal and dual
    // lengths, the adaptive fraction to the boundary) and with the SQP's
    // (one length, the fixed fraction).
    for start in [ColdStart::Plain, ColdStart::Mehrotra] {
        for split in [true, false] {
            random_qps_match_clarabel_from(start, split);
        }
    }
}

fn random_qps_match_clarabel_from(start: ColdStart, split: bool) {
    let rule = if split {
        FractionRule::Auto
    } else {
        FractionRule::Fixed
    };
    let settings = RiccatiSettings::default()
        .cold_start(start)
        .split_step(split)
        .fraction_rule(rule);
    let mut cases = 0;
    let mut active = 0;
    for seed in 0..120u64 {
        let n = 1 + (seed as usize * 7) % 25;
        let nx = 1 + (seed as usize) % 5;
        let nu = 1 + (seed as usize / 5) % 3;
        let ng = (seed as usize / 3) % 3;
        let qp = random_qp(seed, n, nx, nu, ng);
        let reference = clarabel_reference(&qp);
        assert_eq!(
            reference.status,
            clarabel::solver::SolverStatus::Solved,
            "seed {seed}: Clarabel did not solve the reference"
        );
        let (status, s) = solve_with(&qp, settings.clone());
        assert_eq!(
            status,
            QpStatus::Solved,
            "{start:?}, split {split}, seed {seed} (N {n}, nx {nx}, nu {nu}, ng {ng}): {:?}",
            s.info()
        );
        let v = stacked(&s);
        let err = max_gap(&v, &reference.x);
        assert!(
            err < 1e-7,
            "{start:?}, split {split}, seed {seed}: max |v − v_clarabel| = {err:e}"
        );
        let f = objective(&qp, &per_stage(&s));
        assert!(
            (f - reference.objective).abs() < 1e-7 * (1.0 + f.abs()),
            "seed {seed}"
        );
        // Count the bounds active at the optimum: the suite must exercise
        // active sets, not only interior solutions.
        active += (0..=n)
            .map(|k| {
                let sol = s.solution(k);
                sol.lam_lb
                    .iter()
                    .chain(&sol.lam_ub)
                    .chain(&sol.lam_lg)
                    .chain(&sol.lam_ug)
                    .filter(|&&l| l > 1e-6)
                    .count()
            })
            .sum::<usize>();
        cases += 1;
    }
    assert_eq!(cases, 120);
    assert!(
        active > 200,
        "only {active} active constraints over the suite"
    );
}

#[test]
fn multipliers_satisfy_stationarity_and_sign() {
    let qp = random_qp(7, 12, 3, 2, 2);
    let (status, s) = solve(&qp);
    assert_eq!(status, QpStatus::Solved);
    let dims = qp.dims();
    let n = dims.horizon();
    for k in 0..=n {
        let (st, sol) = (qp.stage(k), s.solution(k));
        let (nu, nx, nv, ng) = (dims.nu(k), dims.nx(k), dims.nv(k), dims.ng(k));
        // H v + g + [Bᵀ; Aᵀ]π_{k+1} − [0; π_k] − (λ_lb − λ_ub) − Cᵀ(λ_lg − λ_ug) = 0.
        let mut r: Vec<f64> = (0..nv)
            .map(|i| st.g[i] + (0..nv).map(|j| st.h[i * nv + j] * sol.v[j]).sum::<f64>())
            .collect();
        if k < n {
            let pi = &s.solution(k + 1).pi;
            for (i, &p) in pi.iter().enumerate() {
                for j in 0..nu {
                    r[j] += st.b[i * nu + j] * p;
                }
                for j in 0..nx {
                    r[nu + j] += st.a[i * nx + j] * p;
                }
            }
        }
        for (j, &p) in sol.pi.iter().enumerate() {
            r[nu + j] -= p;
        }
        for i in 0..nv {
            r[i] -= sol.lam_lb[i] - sol.lam_ub[i];
            assert!(sol.lam_lb[i] >= 0.0 && sol.lam_ub[i] >= 0.0);
        }
        for j in 0..ng {
            for l in 0..nv {
                r[l] -= st.d[j * nv + l] * (sol.lam_lg[j] - sol.lam_ug[j]);
            }
        }
        let worst = r.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        assert!(worst < 1e-8, "stage {k}: stationarity residual {worst:e}");
    }
}

/// `x_{k+1} = x_k + u_k`, cost `Σ ½(q x_k² + r u_k²)`, with `q` negative:
/// `H_k` is indefinite, but the dynamics make the reduced Hessian positive
/// definite when `r` is large enough.
fn indefinite_qp(n: usize, q: f64, r: f64, x0: f64) -> OcpQp {
    let dims = OcpQpDims::uniform(n, 1, 1, 0).expect("dims");
    let mut qp = OcpQp::new(dims);
    for k in 0..=n {
        let s = qp.stage_mut(k);
        if k < n {
            s.b[0] = 1.0;
            // An inactive bound, so the interior point runs its iteration.
            s.lb[0] = -100.0;
            s.ub[0] = 100.0;
        }
        match k {
            0 => {
                s.c[0] = x0;
                s.h[0] = r;
            }
            k if k == n => s.h[0] = q,
            _ => {
                s.a[0] = 1.0;
                s.h.copy_from_slice(&[r, 0.0, 0.0, q]);
            }
        }
    }
    qp
}

#[test]
fn an_indefinite_hessian_with_a_positive_definite_reduced_hessian_keeps_its_newton_step() {
    let (n, q, r) = (8, -0.02, 1.0);
    let qp = indefinite_qp(n, q, r, 1.0);
    // Every stage Hessian diag(r, q) is indefinite...
    assert!(q < 0.0);
    // ...yet the reduced Hessian r I + q LᵀL (L the cumulative sum, its
    // largest eigenvalue 29.3 at N = 8) is positive definite: the recursion
    // needs no regularisation, and the solution is the
    // stationary point of the equality-constrained QP, from its full KKT
    // system solved densely.
    let (status, s) = solve(&qp);
    assert_eq!(status, QpStatus::Solved);
    assert_eq!(s.info().regularisation, 0.0);
    assert_eq!(s.info().max_regularisation, 0.0);
    let reference = equality_qp_solution(&qp);
    let v = stacked(&s);
    let err = max_gap(&v, &reference);
    assert!(err < 1e-8, "max |v − v_kkt| = {err:e}");
}

#[test]
fn a_qp_not_convex_on_the_null_space_is_solved_through_shifted_newton_systems() {
    // r = 0.01 with q = −1: the reduced Hessian is indefinite. The bounds
    // keep the QP bounded; the recursion shifts what it must and says so.
    let qp = indefinite_qp(6, -1.0, 0.01, 1.0);
    let (status, s) = solve(&qp);
    assert!(
        s.info().max_regularisation > 0.0,
        "{status:?} {:?}",
        s.info()
    );
}

#[test]
fn the_convexity_shift_is_the_first_of_ipopts_sequence_that_makes_the_reduced_hessian_definite() {
    let settings = RiccatiSettings::default();
    let mut shifted = 0;
    for seed in 0..40 {
        let (n, nx, nu) = (
            2 + (seed % 5) as usize,
            1 + (seed % 3) as usize,
            1 + (seed % 2) as usize,
        );
        let mut qp = random_qp(500 + seed, n, nx, nu, 0);
        // H_k = M Mᵀ + 0.1 I, then minus c I: convex for small c, not for
        // large ones (on the null space, and then the first shift tried
        // may or may not be enough).
        let c = [0.0, 0.05, 0.5, 2.0, 20.0][(seed % 5) as usize];
        for k in 0..=n {
            let nv = qp.dims().nv(k);
            let s = qp.stage_mut(k);
            for i in 0..nv {
                s.h[i * nv + i] -= c;
            }
        }
        let mut solver = RiccatiSolver::new(qp.dims(), settings.clone()).expect("solver");
        for previous in [0.0, 0.3] {
            let delta = solver
                .convexity_shift(&qp, previous)
                .expect("valid QP")
                .expect("a shift exists");
            assert!(
                positive_definite(&reduced_hessian(&qp, delta)),
                "seed {seed}: not definite at δ = {delta:e}"
            );
            if delta == 0.0 {
                continue;
            }
            shifted += 1;
            // The sequence: from the setting ×100, or from previous/3 ×8.
            let (first, growth): (f64, f64) = if previous == 0.0 {
                (settings.regularisation, 100.0)
            } else {
                (previous / 3.0, 8.0)
            };
            let steps = (delta / first).ln() / growth.ln();
            assert!(
                (steps - steps.round()).abs() < 1e-9,
                "seed {seed}: δ = {delta:e} is not {first:e} × {growth}^k"
            );
            let below = if steps.round() == 0.0 {
                0.0
            } else {
                delta / growth
            };
            assert!(
                !positive_definite(&reduced_hessian(&qp, below)),
                "seed {seed}: δ = {below:e} was already enough"
            );
        }
    }
    assert!(shifted >= 20, "only {shifted} QPs needed a shift");
}

/// The stage whose general row [`contradicting_row_qp`] sets.
const CONTRADICTING_STAGE: usize = 3;

/// A random QP made infeasible by a general constraint contradicting a
/// box: at stage 3, `Σ v ≥ top + 1` with `top` the box's largest `Σ v`
/// (returned).
fn contradicting_row_qp(seed: u64) -> (OcpQp, f64) {
    let mut qp = random_qp(1000 + seed, 6, 2, 2, 1);
    let k = CONTRADICTING_STAGE;
    let nv = qp.dims().nv(k);
    let (lb, ub) = (qp.stage(k).lb.clone(), qp.stage(k).ub.clone());
    let st = qp.stage_mut(k);
    for i in 0..nv {
        st.lb[i] = lb[i].clamp(-1.0, 0.0);
        st.ub[i] = ub[i].clamp(0.0, 1.0);
        st.d[i] = 1.0;
    }
    let top: f64 = (0..nv).map(|i| st.ub[i]).sum();
    st.lg[0] = top + 1.0;
    st.ug[0] = f64::INFINITY;
    (qp, top)
}

#[test]
fn infeasible_qps_are_detected_with_a_certificate() {
    // x_{k+1} = x_k + u_k from 0 with |u| ≤ 0.1: x_5 ≥ 1 is out of reach.
    let dims = OcpQpDims::uniform(5, 1, 1, 0).expect("dims");
    let mut qp = OcpQp::new(dims);
    for k in 0..=5 {
        let s = qp.stage_mut(k);
        if k < 5 {
            s.b[0] = 1.0;
            s.lb[0] = -0.1;
            s.ub[0] = 0.1;
            s.h[0] = 1.0;
        }
        if k > 0 && k < 5 {
            s.a[0] = 1.0;
        }
        if k == 5 {
            s.lb[0] = 1.0;
        }
    }
    for start in [ColdStart::Plain, ColdStart::Mehrotra] {
        let (status, s) = solve_from(&qp, start);
        assert_eq!(status, QpStatus::Infeasible, "{start:?}: {:?}", s.info());
    }

    // Random QPs made infeasible by a general constraint contradicting a
    // box: C v ≥ max over the box of C v + 1.
    for seed in 0..20u64 {
        let (qp, _) = contradicting_row_qp(seed);
        for start in [ColdStart::Plain, ColdStart::Mehrotra] {
            let (status, s) = solve_from(&qp, start);
            assert_eq!(
                status,
                QpStatus::Infeasible,
                "{start:?}, seed {seed}: {:?}",
                s.info()
            );
        }
        assert_ne!(
            clarabel_reference(&qp).status,
            clarabel::solver::SolverStatus::Solved
        );
    }
}

#[test]
fn a_warm_start_from_the_solution_converges_to_it() {
    let qp = random_qp(3, 20, 3, 2, 1);
    let (_, mut s) = solve(&qp);
    let cold = s.info().iterations;
    let first = stacked(&s);
    assert_eq!(s.solve_warm(&qp).expect("valid"), QpStatus::Solved);
    let err = max_gap(&stacked(&s), &first);
    assert!(err < 1e-8);
    assert!(
        s.info().iterations <= cold,
        "warm {} > cold {cold}",
        s.info().iterations
    );
}

/// The feedback of a real-time iteration: the QP again with its first
/// stage's constant moved (a measured initial state off the predicted one),
/// from the last solution with a low floor and few iterations.
#[test]
fn a_low_floor_warm_start_solves_a_nearby_qp_in_few_iterations() {
    let warm = WarmStartSettings::default().floor(1e-6).max_iterations(6);
    let (mut converged, mut warm_total, mut cold_total, mut default_total) = (0, 0, 0, 0);
    for seed in 0..20u64 {
        let mut qp = random_qp(seed, 20, 3, 2, 1);
        let (status, mut s) = solve(&qp);
        assert_eq!(status, QpStatus::Solved, "seed {seed}");
        let mut default_floor = solve(&qp).1;
        for c in qp.stage_mut(0).c.iter_mut() {
            *c += 1e-3;
        }
        let (cold_status, cold) = solve(&qp);
        assert_eq!(cold_status, QpStatus::Solved, "seed {seed}");
        let status = s.solve_warm_with(&qp, &warm).expect("valid");
        let iterations = s.info().iterations;
        assert!(iterations <= 6, "seed {seed}: {iterations} iterations");
        if status == QpStatus::Solved {
            converged += 1;
            warm_total += iterations;
            cold_total += cold.info().iterations;
            assert_eq!(
                default_floor.solve_warm(&qp).expect("valid"),
                QpStatus::Solved
            );
            default_total += default_floor.info().iterations;
            let gap = max_gap(&stacked(&s), &stacked(&cold));
            assert!(gap < 1e-8, "seed {seed}: {gap:e} from the cold solution");
        } else {
            assert_ne!(status, QpStatus::Infeasible, "seed {seed}");
        }
    }
    assert!(converged >= 15, "{converged} of 20 within 6 iterations");
    assert!(
        2 * warm_total <= cold_total && warm_total < default_total,
        "warm {warm_total} against cold {cold_total} and {default_total} from the default floor"
    );
}

#[test]
fn a_warm_start_needs_a_positive_floor_and_a_positive_limit() {
    let qp = random_qp(1, 5, 2, 1, 0);
    let mut s = RiccatiSolver::new(qp.dims(), RiccatiSettings::default()).expect("solver");
    for bad in [
        WarmStartSettings::default().floor(0.0),
        WarmStartSettings::default().floor(f64::NAN),
        WarmStartSettings::default().max_iterations(0),
    ] {
        let e = s.solve_warm_with(&qp, &bad).expect_err("bad warm start");
        assert!(matches!(e, QpError::InvalidSetting { .. }), "{e}");
    }
    // Without a previous solution the start is cold, limit or not.
    let warm = WarmStartSettings::default().floor(1e-6).max_iterations(3);
    let status = s.solve_warm_with(&qp, &warm).expect("valid");
    let (cold_status, cold) = solve(&qp);
    assert_eq!(status, cold_status);
    assert_eq!(s.info().iterations, cold.info().iterations);
}

#[test]
fn the_solver_matches_clarabel_on_a_free_initial_state() {
    // nx[0] > 0: x_0 is a variable of the QP, bounded.
    let dims = OcpQpDims::new(vec![2; 6], vec![1, 1, 1, 1, 1, 0], vec![0; 6]).expect("dims");
    let mut qp = random_qp(11, 5, 2, 1, 0);
    let mut free = OcpQp::new(dims);
    for k in 0..=5 {
        let src = qp.stage_mut(k);
        let (h, g, a, b, c, lb, ub) = (
            src.h.to_vec(),
            src.g.to_vec(),
            src.a.to_vec(),
            src.b.to_vec(),
            src.c.to_vec(),
            src.lb.to_vec(),
            src.ub.to_vec(),
        );
        let s = free.stage_mut(k);
        let nv = s.g.len();
        if k == 0 {
            // Stage 0 gains x_0 (2 entries) after u_0.
            s.h[0] = h[0];
            s.h[nv + 1] = 2.0;
            s.h[2 * nv + 2] = 2.0;
            s.g[0] = g[0];
            s.g[1] = 0.3;
            s.a.copy_from_slice(&[1.0, 0.1, 0.0, 1.0]);
            s.lb[1] = -0.2;
            s.ub[1] = 0.2;
            s.lb[0] = lb[0];
            s.ub[0] = ub[0];
        } else {
            s.h.copy_from_slice(&h);
            s.g.copy_from_slice(&g);
            s.a.copy_from_slice(&a);
            s.lb.copy_from_slice(&lb);
            s.ub.copy_from_slice(&ub);
        }
        s.b.copy_from_slice(&b);
        s.c.copy_from_slice(&c);
    }
    let reference = clarabel_reference(&free);
    let (status, s) = solve(&free);
    assert_eq!(status, QpStatus::Solved, "{:?}", s.info());
    let err = max_gap(&stacked(&s), &reference.x);
    assert!(err < 1e-7, "max |v − v_clarabel| = {err:e}");
    assert_eq!(offsets(free.dims())[6], stacked(&s).len());
}

#[test]
fn bad_input_is_an_error_naming_the_value() {
    let mut qp = random_qp(1, 4, 2, 1, 0);
    let mut s = RiccatiSolver::new(qp.dims(), RiccatiSettings::default()).expect("solver");
    qp.stage_mut(2).h[1] = f64::NAN;
    let e = s.solve(&qp).expect_err("NaN Hessian");
    assert!(
        matches!(
            e,
            QpError::NonFinite {
                what: "H",
                stage: 2,
                ..
            }
        ),
        "{e}"
    );
    let mut qp = random_qp(1, 4, 2, 1, 0);
    qp.stage_mut(1).lb[0] = 2.0;
    qp.stage_mut(1).ub[0] = 1.0;
    let e = s.solve(&qp).expect_err("empty box");
    assert!(e.to_string().contains("[2, 1] is empty"), "{e}");
    let other = random_qp(1, 5, 2, 1, 0);
    assert!(matches!(s.solve(&other), Err(QpError::WrongDimensions(_))));
    assert!(OcpQpDims::new(vec![0], vec![1], vec![0]).is_err());
    assert!(OcpQpDims::new(vec![0, 1], vec![1], vec![0, 0]).is_err());
    assert!(OcpQpDims::new(vec![0, 0], vec![1, 0], vec![0, 0]).is_err());
    let e = RiccatiSolver::new(
        qp.dims(),
        RiccatiSettings::default().fraction_to_boundary(1.0),
    )
    .expect_err("τ = 1");
    assert!(e.to_string().contains("fraction_to_boundary = 1"), "{e}");
}

/// The soft rows of a solution: `(stage, row, s_l, s_u, λ_l, λ_u, ρ)`.
fn soft_rows(qp: &OcpQp, s: &RiccatiSolver) -> Vec<(usize, usize, [f64; 5])> {
    let mut rows = vec![];
    for k in 0..=qp.dims().horizon() {
        let (st, sol) = (qp.stage(k), s.solution(k));
        for (j, &rho) in st.penalty.iter().enumerate() {
            if rho.is_finite() {
                let e = [
                    sol.slack_lg[j],
                    sol.slack_ug[j],
                    sol.lam_lg[j],
                    sol.lam_ug[j],
                    rho,
                ];
                rows.push((k, j, e));
            }
        }
    }
    rows
}

/// Random QPs with about half of their general rows soft and those rows'
/// bounds moved by up to ±2 (out of reach of the boxes for many): the
/// solution, the violations and the objective with its penalty equal
/// Clarabel's on the QP with the violations as variables.
#[test]
fn soft_rows_match_clarabel_on_the_relaxed_qp() {
    let (mut violated, mut satisfied, mut at_penalty) = (0, 0, 0);
    for seed in 0..60u64 {
        let n = 1 + (seed as usize * 5) % 18;
        let nx = 1 + (seed as usize) % 4;
        let nu = 1 + (seed as usize / 4) % 3;
        let ng = 1 + (seed as usize / 2) % 3;
        let mut qp = random_qp(500 + seed, n, nx, nu, ng);
        let mut rng = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in 0..=n {
            let st = qp.stage_mut(k);
            for j in 0..ng {
                if next() < 0.5 {
                    st.penalty[j] = 0.2 + 3.0 * next();
                    let shift = 4.0 * next() - 2.0;
                    st.lg[j] += shift;
                    st.ug[j] += shift;
                }
            }
        }
        let reference = clarabel_reference(&qp);
        assert_eq!(
            reference.status,
            clarabel::solver::SolverStatus::Solved,
            "seed {seed}"
        );
        // Solved to 1e-11 and compared to 1e-6: the suite has a weakly
        // active row (seed 36: a hard row with multiplier 1e-5 at distance
        // 1e-6 from its bound), around which the solution moves with the
        // tolerance — 3e-6 from Clarabel's at the default 1e-10, 3e-7 at
        // 1e-11. (At 1e-12 the barrier weights reach 1e13 and the Cholesky
        // pivots' relative floor shifts seed 5's Newton systems.)
        // From either starting point (Mehrotra's is the default here).
        let mut plain = RiccatiSolver::new(
            qp.dims(),
            RiccatiSettings::default()
                .tolerance(1e-11)
                .cold_start(ColdStart::Plain),
        )
        .expect("solver");
        let status = plain.solve(&qp).expect("valid QP");
        assert_eq!(status, QpStatus::Solved, "seed {seed}: {:?}", plain.info());
        let err = max_gap(&stacked(&plain), &reference.x);
        assert!(
            err < 1e-6,
            "plain, seed {seed}: max |v − v_clarabel| = {err:e}"
        );
        let mut s = RiccatiSolver::new(qp.dims(), RiccatiSettings::default().tolerance(1e-11))
            .expect("solver");
        let status = s.solve(&qp).expect("valid QP");
        assert_eq!(status, QpStatus::Solved, "seed {seed}: {:?}", s.info());
        let err = max_gap(&stacked(&s), &reference.x);
        assert!(err < 1e-6, "seed {seed}: max |v − v_clarabel| = {err:e}");
        let rows = soft_rows(&qp, &s);
        assert_eq!(rows.len(), reference.slacks.len());
        let mut penalty = 0.0;
        for ((k, j, [sl, su, ll, lu, rho]), &(rk, rj, cl, cu)) in rows.iter().zip(&reference.slacks)
        {
            assert_eq!((*k, *j), (rk, rj));
            assert!(
                (sl - cl).abs() < 1e-6 && (su - cu).abs() < 1e-6,
                "seed {seed}, stage {k}, row {j}: slacks ({sl}, {su}) vs Clarabel's ({cl}, {cu})"
            );
            assert!(*sl >= 0.0 && *su >= 0.0);
            for l in [ll, lu] {
                assert!(
                    (0.0..=rho + 1e-9).contains(l),
                    "seed {seed}: multiplier {l} outside [0, ρ = {rho}]"
                );
            }
            penalty += rho * (sl + su);
            if sl.max(*su) > 1e-6 {
                violated += 1;
                // A violated row's multiplier is its penalty.
                if (ll.max(*lu) - rho).abs() < 1e-6 {
                    at_penalty += 1;
                }
            } else {
                satisfied += 1;
            }
        }
        let f = objective(&qp, &per_stage(&s)) + penalty;
        assert!(
            (f - reference.objective).abs() < 1e-9 * (1.0 + f.abs()),
            "seed {seed}: {f} vs Clarabel's {}",
            reference.objective
        );
    }
    // The suite must exercise both: rows the penalty gives up and rows
    // it keeps.
    assert!(violated > 30, "only {violated} violated soft rows");
    assert_eq!(at_penalty, violated);
    assert!(satisfied > 30, "only {satisfied} satisfied soft rows");
}

/// An l1 penalty above a row's multiplier is exact: the soft QP has the
/// hard QP's solution, every violation 0.
#[test]
fn a_penalty_above_the_multipliers_gives_the_hard_solution() {
    for seed in 0..10u64 {
        let mut qp = random_qp(900 + seed, 12, 3, 2, 2);
        let (status, hard) = solve(&qp);
        assert_eq!(status, QpStatus::Solved);
        let largest = (0..=12)
            .flat_map(|k| {
                let sol = hard.solution(k);
                sol.lam_lg
                    .iter()
                    .chain(&sol.lam_ug)
                    .copied()
                    .collect::<Vec<_>>()
            })
            .fold(0.0_f64, f64::max);
        for k in 0..=12 {
            qp.stage_mut(k).penalty.fill(2.0 * largest + 1.0);
        }
        let (status, soft) = solve(&qp);
        assert_eq!(status, QpStatus::Solved, "seed {seed}: {:?}", soft.info());
        let err = max_gap(&stacked(&soft), &stacked(&hard));
        assert!(err < 1e-8, "seed {seed}: {err:e}");
        for (_, _, [sl, su, ..]) in soft_rows(&qp, &soft) {
            assert!(sl < 1e-9 && su < 1e-9, "seed {seed}: violation {sl}, {su}");
        }
    }
}

/// The infeasible QPs of the certificate test, their contradicting row
/// made soft: solved, the row violated by what the box leaves out, and a
/// warm start from the solution returns it.
#[test]
fn a_soft_row_makes_an_infeasible_qp_solvable_and_warm_starts() {
    let mut solvable = 0;
    for seed in 0..20u64 {
        let (mut qp, top) = contradicting_row_qp(seed);
        let k = CONTRADICTING_STAGE;
        qp.stage_mut(k).penalty[0] = 10.0;
        let reference = clarabel_reference(&qp);
        let (status, mut s) = solve(&qp);
        if reference.status != clarabel::solver::SolverStatus::Solved {
            // The clamped box contradicts the dynamics: the hard rows alone
            // are inconsistent, and the certificate ignores the soft row.
            assert_eq!(status, QpStatus::Infeasible, "seed {seed}: {:?}", s.info());
            continue;
        }
        solvable += 1;
        assert_eq!(status, QpStatus::Solved, "seed {seed}: {:?}", s.info());
        let cv: f64 = s.solution(k).v.iter().sum();
        let slack = s.solution(k).slack_lg[0];
        assert!(slack >= 1.0 - 1e-8, "seed {seed}: violation {slack}");
        assert!((cv + slack - (top + 1.0)).abs() < 1e-8, "seed {seed}");
        assert!((reference.slacks[0].2 - slack).abs() < 1e-7, "seed {seed}");
        let (cold, first) = (s.info().iterations, stacked(&s));
        assert_eq!(s.solve_warm(&qp).expect("valid"), QpStatus::Solved);
        let err = max_gap(&stacked(&s), &first);
        assert!(err < 1e-8, "seed {seed}: warm start moved {err:e}");
        assert!(s.info().iterations <= cold, "seed {seed}");
    }
    assert!(solvable >= 10, "only {solvable} of 20 solvable");
}

/// The same QPs at the penalties of an SQP's elastic mode, 1e3 to 1e6:
/// solved (`Solved` or, at the iteration limit, `AlmostSolved`), the row
/// violated by what the box leaves out, its multiplier at the penalty.
/// The multipliers of the bounds the row pushes against are of the
/// penalty's size too. (Up to 1e8 is asked of it; from Mehrotra's
/// starting point, the default for QPs with soft rows, 15 of the 17
/// solvable QPs pass at 1e7 and 16 at 1e8.)
#[test]
fn large_penalties_are_solved() {
    let mut solved = 0;
    for seed in 0..20u64 {
        for rho in [1e3, 1e4, 1e5, 1e6] {
            let (mut qp, top) = contradicting_row_qp(seed);
            let k = CONTRADICTING_STAGE;
            qp.stage_mut(k).penalty[0] = rho;
            let reference = clarabel_reference(&qp);
            if reference.status != clarabel::solver::SolverStatus::Solved {
                continue;
            }
            let (status, s) = solve(&qp);
            assert!(
                status.is_success(),
                "seed {seed}, ρ {rho:e}: {status:?} {:?}",
                s.info()
            );
            let sol = s.solution(k);
            let cv: f64 = sol.v.iter().sum();
            let slack = sol.slack_lg[0];
            assert!(
                slack >= 1.0 - 1e-6,
                "seed {seed}, ρ {rho:e}: violation {slack}"
            );
            assert!(
                (cv + slack - (top + 1.0)).abs() < 1e-6,
                "seed {seed}, ρ {rho:e}"
            );
            assert!(
                (sol.lam_lg[0] - rho).abs() <= 1e-6 * rho,
                "seed {seed}: multiplier {} at ρ = {rho:e}",
                sol.lam_lg[0]
            );
            solved += 1;
        }
    }
    assert!(solved >= 60, "only {solved} of 80 solvable");
}

/// At a large penalty the plain cold start's stationarity residual is the
/// penalty, and its first steps are cut short until the barrier has
/// grown; Mehrotra's point (the default for QPs with soft rows) starts
/// balanced. Over the solvable contradicting-row QPs at ρ = 1e5: 512
/// iterations from the plain point, 379 from Mehrotra's (612 and 355
/// with one step length for primal and dual variables).
#[test]
fn mehrotras_start_takes_fewer_iterations_at_a_large_penalty() {
    let (mut plain, mut mehrotra) = (0, 0);
    for seed in 0..20u64 {
        let (mut qp, _) = contradicting_row_qp(seed);
        qp.stage_mut(CONTRADICTING_STAGE).penalty[0] = 1e5;
        if clarabel_reference(&qp).status != clarabel::solver::SolverStatus::Solved {
            continue;
        }
        for (start, total) in [
            (ColdStart::Plain, &mut plain),
            (ColdStart::Auto, &mut mehrotra),
        ] {
            let (status, s) = solve_from(&qp, start);
            assert!(status.is_success(), "{start:?}, seed {seed}: {status:?}");
            *total += s.info().iterations;
        }
    }
    println!("ρ = 1e5: {plain} iterations from the plain start, {mehrotra} from Mehrotra's");
    assert!(4 * mehrotra < 3 * plain, "{mehrotra} against {plain}");
}

/// Separate primal and dual step lengths and the adaptive fraction to the
/// boundary each save iterations: over 400 random QPs (N = 20, four
/// states, two controls, two general rows), every one solved every way,
/// 5 310 iterations with one length and the fixed fraction, 5 015 with
/// separate lengths, 4 737 with the adaptive fraction too (the default).
#[test]
fn separate_step_lengths_and_the_adaptive_fraction_take_fewer_iterations() {
    let configurations = [
        (false, FractionRule::Fixed),
        (true, FractionRule::Fixed),
        (true, FractionRule::Auto),
    ];
    let mut totals = [0; 3];
    for seed in 0..400u64 {
        let qp = random_qp(5000 + seed, 20, 4, 2, 2);
        for ((split, rule), total) in configurations.iter().zip(&mut totals) {
            let settings = RiccatiSettings::default()
                .split_step(*split)
                .fraction_rule(*rule);
            let (status, s) = solve_with(&qp, settings);
            assert_eq!(status, QpStatus::Solved, "{split} {rule:?}, seed {seed}");
            *total += s.info().iterations;
        }
    }
    println!(
        "iterations: one length {}, separate {}, separate and adaptive {}",
        totals[0], totals[1], totals[2]
    );
    assert!(totals[1] < totals[0], "{totals:?}");
    assert!(totals[2] < totals[1], "{totals:?}");
    assert_eq!(
        RiccatiSettings::default(),
        RiccatiSettings::default()
            .split_step(true)
            .fraction_rule(FractionRule::Auto)
    );
}

#[test]
fn a_penalty_must_be_positive() {
    let mut s = RiccatiSolver::new(random_qp(2, 4, 2, 1, 1).dims(), RiccatiSettings::default())
        .expect("solver");
    for bad in [0.0, -1.0, f64::NAN] {
        let mut qp = random_qp(2, 4, 2, 1, 1);
        qp.stage_mut(2).penalty[0] = bad;
        let e = s.solve(&qp).expect_err("bad penalty");
        assert!(
            matches!(
                e,
                QpError::InvalidPenalty {
                    stage: 2,
                    index: 0,
                    ..
                }
            ),
            "{e}"
        );
    }
}

/// A QP stored by `tests/data/car_elastic_qp.json`: per stage its sizes and
/// data, `null` for an infinite bound or penalty.
fn stored_qp(json: &str) -> OcpQp {
    let data: serde_json::Value = serde_json::from_str(json).expect("stored QP");
    let stages = data["stages"].as_array().expect("stages");
    let size = |s: &serde_json::Value, key: &str| s[key].as_u64().expect("size") as usize;
    let dims = OcpQpDims::new(
        stages.iter().map(|s| size(s, "nx")).collect(),
        stages.iter().map(|s| size(s, "nu")).collect(),
        stages.iter().map(|s| size(s, "ng")).collect(),
    )
    .expect("dims");
    let mut qp = OcpQp::new(dims);
    for (k, s) in stages.iter().enumerate() {
        let st = qp.stage_mut(k);
        let fields: [(&str, &mut [f64], f64); 11] = [
            ("a", st.a, f64::NAN),
            ("b", st.b, f64::NAN),
            ("c", st.c, f64::NAN),
            ("h", st.h, f64::NAN),
            ("g", st.g, f64::NAN),
            ("d", st.d, f64::NAN),
            ("lg", st.lg, f64::NEG_INFINITY),
            ("ug", st.ug, f64::INFINITY),
            ("penalty", st.penalty, f64::INFINITY),
            ("lb", st.lb, f64::NEG_INFINITY),
            ("ub", st.ub, f64::INFINITY),
        ];
        for (key, target, missing) in fields {
            let values = s[key].as_array().expect("values");
            assert_eq!(values.len(), target.len(), "stage {k}: {key}");
            for (t, v) in target.iter_mut().zip(values) {
                *t = v.as_f64().unwrap_or(missing);
            }
        }
    }
    qp
}

/// An elastic QP of the SQP's real-time iteration on the car (curvature
/// form, N = 20, from (−0.3, −0.2, 2.0)), the four terminal rows soft at
/// ρ ≈ 582, recorded where the plain cold start ends in `NumericalError`
/// (`recede run --model car --solver sqp --iterations-per-step 3` with the
/// SQP's QPs started from the plain point: 71 of its elastic QPs so, each
/// solved from Mehrotra's point). With the SQP's settings (one step length,
/// the fixed fraction to the boundary) Mehrotra's point, which `Auto`
/// picks for a QP with soft rows, solves it to Clarabel's solution.
#[test]
fn the_cars_elastic_qp_needs_mehrotras_start() {
    let qp = stored_qp(include_str!("data/car_elastic_qp.json"));
    qp.validate().expect("valid stored QP");
    let reference = clarabel_reference(&qp);
    assert_eq!(reference.status, clarabel::solver::SolverStatus::Solved);
    let sqp_like = RiccatiSettings::default()
        .split_step(false)
        .fraction_rule(FractionRule::Fixed);
    let (status, plain) = solve_with(&qp, sqp_like.clone().cold_start(ColdStart::Plain));
    assert_eq!(status, QpStatus::NumericalError, "{:?}", plain.info());
    for start in [ColdStart::Auto, ColdStart::Mehrotra] {
        let (status, s) = solve_with(&qp, sqp_like.clone().cold_start(start));
        assert_eq!(status, QpStatus::Solved, "{start:?}: {:?}", s.info());
        let err = max_gap(&stacked(&s), &reference.x);
        assert!(err < 1e-6, "{start:?}: max |v − v_clarabel| = {err:e}");
        // The soft rows' cost `ρ (s_l + s_u)` with the stages'.
        let dims = qp.dims();
        let penalty: f64 = (0..=dims.horizon())
            .map(|k| {
                let (st, sol) = (qp.stage(k), s.solution(k));
                (0..dims.ng(k))
                    .filter(|&j| st.penalty[j].is_finite())
                    .map(|j| st.penalty[j] * (sol.slack_lg[j] + sol.slack_ug[j]))
                    .sum::<f64>()
            })
            .sum();
        let f = objective(&qp, &per_stage(&s)) + penalty;
        assert!(
            (f - reference.objective).abs() <= 1e-8 * (1.0 + f.abs()),
            "{start:?}: {f} vs Clarabel's {}",
            reference.objective
        );
    }
}
