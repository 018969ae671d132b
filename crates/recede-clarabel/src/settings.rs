//! Settings of the SQP solver: the common ones plus its own, with defaults
//! and a builder.

use recede_nlp::{CommonSettings, SolveError};
use recede_riccati::{ColdStart, FractionRule, RiccatiSettings};

/// Which QP solver takes the SQP's subproblems.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpSolverChoice {
    /// The Riccati interior point when the NLP describes itself as stages
    /// (multiple shooting), Clarabel otherwise.
    Auto,
    /// Clarabel for every QP: any NLP; the exact Hessian made convex first.
    Clarabel,
    /// The Riccati interior point ([`recede_riccati`]); the NLP must have
    /// stage structure. The exact Hessian goes in unchanged.
    Riccati,
}

/// The curvature model in the QP subproblems.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HessianModel {
    /// The exact Hessian of the Lagrangian `W`, used as it is when
    /// positive definite (convex problems see their true Hessian); else
    /// augmented to `W + ρ J_Aᵀ J_A` over the constraints and bounds
    /// estimated active (which leaves the step unchanged while that active
    /// set holds), with a shift `δ I` if no `ρ` suffices; only then, or when
    /// the augmented step is refused, is each dense block (a connected
    /// component of the Hessian's sparsity graph) eigen-decomposed with
    /// faer and its eigenvalues replaced by `max(|λ|, floor)`. On the
    /// Riccati QP the stage recursion takes `W` itself where its reduced
    /// Hessian is positive definite; when that step is refused, the same
    /// QP with the controls' steps in a trust region comes next
    /// ([`SqpSettings::trust_region`]), then `W + δ I` with the least `δ`
    /// (Ipopt's sequence) that makes the QP convex, then Clarabel's
    /// models.
    Exact,
    /// The objective's Hessian `∇²f` alone, the constraints' curvature
    /// (in an OCP, the dynamics' second derivatives weighted by the
    /// costates) left out: for a least-squares objective such as the
    /// quadratic designs' `xᵀQx + uᵀRu` it is the Gauss–Newton matrix, and
    /// positive semidefinite whenever the objective is convex, so the QP
    /// needs no convexification and has one minimiser. Convergence is
    /// linear, at a rate set by the curvature left out against the
    /// objective's (none on linear constraints: Newton's method; slow on
    /// the quadratic unicycle, whose cost has no control term). Otherwise
    /// handled as [`HessianModel::Exact`].
    GaussNewton,
    /// Damped (Powell) BFGS per block, started from the identity. Needs no
    /// second derivatives.
    DampedBfgs,
}

impl HessianModel {
    /// The model is built from evaluated second derivatives.
    pub(crate) fn is_evaluated(self) -> bool {
        matches!(self, Self::Exact | Self::GaussNewton)
    }
}

/// How a step is accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Globalisation {
    /// Backtracking on the l1 exact-penalty merit function
    /// `f + ν Σ violation(g)` with an Armijo test, and optionally a
    /// second-order correction when the full step is rejected.
    L1MeritLineSearch,
    /// Backtracking with the filter of Fletcher & Leyffer in Wächter &
    /// Biegler's form (Ipopt's): a trial must improve the violation or the
    /// objective enough and not be dominated by an earlier point. No
    /// penalty parameter to tune, which matters when the violation is tiny
    /// and the objective must rise to remove it. When the filter refuses
    /// every step length, the l1 merit test is tried along the same step.
    Filter,
    /// Take every full step (no safeguard): for warm-started, real-time use.
    FullStep,
}

/// Settings of [`crate::SqpSolver`].
///
/// ```
/// use recede_clarabel::{HessianModel, SqpSettings};
/// let s = SqpSettings::default().hessian(HessianModel::DampedBfgs).second_order_correction(false);
/// assert!(s.validate().is_ok());
/// assert!(SqpSettings::default().min_curvature(-1.0).validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SqpSettings {
    /// Tolerances, iteration and time limits, verbosity.
    pub common: CommonSettings,
    /// Curvature model.
    pub hessian: HessianModel,
    /// Smallest eigenvalue a convexified Hessian block keeps (default 1e-8).
    pub min_curvature: f64,
    /// Step acceptance.
    pub globalisation: Globalisation,
    /// Try a second-order correction when the full step is rejected
    /// (counters the Maratos effect; default on).
    pub second_order_correction: bool,
    /// Real-time iteration: one QP per call, full step (acados' RTI). The
    /// status is `Solved` only if the KKT tolerances hold after the step.
    pub real_time_iteration: bool,
    /// KKT tolerance under which a stalled solve reports `AlmostSolved`.
    pub acceptable_tolerance: f64,
    /// Stop with `AlmostSolved` after this many successive iterates within
    /// `acceptable_tolerance` (Ipopt's `acceptable_iter`, default 15, the
    /// rule the Ipopt backend runs with); 0 never stops early. A linear
    /// tail (a nearly singular reduced Hessian, the mirrored or BFGS
    /// model) can otherwise take hundreds of iterations for the last
    /// digits.
    pub acceptable_iterations: usize,
    /// Largest l1 penalty (merit and elastic mode) before a persistently
    /// inconsistent linearisation is declared infeasible.
    pub max_penalty: f64,
    /// Iteration limit of one QP (Clarabel's `max_iter`).
    pub qp_max_iterations: u32,
    /// Clarabel's gap and feasibility tolerances.
    pub qp_tolerance: f64,
    /// Which QP solver takes the subproblems. Either way, a QP the Riccati
    /// solver does not solve (iteration limit, an elastic QP it cannot
    /// solve either) goes to Clarabel.
    pub qp_solver: QpSolverChoice,
    /// Settings of the Riccati interior point. A QP it solves with a
    /// positive definite reduced Hessian at its solution gives the exact
    /// step; otherwise the SQP mirrors the negative eigenvalues of the
    /// Hessian blocks and solves again (the step of a convex model, far
    /// from a solution). An exact step the line search refuses is followed
    /// by the trust region's steps, then by the QP shifted to convexity
    /// (`regularisation` is the first shift tried). Every QP starts cold,
    /// an elastic QP (soft rows at the elastic penalty) from Mehrotra's
    /// point and the others from the plain one (`ColdStart::Auto`): from
    /// the plain point the car's real-time iteration (three iterations a
    /// step) from (−0.3, −0.2, 2.0) ended every step near the origin
    /// `NumericalError` from 9 s on, 51 of 80 steps on the fallback, where
    /// with Mehrotra's point none is (`recede run --model car --solver sqp
    /// --iterations-per-step 3 --duration 25 --warm-up` from the bench's
    /// five car starts: 3, 2, 3, 0, 0 fallbacks against 1, 1, 1, 1, 51,
    /// each a `NumericalError` step; 8 in all against 55); on the quadratic unicycle's closed
    /// loop (MS, N = 20) the two starts are as fast (cold steps from
    /// (1, 1, 0) and (2, −1, π) 185 and 1 057 ms against 135 and 962 ms
    /// from the plain point, budgeted p95 5.8 and 3.9 against 5.4 and
    /// 3.8 ms; the quick bench's rows within its noise). Its steps take one
    /// length for primal and dual variables (`split_step(false)`, not the
    /// solver's default): with separate lengths the quick bench's `sqp`
    /// rows from (1, 1, 0) had a lower p95 (3.3 → 2.8–3.0 ms), but the
    /// two-phase real-time iteration's a higher one (0.37–0.39 → 0.62–0.66
    /// ms, the ball at 3.2 s instead of 3.0 s; two alternations each), the
    /// feedback's warm-started QPs end at other points within the QP
    /// tolerance, and the car's paths have not been measured with them.
    /// The fraction to the boundary is fixed (`FractionRule::Fixed`):
    /// with Ipopt's adaptive rule (`Auto`) the car in the curvature form
    /// from (2, 3, π) ends at 50.48111 instead of Ipopt's 50.47631, and the
    /// prepared feedback at the predicted state is no longer the one-shot
    /// iteration's (two tests fail).
    pub riccati: RiccatiSettings,
    /// On the Riccati QP, a trust region for refused exact steps (default
    /// on): the staged QP is solved again with every control's step within
    /// a radius, a quarter of the refused step's largest control step, up
    /// to three radii each a quarter of the last; the radius is kept for
    /// the next iterations, doubled after a step at it is taken whole.
    /// Off, the shifted QP and Clarabel's models follow a refused exact
    /// step directly.
    pub trust_region: bool,
    /// On the Riccati QP, the elastic QP of an inconsistent linearisation
    /// (default on): when the recursion proves the staged QP infeasible,
    /// the same QP is solved with its stage rows (every constraint but the
    /// dynamics) soft at the elastic penalty, an exact l1 penalty, the
    /// dynamics hard. Off, such a step goes to Clarabel's QP and then its
    /// elastic QP, which relaxes every row, the dynamics' too.
    pub elastic_staged: bool,
}

impl Default for SqpSettings {
    /// Common defaults, exact Hessian, filter line search with
    /// second-order correction, the staged QP's trust region, no RTI,
    /// acceptable tolerance 1e-6 (a solve ends there after 15 successive
    /// iterates within it), penalty up to 1e8, QPs to 1e-12 in at most 200 iterations (looser QPs leave
    /// linearisation errors near a solution that the merit function sees
    /// as violation, and the line search stalls: seen on HS010 with BFGS at
    /// 1e-10).
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            hessian: HessianModel::Exact,
            min_curvature: 1e-8,
            globalisation: Globalisation::Filter,
            second_order_correction: true,
            real_time_iteration: false,
            acceptable_tolerance: 1e-6,
            acceptable_iterations: 15,
            max_penalty: 1e8,
            qp_max_iterations: 200,
            qp_tolerance: 1e-12,
            qp_solver: QpSolverChoice::Auto,
            riccati: RiccatiSettings::default()
                .cold_start(ColdStart::Auto)
                .split_step(false)
                .fraction_rule(FractionRule::Fixed),
            trust_region: true,
            elastic_staged: true,
        }
    }
}

impl SqpSettings {
    /// Sets the common settings.
    pub fn common(mut self, common: CommonSettings) -> Self {
        self.common = common;
        self
    }

    /// Sets the curvature model.
    pub fn hessian(mut self, model: HessianModel) -> Self {
        self.hessian = model;
        self
    }

    /// Sets the eigenvalue floor of convexified blocks.
    pub fn min_curvature(mut self, v: f64) -> Self {
        self.min_curvature = v;
        self
    }

    /// Sets the step acceptance.
    pub fn globalisation(mut self, g: Globalisation) -> Self {
        self.globalisation = g;
        self
    }

    /// Turns the second-order correction on or off.
    pub fn second_order_correction(mut self, on: bool) -> Self {
        self.second_order_correction = on;
        self
    }

    /// Real-time iteration: one full SQP step per call.
    pub fn real_time_iteration(mut self, on: bool) -> Self {
        self.real_time_iteration = on;
        self
    }

    /// Sets the acceptable KKT tolerance.
    pub fn acceptable_tolerance(mut self, v: f64) -> Self {
        self.acceptable_tolerance = v;
        self
    }

    /// Sets how many successive acceptable iterates end a solve (0: never).
    pub fn acceptable_iterations(mut self, n: usize) -> Self {
        self.acceptable_iterations = n;
        self
    }

    /// Sets the largest penalty.
    pub fn max_penalty(mut self, v: f64) -> Self {
        self.max_penalty = v;
        self
    }

    /// Sets the QP iteration limit.
    pub fn qp_max_iterations(mut self, n: u32) -> Self {
        self.qp_max_iterations = n;
        self
    }

    /// Sets the QP tolerance.
    pub fn qp_tolerance(mut self, v: f64) -> Self {
        self.qp_tolerance = v;
        self
    }

    /// Sets the QP solver.
    pub fn qp_solver(mut self, choice: QpSolverChoice) -> Self {
        self.qp_solver = choice;
        self
    }

    /// Sets the Riccati interior point's settings.
    pub fn riccati(mut self, settings: RiccatiSettings) -> Self {
        self.riccati = settings;
        self
    }

    /// Turns the staged QP's trust region for refused exact steps on or
    /// off.
    pub fn trust_region(mut self, on: bool) -> Self {
        self.trust_region = on;
        self
    }

    /// Turns the staged elastic QP of inconsistent linearisations on or
    /// off.
    pub fn elastic_staged(mut self, on: bool) -> Self {
        self.elastic_staged = on;
        self
    }

    /// Checks every value, naming the first bad one.
    pub fn validate(&self) -> Result<(), SolveError> {
        self.common.validate()?;
        let positive = [
            ("min_curvature", self.min_curvature),
            ("acceptable_tolerance", self.acceptable_tolerance),
            ("max_penalty", self.max_penalty),
            ("qp_tolerance", self.qp_tolerance),
        ];
        SolveError::require_positive(&positive)?;
        if self.acceptable_tolerance < self.common.tolerance {
            return Err(SolveError::invalid_setting(
                "acceptable_tolerance",
                self.acceptable_tolerance,
                "must be >= tolerance",
            ));
        }
        self.riccati.validate().map_err(|e| match e {
            recede_riccati::QpError::InvalidSetting {
                name,
                value,
                reason,
            } => SolveError::invalid_setting(&format!("riccati.{name}"), value, reason),
            other => SolveError::invalid_setting("riccati", "", &other.to_string()),
        })?;
        if self.qp_max_iterations == 0 {
            return Err(SolveError::invalid_setting(
                "qp_max_iterations",
                0.0,
                "must be >= 1",
            ));
        }
        Ok(())
    }
}
