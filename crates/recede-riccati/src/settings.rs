//! Settings of the interior-point solver, with defaults and a builder.

use crate::error::QpError;

/// Settings of [`crate::RiccatiSolver`].
///
/// ```
/// use recede_riccati::RiccatiSettings;
/// let s = RiccatiSettings::default().tolerance(1e-9).max_iterations(30);
/// assert!(s.validate().is_ok());
/// assert!(RiccatiSettings::default().tolerance(0.0).validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSettings {
    /// Interior-point iteration limit (default 50).
    pub max_iterations: usize,
    /// Tolerance on the stationarity, equality and inequality residuals and
    /// on the largest complementarity product, each relative to `max(1, size of the
    /// data it involves)` (default 1e-10).
    pub tolerance: f64,
    /// Residuals within this (relatively) when the iteration limit is hit
    /// give `AlmostSolved` (default 1e-6).
    pub acceptable_tolerance: f64,
    /// Fraction of the distance to the boundary a step may go (default
    /// 0.995; the least one where [`RiccatiSettings::fraction_rule`] is
    /// adaptive).
    pub fraction_to_boundary: f64,
    /// Whether the fraction to the boundary grows as the barrier vanishes
    /// (default [`FractionRule::Auto`]).
    pub fraction_rule: FractionRule,
    /// The first shift `δ` tried when the recursion finds a stage's reduced
    /// Hessian not positive definite (default 1e-4, Ipopt's).
    pub regularisation: f64,
    /// Relative accuracy of a Farkas certificate of infeasibility
    /// (default 1e-8).
    pub infeasibility_tolerance: f64,
    /// Shift a stage whose reduced Hessian is not positive definite (the
    /// default), or stop at once with [`crate::QpStatus::Indefinite`] — for
    /// a caller with a convexification of its own, such as an SQP.
    pub regularise: bool,
    /// The starting point of a cold solve (default [`ColdStart::Auto`]).
    pub cold_start: ColdStart,
    /// Separate step lengths for the primal variables and slacks and for
    /// the multipliers, each to the fraction of its own boundary (the
    /// default; HPIPM's speed modes do the same), or the shorter one for
    /// both. Measured on the linearised unicycle of the benches with the
    /// fixed fraction to the boundary, cold:
    /// 9, 11, 11, 10, 11 iterations at N = 10, 20, 50, 100, 200 against
    /// 10, 12, 14, 15, 16; warm from the last solution 4, 5, 5, 5, 5
    /// against 4, 4, 4, 5, 5. Over 400 random QPs (N = 20, four states,
    /// two controls, two general rows) 5 015 iterations against 5 310,
    /// every one solved either way.
    pub split_step: bool,
}

/// Where a cold solve starts.
///
/// The plain point puts the controls at the point of their box nearest 0,
/// rolls the states out through the dynamics, and sets each slack to
/// `max(1, its row's value)` with multiplier 1 (a soft row: `λ + μ = ρ`,
/// the large share on the side the start violates). With an l1 penalty
/// `ρ` far above the gradient (an SQP's elastic QP, `ρ` up to 1e8), that
/// point's stationarity residual is `ρ`, and the first steps are cut to
/// `α ≈ 1e-4` for some twenty iterations while the barrier grows.
/// Mehrotra's point (the full affine-scaling step from the plain one,
/// slacks and multipliers shifted positive and by half their mean
/// product) starts where the residuals are balanced; it costs one
/// factorisation and one direction, not counted as an iteration.
/// Measured on the contradicting-row QPs of the tests, soft at ρ = 1e6:
/// 26 iterations on average instead of 42. On QPs without soft rows it
/// saved iterations as N grew with one step length for primal and dual
/// variables (the linearised unicycle of the benches: 10, 12, 14, 15, 16
/// iterations at N = 10, 20, 50, 100, 200 from the plain point against
/// 10, 12, 12, 12, 13), not with separate ones ([`RiccatiSettings::split_step`],
/// the fixed fraction to the boundary: 9, 11, 11, 10, 11 against 9, 11,
/// 11, 11, 11); an SQP's path through its QPs changes with it
/// (the car from (2, 3, π) in the curvature form then ends at a
/// different stationary point), so it is not the default there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColdStart {
    /// The plain point.
    Plain,
    /// Mehrotra's point.
    Mehrotra,
    /// Mehrotra's point for a QP with soft rows, the plain one otherwise.
    #[default]
    Auto,
}

/// How far towards the boundary a step may go.
///
/// Ipopt's rule, `τ = max(fraction_to_boundary, 1 − μ)` with `μ` the mean
/// complementarity, lets the last steps go nearly all the way, where a
/// fixed 0.995 leaves half a percent of each residual for the next
/// iteration. Measured with separate step lengths (the default), the plain
/// start, fixed against adaptive: the benches' unicycle QP cold 9, 11, 11,
/// 10, 11 iterations at N = 10, 20, 50, 100, 200 against 8, 10, 10, 10,
/// 10, warm from the last solution 4, 5, 5, 5, 5 against 3, 4, 4, 4, 5;
/// 400 random QPs (N = 20, four states, two controls, two general rows)
/// 5 015 against 4 737; 200 warm re-solves of random QPs whose first
/// stage moved by 1 % 1 014 against 693. On QPs with soft rows at large
/// penalties it costs robustness (the contradicting-row QPs of the tests
/// from Mehrotra's point, solved of 17 at ρ = 1e6, 1e7, 1e8: 17, 16, 17
/// fixed against 16, 13, 12 adaptive; with the fraction capped at
/// 0.9999, 17, 15, 14), so `Auto` keeps the fixed fraction there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FractionRule {
    /// `fraction_to_boundary` throughout.
    Fixed,
    /// `max(fraction_to_boundary, 1 − μ)`.
    Adaptive,
    /// Adaptive for a QP without soft rows, fixed otherwise.
    #[default]
    Auto,
}

impl Default for RiccatiSettings {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            tolerance: 1e-10,
            acceptable_tolerance: 1e-6,
            fraction_to_boundary: 0.995,
            fraction_rule: FractionRule::Auto,
            regularisation: 1e-4,
            infeasibility_tolerance: 1e-8,
            regularise: true,
            cold_start: ColdStart::Auto,
            split_step: true,
        }
    }
}

impl RiccatiSettings {
    /// Sets the rule of the fraction to the boundary.
    pub fn fraction_rule(mut self, rule: FractionRule) -> Self {
        self.fraction_rule = rule;
        self
    }
    /// Separate primal and dual step lengths (`true`) or one for both.
    pub fn split_step(mut self, on: bool) -> Self {
        self.split_step = on;
        self
    }
    /// Sets the iteration limit.
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }
    /// Sets the tolerance.
    pub fn tolerance(mut self, v: f64) -> Self {
        self.tolerance = v;
        self
    }
    /// Sets the acceptable tolerance.
    pub fn acceptable_tolerance(mut self, v: f64) -> Self {
        self.acceptable_tolerance = v;
        self
    }
    /// Sets the fraction to the boundary.
    pub fn fraction_to_boundary(mut self, v: f64) -> Self {
        self.fraction_to_boundary = v;
        self
    }
    /// Sets the first regularisation shift.
    pub fn regularisation(mut self, v: f64) -> Self {
        self.regularisation = v;
        self
    }
    /// Sets the infeasibility tolerance.
    pub fn infeasibility_tolerance(mut self, v: f64) -> Self {
        self.infeasibility_tolerance = v;
        self
    }

    /// Regularise indefinite stages (`true`) or stop with `Indefinite`.
    pub fn regularise(mut self, on: bool) -> Self {
        self.regularise = on;
        self
    }

    /// Sets the starting point of a cold solve.
    pub fn cold_start(mut self, start: ColdStart) -> Self {
        self.cold_start = start;
        self
    }

    /// Checks every value, naming the first bad one.
    pub fn validate(&self) -> Result<(), QpError> {
        let positive = [
            ("tolerance", self.tolerance),
            ("acceptable_tolerance", self.acceptable_tolerance),
            ("regularisation", self.regularisation),
            ("infeasibility_tolerance", self.infeasibility_tolerance),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(QpError::InvalidSetting {
                    name,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        if self.acceptable_tolerance < self.tolerance {
            return Err(QpError::InvalidSetting {
                name: "acceptable_tolerance",
                value: self.acceptable_tolerance,
                reason: "must be >= tolerance",
            });
        }
        let f = self.fraction_to_boundary;
        if !(f > 0.0 && f < 1.0) {
            return Err(QpError::InvalidSetting {
                name: "fraction_to_boundary",
                value: f,
                reason: "must be in (0, 1)",
            });
        }
        if self.max_iterations == 0 {
            return Err(QpError::InvalidSetting {
                name: "max_iterations",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// How [`crate::RiccatiSolver::solve_warm_with`] starts from the last
/// solution: slacks and inequality multipliers lifted to at least `floor`
/// (default 1e-2: enough room for a different active set), at most
/// `max_iterations` iterations (default: the solver's own limit).
///
/// ```
/// use recede_riccati::WarmStartSettings;
/// let w = WarmStartSettings::default().floor(1e-6).max_iterations(8);
/// assert!(w.validate().is_ok());
/// assert!(WarmStartSettings::default().floor(0.0).validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct WarmStartSettings {
    /// Least slack and multiplier of the starting point.
    pub floor: f64,
    /// Iteration limit of the warm solve (`None`: the solver's).
    pub max_iterations: Option<usize>,
}

impl Default for WarmStartSettings {
    fn default() -> Self {
        Self {
            floor: 1e-2,
            max_iterations: None,
        }
    }
}

impl WarmStartSettings {
    /// Sets the floor.
    pub fn floor(mut self, v: f64) -> Self {
        self.floor = v;
        self
    }
    /// Sets the iteration limit.
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = Some(n);
        self
    }

    /// Checks every value, naming the first bad one.
    pub fn validate(&self) -> Result<(), QpError> {
        if !(self.floor.is_finite() && self.floor > 0.0) {
            return Err(QpError::InvalidSetting {
                name: "floor",
                value: self.floor,
                reason: "must be finite and > 0",
            });
        }
        if self.max_iterations == Some(0) {
            return Err(QpError::InvalidSetting {
                name: "max_iterations",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}
