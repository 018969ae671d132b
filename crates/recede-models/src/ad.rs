//! Exact derivatives by forward-mode automatic differentiation.
//!
//! A function written once over [`Scalar`] (an [`AdFunction`]) gets its
//! value, dense Jacobian, directional derivatives and the weighted Hessian
//! `Σ_k w_k ∇²F_k` (the piece a Lagrangian Hessian needs) from an
//! [`AdWorkspace`], which owns every buffer: after the first call for a
//! given size, evaluations allocate nothing.
//!
//! For up to [`MAX_VECTOR_INPUTS`] inputs, the Jacobian takes one sweep
//! with all directions carried at once (`num-dual`'s `DualSVec64`) and the
//! weighted Hessian one sweep of second-order vector duals
//! (`Dual2SVec64`): the function's own work — its `sin`, `cos`, `atan` —
//! is done once, not once per direction or pair of directions. Wider
//! functions (a single-shooting rollout of the whole horizon) split their
//! inputs into blocks of [`BLOCK_INPUTS`]: one vector-dual sweep per block
//! for the Jacobian, one sweep of vector hyper-duals
//! (`HyperDualSVec64`, a block of first directions against a block of
//! second ones) per pair of blocks for the Hessian, `c (c + 1) / 2` sweeps
//! for `c` blocks instead of `n_in (n_in + 1) / 2` scalar ones.

use crate::dynamics::Dynamics;
use crate::integrate::rk4::{rk4_scratch_len, rk4_steps};
use crate::scalar::{Dual64, HyperDual64, Scalar};
use num_dual::{Dual2SVec64, DualSVec64, HyperDualSVec64};

/// Functions with at most this many inputs are differentiated by vector
/// duals, all directions in one sweep.
pub const MAX_VECTOR_INPUTS: usize = 8;

/// The inputs of a wider function are differentiated in blocks of this
/// many directions.
pub const BLOCK_INPUTS: usize = 8;

/// Input, output and scratch buffers of one scalar type.
#[derive(Debug, Clone)]
struct Buffers<T> {
    z: Vec<T>,
    out: Vec<T>,
    scr: Vec<T>,
}

impl<T> Default for Buffers<T> {
    fn default() -> Self {
        Self {
            z: Vec::new(),
            out: Vec::new(),
            scr: Vec::new(),
        }
    }
}

impl<T: Scalar> Buffers<T> {
    fn fit<F: AdFunction>(&mut self, f: &F) {
        fit(&mut self.z, f.n_in());
        fit(&mut self.out, f.n_out());
        fit(&mut self.scr, f.scratch_len());
    }
}

/// Declares [`VectorBuffers`] with one pair of buffers (first and second
/// order) per input count, and the dispatch on the input count.
macro_rules! vector_buffers {
    ($(($n:literal, $d:ident, $h:ident)),* $(,)?) => {
        /// Buffers of vector duals, one set per input count.
        #[derive(Debug, Clone, Default)]
        struct VectorBuffers {
            $($d: Buffers<DualSVec64<$n>>, $h: Buffers<Dual2SVec64<$n>>,)*
        }

        impl VectorBuffers {
            /// Sizes the buffers `F` needs.
            fn fit<F: AdFunction>(&mut self, f: &F) {
                match f.n_in() {
                    $($n => {
                        self.$d.fit(f);
                        self.$h.fit(f);
                    })*
                    _ => {}
                }
            }

            /// `out = F(z)` and the Jacobian in one sweep; `false` when
            /// `F` has too many inputs.
            fn jacobian<F: AdFunction>(
                &mut self,
                f: &F,
                z: &[f64],
                out: &mut [f64],
                jac: &mut [f64],
            ) -> bool {
                match f.n_in() {
                    $($n => jacobian_sweep::<$n, F>(&mut self.$d, f, z, 0, out, jac),)*
                    _ => return false,
                }
                true
            }

            /// The weighted Hessian in one sweep; `false` when `F` has too
            /// many inputs.
            fn weighted_hessian<F: AdFunction>(
                &mut self,
                f: &F,
                z: &[f64],
                w: &[f64],
                hess: &mut [f64],
            ) -> bool {
                match f.n_in() {
                    $($n => hessian_sweep::<$n, F>(&mut self.$h, f, z, w, hess),)*
                    _ => return false,
                }
                true
            }
        }
    };
}

vector_buffers!(
    (1, d1, h1),
    (2, d2, h2),
    (3, d3, h3),
    (4, d4, h4),
    (5, d5, h5),
    (6, d6, h6),
    (7, d7, h7),
    (8, d8, h8),
);

/// One forward sweep of `N`-vector duals with the directions on inputs
/// `start..start + N` (those below `n_in`): `out = F(z)` and those
/// columns of `jac = ∂F/∂z` (row-major `n_out × n_in`).
fn jacobian_sweep<const N: usize, F: AdFunction>(
    b: &mut Buffers<DualSVec64<N>>,
    f: &F,
    z: &[f64],
    start: usize,
    out: &mut [f64],
    jac: &mut [f64],
) {
    b.fit(f);
    let n = f.n_in();
    let block = start..(start + N).min(n);
    for (j, (zd, &zv)) in b.z.iter_mut().zip(z).enumerate() {
        *zd = DualSVec64::from_re(zv);
        if block.contains(&j) {
            *zd = zd.derivative(j - start);
        }
    }
    f.eval(&b.z, &mut b.out, &mut b.scr);
    for (i, (o, d)) in out.iter_mut().zip(&b.out).enumerate() {
        *o = d.re;
        let row = &mut jac[i * n + block.start..i * n + block.end];
        match &d.eps.0 {
            Some(eps) => {
                for (a, r) in row.iter_mut().enumerate() {
                    *r = eps[a];
                }
            }
            None => row.fill(0.0),
        }
    }
}

/// One forward sweep of second-order `N`-vector duals: the lower triangle
/// of `Σ_k w_k ∇²F_k(z)`, packed row by row.
fn hessian_sweep<const N: usize, F: AdFunction>(
    b: &mut Buffers<Dual2SVec64<N>>,
    f: &F,
    z: &[f64],
    w: &[f64],
    hess: &mut [f64],
) {
    b.fit(f);
    for (j, (zh, &zv)) in b.z.iter_mut().zip(z).enumerate() {
        *zh = Dual2SVec64::from_re(zv).derivative(j);
    }
    f.eval(&b.z, &mut b.out, &mut b.scr);
    hess[..N * (N + 1) / 2].fill(0.0);
    for (o, &wk) in b.out.iter().zip(w) {
        if wk == 0.0 {
            continue;
        }
        if let Some(h) = &o.v2.0 {
            for i in 0..N {
                for j in 0..=i {
                    hess[i * (i + 1) / 2 + j] += wk * h[(i, j)];
                }
            }
        }
    }
}

/// Buffers of the block sweeps for functions wider than
/// [`MAX_VECTOR_INPUTS`].
#[derive(Debug, Clone, Default)]
struct BlockBuffers {
    first: Buffers<DualSVec64<BLOCK_INPUTS>>,
    second: Buffers<HyperDualSVec64<BLOCK_INPUTS, BLOCK_INPUTS>>,
}

impl BlockBuffers {
    fn fit<F: AdFunction>(&mut self, f: &F) {
        if f.n_in() > MAX_VECTOR_INPUTS {
            self.first.fit(f);
            self.second.fit(f);
        }
    }

    /// `out = F(z)` and the Jacobian (row-major `n_out × n_in`), one sweep
    /// per block of [`BLOCK_INPUTS`] directions.
    fn jacobian<F: AdFunction>(&mut self, f: &F, z: &[f64], out: &mut [f64], jac: &mut [f64]) {
        for start in (0..f.n_in()).step_by(BLOCK_INPUTS) {
            jacobian_sweep(&mut self.first, f, z, start, out, jac);
        }
    }

    /// The lower triangle of `Σ_k w_k ∇²F_k(z)`, packed row by row: one
    /// sweep per pair of blocks `(I, J)`, `J <= I`, with the first
    /// directions on block `I` and the second on block `J`, whose mixed
    /// part is the Hessian's block `(I, J)`.
    fn weighted_hessian<F: AdFunction>(&mut self, f: &F, z: &[f64], w: &[f64], hess: &mut [f64]) {
        let b = &mut self.second;
        b.fit(f);
        let n = f.n_in();
        hess[..n * (n + 1) / 2].fill(0.0);
        for first in (0..n).step_by(BLOCK_INPUTS) {
            let rows = first..(first + BLOCK_INPUTS).min(n);
            for second in (0..=first).step_by(BLOCK_INPUTS) {
                let cols = second..(second + BLOCK_INPUTS).min(n);
                for (j, (zh, &zv)) in b.z.iter_mut().zip(z).enumerate() {
                    *zh = HyperDualSVec64::from_re(zv);
                    if rows.contains(&j) {
                        *zh = zh.derivative1(j - first);
                    }
                    if cols.contains(&j) {
                        *zh = zh.derivative2(j - second);
                    }
                }
                f.eval(&b.z, &mut b.out, &mut b.scr);
                for (o, &wk) in b.out.iter().zip(w) {
                    let Some(h) = &o.eps1eps2.0 else { continue };
                    if wk == 0.0 {
                        continue;
                    }
                    for i in rows.clone() {
                        // Only the lower triangle of a diagonal block.
                        for j in cols.start..cols.end.min(i + 1) {
                            hess[i * (i + 1) / 2 + j] += wk * h[(i - first, j - second)];
                        }
                    }
                }
            }
        }
    }
}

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
    vector: VectorBuffers,
    blocks: BlockBuffers,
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
        self.vector.fit(f);
        self.blocks.fit(f);
    }

    /// `out = F(z)`.
    pub fn value<F: AdFunction>(&mut self, f: &F, z: &[f64], out: &mut [f64]) {
        self.fit(f);
        f.eval(z, out, &mut self.scr_f);
    }

    /// `out = F(z)` and `jac = ∂F/∂z`, row-major `n_out × n_in`: one sweep
    /// of vector duals for up to [`MAX_VECTOR_INPUTS`] inputs, else one
    /// per block of [`BLOCK_INPUTS`] inputs.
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
        if !self.vector.jacobian(f, z, out, jac) {
            self.blocks.jacobian(f, z, out, jac);
        }
    }

    /// [`AdWorkspace::jacobian`] by `n_in` forward sweeps of scalar duals,
    /// one direction each (any input count).
    pub fn jacobian_by_sweeps<F: AdFunction>(
        &mut self,
        f: &F,
        z: &[f64],
        out: &mut [f64],
        jac: &mut [f64],
    ) {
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
    /// entry `(i, j)`, `j <= i`, at `i (i + 1) / 2 + j`: one sweep of
    /// second-order vector duals for up to [`MAX_VECTOR_INPUTS`] inputs,
    /// else one sweep of vector hyper-duals per pair of blocks of
    /// [`BLOCK_INPUTS`] inputs.
    pub fn weighted_hessian<F: AdFunction>(
        &mut self,
        f: &F,
        z: &[f64],
        w: &[f64],
        hess: &mut [f64],
    ) {
        if !self.vector.weighted_hessian(f, z, w, hess) {
            self.blocks.weighted_hessian(f, z, w, hess);
        }
    }

    /// [`AdWorkspace::weighted_hessian`] by `n_in (n_in + 1) / 2`
    /// hyper-dual sweeps, one pair of directions each (any input count).
    pub fn weighted_hessian_by_sweeps<F: AdFunction>(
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
