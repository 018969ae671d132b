//! Per-iteration statistics, and the observer that receives them.

/// What one SQP iteration did (iteration 0 is the starting point).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IterationStats {
    /// Iteration number.
    pub iteration: usize,
    /// `f(z)` after the iteration.
    pub objective: f64,
    /// Largest bound or constraint violation.
    pub infeasibility: f64,
    /// Scaled stationarity residual.
    pub stationarity: f64,
    /// Scaled complementarity residual.
    pub complementarity: f64,
    /// `‖α d‖∞`.
    pub step_norm: f64,
    /// Step length `α` (1 for a full or corrected step).
    pub step_length: f64,
    /// The l1 penalty `ν` of the merit function.
    pub penalty: f64,
    /// Clarabel iterations spent in this iteration's QPs.
    pub qp_iterations: u32,
    /// The linearisation was inconsistent and the elastic QP was solved.
    pub elastic: bool,
    /// The accepted step is a second-order correction.
    pub second_order_correction: bool,
    /// Eigenvalues the exact Hessian's convexification changed (0 for
    /// BFGS, or when the Hessian was positive definite).
    pub modified_eigenvalues: usize,
    /// The `ρ` of `ρ J_Eᵀ J_E` added to the exact Hessian to make the QP
    /// convex without changing its step (0 if none was needed).
    pub augmentation: f64,
    /// The `δ` of `δ I` added as well when `ρ` alone did not make the QP
    /// convex; on the staged QP, the shift that made it convex after a
    /// refused exact step.
    pub hessian_shift: f64,
    /// BFGS blocks whose update was damped.
    pub damped_blocks: usize,
    /// The BFGS matrix was reset to the identity after a stalled step.
    pub bfgs_reset: bool,
    /// Clarabel solved a QP although the NLP has a staged one: the staged
    /// QP was not solved (`staged_failed`) or its exact step's full length
    /// was refused and Clarabel's models came next.
    pub qp_fallback: bool,
    /// The Riccati solver did not solve the staged QP (neither with the
    /// exact nor with the mirrored blocks, nor, when it proved it
    /// infeasible, its elastic QP).
    pub staged_failed: bool,
    /// The trust radius on the controls' steps of the staged QP last
    /// solved (0: none, the exact step or one of Clarabel's).
    pub trust_radius: f64,
}

/// Receives every iteration's statistics as the solve runs (argmin's
/// observers, in spirit): for logging, plotting or tests.
///
/// ```
/// use recede_clarabel::{IterationStats, SqpObserver};
/// struct Print;
/// impl SqpObserver for Print {
///     fn observe(&mut self, s: &IterationStats) {
///         println!("{:4} {:+.6e} {:.1e}", s.iteration, s.objective, s.infeasibility);
///     }
/// }
/// ```
pub trait SqpObserver: Send {
    /// Called after the starting point is evaluated and after each iteration.
    fn observe(&mut self, stats: &IterationStats);
}
