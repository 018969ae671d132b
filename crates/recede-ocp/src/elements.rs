//! The element functions a transcription is assembled from, each an
//! [`AdFunction`] so that its exact Jacobian and Hessian come from AD.

use recede_models::Dynamics;
use recede_models::ad::AdFunction;
use recede_models::design::{Design, TerminalSet};
use recede_models::integrate::{rk4_integrate, rk4_scratch_len};
use recede_models::scalar::Scalar;

use crate::ocp::Ocp;
use crate::radau::Radau;

/// The kinds of element; each has its own AD workspace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ElemKind {
    /// Shooting interval `(x_k, u_k) ↦ (∫L, −F(x_k, u_k))` by RK4 on the
    /// model augmented with its running cost.
    Interval = 0,
    /// Radau interval `(u_k, X_1..X_d) ↦ (h Σ w_i L_i, −h f(X_i, u_k))`.
    Collocation = 1,
    /// Obstacle constraints at a node.
    Path = 2,
    /// `(x_N, p) ↦ (W, eq, ineq)` of the terminal branch, `p` its terminal
    /// parameters.
    Terminal = 3,
    /// Single shooting: (all controls, p) ↦ (total cost, path rows,
    /// terminal rows).
    Rollout = 4,
}

pub(crate) const KINDS: usize = 5;

/// One element function, borrowed from its NLP for one call.
pub(crate) struct ElementFn<'a, D> {
    pub ocp: &'a Ocp<D>,
    pub radau: Option<&'a Radau>,
    pub x0: &'a [f64],
    pub t0: f64,
    pub branch: usize,
    pub kind: ElemKind,
    pub k: usize,
}

impl<D: Design> ElementFn<'_, D> {
    fn nx(&self) -> usize {
        self.ocp.model().nx()
    }
    fn nu(&self) -> usize {
        self.ocp.model().nu()
    }
    fn degree(&self) -> usize {
        self.radau.map_or(0, Radau::degree)
    }
    fn terminal_rows(&self) -> usize {
        let b = self.ocp.design().terminal_set().branches()[self.branch];
        b.n_eq + b.n_ineq
    }
    fn terminal_params(&self) -> usize {
        self.ocp.design().terminal_set().branches()[self.branch].n_param
    }

    /// One interval of RK4 on `(x, q)` with `q̇ = L`, in place.
    fn integrate_interval<S: Scalar>(&self, k: usize, aug: &mut [S], u: &[S], scratch: &mut [S]) {
        let (nx, d) = (self.nx(), self.ocp.design());
        let steps = self.ocp.substeps();
        let h = self.ocp.interval_length() / steps as f64;
        let t = self.t0 + self.ocp.interval_length() * k as f64;
        rk4_integrate(
            |t, s: &[S], ds: &mut [S]| {
                let ts = S::cst(t);
                d.model().rhs(ts, &s[..nx], u, &mut ds[..nx]);
                ds[nx] = d.running_cost(ts, &s[..nx], u);
            },
            t,
            h,
            steps,
            aug,
            scratch,
        );
    }

    fn obstacles<S: Scalar>(&self, x: &[S], out: &mut [S]) {
        for (o, ob) in out.iter_mut().zip(self.ocp.obstacles()) {
            let (dx, dy) = (x[0] - ob.cx, x[1] - ob.cy);
            *o = dx * dx + dy * dy - ob.radius * ob.radius;
        }
    }

    /// `W(x_N, p)` and the branch rows, `p` the terminal parameters.
    fn terminal<S: Scalar>(&self, x: &[S], p: &[S], cost: &mut S, rows: &mut [S]) {
        let d = self.ocp.design();
        let b = d.terminal_set().branches()[self.branch];
        *cost = d.terminal_cost(self.branch, S::cst(self.t0 + self.ocp.horizon()), x, p);
        let (eq, ineq) = rows.split_at_mut(b.n_eq);
        d.terminal_set()
            .branch_constraints(self.branch, x, p, eq, ineq);
    }
}

impl<D: Design> AdFunction for ElementFn<'_, D> {
    fn n_in(&self) -> usize {
        let (nx, nu) = (self.nx(), self.nu());
        match self.kind {
            ElemKind::Interval => nx + nu,
            ElemKind::Collocation => nu + self.degree() * nx,
            ElemKind::Path => nx,
            ElemKind::Terminal => nx + self.terminal_params(),
            ElemKind::Rollout => self.ocp.intervals() * nu + self.terminal_params(),
        }
    }

    fn n_out(&self) -> usize {
        let n_obs = self.ocp.obstacles().len();
        match self.kind {
            ElemKind::Interval => 1 + self.nx(),
            ElemKind::Collocation => 1 + self.degree() * self.nx(),
            ElemKind::Path => n_obs,
            ElemKind::Terminal => 1 + self.terminal_rows(),
            ElemKind::Rollout => 1 + self.ocp.intervals() * n_obs + self.terminal_rows(),
        }
    }

    fn scratch_len(&self) -> usize {
        let nx = self.nx();
        match self.kind {
            ElemKind::Interval | ElemKind::Rollout => nx + 1 + rk4_scratch_len(nx + 1),
            ElemKind::Collocation => nx,
            ElemKind::Path | ElemKind::Terminal => 0,
        }
    }

    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], scratch: &mut [S]) {
        let (nx, nu) = (self.nx(), self.nu());
        match self.kind {
            ElemKind::Interval => {
                let (aug, rest) = scratch.split_at_mut(nx + 1);
                aug[..nx].copy_from_slice(&z[..nx]);
                aug[nx] = S::zero();
                self.integrate_interval(self.k, aug, &z[nx..], rest);
                out[0] = aug[nx];
                for c in 0..nx {
                    out[1 + c] = -aug[c];
                }
            }
            ElemKind::Collocation => {
                let (Some(radau), d) = (self.radau, self.ocp.design()) else {
                    return;
                };
                let h = self.ocp.interval_length();
                let u = &z[..nu];
                let f = &mut scratch[..nx];
                let mut cost = S::zero();
                for (i, (&tau, &w)) in radau.nodes.iter().zip(&radau.weights).enumerate() {
                    let t = S::cst(self.t0 + (self.k as f64 + tau) * h);
                    let xi = &z[nu + i * nx..nu + (i + 1) * nx];
                    d.model().rhs(t, xi, u, f);
                    for c in 0..nx {
                        out[1 + i * nx + c] = -f[c] * h;
                    }
                    cost += d.running_cost(t, xi, u) * (h * w);
                }
                out[0] = cost;
            }
            ElemKind::Path => self.obstacles(z, out),
            ElemKind::Terminal => {
                let (cost, rows) = out.split_at_mut(1);
                self.terminal(&z[..nx], &z[nx..], &mut cost[0], rows);
            }
            ElemKind::Rollout => {
                let n_obs = self.ocp.obstacles().len();
                let (aug, rest) = scratch.split_at_mut(nx + 1);
                for (a, &x) in aug.iter_mut().zip(self.x0) {
                    *a = S::cst(x);
                }
                // Each interval's cost from zero, summed in order: the
                // numbers the interval elements of the adjoint sweep give.
                let mut running = S::zero();
                for k in 0..self.ocp.intervals() {
                    aug[nx] = S::zero();
                    self.integrate_interval(k, aug, &z[k * nu..(k + 1) * nu], rest);
                    running += aug[nx];
                    let start = 1 + k * n_obs;
                    self.obstacles(&aug[..nx], &mut out[start..start + n_obs]);
                }
                let (cost, rows) = out.split_at_mut(1);
                let rows = &mut rows[self.ocp.intervals() * n_obs..];
                let mut w = S::zero();
                let params = &z[self.ocp.intervals() * nu..];
                self.terminal(&aug[..nx], params, &mut w, rows);
                cost[0] = running + w;
            }
        }
    }
}
