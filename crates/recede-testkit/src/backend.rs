//! Checks and problems shared by the backends' tests:
//! the Hock–Schittkowski solution check, an independent stationarity
//! measure, an infeasible problem, and HS071 behind an evaluation hook
//! (to fail, panic or record).

use recede_nlp::examples::{Hs071, HsProblem};
use recede_nlp::{EvalError, Nlp, NlpDims, NlpProblemData, Solution, SolveError, Solver, Status};

/// `‖∇f + Jᵀλ − μ_L + μ_U‖∞` at the solution, computed from the NLP
/// itself (not from the backend's residuals).
pub fn stationarity(nlp: &mut dyn Nlp, sol: &Solution) -> f64 {
    let d = NlpProblemData::read(nlp).unwrap();
    let mut r = vec![0.0; d.dims.n];
    nlp.gradient(&sol.z, &mut r).unwrap();
    let mut jac = vec![0.0; d.dims.nnz_jacobian];
    nlp.jacobian_values(&sol.z, &mut jac).unwrap();
    for ((&row, &col), v) in d.jac_rows.iter().zip(&d.jac_cols).zip(&jac) {
        r[col] += sol.lambda[row] * v;
    }
    for (j, rj) in r.iter_mut().enumerate() {
        *rj += sol.z_upper_multipliers[j] - sol.z_lower_multipliers[j];
    }
    r.iter().fold(0.0, |a: f64, v| a.max(v.abs()))
}

/// A Hock–Schittkowski solution: `Solved`, the known optimal value to 1e-7
/// (relative to `1 + |f*|`), the minimiser to `minimiser_tol`, violation
/// at most 1e-8, stationarity of the returned multipliers below 1e-6. The
/// problem's documented local minimum ([`HsProblem::local_minimum`]) is
/// accepted in the same terms.
pub fn assert_hock_schittkowski_solution(
    p: &mut HsProblem,
    sol: &Solution,
    label: &str,
    minimiser_tol: f64,
) {
    let n = p.dims().n;
    assert_eq!(sol.status, Status::Solved, "{} {label}", p.name);
    let close = |value: f64| (sol.objective - value).abs() <= 1e-7 * (1.0 + value.abs());
    let (value, minimiser) = match p.local_minimum {
        Some((value, point)) if !close(p.optimal_value) => (value, point),
        _ => (p.optimal_value, p.minimiser),
    };
    assert!(
        close(value),
        "{} {label}: f = {} vs {}",
        p.name,
        sol.objective,
        value
    );
    for (a, b) in sol.z.iter().zip(&minimiser[..n]) {
        assert!(
            (a - b).abs() < minimiser_tol,
            "{} {label}: {:?}",
            p.name,
            sol.z
        );
    }
    assert!(sol.max_violation <= 1e-8, "{} {label}", p.name);
    assert!(stationarity(p, sol) < 1e-6, "{} {label}", p.name);
}

/// A gradient that fails after three calls ends the solve as
/// `EvaluationError` at a finite point; one that panics becomes
/// `SolveError::CallbackPanicked` naming the backend and carrying the
/// message; the solver solves HS071 afterwards.
pub fn assert_callback_failures_are_reported(solver: &mut dyn Solver) {
    let sol = solver.solve(&mut failing(false), None).unwrap();
    assert_eq!(sol.status, Status::EvaluationError);
    assert!(sol.z.iter().all(|v| v.is_finite()));
    match solver.solve(&mut failing(true), None) {
        Err(SolveError::CallbackPanicked { backend, message }) => {
            assert_eq!(backend, solver.name());
            assert!(message.contains("gradient exploded"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    // The solver is usable afterwards.
    let sol = solver.solve(&mut Hs071::new(), None).unwrap();
    assert_eq!(sol.status, Status::Solved);
}

/// `min x² + y²` with constraints that no point satisfies: `x ≥ 1` with
/// `x ≤ 0` (linear), or the unit disc with `x + y ≥ 3` (nonlinear).
pub struct Infeasible {
    /// Which of the two.
    pub nonlinear: bool,
}

impl Nlp for Infeasible {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: 2,
            m: 2,
            nnz_jacobian: 4,
            nnz_hessian: 2,
        }
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(-10.0);
        u.fill(10.0);
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        if self.nonlinear {
            l.copy_from_slice(&[f64::NEG_INFINITY, 3.0]);
            u.copy_from_slice(&[1.0, f64::INFINITY]);
        } else {
            l.copy_from_slice(&[1.0, f64::NEG_INFINITY]);
            u.copy_from_slice(&[f64::INFINITY, 0.0]);
        }
    }
    fn initial_point(&self, z: &mut [f64]) {
        z.copy_from_slice(&[2.0, -1.0]);
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        r.copy_from_slice(&[0, 0, 1, 1]);
        c.copy_from_slice(&[0, 1, 0, 1]);
    }
    fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        r.copy_from_slice(&[0, 1]);
        c.copy_from_slice(&[0, 1]);
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        Ok(z[0] * z[0] + z[1] * z[1])
    }
    fn gradient(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        g[0] = 2.0 * z[0];
        g[1] = 2.0 * z[1];
        Ok(())
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        if self.nonlinear {
            g[0] = z[0] * z[0] + z[1] * z[1];
            g[1] = z[0] + z[1];
        } else {
            g[0] = z[0];
            g[1] = z[0];
        }
        Ok(())
    }
    fn jacobian_values(&mut self, z: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        if self.nonlinear {
            v.copy_from_slice(&[2.0 * z[0], 2.0 * z[1], 1.0, 1.0]);
        } else {
            v.copy_from_slice(&[1.0, 0.0, 1.0, 0.0]);
        }
        Ok(())
    }
    fn hessian_values(
        &mut self,
        _z: &[f64],
        sigma: f64,
        lambda: &[f64],
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        let c = if self.nonlinear { 2.0 * lambda[0] } else { 0.0 };
        v.fill(2.0 * sigma + c);
        Ok(())
    }
}

/// HS071 with a hook called before every evaluation as `hook(what, z)`
/// (`what`: `"objective"`, `"gradient"`, …); an error from the hook is
/// returned instead of evaluating. `start` replaces the initial point.
pub struct Hooked<F> {
    /// The problem.
    pub inner: Hs071,
    /// Another initial point, if any.
    pub start: Option<[f64; 4]>,
    /// Called before each evaluation.
    pub hook: F,
}

impl<F: FnMut(&'static str, &[f64]) -> Result<(), EvalError>> Nlp for Hooked<F> {
    fn dims(&self) -> NlpDims {
        self.inner.dims()
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.inner.variable_bounds(l, u)
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.inner.constraint_bounds(l, u)
    }
    fn initial_point(&self, z: &mut [f64]) {
        match self.start {
            Some(start) => z.copy_from_slice(&start),
            None => self.inner.initial_point(z),
        }
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        self.inner.jacobian_structure(r, c)
    }
    fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        self.inner.hessian_structure(r, c)
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        (self.hook)("objective", z)?;
        self.inner.objective(z)
    }
    fn gradient(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        (self.hook)("gradient", z)?;
        self.inner.gradient(z, g)
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        (self.hook)("constraints", z)?;
        self.inner.constraints(z, g)
    }
    fn jacobian_values(&mut self, z: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        (self.hook)("jacobian", z)?;
        self.inner.jacobian_values(z, v)
    }
    fn hessian_values(
        &mut self,
        z: &[f64],
        s: f64,
        l: &[f64],
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        (self.hook)("hessian", z)?;
        self.inner.hessian_values(z, s, l, v)
    }
}

/// HS071 whose gradient fails after three calls: with an error, or by
/// panicking with "gradient exploded".
fn failing(panic: bool) -> Hooked<impl FnMut(&'static str, &[f64]) -> Result<(), EvalError>> {
    let mut calls = 0;
    Hooked {
        inner: Hs071::new(),
        start: None,
        hook: move |what, _: &[f64]| {
            if what == "gradient" {
                calls += 1;
                if calls > 3 {
                    if panic {
                        panic!("gradient exploded");
                    }
                    return Err(EvalError::NonFinite {
                        what,
                        index: 0,
                        value: f64::NAN,
                    });
                }
            }
            Ok(())
        },
    }
}
