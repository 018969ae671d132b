//! [`Guarded`]: an [`Nlp`] behind the guards every backend needs — a panic
//! in the NLP's code is caught and turned into a value, non-finite results
//! become [`EvalError`]s, and each call is counted.
//!
//! Backends see two layers of failure: `Err(CallbackPanic)` (stop the solve,
//! report [`crate::SolveError::CallbackPanicked`]) and `Ok(Err(EvalError))`
//! (the point is bad; a line search can step back).
//!
//! ```
//! use recede_nlp::{examples::Hs071, guard::Guarded};
//! let mut nlp = Hs071::new();
//! let mut guarded = Guarded::new(&mut nlp);
//! let f = guarded.objective(&[1.0, 5.0, 5.0, 1.0]).unwrap().unwrap();
//! assert_eq!(f, 16.0);
//! assert_eq!(guarded.counts.objective, 1);
//! ```

use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::error::EvalError;
use crate::problem::Nlp;
use crate::solver::EvalCounts;

/// A callback panicked; the message of its payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CallbackPanic(pub String);

/// What a guarded call returns.
pub type Guard<T> = Result<Result<T, EvalError>, CallbackPanic>;

/// The NLP behind panic and finiteness guards, with counts.
pub struct Guarded<'a> {
    nlp: &'a mut dyn Nlp,
    /// Calls so far.
    pub counts: EvalCounts,
}

/// The text of a panic payload (`&str` or `String`, else a placeholder).
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "non-string panic payload".to_string())
}

impl<'a> Guarded<'a> {
    /// Wraps `nlp` with zero counts.
    pub fn new(nlp: &'a mut dyn Nlp) -> Self {
        Self {
            nlp,
            counts: EvalCounts::default(),
        }
    }

    fn call<T>(&mut self, f: impl FnOnce(&mut dyn Nlp) -> Result<T, EvalError>) -> Guard<T> {
        let nlp = &mut *self.nlp;
        catch_unwind(AssertUnwindSafe(|| f(nlp))).map_err(|p| CallbackPanic(panic_message(&*p)))
    }

    /// `f(z)`, finite.
    pub fn objective(&mut self, z: &[f64]) -> Guard<f64> {
        self.counts.objective += 1;
        self.call(|nlp| {
            let f = nlp.objective(z)?;
            EvalError::check("objective", &[f]).map(|()| f)
        })
    }

    /// `g(z)` into `g`, finite.
    pub fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Guard<()> {
        self.counts.constraints += 1;
        self.call(|nlp| {
            nlp.constraints(z, g)?;
            EvalError::check("constraints", g)
        })
    }

    /// `∇f(z)` into `out`, finite.
    pub fn gradient(&mut self, z: &[f64], out: &mut [f64]) -> Guard<()> {
        self.counts.gradient += 1;
        self.call(|nlp| {
            nlp.gradient(z, out)?;
            EvalError::check("gradient", out)
        })
    }

    /// Jacobian values into `out`, finite.
    pub fn jacobian(&mut self, z: &[f64], out: &mut [f64]) -> Guard<()> {
        self.counts.jacobian += 1;
        self.call(|nlp| {
            nlp.jacobian_values(z, out)?;
            EvalError::check("jacobian", out)
        })
    }

    /// Hessian of `f + λᵀg` (σ = 1) into `out`, finite.
    pub fn hessian(&mut self, z: &[f64], lambda: &[f64], out: &mut [f64]) -> Guard<()> {
        self.counts.hessian += 1;
        self.call(|nlp| {
            nlp.hessian_values(z, 1.0, lambda, out)?;
            EvalError::check("hessian", out)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::examples::Hs071;

    struct Panicky;
    impl Nlp for Panicky {
        fn dims(&self) -> crate::NlpDims {
            crate::NlpDims {
                n: 1,
                ..Default::default()
            }
        }
        fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
            l[0] = f64::NEG_INFINITY;
            u[0] = f64::INFINITY;
        }
        fn constraint_bounds(&self, _: &mut [f64], _: &mut [f64]) {}
        fn initial_point(&self, z: &mut [f64]) {
            z[0] = 0.0;
        }
        fn jacobian_structure(&self, _: &mut [usize], _: &mut [usize]) {}
        fn hessian_structure(&self, _: &mut [usize], _: &mut [usize]) {}
        fn objective(&mut self, _: &[f64]) -> Result<f64, EvalError> {
            panic!("boom")
        }
        fn gradient(&mut self, _: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
            g[0] = f64::NAN;
            Ok(())
        }
        fn constraints(&mut self, _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
            Ok(())
        }
        fn jacobian_values(&mut self, _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
            Ok(())
        }
        fn hessian_values(
            &mut self,
            _: &[f64],
            _: f64,
            _: &[f64],
            _: &mut [f64],
        ) -> Result<(), EvalError> {
            Ok(())
        }
    }

    #[test]
    fn panics_and_non_finite_values_become_values() {
        let mut nlp = Panicky;
        let mut g = Guarded::new(&mut nlp);
        assert_eq!(g.objective(&[0.0]), Err(CallbackPanic("boom".to_string())));
        let mut out = [0.0];
        assert!(matches!(
            g.gradient(&[0.0], &mut out),
            Ok(Err(EvalError::NonFinite {
                what: "gradient",
                index: 0,
                value
            })) if value.is_nan()
        ));
        assert_eq!((g.counts.objective, g.counts.gradient), (1, 1));
        let mut hs = Hs071::new();
        assert!(Guarded::new(&mut hs).objective(&[1.0; 4]).is_ok());
    }
}
