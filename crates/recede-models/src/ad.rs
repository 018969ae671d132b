//! Exact derivatives by forward-mode automatic differentiation.
//!
//! A function written once over [`Scalar`] (an [`AdFunction`]) gets its
//! value, dense Jacobian, directional derivatives and the weighted Hessian
//! `Σ_k w_k ∇²F_k` (the piece a Lagrangian Hessian needs) from an
//! [`AdWorkspace`], which owns every buffer: after the first call for a
//! given size, evaluations allocate nothing.

use crate::dynamics::Dynamics;
use crate::integrate::rk4::{rk4_scratch_len, rk4_steps};
use crate::scalar::{Dual64, HyperDual64, Scalar};

/// A vector function `F: R^n_in → R^n_out`, generic over the scalar.
pub trait AdFunction {
    /// Input dimension.
    fn n_in(&self) -> usize;
    /// Output dimension.
    fn n_out(&self) -> usize;
    /// Length of the scratch slice `eval` needs.
    fn scratch_len(&self) -> usize {
        0
    }
    /// Writes `F(z)` into `out`, using `scratch` (length `scratch_len`) for
    /// intermediates.
    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], scratch: &mut [S]);
}

/// Buffers for evaluating an [`AdFunction`] and its derivatives.
#[derive(Debug, Default, Clone)]
pub struct AdWorkspace {
    z_f: Vec<f64>,
    out_f: Vec<f64>,
    scr_f: Vec<f64>,
    z_d: Vec<Dual64>,
    out_d: Vec<Dual64>,
    scr_d: Vec<Dual64>,
    z_h: Vec<HyperDual64>,
    out_h: Vec<HyperDual64>,
    scr_h: Vec<HyperDual64>,
}

fn fit<T: Scalar>(v: &mut Vec<T>, n: usize) {
    if v.len() != n {
        v.resize(n, T::zero());
    }
}

impl AdWorkspace {
    /// A workspace sized for `f`.
    pub fn for_function<F: AdFunction>(f: &F) -> Self {
        let mut ws = Self::default();
        ws.fit(f);
        ws
    }

    fn fit<F: AdFunction>(&mut self, f: &F) {
        let (n, m, s) = (f.n_in(), f.n_out(), f.scratch_len());
        fit(&mut self.z_f, n);
        fit(&mut self.out_f, m);
        fit(&mut self.scr_f, s);
        fit(&mut self.z_d, n);
        fit(&mut self.out_d, m);
        fit(&mut self.scr_d, s);
        fit(&mut self.z_h, n);
        fit(&mut self.out_h, m);
        fit(&mut self.scr_h, s);
    }

    /// `out = F(z)`.
    pub fn value<F: AdFunction>(&mut self, f: &F, z: &[f64], out: &mut [f64]) {
        self.fit(f);
        f.eval(z, out, &mut self.scr_f);
    }

    /// `out = F(z)` and `jac = ∂F/∂z`, row-major `n_out × n_in`, by `n_in`
    /// forward sweeps.
    ///
    /// ```
    /// use recede_models::ad::{AdWorkspace, DynamicsFn};
    /// use recede_models::Unicycle;
    /// let m = Unicycle::paper();
    /// let f = DynamicsFn { model: &m, t: 0.0 };
    /// let mut ws = AdWorkspace::for_function(&f);
    /// let (mut val, mut jac) = ([0.0; 3], [0.0; 15]);
    /// // z = (x, y, θ, u1, u2)
    /// ws.jacobian(&f, &[0.0, 0.0, 0.0, 1.0, 1.0], &mut val, &mut jac);
    /// assert_eq!(jac[5 + 2], 2.0); // ∂ẏ/∂θ = (u1 + u2) cos θ
    /// ```
    pub fn jacobian<F: AdFunction>(&mut self, f: &F, z: &[f64], out: &mut [f64], jac: &mut [f64]) {
        self.fit(f);
        let n = f.n_in();
        for (zd, &zv) in self.z_d.iter_mut().zip(z) {
            *zd = Dual64::from(zv);
        }
        for j in 0..n {
            self.z_d[j].eps = 1.0;
            f.eval(&self.z_d, &mut self.out_d, &mut self.scr_d);
            self.z_d[j].eps = 0.0;
            for (i, o) in self.out_d.iter().enumerate() {
                jac[i * n + j] = o.eps;
            }
        }
        for (o, d) in out.iter_mut().zip(&self.out_d) {
            *o = d.re;
        }
    }

    /// `out = F(z)` and `dout = (∂F/∂z) · dir`, one forward sweep.
    pub fn directional<F: AdFunction>(
        &mut self,
        f: &F,
        z: &[f64],
        dir: &[f64],
        out: &mut [f64],
        dout: &mut [f64],
    ) {
        self.fit(f);
        for ((zd, &zv), &dv) in self.z_d.iter_mut().zip(z).zip(dir) {
            *zd = Dual64::new(zv, dv);
        }
        f.eval(&self.z_d, &mut self.out_d, &mut self.scr_d);
        for ((o, d), od) in out.iter_mut().zip(dout.iter_mut()).zip(&self.out_d) {
            *o = od.re;
            *d = od.eps;
        }
    }

    /// The lower triangle of `Σ_k w_k ∇²F_k(z)`, packed row by row:
    /// entry `(i, j)`, `j <= i`, at `i (i + 1) / 2 + j`. Uses
    /// `n_in (n_in + 1) / 2` hyper-dual sweeps.
    pub fn weighted_hessian<F: AdFunction>(
        &mut self,
        f: &F,
        z: &[f64],
        w: &[f64],
        hess: &mut [f64],
    ) {
        self.fit(f);
        let n = f.n_in();
        for (zh, &zv) in self.z_h.iter_mut().zip(z) {
            *zh = HyperDual64::from(zv);
        }
        for i in 0..n {
            for j in 0..=i {
                self.z_h[i].eps1 = 1.0;
                self.z_h[j].eps2 = 1.0;
                f.eval(&self.z_h, &mut self.out_h, &mut self.scr_h);
                self.z_h[i].eps1 = 0.0;
                self.z_h[j].eps2 = 0.0;
                hess[i * (i + 1) / 2 + j] = self
                    .out_h
                    .iter()
                    .zip(w)
                    .map(|(o, &wk)| wk * o.eps1eps2)
                    .sum();
            }
        }
    }
}

/// `z = (x, u) ↦ f(t, x, u)` at a fixed time, as an [`AdFunction`].
#[derive(Debug, Clone, Copy)]
pub struct DynamicsFn<'a, D> {
    /// The model.
    pub model: &'a D,
    /// The time.
    pub t: f64,
}

impl<D: Dynamics> AdFunction for DynamicsFn<'_, D> {
    fn n_in(&self) -> usize {
        self.model.nx() + self.model.nu()
    }
    fn n_out(&self) -> usize {
        self.model.nx()
    }
    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], _scratch: &mut [S]) {
        let nx = self.model.nx();
        self.model.rhs(S::cst(self.t), &z[..nx], &z[nx..], out);
    }
}

/// `z = (x, u) ↦` the state after `substeps` RK4 steps of length `h` from
/// `(t, x)` under the constant input `u`: the step map of shooting methods.
#[derive(Debug, Clone, Copy)]
pub struct Rk4StepFn<'a, D> {
    /// The model.
    pub model: &'a D,
    /// Start time.
    pub t: f64,
    /// Length of one RK4 step.
    pub h: f64,
    /// Number of steps.
    pub substeps: usize,
}

impl<D: Dynamics> AdFunction for Rk4StepFn<'_, D> {
    fn n_in(&self) -> usize {
        self.model.nx() + self.model.nu()
    }
    fn n_out(&self) -> usize {
        self.model.nx()
    }
    fn scratch_len(&self) -> usize {
        rk4_scratch_len(self.model.nx())
    }
    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], scratch: &mut [S]) {
        let nx = self.model.nx();
        out.copy_from_slice(&z[..nx]);
        rk4_steps(
            self.model,
            self.t,
            self.h,
            self.substeps,
            out,
            &z[nx..],
            scratch,
        );
    }
}
