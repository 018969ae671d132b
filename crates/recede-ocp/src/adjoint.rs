//! Single shooting's derivatives by the discrete adjoint of its rollout.
//!
//! Single shooting is one element `(u_0..u_{N−1}, p) ↦ (cost, path rows,
//! terminal rows)` whose inputs grow with `N`; forward-mode AD over it
//! costs one rollout per input, `O(N²)` per Jacobian. The rollout is a chain
//! of interval maps `x_{k+1} = F_k(x_k, u_k)`, `c_k = ∫L`, so:
//!
//! - a forward pass evaluates each interval with its small Jacobian
//!   `∂(c_k, x_{k+1}) / ∂(x_k, u_k)` (vector duals, one sweep), the path
//!   rows at each node and the terminal element with theirs;
//! - a backward pass per output row carries its adjoint `μ_k = ∂row/∂x_k`
//!   from the row's node to the start: `∂row/∂u_k = [σ ∂c_k/∂u + (∂x_{k+1}/∂u)ᵀ μ_{k+1}]`,
//!   `μ_k = σ ∂c_k/∂x + (∂x_{k+1}/∂x)ᵀ μ_{k+1}` (`σ = 1` on the cost row,
//!   whose value holds every `c_k`, else 0).
//!
//! A gradient costs one forward pass and one `O(N)` backward pass; values
//! are the same numbers the element's own evaluation gives, bit for bit
//! (the same interval, path and terminal code in the same order).

use recede_models::Dynamics;
use recede_models::ad::AdWorkspace;
use recede_models::design::{Design, TerminalSet};

use crate::elements::{ElemKind, ElementFn};
use crate::ocp::Ocp;

/// The buffers of one rollout's forward and backward passes, sized once.
#[derive(Debug, Clone, Default)]
pub(crate) struct RolloutSweep {
    nx: usize,
    nu: usize,
    intervals: usize,
    n_obs: usize,
    n_param: usize,
    n_term: usize,
    /// Node states `x_0..x_N`, one after another.
    states: Vec<f64>,
    /// Per interval: `(c_k, −x_{k+1})`.
    interval_out: Vec<f64>,
    /// Per interval: its Jacobian, row-major `(1 + nx) × (nx + nu)`.
    interval_jac: Vec<f64>,
    /// Per node `1..=N`: the path rows.
    path_out: Vec<f64>,
    /// Per node `1..=N`: their Jacobian, `n_obs × nx`.
    path_jac: Vec<f64>,
    /// `(W, terminal rows)`.
    terminal_out: Vec<f64>,
    /// Their Jacobian, `(1 + n_term) × (nx + n_param)`.
    terminal_jac: Vec<f64>,
    zin: Vec<f64>,
    adjoint: Vec<f64>,
    next: Vec<f64>,
    /// Interval, path and terminal workspaces.
    workspaces: [AdWorkspace; 3],
}

/// Everything an element function needs but its kind and interval.
pub(crate) struct Context<'a, D> {
    pub ocp: &'a Ocp<D>,
    pub x0: &'a [f64],
    pub t0: f64,
    pub branch: usize,
}

impl<'a, D: Design> Context<'a, D> {
    fn element(&self, kind: ElemKind, k: usize) -> ElementFn<'a, D> {
        ElementFn {
            ocp: self.ocp,
            radau: None,
            x0: self.x0,
            t0: self.t0,
            branch: self.branch,
            kind,
            k,
        }
    }
}

impl RolloutSweep {
    /// Buffers for single shooting of `ctx`'s OCP on its branch.
    pub(crate) fn new<D: Design>(ctx: &Context<'_, D>) -> Self {
        let ocp = ctx.ocp;
        let (nx, nu) = (ocp.model().nx(), ocp.model().nu());
        let intervals = ocp.intervals();
        let n_obs = ocp.obstacles().len();
        let info = ocp.design().terminal_set().branches()[ctx.branch];
        let (n_param, n_term) = (info.n_param, info.n_eq + info.n_ineq);
        let workspaces = [
            AdWorkspace::for_function(&ctx.element(ElemKind::Interval, 0)),
            if n_obs > 0 {
                AdWorkspace::for_function(&ctx.element(ElemKind::Path, 1))
            } else {
                AdWorkspace::default()
            },
            AdWorkspace::for_function(&ctx.element(ElemKind::Terminal, intervals)),
        ];
        Self {
            nx,
            nu,
            intervals,
            n_obs,
            n_param,
            n_term,
            states: vec![0.0; (intervals + 1) * nx],
            interval_out: vec![0.0; intervals * (1 + nx)],
            interval_jac: vec![0.0; intervals * (1 + nx) * (nx + nu)],
            path_out: vec![0.0; intervals * n_obs],
            path_jac: vec![0.0; intervals * n_obs * nx],
            terminal_out: vec![0.0; 1 + n_term],
            terminal_jac: vec![0.0; (1 + n_term) * (nx + n_param)],
            zin: vec![0.0; nx + nu.max(n_param)],
            adjoint: vec![0.0; nx],
            next: vec![0.0; nx],
            workspaces,
        }
    }

    /// The rollout element's outputs at `z = (u_0..u_{N−1}, p)` into `out`
    /// and, with `jac`, its Jacobian (row-major `n_out × n_in`).
    pub(crate) fn evaluate<D: Design>(
        &mut self,
        ctx: &Context<'_, D>,
        z: &[f64],
        out: &mut [f64],
        jac: Option<&mut [f64]>,
    ) {
        let with_jacobian = jac.is_some();
        self.forward(ctx, z, with_jacobian);
        let (nx, n_int, n_obs) = (self.nx, self.intervals, self.n_obs);
        let mut running = 0.0;
        for k in 0..n_int {
            running += self.interval_out[k * (1 + nx)];
        }
        out[0] = running + self.terminal_out[0];
        out[1..1 + n_int * n_obs].copy_from_slice(&self.path_out);
        out[1 + n_int * n_obs..].copy_from_slice(&self.terminal_out[1..]);
        if let Some(jac) = jac {
            self.backward(jac);
        }
    }

    /// The forward pass: states, interval costs, path and terminal rows,
    /// and with `jacobians` each piece's Jacobian.
    fn forward<D: Design>(&mut self, ctx: &Context<'_, D>, z: &[f64], jacobians: bool) {
        let (nx, nu, n_obs) = (self.nx, self.nu, self.n_obs);
        self.states[..nx].copy_from_slice(ctx.x0);
        let [interval_ws, path_ws, terminal_ws] = &mut self.workspaces;
        for k in 0..self.intervals {
            let f = ctx.element(ElemKind::Interval, k);
            let zin = &mut self.zin[..nx + nu];
            zin[..nx].copy_from_slice(&self.states[k * nx..(k + 1) * nx]);
            zin[nx..].copy_from_slice(&z[k * nu..(k + 1) * nu]);
            let out = &mut self.interval_out[k * (1 + nx)..(k + 1) * (1 + nx)];
            if jacobians {
                let size = (1 + nx) * (nx + nu);
                let jac = &mut self.interval_jac[k * size..(k + 1) * size];
                interval_ws.jacobian(&f, zin, out, jac);
            } else {
                interval_ws.value(&f, zin, out);
            }
            let next = &mut self.states[(k + 1) * nx..(k + 2) * nx];
            for (x, &o) in next.iter_mut().zip(&out[1..]) {
                *x = -o;
            }
            if n_obs > 0 {
                let f = ctx.element(ElemKind::Path, k + 1);
                let x = &self.states[(k + 1) * nx..(k + 2) * nx];
                let out = &mut self.path_out[k * n_obs..(k + 1) * n_obs];
                if jacobians {
                    let jac = &mut self.path_jac[k * n_obs * nx..(k + 1) * n_obs * nx];
                    path_ws.jacobian(&f, x, out, jac);
                } else {
                    path_ws.value(&f, x, out);
                }
            }
        }
        let f = ctx.element(ElemKind::Terminal, self.intervals);
        let (n_int, n_param) = (self.intervals, self.n_param);
        let zin = &mut self.zin[..nx + n_param];
        zin[..nx].copy_from_slice(&self.states[n_int * nx..]);
        zin[nx..].copy_from_slice(&z[n_int * nu..n_int * nu + n_param]);
        if jacobians {
            terminal_ws.jacobian(&f, zin, &mut self.terminal_out, &mut self.terminal_jac);
        } else {
            terminal_ws.value(&f, zin, &mut self.terminal_out);
        }
    }

    /// Every output row's gradient by its backward pass (after a forward
    /// pass with Jacobians).
    fn backward(&mut self, jac: &mut [f64]) {
        let (nx, nu, n_int, n_obs, n_param) =
            (self.nx, self.nu, self.intervals, self.n_obs, self.n_param);
        let n_in = n_int * nu + n_param;
        let n_out = 1 + n_int * n_obs + self.n_term;
        jac[..n_out * n_in].fill(0.0);
        let tw = nx + n_param;
        // The cost row and the terminal rows start at x_N.
        let terminal_rows = std::iter::once(0).chain(1 + n_int * n_obs..n_out);
        for (t, row) in terminal_rows.enumerate() {
            let seed = &self.terminal_jac[t * tw..(t + 1) * tw];
            self.adjoint.copy_from_slice(&seed[..nx]);
            let out = &mut jac[row * n_in..(row + 1) * n_in];
            out[n_int * nu..].copy_from_slice(&seed[nx..]);
            let sigma = if row == 0 { 1.0 } else { 0.0 };
            self.pull_back(n_int, sigma, out);
        }
        // Path row o at node k + 1 depends on u_0..u_k.
        for k in 0..n_int {
            for o in 0..n_obs {
                let row = 1 + k * n_obs + o;
                let seed = &self.path_jac[(k * n_obs + o) * nx..(k * n_obs + o + 1) * nx];
                self.adjoint.copy_from_slice(seed);
                self.pull_back(k + 1, 0.0, &mut jac[row * n_in..(row + 1) * n_in]);
            }
        }
    }

    /// Carries `self.adjoint = ∂row/∂x_node` back to `x_0`, writing
    /// `∂row/∂u_k` for `k < node`; `sigma` weighs the interval costs.
    fn pull_back(&mut self, node: usize, sigma: f64, row: &mut [f64]) {
        let (nx, nu) = (self.nx, self.nu);
        let width = nx + nu;
        let size = (1 + nx) * width;
        for k in (0..node).rev() {
            let jk = &self.interval_jac[k * size..(k + 1) * size];
            // Column j of [σ e_0 − (0, μ)]ᵀ J_k: the interval outputs are
            // (c_k, −x_{k+1}).
            for j in 0..width {
                let mut v = sigma * jk[j];
                for (a, &mu) in self.adjoint.iter().enumerate() {
                    v -= mu * jk[(1 + a) * width + j];
                }
                if j < nx {
                    self.next[j] = v;
                } else {
                    row[k * nu + j - nx] = v;
                }
            }
            std::mem::swap(&mut self.adjoint, &mut self.next);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::ocp::Obstacle;
    use crate::paper;
    use recede_models::ad::AdFunction;

    /// The sweep against forward-mode AD over the whole rollout element
    /// (one scalar sweep per input): values bit for bit, Jacobians to
    /// rounding, at controls spread over the box.
    fn agrees_with_forward_mode<D: Design>(ocp: &Ocp<D>, x0: &[f64], branch: usize) {
        let ctx = Context {
            ocp,
            x0,
            t0: 0.3,
            branch,
        };
        let rollout = ctx.element(ElemKind::Rollout, 0);
        let (n_in, n_out) = (rollout.n_in(), rollout.n_out());
        let b = ocp.model().input_bounds();
        let nu = ocp.model().nu();
        let z: Vec<f64> = (0..n_in)
            .map(|i| {
                let s = 0.5 + 0.45 * (1.7 * i as f64).sin();
                if i < ocp.intervals() * nu {
                    let (l, u) = (b.lower()[i % nu], b.upper()[i % nu]);
                    l + s * (u - l)
                } else {
                    s
                }
            })
            .collect();
        let mut ws = AdWorkspace::for_function(&rollout);
        let (mut out_fwd, mut jac_fwd) = (vec![0.0; n_out], vec![0.0; n_out * n_in]);
        ws.jacobian_by_sweeps(&rollout, &z, &mut out_fwd, &mut jac_fwd);
        let mut value = vec![0.0; n_out];
        ws.value(&rollout, &z, &mut value);

        let mut sweep = RolloutSweep::new(&ctx);
        let (mut out, mut jac) = (vec![f64::NAN; n_out], vec![f64::NAN; n_out * n_in]);
        sweep.evaluate(&ctx, &z, &mut out, Some(&mut jac));
        assert_eq!(out, value, "values differ from the element's own");
        let mut only_values = vec![f64::NAN; n_out];
        sweep.evaluate(&ctx, &z, &mut only_values, None);
        assert_eq!(only_values, value);
        let scale = jac_fwd.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
        for r in 0..n_out {
            for c in 0..n_in {
                let (a, f) = (jac[r * n_in + c], jac_fwd[r * n_in + c]);
                assert!(
                    (a - f).abs() <= 1e-13 * scale,
                    "row {r} col {c}: adjoint {a} forward {f}"
                );
            }
        }
    }

    #[test]
    fn unicycle_designs() {
        agrees_with_forward_mode(&paper::unicycle(7).unwrap(), &[1.0, 1.0, 0.0], 0);
        agrees_with_forward_mode(&paper::unicycle_quadratic(5).unwrap(), &[2.0, -1.0, 3.1], 0);
    }

    #[test]
    fn car_on_every_branch_with_an_obstacle() {
        let ocp = paper::car_curvature(6)
            .unwrap()
            .with_obstacle(Obstacle {
                cx: 0.0,
                cy: 1.0,
                radius: 0.5,
            })
            .unwrap()
            .with_obstacle(Obstacle {
                cx: 0.5,
                cy: 2.0,
                radius: 0.2,
            })
            .unwrap();
        for branch in 0..ocp.branch_count() {
            agrees_with_forward_mode(&ocp, &[0.3, 2.0, 3.0], branch);
        }
        let ocp = paper::car(4).unwrap();
        for branch in 0..ocp.branch_count() {
            agrees_with_forward_mode(&ocp, &[1.0, 3.0, 3.0], branch);
        }
    }
}
