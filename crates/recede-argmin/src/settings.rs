//! Settings of the augmented-Lagrangian solver: the common ones plus its
//! own, with defaults and a builder.

use recede_nlp::{CommonSettings, SolveError};

/// The line search of the inner L-BFGS, both from argmin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineSearchMethod {
    /// Moré–Thuente (strong Wolfe conditions, `c1 = 1e-4`, `c2 = 0.9`).
    MoreThuente,
    /// Hager–Zhang (approximate Wolfe conditions, argmin's defaults).
    HagerZhang,
}

/// Settings of [`crate::AugLagSolver`].
///
/// `common.max_iterations` bounds the total number of inner L-BFGS
/// iterations over all subproblems — the work that costs — and
/// `max_outer_iterations` the number of multiplier updates.
///
/// ```
/// use recede_argmin::{AugLagSettings, LineSearchMethod};
/// let s = AugLagSettings::default().memory(5).line_search(LineSearchMethod::HagerZhang);
/// assert!(s.validate().is_ok());
/// assert!(AugLagSettings::default().penalty_growth(1.0).validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct AugLagSettings {
    /// Tolerances, iteration and time limits, verbosity.
    pub common: CommonSettings,
    /// Pairs kept by L-BFGS.
    pub memory: usize,
    /// Inner line search.
    pub line_search: LineSearchMethod,
    /// L-BFGS's initial matrix carries the penalty's curvature `ρ J_Aᵀ J_A`
    /// of up to 8 penalised rows (else the scaled identity).
    pub precondition: bool,
    /// Limit on multiplier updates.
    pub max_outer_iterations: usize,
    /// First penalty; `None` chooses it from the starting point as ALGENCAN
    /// does: `10 max(1, |f|) / max(1, ½‖violation‖²)`, clipped to
    /// `[1e-8, 1e8]`.
    pub initial_penalty: Option<f64>,
    /// Factor by which the penalty grows when the violation did not shrink
    /// enough.
    pub penalty_growth: f64,
    /// The violation must shrink by this factor per outer iteration, else
    /// the penalty grows.
    pub required_reduction: f64,
    /// Largest penalty; a violation that stalls there ends the solve as
    /// `Infeasible`.
    pub max_penalty: f64,
    /// Multipliers used in the merit function are clipped to `±` this
    /// (safeguarded augmented Lagrangian, Birgin & Martínez).
    pub max_multiplier: f64,
    /// Projected-gradient tolerance of the first subproblem; each later one
    /// is ten times tighter, down to `common.tolerance`.
    pub initial_inner_tolerance: f64,
    /// KKT tolerance under which a solve stopped by a limit reports
    /// `AlmostSolved`.
    pub acceptable_tolerance: f64,
    /// In a solve warm-started with multipliers (a controller's steady
    /// state), L-BFGS keeps its pairs from one subproblem to the next while
    /// the penalty is unchanged, instead of starting each with an empty
    /// memory. A cold solve always clears it: there the iterates travel far
    /// between subproblems, and pairs learnt elsewhere steered the car by
    /// single shooting from (2, 3, π) to a stationary point above the
    /// optimum.
    pub warm_memory: bool,
}

impl Default for AugLagSettings {
    /// Common defaults except 100 000 inner iterations (L-BFGS takes many
    /// cheap ones), memory 40 (multiple shooting, unicycle N = 20: 3 713
    /// iterations against 9 825 with 10), Moré–Thuente, the penalty's
    /// curvature in the initial matrix, 50 outer
    /// iterations, penalty from the start point growing ×10 unless the
    /// violation halves, up to 1e12 (the car from (0, 2, π) by single
    /// shooting leaves its starting plan only at 1.7e10), multipliers
    /// clipped at 1e12, first subproblem to 1e-2, acceptable tolerance
    /// 1e-6, a warm solve's pairs kept at one penalty (single shooting's
    /// closed loop, quadratic unicycle: median L-BFGS iterations a step
    /// 429 → 342 and 306 → 254 from (1, 1, 0) and (2, −1, π)).
    fn default() -> Self {
        Self {
            common: CommonSettings::default().with_max_iterations(100_000),
            memory: 40,
            line_search: LineSearchMethod::MoreThuente,
            precondition: true,
            max_outer_iterations: 50,
            initial_penalty: None,
            penalty_growth: 10.0,
            required_reduction: 0.5,
            max_penalty: 1e12,
            max_multiplier: 1e12,
            initial_inner_tolerance: 1e-2,
            acceptable_tolerance: 1e-6,
            warm_memory: true,
        }
    }
}

impl AugLagSettings {
    /// Sets the common settings.
    pub fn common(mut self, common: CommonSettings) -> Self {
        self.common = common;
        self
    }

    /// Keeps L-BFGS's pairs between a warm solve's subproblems at one
    /// penalty (`true`) or clears them at every subproblem.
    pub fn warm_memory(mut self, on: bool) -> Self {
        self.warm_memory = on;
        self
    }

    /// Sets the L-BFGS memory.
    pub fn memory(mut self, m: usize) -> Self {
        self.memory = m;
        self
    }

    /// Sets the line search.
    pub fn line_search(mut self, method: LineSearchMethod) -> Self {
        self.line_search = method;
        self
    }

    /// Sets whether the initial matrix carries the penalty's curvature.
    pub fn precondition(mut self, on: bool) -> Self {
        self.precondition = on;
        self
    }

    /// Sets the limit on multiplier updates.
    pub fn max_outer_iterations(mut self, n: usize) -> Self {
        self.max_outer_iterations = n;
        self
    }

    /// Sets the first penalty.
    pub fn initial_penalty(mut self, rho: f64) -> Self {
        self.initial_penalty = Some(rho);
        self
    }

    /// Sets the penalty growth factor.
    pub fn penalty_growth(mut self, v: f64) -> Self {
        self.penalty_growth = v;
        self
    }

    /// Sets the required violation reduction per outer iteration.
    pub fn required_reduction(mut self, v: f64) -> Self {
        self.required_reduction = v;
        self
    }

    /// Sets the largest penalty.
    pub fn max_penalty(mut self, v: f64) -> Self {
        self.max_penalty = v;
        self
    }

    /// Sets the multiplier safeguard.
    pub fn max_multiplier(mut self, v: f64) -> Self {
        self.max_multiplier = v;
        self
    }

    /// Sets the first subproblem's tolerance.
    pub fn initial_inner_tolerance(mut self, v: f64) -> Self {
        self.initial_inner_tolerance = v;
        self
    }

    /// Sets the acceptable KKT tolerance.
    pub fn acceptable_tolerance(mut self, v: f64) -> Self {
        self.acceptable_tolerance = v;
        self
    }

    /// Checks every value, naming the first bad one.
    pub fn validate(&self) -> Result<(), SolveError> {
        self.common.validate()?;
        if self.memory == 0 {
            return Err(SolveError::invalid_setting("memory", 0.0, "must be >= 1"));
        }
        if self.max_outer_iterations == 0 {
            return Err(SolveError::invalid_setting(
                "max_outer_iterations",
                0.0,
                "must be >= 1",
            ));
        }
        let positive = [
            ("max_penalty", self.max_penalty),
            ("max_multiplier", self.max_multiplier),
            ("initial_inner_tolerance", self.initial_inner_tolerance),
            ("acceptable_tolerance", self.acceptable_tolerance),
        ];
        SolveError::require_positive(&positive)?;
        if let Some(rho) = self.initial_penalty
            && !(rho.is_finite() && rho > 0.0 && rho <= self.max_penalty)
        {
            return Err(SolveError::invalid_setting(
                "initial_penalty",
                rho,
                "must be in (0, max_penalty]",
            ));
        }
        if !(self.penalty_growth.is_finite() && self.penalty_growth > 1.0) {
            return Err(SolveError::invalid_setting(
                "penalty_growth",
                self.penalty_growth,
                "must be > 1",
            ));
        }
        if !(self.required_reduction > 0.0 && self.required_reduction < 1.0) {
            return Err(SolveError::invalid_setting(
                "required_reduction",
                self.required_reduction,
                "must be in (0, 1)",
            ));
        }
        if self.acceptable_tolerance < self.common.tolerance {
            return Err(SolveError::invalid_setting(
                "acceptable_tolerance",
                self.acceptable_tolerance,
                "must be >= tolerance",
            ));
        }
        Ok(())
    }
}
