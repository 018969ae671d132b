//! The safeguarded Powell–Hestenes–Rockafellar augmented Lagrangian of
//! `min f s.t. gl ≤ g ≤ gu` (bounds on `z` stay outside it, kept exactly by
//! the inner solver):
//!
//! ```text
//! Φ(z) = f(z) + Σ_i ψ_i,   s_i = g_i + λ̄_i/ρ,
//! ψ_i = λ̄_i (g_i − gu_i) + ρ/2 (g_i − gu_i)²   if s_i > gu_i,
//!       λ̄_i (g_i − gl_i) + ρ/2 (g_i − gl_i)²   if s_i < gl_i,
//!       −λ̄_i² / (2ρ)                           otherwise,
//! ∇Φ(z) = ∇f(z) + J(z)ᵀ λ̂,   λ̂_i = ρ (s_i − clamp(s_i, gl_i, gu_i)).
//! ```
//!
//! This is `f + ρ/2 dist(g + λ̄/ρ, [gl, gu])² − ‖λ̄‖²/(2ρ)`, written so that
//! no term of size `λ̄²/ρ` is added to an active row (it would cost digits
//! in the line search's differences). `λ̂` is the first-order multiplier
//! update, with Ipopt's sign convention (`L = f + λᵀg`, `λ > 0` at an
//! upper bound). One point is cached: a line search asks for the value and
//! then the gradient at the same point, and the outer loop reads `g`, `∇f`
//! and `J` at the subproblem's solution without evaluating again. No
//! allocation after construction.

use std::cell::RefCell;

use argmin::core::{CostFunction, Gradient};
use recede_nlp::guard::{CallbackPanic, Guarded};
use recede_nlp::{EvalCounts, EvalError, Nlp, NlpProblemData};

/// Why an evaluation of `Φ` failed.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Failure {
    /// The NLP returned an error or a non-finite value.
    Eval(EvalError),
    /// The NLP's code panicked.
    Panic(String),
}

impl From<CallbackPanic> for Failure {
    fn from(p: CallbackPanic) -> Self {
        Failure::Panic(p.0)
    }
}

fn checked(r: recede_nlp::guard::Guard<()>) -> Result<(), Failure> {
    r?.map_err(Failure::Eval)
}

/// `Φ`, `∇Φ` and what they are made of, at one cached point.
pub(crate) struct AugmentedLagrangian<'a> {
    nlp: Guarded<'a>,
    data: &'a NlpProblemData,
    lambda_bar: Vec<f64>,
    rho: f64,
    at: Vec<f64>,
    /// `f` and `g` at `at`.
    have_values: bool,
    /// `∇f` and `J` at `at`.
    have_derivatives: bool,
    /// `Φ` and `λ̂` for the current `λ̄`, `ρ`.
    have_merit: bool,
    /// `∇Φ` for the current `λ̄`, `ρ`.
    have_merit_gradient: bool,
    f: f64,
    g: Vec<f64>,
    grad_f: Vec<f64>,
    jac: Vec<f64>,
    lambda_hat: Vec<f64>,
    value: f64,
    grad: Vec<f64>,
    /// The last failure, for the outer loop to read after argmin has turned
    /// it into an opaque error.
    failure: Option<Failure>,
}

impl<'a> AugmentedLagrangian<'a> {
    /// Workspaces sized for `data`; multipliers zero, penalty one.
    pub(crate) fn new(nlp: &'a mut dyn Nlp, data: &'a NlpProblemData) -> Self {
        let (n, m) = (data.dims.n, data.dims.m);
        Self {
            nlp: Guarded::new(nlp),
            data,
            lambda_bar: vec![0.0; m],
            rho: 1.0,
            at: vec![f64::NAN; n],
            have_values: false,
            have_derivatives: false,
            have_merit: false,
            have_merit_gradient: false,
            f: f64::NAN,
            g: vec![0.0; m],
            grad_f: vec![0.0; n],
            jac: vec![0.0; data.dims.nnz_jacobian],
            lambda_hat: vec![0.0; m],
            value: f64::NAN,
            grad: vec![0.0; n],
            failure: None,
        }
    }

    /// Sets the multipliers and penalty of the merit function (`λ̄` is
    /// copied as given; the caller clips it).
    pub(crate) fn set_merit(&mut self, lambda_bar: &[f64], rho: f64) {
        self.lambda_bar.copy_from_slice(lambda_bar);
        self.rho = rho;
        self.have_merit = false;
        self.have_merit_gradient = false;
    }

    fn move_to(&mut self, z: &[f64]) {
        // Bitwise comparison: the cache serves exactly the same point.
        if self
            .at
            .iter()
            .zip(z)
            .any(|(a, b)| a.to_bits() != b.to_bits())
        {
            self.at.copy_from_slice(z);
            self.have_values = false;
            self.have_derivatives = false;
            self.have_merit = false;
            self.have_merit_gradient = false;
        }
    }

    /// `f(z)` and `g(z)`, cached. `∇f` and `J` are evaluated with them:
    /// every point this solver evaluates is asked for its gradient too (a
    /// line search's trial points, the iterates), and an NLP that
    /// evaluates its elements once per point for values and derivatives
    /// alike (multiple and single shooting's `OcpNlp`) then runs one
    /// differentiated pass per point instead of a plain one and a
    /// differentiated one.
    pub(crate) fn values(&mut self, z: &[f64]) -> Result<f64, Failure> {
        self.move_to(z);
        if !self.have_values {
            self.derivatives(z)?;
            self.f = self.nlp.objective(z)?.map_err(Failure::Eval)?;
            checked(self.nlp.constraints(z, &mut self.g))?;
            self.have_values = true;
        }
        Ok(self.f)
    }

    /// `∇f(z)` and `J(z)`, cached (for the point [`Self::move_to`] set).
    fn derivatives(&mut self, z: &[f64]) -> Result<(), Failure> {
        if !self.have_derivatives {
            checked(self.nlp.gradient(z, &mut self.grad_f))?;
            checked(self.nlp.jacobian(z, &mut self.jac))?;
            self.have_derivatives = true;
        }
        Ok(())
    }

    /// `Φ(z)`.
    pub(crate) fn value(&mut self, z: &[f64]) -> Result<f64, Failure> {
        self.values(z)?;
        if !self.have_merit {
            let rho = self.rho;
            let mut value = self.f;
            for i in 0..self.g.len() {
                let (g, lb) = (self.g[i], self.lambda_bar[i]);
                let (term, lambda) = match self.penalised_bound(i) {
                    Some(bound) => {
                        let r = g - bound;
                        (lb * r + 0.5 * rho * r * r, lb + rho * r)
                    }
                    None => (-0.5 * lb * lb / rho, 0.0),
                };
                value += term;
                self.lambda_hat[i] = lambda;
            }
            self.value = value;
            self.have_merit = true;
        }
        Ok(self.value)
    }

    /// `∇Φ(z)`.
    pub(crate) fn gradient(&mut self, z: &[f64]) -> Result<&[f64], Failure> {
        self.value(z)?;
        if !self.have_merit_gradient {
            self.grad.copy_from_slice(&self.grad_f);
            let d = self.data;
            for ((&r, &c), &v) in d.jac_rows.iter().zip(&d.jac_cols).zip(&self.jac) {
                self.grad[c] += v * self.lambda_hat[r];
            }
            self.have_merit_gradient = true;
        }
        Ok(&self.grad)
    }

    /// `‖g − clamp(g + λ̄/ρ, gl, gu)‖∞` at the cached point: zero exactly
    /// when `g` is feasible and `λ̄` complementary to it (ALGENCAN's
    /// measure for the penalty update).
    pub(crate) fn infeasibility(&self) -> f64 {
        let d = self.data;
        (0..self.g.len())
            .map(|i| {
                let s = self.g[i] + self.lambda_bar[i] / self.rho;
                (self.g[i] - s.clamp(d.gl[i], d.gu[i])).abs()
            })
            .fold(0.0, f64::max)
    }

    /// The rows the merit function penalises at the cached point (those
    /// whose shifted value `g + λ̄/ρ` lies outside their bounds), up to
    /// `limit + 1` of them (so that a caller with room for `limit + 1`
    /// learns there are too many without an allocation).
    pub(crate) fn penalised_rows(&self, rows: &mut Vec<usize>, limit: usize) {
        rows.clear();
        for i in 0..self.g.len() {
            if self.penalised_bound(i).is_some() {
                rows.push(i);
                if rows.len() > limit {
                    return;
                }
            }
        }
    }

    /// The bound row `i`'s shifted value `g + λ̄/ρ` lies beyond (the row
    /// is then penalised against it), if any.
    fn penalised_bound(&self, i: usize) -> Option<f64> {
        let (d, s) = (self.data, self.g[i] + self.lambda_bar[i] / self.rho);
        if s > d.gu[i] {
            Some(d.gu[i])
        } else if s < d.gl[i] {
            Some(d.gl[i])
        } else {
            None
        }
    }

    /// The penalty in force.
    pub(crate) fn rho(&self) -> f64 {
        self.rho
    }

    /// Row `r` of `J` at the cached point, densely.
    pub(crate) fn jacobian_row(&self, r: usize, out: &mut [f64]) {
        out.fill(0.0);
        let d = self.data;
        for ((&row, &col), &v) in d.jac_rows.iter().zip(&d.jac_cols).zip(&self.jac) {
            if row == r {
                out[col] += v;
            }
        }
    }

    /// The cached point.
    pub(crate) fn point(&self) -> &[f64] {
        &self.at
    }
    /// `g` at the cached point.
    pub(crate) fn g(&self) -> &[f64] {
        &self.g
    }
    /// `∇f` at the cached point.
    pub(crate) fn grad_f(&self) -> &[f64] {
        &self.grad_f
    }
    /// `J` at the cached point.
    pub(crate) fn jacobian(&self) -> &[f64] {
        &self.jac
    }
    /// `λ̂` at the cached point.
    pub(crate) fn lambda_hat(&self) -> &[f64] {
        &self.lambda_hat
    }
    /// `∇Φ` at the cached point (valid after [`Self::gradient`]).
    pub(crate) fn merit_gradient(&self) -> &[f64] {
        &self.grad
    }
    /// Callback counts so far.
    pub(crate) fn counts(&self) -> EvalCounts {
        self.nlp.counts
    }
    /// Takes the last recorded failure.
    pub(crate) fn take_failure(&mut self) -> Option<Failure> {
        self.failure.take()
    }
}

/// `Φ` as argmin sees it: `&self` methods over a `RefCell`, owned
/// `Vec<f64>` gradients (argmin's interface; the one allocation per
/// gradient call is argmin's, not ours).
pub(crate) struct MeritProblem<'r, 'a> {
    al: RefCell<&'r mut AugmentedLagrangian<'a>>,
}

impl<'r, 'a> MeritProblem<'r, 'a> {
    pub(crate) fn new(al: &'r mut AugmentedLagrangian<'a>) -> Self {
        Self {
            al: RefCell::new(al),
        }
    }

    /// Runs `f` on the merit function (for the inner solver's own reads).
    pub(crate) fn with<T>(&self, f: impl FnOnce(&mut AugmentedLagrangian<'a>) -> T) -> T {
        f(&mut self.al.borrow_mut())
    }
}

fn record(al: &mut AugmentedLagrangian<'_>, failure: Failure) -> argmin::core::Error {
    let message = match &failure {
        Failure::Eval(e) => e.to_string(),
        Failure::Panic(m) => format!("callback panicked: {m}"),
    };
    al.failure = Some(failure);
    argmin::core::Error::msg(message)
}

/// A line search's arithmetic (secant steps between equal values) can
/// produce a non-finite trial point; that is the search's failure, not the
/// NLP's, so the NLP is not called and no failure is recorded.
fn refuse_non_finite(z: &[f64]) -> Result<(), argmin::core::Error> {
    if z.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(argmin::core::Error::msg("non-finite trial point"))
    }
}

impl CostFunction for MeritProblem<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, z: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        refuse_non_finite(z)?;
        let mut al = self.al.borrow_mut();
        al.value(z).map_err(|f| record(&mut al, f))
    }
}

impl Gradient for MeritProblem<'_, '_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, z: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        refuse_non_finite(z)?;
        let mut al = self.al.borrow_mut();
        match al.gradient(z) {
            Ok(g) => Ok(g.to_vec()),
            Err(f) => Err(record(&mut al, f)),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use recede_nlp::examples::Hs071;

    /// Central differences of `Φ` against `∇Φ`, with multipliers that put
    /// HS071's rows on every branch (above, below, inside).
    #[test]
    fn gradient_matches_finite_differences_on_every_branch() {
        let mut nlp = Hs071::new();
        let data = NlpProblemData::read(&nlp).unwrap();
        let mut al = AugmentedLagrangian::new(&mut nlp, &data);
        let z = [1.2, 4.1, 3.9, 1.7];
        for (lambda, rho) in [
            ([0.0, 0.0], 10.0),
            ([-30.0, 2.0], 0.5),
            ([5.0, -3.0], 100.0),
        ] {
            al.set_merit(&lambda, rho);
            let grad = al.gradient(&z).unwrap().to_vec();
            for j in 0..4 {
                let h = 1e-6;
                let (mut zp, mut zm) = (z, z);
                zp[j] += h;
                zm[j] -= h;
                let fd = (al.value(&zp).unwrap() - al.value(&zm).unwrap()) / (2.0 * h);
                assert!(
                    (fd - grad[j]).abs() <= 1e-6 * (1.0 + grad[j].abs()),
                    "λ̄ {lambda:?} ρ {rho}: ∂{j} {} vs {fd}",
                    grad[j]
                );
            }
        }
    }

    /// The merit function is `f + ρ/2 dist(g + λ̄/ρ, [gl, gu])² − ‖λ̄‖²/(2ρ)`.
    #[test]
    fn value_is_the_phr_formula() {
        let mut nlp = Hs071::new();
        let data = NlpProblemData::read(&nlp).unwrap();
        let z = [1.2, 4.1, 3.9, 1.7];
        let (f, mut g) = (nlp.objective(&z).unwrap(), [0.0; 2]);
        nlp.constraints(&z, &mut g).unwrap();
        let mut al = AugmentedLagrangian::new(&mut nlp, &data);
        let (lambda, rho) = ([-30.0, 2.0], 0.5);
        al.set_merit(&lambda, rho);
        let mut expected = f;
        for i in 0..2 {
            let s: f64 = g[i] + lambda[i] / rho;
            let dist = s - s.clamp(data.gl[i], data.gu[i]);
            expected += 0.5 * rho * dist * dist - lambda[i] * lambda[i] / (2.0 * rho);
        }
        let value = al.value(&z).unwrap();
        assert!(
            (value - expected).abs() < 1e-10 * expected.abs(),
            "{value} vs {expected}"
        );
    }

    /// Every point is asked for `Φ` and then `∇Φ`: the first request
    /// evaluates the derivatives too, so an NLP that caches its elements
    /// per point runs one pass, and the second request evaluates nothing.
    #[test]
    fn a_new_point_is_evaluated_with_its_derivatives_in_one_visit() {
        let mut nlp = Hs071::new();
        let data = NlpProblemData::read(&nlp).unwrap();
        let mut al = AugmentedLagrangian::new(&mut nlp, &data);
        al.set_merit(&[1.0, -1.0], 10.0);
        for (k, z) in [[1.2, 4.1, 3.9, 1.7], [1.3, 4.0, 3.8, 1.6]]
            .iter()
            .enumerate()
        {
            al.value(z).unwrap();
            let c = al.counts();
            let visits = k + 1;
            assert_eq!(
                (c.objective, c.constraints, c.gradient, c.jacobian),
                (visits, visits, visits, visits)
            );
            al.gradient(z).unwrap();
            assert_eq!(al.counts(), c);
        }
    }

    #[test]
    fn evaluations_do_not_allocate() {
        let mut nlp = Hs071::new();
        let data = NlpProblemData::read(&nlp).unwrap();
        let mut al = AugmentedLagrangian::new(&mut nlp, &data);
        al.set_merit(&[1.0, -1.0], 10.0);
        let mut z = [1.2, 4.1, 3.9, 1.7];
        let allocations = recede_testkit::alloc::allocations_during(|| {
            for k in 0..10 {
                z[0] += 1e-3 * k as f64;
                let _ = al.gradient(&z);
                al.set_merit(&[0.5, -0.5], 20.0);
                let _ = al.value(&z);
            }
        });
        assert_eq!(allocations, 0);
    }
}
