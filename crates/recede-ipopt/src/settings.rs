//! Typed Ipopt settings, with a pass-through for every other option.

use recede_nlp::{CommonSettings, SolveError};

/// Ipopt's barrier-parameter update.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MuStrategy {
    /// Fiacco–McCormick monotone decrease (Ipopt's default).
    Monotone,
    /// Adaptive (often fewer iterations on well-scaled problems).
    Adaptive,
}

/// Second derivatives: the exact Lagrangian Hessian, or L-BFGS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HessianMode {
    /// Exact Hessian from the NLP.
    Exact,
    /// Ipopt's limited-memory quasi-Newton approximation.
    LimitedMemory,
}

/// A value for a pass-through option.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionValue {
    /// A string option.
    Str(String),
    /// A numeric option.
    Num(f64),
    /// An integer option.
    Int(i32),
}

/// Settings of [`crate::IpoptSolver`]: the common ones plus Ipopt's.
///
/// ```
/// use recede_ipopt::{IpoptSettings, MuStrategy, OptionValue};
/// let s = IpoptSettings::default()
///     .mu_strategy(MuStrategy::Adaptive)
///     .option("bound_push", OptionValue::Num(1e-4));
/// assert!(s.validate().is_ok());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct IpoptSettings {
    /// Tolerance, iterations, time limit, verbosity.
    pub common: CommonSettings,
    /// Ipopt's `acceptable_tol` (default 1e-6).
    pub acceptable_tolerance: f64,
    /// Barrier update.
    pub mu_strategy: MuStrategy,
    /// Linear solver name (Debian's build has `mumps`).
    pub linear_solver: String,
    /// Exact or limited-memory Hessian.
    pub hessian: HessianMode,
    /// Use the multipliers of a warm start (`warm_start_init_point`).
    pub warm_start: bool,
    /// Any other Ipopt option, applied last (Ipopt rejects unknown names
    /// and bad values, which becomes [`SolveError::InvalidSetting`]).
    pub extra: Vec<(String, OptionValue)>,
}

impl Default for IpoptSettings {
    /// Common defaults, acceptable tolerance 1e-6, monotone µ, MUMPS, exact
    /// Hessian, warm starts honoured, no extra options.
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            acceptable_tolerance: 1e-6,
            mu_strategy: MuStrategy::Monotone,
            linear_solver: "mumps".to_string(),
            hessian: HessianMode::Exact,
            warm_start: true,
            extra: Vec::new(),
        }
    }
}

impl IpoptSettings {
    /// Sets the barrier strategy.
    pub fn mu_strategy(mut self, s: MuStrategy) -> Self {
        self.mu_strategy = s;
        self
    }
    /// Sets the Hessian mode.
    pub fn hessian(mut self, h: HessianMode) -> Self {
        self.hessian = h;
        self
    }
    /// Replaces the common settings.
    pub fn common(mut self, c: CommonSettings) -> Self {
        self.common = c;
        self
    }
    /// Adds a pass-through option.
    pub fn option(mut self, name: &str, value: OptionValue) -> Self {
        self.extra.push((name.to_string(), value));
        self
    }

    /// Checks values that need no Ipopt to judge.
    pub fn validate(&self) -> Result<(), SolveError> {
        self.common.validate()?;
        if !(self.acceptable_tolerance.is_finite() && self.acceptable_tolerance > 0.0) {
            return Err(SolveError::InvalidSetting {
                name: "acceptable_tolerance".into(),
                value: self.acceptable_tolerance.to_string(),
                reason: "must be finite and > 0".into(),
            });
        }
        for (name, value) in &self.extra {
            if name.is_empty()
                || name.contains('\0')
                || matches!(value, OptionValue::Str(s) if s.contains('\0'))
            {
                return Err(SolveError::InvalidSetting {
                    name: name.clone(),
                    value: format!("{value:?}"),
                    reason: "option names and values must be non-empty C strings".into(),
                });
            }
        }
        Ok(())
    }
}
