//! The discrete LQ reference of the linear-quadratic OCP tests (double
//! integrator), shared by every backend's tests.
//!
//! The discrete LQ data are computed here independently of the NLP
//! assembly: the one-step map and the stage cost of RK4 by probing the
//! integrator with unit vectors (both are exactly linear / quadratic), those
//! of Radau collocation by solving its linear stage equations with the
//! scheme's nodes, differentiation matrix and weights.

use recede_models::DoubleIntegrator;
use recede_models::design::QuadraticDesign;
use recede_models::integrate::{rk4_integrate, rk4_scratch_len};
use recede_nlp::{Solution, Solver, Status};
use recede_ocp::{Ocp, OcpNlp, Radau, Transcription};

pub const NX: usize = 2;
pub const A: [[f64; 2]; 2] = [[0.0, 1.0], [0.0, 0.0]];
pub const B: [f64; 2] = [0.0, 1.0];
pub const Q: [f64; 2] = [1.0, 0.5];
pub const R: f64 = 0.2;
pub const P: [f64; 2] = [3.0, 3.0];
pub const T: f64 = 3.0;
pub const N: usize = 15;
pub const X0: [f64; 2] = [1.0, -0.5];

/// One step (x, u) ↦ (x⁺, stage cost) of a transcription's discretisation.
pub type Step = dyn Fn(&[f64; 2], f64) -> ([f64; 2], f64);

pub fn rk4_step(h: f64, substeps: usize) -> Box<Step> {
    Box::new(move |x, u| {
        let mut z = vec![x[0], x[1], 0.0];
        let mut scratch = vec![0.0; rk4_scratch_len(3)];
        rk4_integrate(
            |_t, s: &[f64], ds: &mut [f64]| {
                ds[0] = A[0][0] * s[0] + A[0][1] * s[1] + B[0] * u;
                ds[1] = A[1][0] * s[0] + A[1][1] * s[1] + B[1] * u;
                ds[2] = Q[0] * s[0] * s[0] + Q[1] * s[1] * s[1] + R * u * u;
            },
            0.0,
            h / substeps as f64,
            substeps,
            &mut z,
            &mut scratch,
        );
        ([z[0], z[1]], z[2])
    })
}

/// Solves the dense system `m y = b` by Gaussian elimination.
fn solve(mut m: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
            .unwrap();
        m.swap(c, p);
        b.swap(c, p);
        let (pivot_row, pivot_b) = (m[c].clone(), b[c]);
        for (row, br) in m.iter_mut().zip(b.iter_mut()).skip(c + 1) {
            let f = row[c] / pivot_row[c];
            for (x, p) in row[c..].iter_mut().zip(&pivot_row[c..]) {
                *x -= f * p;
            }
            *br -= f * pivot_b;
        }
    }
    let mut y = vec![0.0; n];
    for r in (0..n).rev() {
        y[r] = (b[r] - (r + 1..n).map(|k| m[r][k] * y[k]).sum::<f64>()) / m[r][r];
    }
    y
}

pub fn radau_step(h: f64, degree: usize) -> Box<Step> {
    let rd = Radau::new(degree);
    Box::new(move |x, u| {
        // Σ_{j>=1} D_ij X_j − h A X_i = −D_i0 x + h B u, i = 1..d.
        let d = degree;
        let n = d * NX;
        let mut m = vec![vec![0.0; n]; n];
        let mut b = vec![0.0; n];
        for i in 0..d {
            for c in 0..NX {
                let row = i * NX + c;
                for j in 1..=d {
                    m[row][(j - 1) * NX + c] += rd.diff[i * (d + 1) + j];
                }
                for c2 in 0..NX {
                    m[row][i * NX + c2] -= h * A[c][c2];
                }
                b[row] = -rd.diff[i * (d + 1)] * x[c] + h * B[c] * u;
            }
        }
        let xs = solve(m, b);
        let cost: f64 = (0..d)
            .map(|i| {
                let xi = &xs[i * NX..(i + 1) * NX];
                h * rd.weights[i] * (Q[0] * xi[0] * xi[0] + Q[1] * xi[1] * xi[1] + R * u * u)
            })
            .sum();
        ([xs[(d - 1) * NX], xs[(d - 1) * NX + 1]], cost)
    })
}

/// Riccati recursion on the step's linear map and quadratic stage cost;
/// returns the optimal value and controls from X0.
pub fn riccati(step: &Step) -> (f64, Vec<f64>) {
    // Linear map by unit vectors, quadratic form by polarisation.
    let basis = |i: usize| -> ([f64; 2], f64) {
        match i {
            0 => ([1.0, 0.0], 0.0),
            1 => ([0.0, 1.0], 0.0),
            _ => ([0.0, 0.0], 1.0),
        }
    };
    let mut phi = [[0.0; 3]; 2]; // columns x1, x2, u
    let mut mq = [[0.0; 3]; 3];
    for i in 0..3 {
        let (x, u) = basis(i);
        let (xn, c) = step(&x, u);
        phi[0][i] = xn[0];
        phi[1][i] = xn[1];
        mq[i][i] = c;
    }
    for i in 0..3 {
        for j in 0..i {
            let (xi, ui) = basis(i);
            let (xj, uj) = basis(j);
            let (_, c) = step(&[xi[0] + xj[0], xi[1] + xj[1]], ui + uj);
            mq[i][j] = 0.5 * (c - mq[i][i] - mq[j][j]);
            mq[j][i] = mq[i][j];
        }
    }
    let mut p = [[P[0], 0.0], [0.0, P[1]]];
    let mut gains = Vec::new();
    for _ in 0..N {
        // H = M + [Φ Γ]ᵀ P [Φ Γ], a 3 × 3 matrix over (x1, x2, u).
        let mut hm = mq;
        for a in 0..3 {
            for b in 0..3 {
                for r in 0..2 {
                    for s in 0..2 {
                        hm[a][b] += phi[r][a] * p[r][s] * phi[s][b];
                    }
                }
            }
        }
        let k = [hm[2][0] / hm[2][2], hm[2][1] / hm[2][2]];
        for r in 0..2 {
            for s in 0..2 {
                p[r][s] = hm[r][s] - hm[r][2] * k[s];
            }
        }
        gains.push(k);
    }
    gains.reverse();
    let value =
        X0[0] * (p[0][0] * X0[0] + p[0][1] * X0[1]) + X0[1] * (p[1][0] * X0[0] + p[1][1] * X0[1]);
    let mut x = X0;
    let mut us = Vec::new();
    for k in gains {
        let u = -(k[0] * x[0] + k[1] * x[1]);
        us.push(u);
        x = step(&x, u).0;
    }
    (value, us)
}

/// The LQ OCP.
pub type LqOcp = Ocp<QuadraticDesign<DoubleIntegrator>>;
/// Each transcription with the step of its own discretisation.
pub type Cases = Vec<(Transcription, Box<Step>)>;

/// The LQ OCP with `substeps` RK4 steps per interval, and its cases.
pub fn cases(substeps: usize) -> (LqOcp, Cases) {
    let model = DoubleIntegrator::new(f64::INFINITY).unwrap();
    let design = QuadraticDesign::new(model, Q.to_vec(), vec![R], P.to_vec(), T).unwrap();
    let h = T / N as f64;
    let ocp = Ocp::new(design, N)
        .unwrap()
        .with_substeps(substeps)
        .unwrap();
    let cases: Cases = vec![
        (Transcription::SingleShooting, rk4_step(h, substeps)),
        (Transcription::MultipleShooting, rk4_step(h, substeps)),
        (Transcription::COLLOCATION, radau_step(h, 3)),
        (Transcription::Collocation { degree: 1 }, radau_step(h, 1)),
    ];
    (ocp, cases)
}

/// Solves the LQ OCP with `solver` through every transcription (1 and 3
/// RK4 substeps) and asserts `Solved`, the Riccati value to `value_tol`
/// (relative) and the Riccati controls to `control_tol`; `check` sees each
/// transcription's solution for backend-specific assertions.
pub fn assert_matches_riccati<S: Solver>(
    solver: &mut S,
    value_tol: f64,
    control_tol: f64,
    mut check: impl FnMut(Transcription, &Solution, &S),
) {
    for substeps in [1, 3] {
        let (ocp, cases) = cases(substeps);
        for (t, step) in cases {
            let (value, controls) = riccati(step.as_ref());
            let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &X0).unwrap();
            let sol = solver.solve(&mut nlp, None).unwrap();
            assert_eq!(sol.status, Status::Solved, "{}", t.name());
            assert!(
                (sol.objective - value).abs() <= value_tol * value,
                "{}: {} vs Riccati {value}",
                t.name(),
                sol.objective
            );
            let got = nlp.controls(&sol.z);
            for (k, (a, b)) in got.iter().zip(&controls).enumerate() {
                assert!(
                    (a - b).abs() <= control_tol * (1.0 + b.abs()),
                    "{}: u[{k}] = {a} vs Riccati {b}",
                    t.name()
                );
            }
            check(t, &sol, &*solver);
        }
    }
}
