//! `IpoptSolver`: the [`Solver`] trait over Ipopt's C interface.

use std::ffi::CString;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use recede_ipopt_sys as sys;
use recede_nlp::{
    CommonSettings, EvalCounts, EvalError, Nlp, NlpProblemData, Solution, SolveError, SolveLimits,
    Solver, SolverStats, Status, WarmStart,
};

use crate::settings::{HessianMode, IpoptSettings, MuStrategy, OptionValue};
use sys::{FALSE, TRUE};

/// Debian's Ipopt 3.11 links sequential MUMPS, whose global state makes
/// concurrent solves crash (seen here: SIGSEGV with two threads). Every
/// call into Ipopt holds this lock, so solves in parallel threads are safe
/// but serialised.
static IPOPT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

const NAME: &str = "ipopt";

/// What stopped the callbacks.
enum Failure {
    /// A callback returned an [`EvalError`] (NaN or infinity).
    Eval,
    /// A callback panicked, with this message.
    Panic(String),
}

/// Everything a callback needs, behind Ipopt's `user_data` pointer.
struct CallbackData<'a> {
    nlp: &'a mut dyn Nlp,
    data: &'a NlpProblemData,
    counts: EvalCounts,
    iterations: usize,
    deadline: Option<Instant>,
    cancel: &'a AtomicBool,
    failure: Option<Failure>,
    timed_out: bool,
    cancelled: bool,
}

/// Runs `f` on the callback data, catching panics and evaluation errors;
/// after the first failure every callback refuses, so Ipopt stops. `f`
/// returns whether Ipopt should go on.
fn guarded(
    user_data: sys::UserDataPtr,
    f: impl FnOnce(&mut CallbackData<'_>) -> Result<bool, EvalError>,
) -> sys::Bool {
    if user_data.is_null() {
        return FALSE;
    }
    // SAFETY: `user_data` is the `&mut CallbackData` that `solve` passes to
    // `IpoptSolve`, which calls back synchronously while it is alive; no
    // other reference to it exists during the callback.
    let data = unsafe { &mut *user_data.cast::<CallbackData<'_>>() };
    if data.failure.is_some() {
        return FALSE;
    }
    match catch_unwind(AssertUnwindSafe(|| f(&mut *data))) {
        Ok(Ok(true)) => TRUE,
        Ok(Ok(false)) => FALSE,
        Ok(Err(_)) => {
            data.failure = Some(Failure::Eval);
            FALSE
        }
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "non-string panic payload".to_string());
            data.failure = Some(Failure::Panic(message));
            FALSE
        }
    }
}

/// A slice from an Ipopt array pointer (empty for a null pointer or zero length).
///
/// # Safety
/// `p` must point to `len` valid numbers for the duration of the borrow.
unsafe fn slice<'s, T>(p: *const T, len: sys::Index) -> &'s [T] {
    if p.is_null() || len <= 0 {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(p, len as usize) }
    }
}

/// A mutable slice from an Ipopt array pointer.
///
/// # Safety
/// As [`slice`], and no other reference to the array may exist.
unsafe fn slice_mut<'s, T>(p: *mut T, len: sys::Index) -> &'s mut [T] {
    if p.is_null() || len <= 0 {
        &mut []
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts_mut(p, len as usize) }
    }
}

extern "C" fn eval_f(
    n: sys::Index,
    x: *mut f64,
    _new: sys::Bool,
    obj: *mut f64,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    guarded(ud, |d| {
        d.counts.objective += 1;
        // SAFETY: Ipopt passes n variables and one output number.
        let x = unsafe { slice(x, n) };
        let f = d.nlp.objective(x)?;
        if obj.is_null() {
            return Err(EvalError::NonFinite {
                what: "objective",
                index: 0,
                value: f64::NAN,
            });
        }
        // SAFETY: `obj` is non-null and points to one number.
        unsafe { *obj = f };
        Ok(true)
    })
}

extern "C" fn eval_grad_f(
    n: sys::Index,
    x: *mut f64,
    _new: sys::Bool,
    grad: *mut f64,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    guarded(ud, |d| {
        d.counts.gradient += 1;
        // SAFETY: Ipopt passes arrays of n numbers.
        let (x, g) = unsafe { (slice(x, n), slice_mut(grad, n)) };
        d.nlp.gradient(x, g).map(|()| true)
    })
}

extern "C" fn eval_g(
    n: sys::Index,
    x: *mut f64,
    _new: sys::Bool,
    m: sys::Index,
    g: *mut f64,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    guarded(ud, |d| {
        d.counts.constraints += 1;
        // SAFETY: Ipopt passes n variables and m constraint slots.
        let (x, g) = unsafe { (slice(x, n), slice_mut(g, m)) };
        d.nlp.constraints(x, g).map(|()| true)
    })
}

fn write_structure(
    rows: &[usize],
    cols: &[usize],
    i_row: *mut sys::Index,
    j_col: *mut sys::Index,
    nele: sys::Index,
) {
    // SAFETY: Ipopt passes two arrays of nele indices in structure mode.
    let (ir, jc) = unsafe { (slice_mut(i_row, nele), slice_mut(j_col, nele)) };
    for (k, (r, c)) in rows
        .iter()
        .zip(cols)
        .enumerate()
        .take(ir.len().min(jc.len()))
    {
        // Sizes were checked to fit in i32 before the solve.
        ir[k] = *r as sys::Index;
        jc[k] = *c as sys::Index;
    }
}

#[allow(clippy::too_many_arguments)] // Ipopt's signature
extern "C" fn eval_jac_g(
    n: sys::Index,
    x: *mut f64,
    _new: sys::Bool,
    _m: sys::Index,
    nele: sys::Index,
    i_row: *mut sys::Index,
    j_col: *mut sys::Index,
    values: *mut f64,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    guarded(ud, |d| {
        if values.is_null() {
            write_structure(&d.data.jac_rows, &d.data.jac_cols, i_row, j_col, nele);
            return Ok(true);
        }
        d.counts.jacobian += 1;
        // SAFETY: value mode: n variables and nele values.
        let (x, v) = unsafe { (slice(x, n), slice_mut(values, nele)) };
        d.nlp.jacobian_values(x, v).map(|()| true)
    })
}

#[allow(clippy::too_many_arguments)] // Ipopt's signature
extern "C" fn eval_h(
    n: sys::Index,
    x: *mut f64,
    _new: sys::Bool,
    obj_factor: f64,
    m: sys::Index,
    lambda: *mut f64,
    _new_lambda: sys::Bool,
    nele: sys::Index,
    i_row: *mut sys::Index,
    j_col: *mut sys::Index,
    values: *mut f64,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    guarded(ud, |d| {
        if values.is_null() {
            write_structure(&d.data.hess_rows, &d.data.hess_cols, i_row, j_col, nele);
            return Ok(true);
        }
        d.counts.hessian += 1;
        // SAFETY: value mode: n variables, m multipliers, nele values.
        let (x, l, v) = unsafe { (slice(x, n), slice(lambda, m), slice_mut(values, nele)) };
        d.nlp.hessian_values(x, obj_factor, l, v).map(|()| true)
    })
}

#[allow(clippy::too_many_arguments)] // Ipopt's signature
extern "C" fn intermediate(
    _alg_mod: sys::Index,
    iter_count: sys::Index,
    _obj: f64,
    _inf_pr: f64,
    _inf_du: f64,
    _mu: f64,
    _d_norm: f64,
    _reg: f64,
    _alpha_du: f64,
    _alpha_pr: f64,
    _ls: sys::Index,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    guarded(ud, |d| {
        d.iterations = iter_count.max(0) as usize;
        if d.cancel.load(Ordering::Relaxed) {
            d.cancelled = true;
        }
        if d.deadline.is_some_and(|t| Instant::now() >= t) {
            d.timed_out = true;
        }
        Ok(!(d.timed_out || d.cancelled))
    })
}

/// Frees the Ipopt problem on every path.
struct Problem(sys::IpoptProblem);

/// Ipopt problems created and not yet freed, in this process.
static LIVE_PROBLEMS: AtomicUsize = AtomicUsize::new(0);

/// How many Ipopt problems are alive (created, not yet freed): one per
/// problem an [`IpoptSolver`] keeps (those of its last four NLPs), 0 once
/// those solvers are dropped, whatever way their solves ended — the leak
/// check of the tests (`tests/no_leaks.rs`).
///
/// ```
/// use recede_ipopt::{IpoptSolver, live_problems};
/// use recede_nlp::{examples::Hs071, Solver};
/// IpoptSolver::default().solve(&mut Hs071::new(), None).unwrap();
/// assert_eq!(live_problems(), 0);
/// ```
pub fn live_problems() -> usize {
    LIVE_PROBLEMS.load(Ordering::SeqCst)
}

impl Drop for Problem {
    fn drop(&mut self) {
        // SAFETY: created by CreateIpoptProblem, freed exactly once here.
        unsafe { sys::FreeIpoptProblem(self.0) };
        LIVE_PROBLEMS.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Problem {
    /// Owns `raw`, a non-null problem from CreateIpoptProblem.
    fn new(raw: sys::IpoptProblem) -> Self {
        LIVE_PROBLEMS.fetch_add(1, Ordering::SeqCst);
        Self(raw)
    }

    fn set(&self, name: &str, value: &OptionValue) -> Result<(), SolveError> {
        let bad = |reason: &str| SolveError::InvalidSetting {
            name: name.to_string(),
            value: format!("{value:?}"),
            reason: reason.to_string(),
        };
        let key = CString::new(name).map_err(|_| bad("name contains NUL"))?;
        let key_ptr = key.as_ptr().cast_mut();
        // SAFETY: the problem is live; Ipopt copies the C strings, which stay
        // alive for the call (it takes non-const char* but does not write).
        let ok = unsafe {
            match value {
                OptionValue::Str(s) => {
                    let v = CString::new(s.as_str()).map_err(|_| bad("value contains NUL"))?;
                    sys::AddIpoptStrOption(self.0, key_ptr, v.as_ptr().cast_mut())
                }
                OptionValue::Num(v) => sys::AddIpoptNumOption(self.0, key_ptr, *v),
                OptionValue::Int(v) => sys::AddIpoptIntOption(self.0, key_ptr, *v),
            }
        };
        if ok == TRUE {
            Ok(())
        } else {
            Err(bad("rejected by Ipopt (unknown option or invalid value)"))
        }
    }
}

// SAFETY: an Ipopt problem has no affinity to the thread that created it;
// every use (solve, options, free) holds `IPOPT_LOCK`.
unsafe impl Send for Problem {}

/// An Ipopt problem kept for the next solve of an NLP with the same sizes
/// and bounds (what `CreateIpoptProblem` copies): creating a problem
/// registers all of Ipopt's options, about 0.2 ms with Debian's Ipopt
/// 3.11 — 2–3 % of a warm closed-loop step.
struct KeptProblem {
    problem: Problem,
    dims: recede_nlp::NlpDims,
    /// `zl, zu, gl, gu` as given to Ipopt.
    bounds: Vec<f64>,
}

impl KeptProblem {
    /// Whether the problem was created for `dims` and these bounds (bit
    /// for bit, in the order `zl, zu, gl, gu`).
    fn fits(&self, dims: recede_nlp::NlpDims, bounds: [&[f64]; 4]) -> bool {
        let mut kept = self.bounds.iter();
        self.dims == dims
            && self.bounds.len() == bounds.iter().map(|b| b.len()).sum::<usize>()
            && bounds
                .into_iter()
                .flatten()
                .all(|b| kept.next().is_some_and(|a| a.to_bits() == b.to_bits()))
    }
}

/// Problems a solver keeps: one per NLP of a closed loop's terminal
/// branches (the car has three), the least recently used dropped first.
const KEPT_PROBLEMS: usize = 4;

/// The Ipopt backend. It keeps the Ipopt problems of the last four NLPs
/// it solved and solves an NLP of the same sizes and bounds as one of them
/// with its problem (every option is set again each solve).
///
/// ```
/// use recede_ipopt::IpoptSolver;
/// use recede_nlp::{examples::Hs071, Solver, Status};
/// let mut solver = IpoptSolver::default();
/// let sol = solver.solve(&mut Hs071::new(), None).unwrap();
/// assert_eq!(sol.status, Status::Solved);
/// assert!((sol.objective - 17.014017).abs() < 1e-5);
/// ```
#[derive(Default)]
pub struct IpoptSolver {
    settings: IpoptSettings,
    cancel: Arc<AtomicBool>,
    /// Most recently used last.
    kept: Vec<KeptProblem>,
}

impl std::fmt::Debug for IpoptSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IpoptSolver")
            .field("settings", &self.settings)
            .field("kept_problems", &self.kept.len())
            .finish_non_exhaustive()
    }
}

/// A clone has the same settings and shares the cancel flag; it creates
/// its own Ipopt problem at its first solve.
impl Clone for IpoptSolver {
    fn clone(&self) -> Self {
        Self {
            settings: self.settings.clone(),
            cancel: Arc::clone(&self.cancel),
            kept: Vec::new(),
        }
    }
}

impl Drop for IpoptSolver {
    fn drop(&mut self) {
        if !self.kept.is_empty() {
            // Freeing a problem ends its MUMPS instance: under the lock.
            let _guard = IPOPT_LOCK
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            self.kept.clear();
        }
    }
}

impl IpoptSolver {
    /// A solver with `settings` (checked here).
    pub fn new(settings: IpoptSettings) -> Result<Self, SolveError> {
        settings.validate()?;
        Ok(Self {
            settings,
            cancel: Arc::default(),
            kept: Vec::new(),
        })
    }

    /// The Ipopt settings.
    pub fn ipopt_settings(&self) -> &IpoptSettings {
        &self.settings
    }

    /// A flag that stops a running solve at its next iteration when set
    /// (status `Interrupted`); cleared at the start of each solve.
    pub fn cancel_handle(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.cancel)
    }

    /// Ipopt's options for a solve with at most `max_iterations` and
    /// `time_left`.
    fn options(
        &self,
        warm: bool,
        max_iterations: usize,
        time_left: Option<Duration>,
    ) -> Vec<(&'static str, OptionValue)> {
        let s = &self.settings;
        let c = &s.common;
        let print_level = match c.verbosity {
            0 => 0,
            1 => 3,
            2 => 5,
            v => i32::from(v.min(10)) + 2,
        };
        let mut o = vec![
            ("option_file_name", OptionValue::Str(String::new())),
            ("sb", OptionValue::Str("yes".into())),
            ("print_level", OptionValue::Int(print_level)),
            ("tol", OptionValue::Num(c.tolerance)),
            ("constr_viol_tol", OptionValue::Num(c.constraint_tolerance)),
            ("acceptable_tol", OptionValue::Num(s.acceptable_tolerance)),
            // Ipopt relaxes bounds by 1e-8 and then projects the solution
            // back onto them (`honor_original_bounds`), which moves it off
            // the constraints it satisfied (2.5e-7 on HS071): solve the
            // problem as stated instead.
            ("bound_relax_factor", OptionValue::Num(0.0)),
            (
                "max_iter",
                OptionValue::Int(i32::try_from(max_iterations).unwrap_or(i32::MAX)),
            ),
            ("linear_solver", OptionValue::Str(s.linear_solver.clone())),
            (
                "mu_strategy",
                OptionValue::Str(match s.mu_strategy {
                    MuStrategy::Monotone => "monotone".into(),
                    MuStrategy::Adaptive => "adaptive".into(),
                }),
            ),
            (
                "hessian_approximation",
                OptionValue::Str(match s.hessian {
                    HessianMode::Exact => "exact".into(),
                    HessianMode::LimitedMemory => "limited-memory".into(),
                }),
            ),
        ];
        // A kept problem keeps the options of its last solve: those that
        // differ between solves are set every time, to Ipopt's defaults
        // where this solve has nothing of its own (no time limit: 1e6 s).
        o.push((
            "max_cpu_time",
            OptionValue::Num(time_left.map_or(1e6, |limit| limit.as_secs_f64().max(1e-6))),
        ));
        let (init_point, bound_push, mu_init) = if warm {
            ("yes", 1e-9, 1e-6)
        } else {
            ("no", 1e-3, 0.1)
        };
        o.push(("warm_start_init_point", OptionValue::Str(init_point.into())));
        o.push(("warm_start_bound_push", OptionValue::Num(bound_push)));
        o.push(("warm_start_mult_bound_push", OptionValue::Num(bound_push)));
        o.push(("mu_init", OptionValue::Num(mu_init)));
        o
    }
}

fn to_index(what: &'static str, v: usize) -> Result<sys::Index, SolveError> {
    sys::Index::try_from(v).map_err(|_| SolveError::Backend {
        backend: NAME,
        message: format!("{what} = {v} exceeds Ipopt's 32-bit index"),
    })
}

impl Solver for IpoptSolver {
    fn name(&self) -> &'static str {
        NAME
    }

    fn settings(&self) -> &CommonSettings {
        &self.settings.common
    }

    fn settings_mut(&mut self) -> &mut CommonSettings {
        &mut self.settings.common
    }

    fn solve_within(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
        limits: SolveLimits,
    ) -> Result<Solution, SolveError> {
        let start = Instant::now();
        let deadline = limits.deadline(&self.settings.common, start);
        self.settings.validate()?;
        let data = NlpProblemData::read(nlp)?;
        let (n, m) = (data.dims.n, data.dims.m);
        let (ni, mi) = (to_index("n", n)?, to_index("m", m)?);
        let (nj, nh) = (
            to_index("nnz_jacobian", data.dims.nnz_jacobian)?,
            to_index("nnz_hessian", data.dims.nnz_hessian)?,
        );

        let mut x = data.z0.clone();
        let mut mult_g = vec![0.0; m];
        let mut mult_l = vec![0.0; n];
        let mut mult_u = vec![0.0; n];
        let mut use_multipliers = false;
        if let Some(ws) = warm_start {
            ws.validate(data.dims)?;
            x.copy_from_slice(&ws.z);
            if let (true, Some(l), Some((bl, bu))) =
                (self.settings.warm_start, &ws.lambda, &ws.bound_multipliers)
            {
                mult_g.copy_from_slice(l);
                mult_l.copy_from_slice(bl);
                mult_u.copy_from_slice(bu);
                use_multipliers = true;
            }
        }

        // No panic can occur while the lock is held (callbacks catch them),
        // so a poisoned lock carries no broken state.
        let _guard = IPOPT_LOCK
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let (mut zl, mut zu, mut gl, mut gu) = (
            data.zl.clone(),
            data.zu.clone(),
            data.gl.clone(),
            data.gu.clone(),
        );
        // Ipopt reads ±1e19 as infinite.
        for v in zl.iter_mut().chain(gl.iter_mut()) {
            *v = v.max(-1e20);
        }
        for v in zu.iter_mut().chain(gu.iter_mut()) {
            *v = v.min(1e20);
        }
        // A solve that ends in an error drops it: the next one starts afresh.
        let bounds = [&zl[..], &zu[..], &gl[..], &gu[..]];
        let found = self.kept.iter().position(|k| k.fits(data.dims, bounds));
        let kept = match found {
            Some(i) => self.kept.remove(i),
            None => {
                if self.kept.len() >= KEPT_PROBLEMS {
                    self.kept.remove(0);
                }
                // SAFETY: bounds are arrays of n and m numbers, copied by
                // Ipopt; the callbacks have the declared signatures.
                let raw = unsafe {
                    sys::CreateIpoptProblem(
                        ni,
                        zl.as_mut_ptr(),
                        zu.as_mut_ptr(),
                        mi,
                        gl.as_mut_ptr(),
                        gu.as_mut_ptr(),
                        nj,
                        nh,
                        0,
                        eval_f,
                        eval_g,
                        eval_grad_f,
                        eval_jac_g,
                        eval_h,
                    )
                };
                if raw.is_null() {
                    return Err(SolveError::Backend {
                        backend: NAME,
                        message: "CreateIpoptProblem returned null".into(),
                    });
                }
                KeptProblem {
                    problem: Problem::new(raw),
                    dims: data.dims,
                    bounds: [&zl[..], &zu[..], &gl[..], &gu[..]].concat(),
                }
            }
        };
        let problem = &kept.problem;
        let max_iterations = limits.max_iterations(&self.settings.common);
        // Waiting for the lock used some of the time.
        let time_left = deadline.map(|d| d.saturating_duration_since(Instant::now()));
        for (name, value) in self.options(use_multipliers, max_iterations, time_left) {
            problem.set(name, &value)?;
        }
        for (name, value) in &self.settings.extra {
            problem.set(name, value)?;
        }
        // SAFETY: the problem is live; the callback has the declared signature.
        unsafe { sys::SetIntermediateCallback(problem.0, intermediate) };

        self.cancel.store(false, Ordering::Relaxed);
        let mut cb = CallbackData {
            nlp,
            data: &data,
            counts: EvalCounts::default(),
            iterations: 0,
            deadline,
            cancel: &self.cancel,
            failure: None,
            timed_out: false,
            cancelled: false,
        };
        let mut g = vec![0.0; m];
        let mut obj = f64::NAN;
        let null_if = |use_it: bool, v: &mut Vec<f64>| {
            if use_it {
                v.as_mut_ptr()
            } else {
                ptr::null_mut()
            }
        };
        let (pg, pl, pu) = (
            null_if(use_multipliers, &mut mult_g),
            null_if(use_multipliers, &mut mult_l),
            null_if(use_multipliers, &mut mult_u),
        );
        // With no warm multipliers Ipopt still writes the final ones: give
        // it output arrays.
        let (pg, pl, pu) = if use_multipliers {
            (pg, pl, pu)
        } else {
            (
                mult_g.as_mut_ptr(),
                mult_l.as_mut_ptr(),
                mult_u.as_mut_ptr(),
            )
        };
        // SAFETY: arrays sized n / m live across the call; `cb` outlives it
        // and is only accessed through the callbacks during it.
        let code = unsafe {
            sys::IpoptSolve(
                problem.0,
                x.as_mut_ptr(),
                g.as_mut_ptr(),
                &mut obj,
                pg,
                pl,
                pu,
                (&mut cb as *mut CallbackData<'_>).cast(),
            )
        };
        let status = match (&cb.failure, cb.timed_out, cb.cancelled) {
            (Some(Failure::Panic(message)), _, _) => {
                return Err(SolveError::CallbackPanicked {
                    backend: NAME,
                    message: message.clone(),
                });
            }
            (Some(Failure::Eval), _, _) => Status::EvaluationError,
            (None, true, _) => Status::TimeLimit,
            (None, false, true) => Status::Interrupted,
            (None, false, false) => map_status(code)?,
        };
        self.kept.push(kept);
        let counts = cb.counts;
        let iterations = cb.iterations;
        // Objective and violation measured by the NLP itself at the point
        // returned, against the original (unrelaxed) bounds.
        if cb.nlp.constraints(&x, &mut g).is_err() {
            g.fill(f64::NAN);
        }
        obj = cb.nlp.objective(&x).unwrap_or(f64::NAN);
        let max_violation = data.max_violation(&x, &g);
        Ok(Solution {
            status,
            z: x,
            lambda: mult_g,
            z_lower_multipliers: mult_l,
            z_upper_multipliers: mult_u,
            objective: obj,
            max_violation: if max_violation.is_nan() {
                f64::INFINITY
            } else {
                max_violation
            },
            stats: SolverStats {
                iterations,
                solve_time: start.elapsed(),
                evaluations: counts,
            },
        })
    }
}

/// Ipopt's return code as our status, or an error for calls that could
/// not proceed.
fn map_status(code: i32) -> Result<Status, SolveError> {
    use sys::status as s;
    Ok(match code {
        s::SOLVE_SUCCEEDED => Status::Solved,
        s::SOLVED_TO_ACCEPTABLE_LEVEL | s::FEASIBLE_POINT_FOUND => Status::AlmostSolved,
        s::INFEASIBLE_PROBLEM_DETECTED => Status::Infeasible,
        s::DIVERGING_ITERATES => Status::Unbounded,
        s::USER_REQUESTED_STOP => Status::Interrupted,
        s::MAXIMUM_ITERATIONS_EXCEEDED => Status::MaxIterations,
        s::MAXIMUM_CPUTIME_EXCEEDED => Status::TimeLimit,
        s::SEARCH_DIRECTION_BECOMES_TOO_SMALL
        | s::RESTORATION_FAILED
        | s::ERROR_IN_STEP_COMPUTATION => Status::NumericalError,
        s::INVALID_NUMBER_DETECTED => Status::EvaluationError,
        s::INVALID_OPTION => {
            return Err(SolveError::InvalidSetting {
                name: "ipopt".into(),
                value: String::new(),
                reason: "Ipopt reported an invalid option".into(),
            });
        }
        other => {
            let what = match other {
                s::NOT_ENOUGH_DEGREES_OF_FREEDOM => "not enough degrees of freedom",
                s::INVALID_PROBLEM_DEFINITION => "invalid problem definition",
                s::INSUFFICIENT_MEMORY => "insufficient memory",
                s::UNRECOVERABLE_EXCEPTION | s::NONIPOPT_EXCEPTION_THROWN | s::INTERNAL_ERROR => {
                    "internal error"
                }
                _ => "unknown return code",
            };
            return Err(SolveError::Backend {
                backend: NAME,
                message: format!("{what} (Ipopt status {other})"),
            });
        }
    })
}
