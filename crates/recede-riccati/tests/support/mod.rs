//! Test support: random OCP-QPs with a known feasible point, the same QP
//! stacked for Clarabel, a dense KKT solve, and the textbook Riccati
//! recursion.
#![allow(dead_code, clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use recede_riccati::{OcpQp, OcpQpDims};

/// A random QP: `H_k = M Mᵀ + εI`, random dynamics, and bounds around a
/// rolled-out trajectory `v*` (so it is feasible), some of them tight
/// enough to be active at the optimum.
pub fn random_qp(seed: u64, n: usize, nx: usize, nu: usize, ng: usize) -> OcpQp {
    let mut rng = StdRng::seed_from_u64(seed);
    let dims = OcpQpDims::uniform(n, nx, nu, ng).expect("dims");
    let mut qp = OcpQp::new(dims.clone());
    let mut x: Vec<f64> = vec![];
    for k in 0..=n {
        let (nxk, nuk, nv) = (dims.nx(k), dims.nu(k), dims.nv(k));
        let nx1 = if k < n { dims.nx(k + 1) } else { 0 };
        let s = qp.stage_mut(k);
        // Cost.
        let mut m = vec![0.0; nv * nv];
        m.iter_mut().for_each(|v| *v = rng.random_range(-1.0..1.0));
        for i in 0..nv {
            for j in 0..nv {
                s.h[i * nv + j] = (0..nv).map(|l| m[i * nv + l] * m[j * nv + l]).sum::<f64>();
            }
            s.h[i * nv + i] += 0.1;
        }
        s.g.iter_mut()
            .for_each(|v| *v = rng.random_range(-2.0..2.0));
        // Dynamics.
        for (i, a) in s.a.iter_mut().enumerate() {
            let (r, c) = (i / nxk.max(1), i % nxk.max(1));
            *a = if r == c { 1.0 } else { 0.0 } + rng.random_range(-0.3..0.3);
        }
        s.b.iter_mut()
            .for_each(|v| *v = rng.random_range(-1.0..1.0));
        s.c.iter_mut()
            .for_each(|v| *v = rng.random_range(-0.5..0.5));
        // A feasible point: u* random, x* from the rollout.
        let u: Vec<f64> = (0..nuk).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut v = u.clone();
        v.extend_from_slice(&x);
        let next: Vec<f64> = (0..nx1)
            .map(|i| {
                s.c[i]
                    + (0..nxk).map(|j| s.a[i * nxk + j] * x[j]).sum::<f64>()
                    + (0..nuk).map(|j| s.b[i * nuk + j] * u[j]).sum::<f64>()
            })
            .collect();
        for i in 0..nv {
            let kind = rng.random_range(0..4);
            if kind >= 1 {
                s.lb[i] = v[i] - rng.random_range(0.0..0.5);
            }
            if kind >= 2 {
                s.ub[i] = v[i] + rng.random_range(0.0..0.5);
            }
        }
        s.d.iter_mut()
            .for_each(|c| *c = rng.random_range(-1.0..1.0));
        for j in 0..ng {
            let cv: f64 = (0..nv).map(|l| s.d[j * nv + l] * v[l]).sum();
            match rng.random_range(0..3) {
                0 => s.lg[j] = cv - rng.random_range(0.0..0.3),
                1 => s.ug[j] = cv + rng.random_range(0.0..0.3),
                _ => {
                    s.lg[j] = cv - rng.random_range(0.0..0.3);
                    s.ug[j] = cv + rng.random_range(0.0..0.3);
                }
            }
        }
        x = next;
    }
    qp
}

/// The stacked variables' offsets: stage `k` starts at `offsets[k]`.
pub fn offsets(dims: &OcpQpDims) -> Vec<usize> {
    let mut o = vec![0];
    for k in 0..=dims.horizon() {
        o.push(o[k] + dims.nv(k));
    }
    o
}

/// What Clarabel finds for the stacked QP.
pub struct Reference {
    pub status: SolverStatus,
    /// The stages' variables, stacked.
    pub x: Vec<f64>,
    /// The soft rows' violations `(stage, row, s_l, s_u)`, in stage order.
    pub slacks: Vec<(usize, usize, f64, f64)>,
    pub objective: f64,
}

fn csc(nrows: usize, ncols: usize, dense: &[Vec<f64>], upper: bool) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let mut rowval = vec![];
    let mut nzval = vec![];
    for c in 0..ncols {
        for (r, row) in dense.iter().enumerate().take(nrows) {
            if row[c] != 0.0 && (!upper || r <= c) {
                rowval.push(r);
                nzval.push(row[c]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(nrows, ncols, colptr, rowval, nzval)
}

/// Solves `qp` with Clarabel (dynamics in the zero cone, finite bounds in
/// the nonnegative cone), to 1e-13: at 1e-11 its solution of a QP with a
/// nearly active bound (seed 116) is 1.6e-7 off the optimum it reaches at
/// 1e-13. A soft row's violations are two more variables `s_l, s_u ≥ 0`
/// with cost `ρ (s_l + s_u)`, after the stages' variables.
pub fn clarabel_reference(qp: &OcpQp) -> Reference {
    let dims = qp.dims();
    let n = dims.horizon();
    let off = offsets(dims);
    let nstage = off[n + 1];
    let mut soft = vec![];
    for k in 0..=n {
        for (j, p) in qp.stage(k).penalty.iter().enumerate() {
            if p.is_finite() {
                soft.push((k, j));
            }
        }
    }
    let nvar = nstage + 2 * soft.len();
    // Column of (stage, row)'s s_l (s_u follows it).
    let slack_col = |k: usize, j: usize| {
        soft.iter()
            .position(|&e| e == (k, j))
            .map(|i| nstage + 2 * i)
    };
    let mut p = vec![vec![0.0; nvar]; nvar];
    let mut q = vec![0.0; nvar];
    let mut eq_rows: Vec<(Vec<f64>, f64)> = vec![];
    let mut ineq_rows: Vec<(Vec<f64>, f64)> = vec![];
    for k in 0..=n {
        let s = qp.stage(k);
        let (nu, nx, nv, ng) = (dims.nu(k), dims.nx(k), dims.nv(k), dims.ng(k));
        for i in 0..nv {
            q[off[k] + i] = s.g[i];
            for j in 0..nv {
                p[off[k] + i][off[k] + j] = s.h[i * nv + j];
            }
        }
        if k < n {
            // x_{k+1} − A x − B u = b  →  Ax + s = b form.
            for i in 0..dims.nx(k + 1) {
                let mut row = vec![0.0; nvar];
                row[off[k + 1] + dims.nu(k + 1) + i] = 1.0;
                for j in 0..nx {
                    row[off[k] + nu + j] -= s.a[i * nx + j];
                }
                for j in 0..nu {
                    row[off[k] + j] -= s.b[i * nu + j];
                }
                eq_rows.push((row, s.c[i]));
            }
        }
        for i in 0..nv {
            let mut row = vec![0.0; nvar];
            row[off[k] + i] = 1.0;
            if s.ub[i].is_finite() {
                ineq_rows.push((row.clone(), s.ub[i]));
            }
            if s.lb[i].is_finite() {
                row[off[k] + i] = -1.0;
                ineq_rows.push((row, -s.lb[i]));
            }
        }
        for j in 0..ng {
            let mut row = vec![0.0; nvar];
            for l in 0..nv {
                row[off[k] + l] = s.d[j * nv + l];
            }
            let col = slack_col(k, j);
            if s.ug[j].is_finite() {
                let mut upper = row.clone();
                if let Some(c) = col {
                    upper[c + 1] = -1.0;
                }
                ineq_rows.push((upper, s.ug[j]));
            }
            if s.lg[j].is_finite() {
                let mut lower: Vec<f64> = row.iter().map(|v| -v).collect();
                if let Some(c) = col {
                    lower[c] = -1.0;
                }
                ineq_rows.push((lower, -s.lg[j]));
            }
            if let Some(c) = col {
                q[c] = s.penalty[j];
                q[c + 1] = s.penalty[j];
                for side in [c, c + 1] {
                    let mut nonneg = vec![0.0; nvar];
                    nonneg[side] = -1.0;
                    ineq_rows.push((nonneg, 0.0));
                }
            }
        }
    }
    let (ne, ni) = (eq_rows.len(), ineq_rows.len());
    let rows: Vec<Vec<f64>> = eq_rows
        .iter()
        .chain(&ineq_rows)
        .map(|r| r.0.clone())
        .collect();
    let b: Vec<f64> = eq_rows.iter().chain(&ineq_rows).map(|r| r.1).collect();
    let a = csc(ne + ni, nvar, &rows, false);
    let pm = csc(nvar, nvar, &p, true);
    let mut cones = vec![];
    if ne > 0 {
        cones.push(SupportedConeT::ZeroConeT(ne));
    }
    if ni > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(ni));
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-13)
        .tol_gap_rel(1e-13)
        .tol_feas(1e-13)
        .max_iter(500)
        .build()
        .expect("settings");
    let mut solver = DefaultSolver::new(&pm, &q, &a, &b, &cones, settings).expect("clarabel");
    solver.solve();
    let x = solver.solution.x.clone();
    let objective = solver.solution.obj_val;
    let slacks = soft
        .iter()
        .enumerate()
        .map(|(i, &(k, j))| (k, j, x[nstage + 2 * i], x[nstage + 2 * i + 1]))
        .collect();
    Reference {
        status: solver.solution.status,
        x: x[..nstage].to_vec(),
        slacks,
        objective,
    }
}

/// `½ vᵀHv + gᵀv` summed over the stages.
pub fn objective(qp: &OcpQp, v: &[Vec<f64>]) -> f64 {
    let dims = qp.dims();
    (0..=dims.horizon())
        .map(|k| {
            let (s, nv) = (qp.stage(k), dims.nv(k));
            let mut f = 0.0;
            for i in 0..nv {
                f += s.g[i] * v[k][i];
                for j in 0..nv {
                    f += 0.5 * v[k][i] * s.h[i * nv + j] * v[k][j];
                }
            }
            f
        })
        .sum()
}

/// Solves the square system `m x = rhs` by Gaussian elimination with
/// partial pivoting.
pub fn dense_solve(mut m: Vec<Vec<f64>>, mut rhs: Vec<f64>) -> Vec<f64> {
    let n = rhs.len();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))
            .expect("rows");
        m.swap(c, p);
        rhs.swap(c, p);
        for r in c + 1..n {
            let f = m[r][c] / m[c][c];
            if f != 0.0 {
                for j in c..n {
                    m[r][j] -= f * m[c][j];
                }
                rhs[r] -= f * rhs[c];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|j| m[r][j] * x[j]).sum();
        x[r] = (rhs[r] - s) / m[r][r];
    }
    x
}

/// The solution of the equality-constrained QP (bounds ignored) from its
/// full KKT system `[H Eᵀ; E 0]`.
pub fn equality_qp_solution(qp: &OcpQp) -> Vec<f64> {
    let dims = qp.dims();
    let n = dims.horizon();
    let off = offsets(dims);
    let nvar = off[n + 1];
    let neq: usize = (1..=n).map(|k| dims.nx(k)).sum();
    let size = nvar + neq;
    let mut m = vec![vec![0.0; size]; size];
    let mut rhs = vec![0.0; size];
    let mut row = nvar;
    for k in 0..=n {
        let s = qp.stage(k);
        let (nu, nx, nv) = (dims.nu(k), dims.nx(k), dims.nv(k));
        for i in 0..nv {
            rhs[off[k] + i] = -s.g[i];
            for j in 0..nv {
                m[off[k] + i][off[k] + j] = s.h[i * nv + j];
            }
        }
        if k < n {
            for i in 0..dims.nx(k + 1) {
                let mut e = vec![(off[k + 1] + dims.nu(k + 1) + i, 1.0)];
                e.extend((0..nx).map(|j| (off[k] + nu + j, -s.a[i * nx + j])));
                e.extend((0..nu).map(|j| (off[k] + j, -s.b[i * nu + j])));
                for (c, v) in e {
                    m[row][c] = v;
                    m[c][row] = v;
                }
                rhs[row] = s.c[i];
                row += 1;
            }
        }
    }
    dense_solve(m, rhs)[..nvar].to_vec()
}

/// The Hessian of `qp` plus `delta I`, reduced to the null space of its
/// dynamics: `Zᵀ (H + δ I) Z` with `Z` the stacked `(u, x)` response to
/// each free variable (every control, and `x_0` when it is a variable).
pub fn reduced_hessian(qp: &OcpQp, delta: f64) -> Vec<Vec<f64>> {
    let dims = qp.dims();
    let n = dims.horizon();
    let off = offsets(dims);
    let nvar = off[n + 1];
    let mut free = vec![];
    for k in 0..=n {
        free.extend((0..dims.nu(k)).map(|i| (k, i)));
        if k == 0 {
            free.extend((0..dims.nx(0)).map(|i| (0, dims.nu(0) + i)));
        }
    }
    let columns: Vec<Vec<f64>> = free
        .iter()
        .map(|&(k0, i0)| {
            let mut z = vec![0.0; nvar];
            z[off[k0] + i0] = 1.0;
            for k in k0..n {
                let s = qp.stage(k);
                let (nu, nx) = (dims.nu(k), dims.nx(k));
                for r in 0..dims.nx(k + 1) {
                    let mut x = 0.0;
                    for j in 0..nx {
                        x += s.a[r * nx + j] * z[off[k] + nu + j];
                    }
                    for j in 0..nu {
                        x += s.b[r * nu + j] * z[off[k] + j];
                    }
                    z[off[k + 1] + dims.nu(k + 1) + r] = x;
                }
            }
            z
        })
        .collect();
    let hz: Vec<Vec<f64>> = columns
        .iter()
        .map(|z| {
            let mut out = vec![0.0; nvar];
            for k in 0..=n {
                let (h, nv) = (&qp.stage(k).h, dims.nv(k));
                for a in 0..nv {
                    out[off[k] + a] = delta * z[off[k] + a]
                        + (0..nv).map(|b| h[a * nv + b] * z[off[k] + b]).sum::<f64>();
                }
            }
            out
        })
        .collect();
    columns
        .iter()
        .map(|zi| {
            hz.iter()
                .map(|hzj| zi.iter().zip(hzj).map(|(a, b)| a * b).sum())
                .collect()
        })
        .collect()
}

/// Whether the symmetric matrix `m` is positive definite (a dense Cholesky
/// factorisation with pivots above `1e-10` times the largest diagonal).
pub fn positive_definite(m: &[Vec<f64>]) -> bool {
    let n = m.len();
    let scale = (0..n).fold(0.0_f64, |s, i| s.max(m[i][i].abs())).max(1.0);
    let mut l = vec![vec![0.0; n]; n];
    for j in 0..n {
        let d = m[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if d <= 1e-10 * scale {
            return false;
        }
        l[j][j] = d.sqrt();
        for i in j + 1..n {
            l[i][j] = (m[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / l[j][j];
        }
    }
    true
}
