//! `OcpNlp`: one terminal branch of an OCP transcribed into an [`Nlp`],
//! assembled from element functions with exact sparse derivatives.

use std::collections::HashMap;

use recede_models::Dynamics;
use recede_models::ad::{AdFunction, AdWorkspace};
use recede_models::design::{Design, Segment, TerminalSet, plan_average};
use recede_models::integrate::{rk4_scratch_len, rk4_steps};
use recede_nlp::{EvalError, Nlp, NlpDims, Stage, StageStructure};

use crate::adjoint::{Context, RolloutSweep};
use crate::elements::{ElemKind, ElementFn, KINDS};
use crate::error::{OcpError, check_vector};
use crate::ocp::Ocp;
use crate::radau::Radau;
use crate::transcription::{Layout, Transcription};

/// The element function of element `$e`, borrowing only the fields it
/// needs (so the workspaces stay free for mutable use).
macro_rules! element_fn {
    ($nlp:expr, $e:expr) => {
        ElementFn {
            ocp: $nlp.ocp,
            radau: $nlp.radau.as_ref(),
            x0: &$nlp.x0,
            t0: $nlp.t0,
            branch: $nlp.branch,
            kind: $e.kind,
            k: $e.k,
        }
    };
}

/// A feedback `k(t, x)` writing the control into its last argument.
pub type Feedback<'f> = dyn FnMut(f64, &[f64], &mut [f64]) + 'f;

/// Hands out constraint rows with their bounds.
#[derive(Default)]
struct RowAlloc {
    gl: Vec<f64>,
    gu: Vec<f64>,
}

impl RowAlloc {
    fn rows(&mut self, count: usize, lo: f64, hi: f64) -> Vec<Target> {
        let start = self.gl.len();
        self.gl.extend(std::iter::repeat_n(lo, count));
        self.gu.extend(std::iter::repeat_n(hi, count));
        (start..start + count).map(Target::Row).collect()
    }

    /// Terminal equalities within `±tol`, then inequalities `<= 0`.
    fn terminal(&mut self, n_eq: usize, n_ineq: usize, tol: f64) -> Vec<Target> {
        let mut t = self.rows(n_eq, -tol, tol);
        t.extend(self.rows(n_ineq, f64::NEG_INFINITY, 0.0));
        t
    }
}

/// Every element's outputs (and Jacobians) at the last point evaluated:
/// the objective and the constraints at one point evaluate each element
/// once, and so do the gradient and the Jacobian. A new initial state at
/// the same time leaves the elements that do not read it valid, so a
/// real-time feedback (same point, new measured state) re-evaluates only
/// the first interval's.
#[derive(Debug, Clone, Default)]
struct PointCache {
    /// The point.
    z: Vec<f64>,
    /// `out` holds every element's values at `z`.
    values: bool,
    /// `jac` holds every element's Jacobian at `z` (and `out` its values).
    jacobians: bool,
    /// The elements that read the initial state are out of date.
    x0_stale: bool,
    /// The elements' outputs, one after another.
    out: Vec<f64>,
    /// The elements' Jacobians (row-major `n_out × n_in`), one after another.
    jac: Vec<f64>,
    /// Per element: where its outputs start.
    out_at: Vec<usize>,
    /// Per element: where its Jacobian starts.
    jac_at: Vec<usize>,
    /// Per element: its input count.
    n_in: Vec<usize>,
}

impl PointCache {
    /// Whether the cache holds what is asked at `z`, the elements that read
    /// the initial state aside.
    fn holds(&self, z: &[f64], jacobians: bool) -> bool {
        (self.jacobians || (self.values && !jacobians)) && self.z == z
    }

    fn invalidate(&mut self) {
        self.values = false;
        self.jacobians = false;
        self.x0_stale = false;
    }
}

/// Copies `e`'s inputs from `z` (variables) and `x0` (constants).
fn gather(buf: &mut Buffers, e: &Element, z: &[f64], x0: &[f64]) {
    for (slot, inp) in buf.zin.iter_mut().zip(&e.inputs) {
        *slot = match *inp {
            Input::Var(v) => z[v],
            Input::Fixed(c) => x0[c],
        };
    }
}

/// Where an element input comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Input {
    /// Variable `z[i]`.
    Var(usize),
    /// Component `i` of the initial state (a constant).
    Fixed(usize),
}

/// Where an element output goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    /// Added to the objective.
    Objective,
    /// Constraint row.
    Row(usize),
}

/// One element: its function (kind, interval), where its inputs come from,
/// where its outputs go, linear terms added to its rows, and the positions
/// its derivatives scatter to (computed once).
#[derive(Debug, Clone)]
struct Element {
    kind: ElemKind,
    k: usize,
    inputs: Vec<Input>,
    outputs: Vec<Target>,
    /// `(local output, input, coefficient)`: `g[row] += coefficient · input`.
    linear: Vec<(usize, Input, f64)>,
    /// `(local output, local input, Jacobian position)`.
    jac_map: Vec<(usize, usize, usize)>,
    /// `(local output, local input, variable)` for objective outputs.
    grad_map: Vec<(usize, usize, usize)>,
    /// `(Jacobian position, coefficient)` of the linear terms.
    lin_jac: Vec<(usize, f64)>,
    /// `(packed local lower-triangle index, Hessian position)`.
    hess_map: Vec<(usize, usize)>,
    /// The element's function reads the initial state (a fixed input, or
    /// single shooting's rollout from it).
    reads_x0: bool,
}

impl Element {
    fn new(kind: ElemKind, k: usize, inputs: Vec<Input>, outputs: Vec<Target>) -> Self {
        let reads_x0 =
            kind == ElemKind::Rollout || inputs.iter().any(|i| matches!(i, Input::Fixed(_)));
        Self {
            reads_x0,
            kind,
            k,
            inputs,
            outputs,
            linear: Vec::new(),
            jac_map: Vec::new(),
            grad_map: Vec::new(),
            lin_jac: Vec::new(),
            hess_map: Vec::new(),
        }
    }
    fn has_rows(&self) -> bool {
        self.outputs.iter().any(|t| matches!(t, Target::Row(_)))
    }
    fn has_objective(&self) -> bool {
        self.outputs.contains(&Target::Objective)
    }
}

/// Per-call buffers, sized for the largest element.
#[derive(Debug, Clone, Default)]
struct Buffers {
    zin: Vec<f64>,
    hess: Vec<f64>,
    weights: Vec<f64>,
}

/// A trajectory decoded from an NLP point: node times, node states
/// `x_0..x_N` and the controls `u_0..u_{N−1}`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// `t_0 + k T / N`, `k = 0..=N`.
    pub times: Vec<f64>,
    /// Node states.
    pub states: Vec<Vec<f64>>,
    /// Interval controls.
    pub controls: Vec<Vec<f64>>,
}

/// Buffers of an [`OcpNlp`]'s point building (rollouts, shifts), from
/// [`OcpNlp::guess_workspace`], so that a closed loop builds its shifted
/// plans without allocating.
#[derive(Debug, Clone, Default)]
pub struct GuessWorkspace {
    /// Node states of the last rollout, flattened.
    states: Vec<f64>,
    /// The controls the last rollout applied (clamped), flattened.
    used: Vec<f64>,
    /// Controls to roll out.
    controls: Vec<f64>,
    rk4: Vec<f64>,
    u: Vec<f64>,
    x: Vec<f64>,
}

/// One terminal branch of an [`Ocp`] from `(t0, x0)`, transcribed.
///
/// Variables: single shooting `z = (u_0, …, u_{N−1})`; multiple shooting
/// `z = (u_0, x_1, u_1, x_2, …, u_{N−1}, x_N)`; Radau collocation of degree
/// `d` `z = (u_0, X_{0,1..d}, u_1, X_{1,1..d}, …)` with `X_{k,d} = x_{k+1}`.
/// In all three `u_0` comes first, and the branch's terminal parameters (if
/// it has any, within their bounds) come last. Constraints, per interval: continuity or
/// collocation residuals (`= 0`), then the obstacles at the interval's end
/// node (`>= 0`); last the terminal branch: equalities within
/// `±terminal_tolerance`, inequalities `<= 0`.
///
/// The structure is built once; [`OcpNlp::set_initial_state`] re-targets the
/// same NLP to a new measured state, as a closed loop does each step.
///
/// ```
/// use recede_nlp::{check_derivatives, CheckOptions, Nlp};
/// use recede_ocp::{paper, OcpNlp, Transcription};
/// let ocp = paper::unicycle(10).unwrap();
/// let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &[1.0, 1.0, 0.0]).unwrap();
/// let z = nlp.current_guess().to_vec();
/// let lambda = vec![0.1; nlp.dims().m];
/// let report = check_derivatives(&mut nlp, &z, &lambda, &CheckOptions::default()).unwrap();
/// assert!(report.passed(), "{report}");
/// ```
pub struct OcpNlp<'a, D> {
    ocp: &'a Ocp<D>,
    transcription: Transcription,
    radau: Option<Radau>,
    layout: Layout,
    branch: usize,
    t0: f64,
    x0: Vec<f64>,
    elements: Vec<Element>,
    dims: NlpDims,
    jac_rows: Vec<usize>,
    jac_cols: Vec<usize>,
    hess_rows: Vec<usize>,
    hess_cols: Vec<usize>,
    zl: Vec<f64>,
    zu: Vec<f64>,
    gl: Vec<f64>,
    gu: Vec<f64>,
    guess: Vec<f64>,
    workspaces: [AdWorkspace; KINDS],
    /// Single shooting's values and Jacobian by the adjoint sweep.
    sweep: Option<RolloutSweep>,
    buf: Buffers,
    cache: PointCache,
}

impl<'a, D: Design> OcpNlp<'a, D> {
    /// Transcribes terminal branch `branch` of `ocp` from `(t0, x0)`. The
    /// initial guess follows the design's auxiliary strategy where it is
    /// defined at `x0` ([`OcpNlp::guess_from_plan`]), else rolls out the
    /// midpoint of the input box.
    pub fn new(
        ocp: &'a Ocp<D>,
        transcription: Transcription,
        branch: usize,
        t0: f64,
        x0: &[f64],
    ) -> Result<Self, OcpError> {
        transcription.validate()?;
        let model = ocp.model();
        let (nx, nu, n_int) = (model.nx(), model.nu(), ocp.intervals());
        check_vector("initial state", x0, nx)?;
        check_vector("initial time", &[t0], 1)?;
        let count = ocp.branch_count();
        if branch >= count {
            return Err(OcpError::UnknownBranch { branch, count });
        }
        let radau = match transcription {
            Transcription::Collocation { degree } => Some(Radau::new(degree)),
            _ => None,
        };
        let layout = Layout::new(transcription, nx, nu, n_int);
        let info = ocp.design().terminal_set().branches()[branch];
        // The terminal parameters come last.
        let n = layout.n() + info.n_param;
        let params = layout.n()..n;
        let n_obs = ocp.obstacles().len();
        let tol = ocp.terminal_tolerance();

        let mut elements = Vec::new();
        let mut alloc = RowAlloc::default();
        let vars = |start: usize, len: usize| (start..start + len).map(Input::Var);

        match transcription {
            Transcription::SingleShooting => {
                let mut outputs = vec![Target::Objective];
                for _ in 0..n_int {
                    outputs.extend(alloc.rows(n_obs, 0.0, f64::INFINITY));
                }
                outputs.extend(alloc.terminal(info.n_eq, info.n_ineq, tol));
                elements.push(Element::new(
                    ElemKind::Rollout,
                    0,
                    vars(0, layout.n())
                        .chain(params.clone().map(Input::Var))
                        .collect(),
                    outputs,
                ));
            }
            Transcription::MultipleShooting | Transcription::Collocation { .. } => {
                let d = layout.states_per_interval;
                for k in 0..n_int {
                    let start: Vec<Input> = if k == 0 {
                        (0..nx).map(Input::Fixed).collect()
                    } else {
                        vars(layout.node(k - 1), nx).collect()
                    };
                    let mut outputs = vec![Target::Objective];
                    outputs.extend(alloc.rows(d * nx, 0.0, 0.0));
                    let mut e = if let Some(r) = &radau {
                        let mut inputs: Vec<Input> = vars(layout.control(k), nu).collect();
                        inputs.extend(vars(layout.state(k, 0), d * nx));
                        let mut e = Element::new(ElemKind::Collocation, k, inputs, outputs);
                        // Σ_j D_ij X_j: X_0 is the interval's start state.
                        for i in 0..d {
                            for (c, &x_start) in start.iter().enumerate() {
                                let out = 1 + i * nx + c;
                                e.linear.push((out, x_start, r.diff[i * (d + 1)]));
                                for j in 1..=d {
                                    e.linear.push((
                                        out,
                                        Input::Var(layout.state(k, j - 1) + c),
                                        r.diff[i * (d + 1) + j],
                                    ));
                                }
                            }
                        }
                        e
                    } else {
                        let mut inputs = start.clone();
                        inputs.extend(vars(layout.control(k), nu));
                        let mut e = Element::new(ElemKind::Interval, k, inputs, outputs);
                        for c in 0..nx {
                            e.linear.push((1 + c, Input::Var(layout.node(k) + c), 1.0));
                        }
                        e
                    };
                    e.linear.shrink_to_fit();
                    elements.push(e);
                    if n_obs > 0 {
                        let outputs = alloc.rows(n_obs, 0.0, f64::INFINITY);
                        elements.push(Element::new(
                            ElemKind::Path,
                            k + 1,
                            vars(layout.node(k), nx).collect(),
                            outputs,
                        ));
                    }
                }
                let mut outputs = vec![Target::Objective];
                outputs.extend(alloc.terminal(info.n_eq, info.n_ineq, tol));
                elements.push(Element::new(
                    ElemKind::Terminal,
                    n_int,
                    vars(layout.node(n_int - 1), nx)
                        .chain(params.clone().map(Input::Var))
                        .collect(),
                    outputs,
                ));
            }
        }

        // Sparsity, built once: (row, col) → position.
        let mut jac_index: HashMap<(usize, usize), usize> = HashMap::new();
        let mut hess_index: HashMap<(usize, usize), usize> = HashMap::new();
        let (mut jac_rows, mut jac_cols, mut hess_rows, mut hess_cols) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut jac_pos = |r: usize, c: usize| {
            *jac_index.entry((r, c)).or_insert_with(|| {
                jac_rows.push(r);
                jac_cols.push(c);
                jac_rows.len() - 1
            })
        };
        for e in &mut elements {
            for (o, &t) in e.outputs.iter().enumerate() {
                for (i, &inp) in e.inputs.iter().enumerate() {
                    if let Input::Var(v) = inp {
                        match t {
                            Target::Row(r) => e.jac_map.push((o, i, jac_pos(r, v))),
                            Target::Objective => e.grad_map.push((o, i, v)),
                        }
                    }
                }
            }
            for &(o, inp, coeff) in &e.linear {
                if let (Target::Row(r), Input::Var(v)) = (e.outputs[o], inp) {
                    e.lin_jac.push((jac_pos(r, v), coeff));
                }
            }
            for i in 0..e.inputs.len() {
                for j in 0..=i {
                    if let (Input::Var(a), Input::Var(b)) = (e.inputs[i], e.inputs[j]) {
                        let key = (a.max(b), a.min(b));
                        let pos = *hess_index.entry(key).or_insert_with(|| {
                            hess_rows.push(key.0);
                            hess_cols.push(key.1);
                            hess_rows.len() - 1
                        });
                        e.hess_map.push((i * (i + 1) / 2 + j, pos));
                    }
                }
            }
        }

        let mut zl = vec![f64::NEG_INFINITY; n];
        let mut zu = vec![f64::INFINITY; n];
        let b = model.input_bounds();
        for k in 0..n_int {
            let s = layout.control(k);
            zl[s..s + nu].copy_from_slice(b.lower());
            zu[s..s + nu].copy_from_slice(b.upper());
        }
        if !params.is_empty() {
            let set = ocp.design().terminal_set();
            set.parameter_bounds(branch, &mut zl[params.clone()], &mut zu[params.clone()]);
        }
        let dims = NlpDims {
            n,
            m: alloc.gl.len(),
            nnz_jacobian: jac_rows.len(),
            nnz_hessian: hess_rows.len(),
        };
        let mut nlp = Self {
            ocp,
            transcription,
            radau,
            layout,
            branch,
            t0,
            x0: x0.to_vec(),
            elements,
            dims,
            jac_rows,
            jac_cols,
            hess_rows,
            hess_cols,
            zl,
            zu,
            gl: alloc.gl,
            gu: alloc.gu,
            guess: vec![0.0; n],
            workspaces: Default::default(),
            sweep: None,
            buf: Buffers::default(),
            cache: PointCache::default(),
        };
        nlp.size_buffers();
        nlp.guess = nlp.default_guess()?;
        Ok(nlp)
    }

    /// The default guess from the current `(t0, x0)`: the auxiliary
    /// strategy where the design has one there (the feasible candidate of
    /// the stability proof), else the midpoint of the input box held
    /// constant.
    pub fn default_guess(&self) -> Result<Vec<f64>, OcpError> {
        if let Ok(plan) = self.ocp.design().auxiliary_plan(&self.x0) {
            return self.guess_from_plan(&plan);
        }
        let b = self.ocp.model().input_bounds();
        let mid: Vec<f64> = b
            .lower()
            .iter()
            .zip(b.upper())
            .map(|(&l, &h)| {
                if l.is_finite() && h.is_finite() {
                    0.5 * (l + h)
                } else {
                    0.0f64.clamp(l, h)
                }
            })
            .collect();
        self.constant_guess(&mid)
    }

    /// A guess holding the control `u` (clamped to `U`) over the horizon:
    /// with the corners of `U` these are the "full turn left / right,
    /// straight" manoeuvres tried when the default guess fails.
    pub fn constant_guess(&self, u: &[f64]) -> Result<Vec<f64>, OcpError> {
        check_vector("control", u, self.layout.nu)?;
        let controls: Vec<f64> = u
            .iter()
            .copied()
            .cycle()
            .take(self.layout.intervals * self.layout.nu)
            .collect();
        self.encode_controls(&controls)
    }

    fn size_buffers(&mut self) {
        let kinds = [
            ElemKind::Interval,
            ElemKind::Collocation,
            ElemKind::Path,
            ElemKind::Terminal,
            ElemKind::Rollout,
        ];
        let (mut n_in, mut n_out) = (0, 0);
        for e in &self.elements {
            let f = element_fn!(self, e);
            n_in = n_in.max(f.n_in());
            n_out = n_out.max(f.n_out());
        }
        let mut ws: [AdWorkspace; KINDS] = Default::default();
        for kind in kinds {
            if let Some(e) = self.elements.iter().find(|e| e.kind == kind) {
                ws[kind as usize] = AdWorkspace::for_function(&element_fn!(self, e));
            }
        }
        self.workspaces = ws;
        self.sweep = (self.transcription == Transcription::SingleShooting)
            .then(|| RolloutSweep::new(&self.context()));
        self.buf = Buffers {
            zin: vec![0.0; n_in],
            hess: vec![0.0; n_in * (n_in + 1) / 2],
            weights: vec![0.0; n_out],
        };
        let mut cache = PointCache {
            z: vec![0.0; self.dims.n],
            ..PointCache::default()
        };
        let (mut out_len, mut jac_len) = (0, 0);
        for e in &self.elements {
            let f = element_fn!(self, e);
            cache.out_at.push(out_len);
            cache.jac_at.push(jac_len);
            cache.n_in.push(f.n_in());
            out_len += f.n_out();
            jac_len += f.n_out() * f.n_in();
        }
        cache.out = vec![0.0; out_len];
        cache.jac = vec![0.0; jac_len];
        self.cache = cache;
    }

    /// Every element's values at `z` into the cache (nothing to do when it
    /// holds them); with `jacobians`, their Jacobians too. When the cache
    /// holds `z` but the initial state has changed, only the elements that
    /// read it are evaluated again, at the level the cache holds.
    fn evaluate_elements(&mut self, z: &[f64], jacobians: bool) {
        let held = self.cache.holds(z, jacobians);
        if held && !self.cache.x0_stale {
            return;
        }
        let jacobians = if held {
            self.cache.jacobians
        } else {
            jacobians
        };
        let c = &mut self.cache;
        for (i, e) in self.elements.iter().enumerate() {
            if held && !e.reads_x0 {
                continue;
            }
            let f = element_fn!(self, e);
            gather(&mut self.buf, e, z, &self.x0);
            let (n_in, n_out) = (f.n_in(), f.n_out());
            let (o, j) = (c.out_at[i], c.jac_at[i]);
            let ws = &mut self.workspaces[e.kind as usize];
            let zin = &self.buf.zin[..n_in];
            if let (ElemKind::Rollout, Some(sweep)) = (e.kind, self.sweep.as_mut()) {
                let ctx = Context {
                    ocp: self.ocp,
                    x0: &self.x0,
                    t0: self.t0,
                    branch: self.branch,
                };
                let jac = jacobians.then(|| &mut c.jac[j..j + n_in * n_out]);
                sweep.evaluate(&ctx, zin, &mut c.out[o..o + n_out], jac);
            } else if jacobians {
                ws.jacobian(
                    &f,
                    zin,
                    &mut c.out[o..o + n_out],
                    &mut c.jac[j..j + n_in * n_out],
                );
            } else {
                ws.value(&f, zin, &mut c.out[o..o + n_out]);
            }
        }
        c.z.copy_from_slice(z);
        c.values = true;
        c.jacobians = jacobians;
        c.x0_stale = false;
    }

    fn context(&self) -> Context<'_, D> {
        Context {
            ocp: self.ocp,
            x0: &self.x0,
            t0: self.t0,
            branch: self.branch,
        }
    }

    /// Re-targets the NLP to a new measured state (structure unchanged).
    pub fn set_initial_state(&mut self, t0: f64, x0: &[f64]) -> Result<(), OcpError> {
        check_vector("initial state", x0, self.layout.nx)?;
        check_vector("initial time", &[t0], 1)?;
        // Element functions read the time: a new time invalidates them all.
        if t0.to_bits() != self.t0.to_bits() {
            self.cache.invalidate();
        } else if self.x0 != x0 {
            self.cache.x0_stale = true;
        }
        self.x0.copy_from_slice(x0);
        self.t0 = t0;
        Ok(())
    }

    /// Sets the point [`Nlp::initial_point`] returns.
    pub fn set_initial_guess(&mut self, z: &[f64]) -> Result<(), OcpError> {
        check_vector("initial guess", z, self.dims.n)?;
        self.guess.copy_from_slice(z);
        Ok(())
    }

    /// The point [`Nlp::initial_point`] returns.
    pub fn current_guess(&self) -> &[f64] {
        &self.guess
    }

    /// The OCP.
    pub fn ocp(&self) -> &Ocp<D> {
        self.ocp
    }
    /// The transcription.
    pub fn transcription(&self) -> Transcription {
        self.transcription
    }
    /// The terminal branch.
    pub fn branch(&self) -> usize {
        self.branch
    }
    /// The initial time.
    pub fn t0(&self) -> f64 {
        self.t0
    }
    /// The initial state.
    pub fn x0(&self) -> &[f64] {
        &self.x0
    }

    /// `u_0`, the control the sampling feedback applies.
    pub fn first_control<'z>(&self, z: &'z [f64]) -> &'z [f64] {
        &z[..self.layout.nu]
    }

    /// The terminal parameters of the branch in `z` (empty for most
    /// branches; the car's turning angle and arc length in its curvature form).
    pub fn terminal_parameters<'z>(&self, z: &'z [f64]) -> &'z [f64] {
        &z[self.layout.n()..]
    }

    /// A point of a sibling NLP (same OCP and transcription, any branch) as
    /// a point of this one: the same controls and states, this branch's
    /// terminal parameters at the end state — how a plan moves to the
    /// branch its end state lies on.
    pub fn from_sibling(&self, z: &[f64]) -> Result<Vec<f64>, OcpError> {
        let mut out = vec![0.0; self.dims.n];
        self.from_sibling_into(z, &mut self.guess_workspace(), &mut out)?;
        Ok(out)
    }

    /// [`OcpNlp::from_sibling`] into `out` (of this NLP's length), with
    /// `ws` from [`OcpNlp::guess_workspace`]: no allocation.
    pub fn from_sibling_into(
        &self,
        z: &[f64],
        ws: &mut GuessWorkspace,
        out: &mut [f64],
    ) -> Result<(), OcpError> {
        let l = self.layout;
        if z.len() < l.n() {
            return Err(OcpError::DimensionMismatch {
                what: "sibling point",
                expected: l.n(),
                got: z.len(),
            });
        }
        check_vector("point", out, self.dims.n)?;
        out[..l.n()].copy_from_slice(&z[..l.n()]);
        out[l.n()..].fill(0.0);
        if self.dims.n > l.n() {
            let nx = l.nx;
            let states = self.states_into(out, ws)?;
            let end = &states[states.len() - nx..];
            let set = self.ocp.design().terminal_set();
            set.parameters_at(self.branch, end, &mut out[l.n()..]);
        }
        Ok(())
    }

    /// Buffers for building points without allocating
    /// ([`OcpNlp::shifted_guess_into`], [`OcpNlp::from_sibling_into`],
    /// [`OcpNlp::states_into`]): sized for this NLP once.
    pub fn guess_workspace(&self) -> GuessWorkspace {
        let l = self.layout;
        GuessWorkspace {
            states: vec![0.0; (l.intervals + 1) * l.nx],
            used: vec![0.0; l.intervals * l.nu],
            controls: vec![0.0; l.intervals * l.nu],
            rk4: vec![0.0; rk4_scratch_len(l.nx)],
            u: vec![0.0; l.nu],
            x: vec![0.0; l.nx],
        }
    }

    /// The controls `u_0..u_{N−1}`, flattened.
    pub fn controls(&self, z: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.layout.intervals * self.layout.nu];
        self.controls_into(z, &mut out);
        out
    }

    fn controls_into(&self, z: &[f64], out: &mut [f64]) {
        let nu = self.layout.nu;
        for (k, u) in out.chunks_mut(nu).enumerate() {
            u.copy_from_slice(self.control(z, k));
        }
    }

    /// `u_k` in `z`.
    pub fn control<'z>(&self, z: &'z [f64], k: usize) -> &'z [f64] {
        let at = self.layout.control(k);
        &z[at..at + self.layout.nu]
    }

    /// RK4 rollout (the transcriptions' own integrator) from `(t0, x0)` of
    /// `controls` (flattened; past their end `feedback`'s, or the last
    /// control repeated), clamped to `U`: the node states into
    /// `ws.states`, the controls used into `ws.used`.
    fn rollout_into(
        &self,
        controls: &[f64],
        mut feedback: Option<&mut Feedback<'_>>,
        ws: &mut GuessWorkspace,
    ) {
        let (nx, nu) = (self.layout.nx, self.layout.nu);
        let steps = self.ocp.substeps();
        let h = self.ocp.interval_length();
        let GuessWorkspace {
            states,
            used,
            rk4,
            u,
            ..
        } = ws;
        u.fill(0.0);
        states[..nx].copy_from_slice(&self.x0);
        for k in 0..self.layout.intervals {
            let t = self.t0 + h * k as f64;
            let (done, next) = states.split_at_mut((k + 1) * nx);
            let x = &mut next[..nx];
            x.copy_from_slice(&done[k * nx..]);
            match (feedback.as_deref_mut(), controls.get(k * nu..(k + 1) * nu)) {
                (_, Some(c)) => u.copy_from_slice(c),
                (Some(f), None) => f(t, &done[k * nx..], u),
                (None, None) => {}
            }
            self.ocp.model().input_bounds().clamp(u);
            used[k * nu..(k + 1) * nu].copy_from_slice(u);
            rk4_steps(self.ocp.model(), t, h / steps as f64, steps, x, u, rk4);
        }
    }

    /// An NLP point from flattened controls (`N · nu`), states filled by RK4
    /// rollout from `(t0, x0)`; collocation states at the Radau points by
    /// RK4 over the partial interval.
    pub fn encode_controls(&self, controls: &[f64]) -> Result<Vec<f64>, OcpError> {
        check_vector("controls", controls, self.layout.intervals * self.layout.nu)?;
        let mut ws = self.guess_workspace();
        self.rollout_into(controls, None, &mut ws);
        let mut z = vec![0.0; self.dims.n];
        self.encode_into(&mut ws, &mut z);
        Ok(z)
    }

    /// The NLP point of the rollout in `ws` (its node states and controls)
    /// into `z`; the terminal parameters (if any) are those of the branch
    /// point nearest the last state.
    fn encode_into(&self, ws: &mut GuessWorkspace, z: &mut [f64]) {
        let l = self.layout;
        let GuessWorkspace {
            states,
            used,
            rk4,
            x,
            ..
        } = ws;
        z.fill(0.0);
        if self.dims.n > l.n() {
            let set = self.ocp.design().terminal_set();
            set.parameters_at(self.branch, &states[l.intervals * l.nx..], &mut z[l.n()..]);
        }
        let h = self.ocp.interval_length();
        for k in 0..l.intervals {
            let u = &used[k * l.nu..(k + 1) * l.nu];
            z[l.control(k)..l.control(k) + l.nu].copy_from_slice(u);
            let start = &states[k * l.nx..(k + 1) * l.nx];
            match &self.radau {
                Some(r) => {
                    for (i, &tau) in r.nodes.iter().enumerate() {
                        x.copy_from_slice(start);
                        let steps = self.ocp.substeps();
                        let t = self.t0 + h * k as f64;
                        rk4_steps(
                            self.ocp.model(),
                            t,
                            tau * h / steps as f64,
                            steps,
                            x,
                            u,
                            rk4,
                        );
                        z[l.state(k, i)..l.state(k, i) + l.nx].copy_from_slice(x);
                    }
                }
                None if l.states_per_interval == 1 => {
                    z[l.node(k)..l.node(k) + l.nx]
                        .copy_from_slice(&states[(k + 1) * l.nx..(k + 2) * l.nx]);
                }
                None => {}
            }
        }
    }

    /// A guess from a piecewise-constant plan with its own switching times
    /// (e.g. the auxiliary strategy): each interval takes the time average
    /// of the plan's controls over it (in `U`, which is convex); past the
    /// plan's end the input is zero, clamped to `U`.
    pub fn guess_from_plan(&self, plan: &[Segment]) -> Result<Vec<f64>, OcpError> {
        let (nu, n_int) = (self.layout.nu, self.layout.intervals);
        let h = self.ocp.interval_length();
        for seg in plan {
            check_vector("plan control", &seg.control, nu)?;
        }
        let mut controls = vec![0.0; n_int * nu];
        for (k, u) in controls.chunks_mut(nu).enumerate() {
            plan_average(plan, h * k as f64, h * (k + 1) as f64, u);
        }
        for u in controls.chunks_mut(nu) {
            self.ocp.model().input_bounds().clamp(u);
        }
        self.encode_controls(&controls)
    }

    /// A guess from a feedback `k(t, x)` (e.g. the auxiliary strategy)
    /// applied at the start of each interval, clamped to `U`.
    pub fn guess_from_feedback(&self, feedback: &mut Feedback<'_>) -> Vec<f64> {
        let mut ws = self.guess_workspace();
        self.rollout_into(&[], Some(feedback), &mut ws);
        let mut z = vec![0.0; self.dims.n];
        self.encode_into(&mut ws, &mut z);
        z
    }

    /// The warm start of the stability proof: the previous solution `prev`
    /// (from the previous initial state) shifted by `delta`, the intervals
    /// beyond its horizon completed by `tail` (e.g. the auxiliary feedback;
    /// the last control is repeated without one), states rolled out from the
    /// current `(t0, x0)` — so call [`OcpNlp::set_initial_state`] first.
    pub fn shifted_guess(
        &self,
        prev: &[f64],
        delta: f64,
        tail: Option<&mut Feedback<'_>>,
    ) -> Result<Vec<f64>, OcpError> {
        let mut z = vec![0.0; self.dims.n];
        self.shifted_guess_into(prev, delta, tail, &mut self.guess_workspace(), &mut z)?;
        Ok(z)
    }

    /// [`OcpNlp::shifted_guess`] into `z` (of this NLP's length), with `ws`
    /// from [`OcpNlp::guess_workspace`]: no allocation (a closed loop
    /// shifts its plan at every step).
    pub fn shifted_guess_into(
        &self,
        prev: &[f64],
        delta: f64,
        tail: Option<&mut Feedback<'_>>,
        ws: &mut GuessWorkspace,
        z: &mut [f64],
    ) -> Result<(), OcpError> {
        check_vector("previous solution", prev, self.dims.n)?;
        check_vector("point", z, self.dims.n)?;
        if !(delta.is_finite() && delta >= 0.0) {
            return Err(OcpError::InvalidParameter {
                name: "delta",
                value: delta,
                reason: "must be finite and >= 0",
            });
        }
        let (nu, n_int) = (self.layout.nu, self.layout.intervals);
        let h = self.ocp.interval_length();
        let mut controls = std::mem::take(&mut ws.controls);
        // The old control in force at the midpoint of each new interval,
        // while there is one.
        let mut kept = 0;
        for j in 0..n_int {
            let k = ((delta + (j as f64 + 0.5) * h) / h).floor() as usize;
            if k >= n_int {
                break;
            }
            controls[j * nu..(j + 1) * nu].copy_from_slice(self.control(prev, k));
            kept += 1;
        }
        match tail {
            Some(f) => self.rollout_into(&controls[..kept * nu], Some(f), ws),
            None => {
                let last = self.control(prev, n_int - 1);
                for u in controls[kept * nu..].chunks_mut(nu) {
                    u.copy_from_slice(last);
                }
                self.rollout_into(&controls, None, ws);
            }
        }
        ws.controls = controls;
        self.encode_into(ws, z);
        Ok(())
    }

    /// The node states `x_0..x_N` of `z`, flattened, in `ws` (single
    /// shooting rolls them out): no allocation.
    pub fn states_into<'w>(
        &self,
        z: &[f64],
        ws: &'w mut GuessWorkspace,
    ) -> Result<&'w [f64], OcpError> {
        check_vector("z", z, self.dims.n)?;
        let l = self.layout;
        if l.states_per_interval == 0 {
            let mut controls = std::mem::take(&mut ws.controls);
            self.controls_into(z, &mut controls);
            self.rollout_into(&controls, None, ws);
            ws.controls = controls;
        } else {
            ws.states[..l.nx].copy_from_slice(&self.x0);
            for k in 0..l.intervals {
                ws.states[(k + 1) * l.nx..(k + 2) * l.nx]
                    .copy_from_slice(&z[l.node(k)..l.node(k) + l.nx]);
            }
        }
        Ok(&ws.states)
    }

    /// Decodes `z` into node times, states and controls (single shooting
    /// rolls the states out).
    pub fn trajectory(&self, z: &[f64]) -> Result<Trajectory, OcpError> {
        let l = self.layout;
        let h = self.ocp.interval_length();
        let mut ws = self.guess_workspace();
        let states = self.states_into(z, &mut ws)?;
        Ok(Trajectory {
            times: (0..=l.intervals).map(|k| self.t0 + h * k as f64).collect(),
            states: states.chunks(l.nx).map(<[f64]>::to_vec).collect(),
            controls: (0..l.intervals)
                .map(|k| self.control(z, k).to_vec())
                .collect(),
        })
    }
}

impl<D: Design> Nlp for OcpNlp<'_, D> {
    fn dims(&self) -> NlpDims {
        self.dims
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.zl);
        upper.copy_from_slice(&self.zu);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.gl);
        upper.copy_from_slice(&self.gu);
    }
    fn initial_point(&self, z: &mut [f64]) {
        z.copy_from_slice(&self.guess);
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows.copy_from_slice(&self.jac_rows);
        cols.copy_from_slice(&self.jac_cols);
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows.copy_from_slice(&self.hess_rows);
        cols.copy_from_slice(&self.hess_cols);
    }

    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        EvalError::check_len("z", z.len(), self.dims.n)?;
        self.evaluate_elements(z, false);
        let c = &self.cache;
        let mut f = 0.0;
        for (i, e) in self.elements.iter().enumerate() {
            if !e.has_objective() {
                continue;
            }
            for (o, t) in e.outputs.iter().enumerate() {
                if *t == Target::Objective {
                    f += c.out[c.out_at[i] + o];
                }
            }
        }
        if f.is_finite() {
            Ok(f)
        } else {
            Err(EvalError::NonFinite {
                what: "objective",
                index: 0,
                value: f,
            })
        }
    }

    fn gradient(&mut self, z: &[f64], grad: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.dims.n)?;
        EvalError::check_len("gradient", grad.len(), self.dims.n)?;
        grad.fill(0.0);
        self.evaluate_elements(z, true);
        let c = &self.cache;
        for (k, e) in self.elements.iter().enumerate() {
            let (at, n_in) = (c.jac_at[k], c.n_in[k]);
            for &(o, i, v) in &e.grad_map {
                grad[v] += c.jac[at + o * n_in + i];
            }
        }
        EvalError::check("gradient", grad)
    }

    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.dims.n)?;
        EvalError::check_len("constraints", g.len(), self.dims.m)?;
        self.evaluate_elements(z, false);
        let cache = &self.cache;
        for (k, e) in self.elements.iter().enumerate() {
            if !e.has_rows() {
                continue;
            }
            for (o, t) in e.outputs.iter().enumerate() {
                if let Target::Row(r) = *t {
                    g[r] = cache.out[cache.out_at[k] + o];
                }
            }
            for &(o, inp, coeff) in &e.linear {
                if let Target::Row(r) = e.outputs[o] {
                    g[r] += coeff
                        * match inp {
                            Input::Var(v) => z[v],
                            Input::Fixed(c) => self.x0[c],
                        };
                }
            }
        }
        EvalError::check("constraints", g)
    }

    fn jacobian_values(&mut self, z: &[f64], values: &mut [f64]) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.dims.n)?;
        EvalError::check_len("jacobian", values.len(), self.dims.nnz_jacobian)?;
        values.fill(0.0);
        self.evaluate_elements(z, true);
        let c = &self.cache;
        for (k, e) in self.elements.iter().enumerate() {
            if !e.has_rows() {
                continue;
            }
            let (at, n_in) = (c.jac_at[k], c.n_in[k]);
            for &(o, i, pos) in &e.jac_map {
                values[pos] += c.jac[at + o * n_in + i];
            }
            for &(pos, coeff) in &e.lin_jac {
                values[pos] += coeff;
            }
        }
        EvalError::check("jacobian", values)
    }

    fn hessian_values(
        &mut self,
        z: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> Result<(), EvalError> {
        EvalError::check_len("z", z.len(), self.dims.n)?;
        EvalError::check_len("lambda", lambda.len(), self.dims.m)?;
        EvalError::check_len("hessian", values.len(), self.dims.nnz_hessian)?;
        values.fill(0.0);
        for e in &self.elements {
            let func = element_fn!(self, e);
            let (n_in, n_out) = (func.n_in(), func.n_out());
            let mut any = false;
            for (w, t) in self.buf.weights[..n_out].iter_mut().zip(&e.outputs) {
                *w = match *t {
                    Target::Objective => sigma,
                    Target::Row(r) => lambda[r],
                };
                any |= *w != 0.0;
            }
            if !any {
                continue;
            }
            gather(&mut self.buf, e, z, &self.x0);
            self.workspaces[e.kind as usize].weighted_hessian(
                &func,
                &self.buf.zin[..n_in],
                &self.buf.weights[..n_out],
                &mut self.buf.hess[..n_in * (n_in + 1) / 2],
            );
            for &(l, pos) in &e.hess_map {
                values[pos] += self.buf.hess[l];
            }
        }
        EvalError::check("hessian", values)
    }

    /// Multiple shooting only: stage 0 is `u_0` (`x_0` is fixed), stage
    /// `k` is `(x_k, u_k)`, the terminal stage `x_N` with the branch's
    /// terminal parameters as its controls; the continuity rows of interval
    /// `k` couple stage `k` to `k + 1`, the obstacle rows at node `k` and the
    /// terminal rows are their stages' own.
    fn stages(&self) -> Option<StageStructure> {
        if self.transcription != Transcription::MultipleShooting {
            return None;
        }
        let l = self.layout;
        let (nx, nu, n_int) = (l.nx, l.nu, l.intervals);
        let mut stages: Vec<Stage> = (0..=n_int)
            .map(|k| Stage {
                states: if k == 0 {
                    Vec::new()
                } else {
                    (l.node(k - 1)..l.node(k - 1) + nx).collect()
                },
                controls: if k < n_int {
                    (l.control(k)..l.control(k) + nu).collect()
                } else {
                    (l.n()..self.dims.n).collect()
                },
                dynamics: Vec::new(),
                constraints: Vec::new(),
            })
            .collect();
        for e in &self.elements {
            let rows = e.outputs.iter().filter_map(|t| match *t {
                Target::Row(r) => Some(r),
                Target::Objective => None,
            });
            match e.kind {
                ElemKind::Interval => stages[e.k].dynamics.extend(rows),
                ElemKind::Path | ElemKind::Terminal => stages[e.k].constraints.extend(rows),
                ElemKind::Collocation | ElemKind::Rollout => return None,
            }
        }
        Some(StageStructure { stages })
    }

    fn constraint_label(&self, row: usize) -> String {
        let names = self.ocp.model().state_names();
        for e in &self.elements {
            if let Some(o) = e.outputs.iter().position(|t| *t == Target::Row(row)) {
                let nx = self.layout.nx;
                return match e.kind {
                    ElemKind::Interval => format!("continuity[{}].{}", e.k, names[o - 1]),
                    ElemKind::Collocation => format!(
                        "collocation[{}][{}].{}",
                        e.k,
                        (o - 1) / nx,
                        names[(o - 1) % nx]
                    ),
                    ElemKind::Path => format!("obstacle[{}] at node {}", o, e.k),
                    ElemKind::Terminal | ElemKind::Rollout => {
                        let info = self.ocp.design().terminal_set().branches()[self.branch];
                        let first_terminal = e.outputs.len() - info.n_eq - info.n_ineq;
                        if o < first_terminal {
                            let n_obs = self.ocp.obstacles().len().max(1);
                            format!(
                                "obstacle[{}] at node {}",
                                (o - 1) % n_obs,
                                (o - 1) / n_obs + 1
                            )
                        } else if o - first_terminal < info.n_eq {
                            format!("terminal {} eq[{}]", info.name, o - first_terminal)
                        } else {
                            format!(
                                "terminal {} ineq[{}]",
                                info.name,
                                o - first_terminal - info.n_eq
                            )
                        }
                    }
                };
            }
        }
        format!("g[{row}]")
    }
}
