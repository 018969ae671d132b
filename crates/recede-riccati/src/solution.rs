//! What a solve returns: status, statistics, and the primal-dual solution
//! per stage.

/// How a solve ended. Not converging is a status, not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum QpStatus {
    /// Every residual within the tolerance.
    Solved,
    /// Stopped at the iteration limit with the residuals within the
    /// acceptable tolerance.
    AlmostSolved,
    /// Stopped at the iteration limit.
    MaxIterations,
    /// A Farkas certificate proves the constraints inconsistent.
    Infeasible,
    /// A stage's reduced Hessian is not positive definite and
    /// regularisation is off: the QP is not convex on the dynamics' null
    /// space.
    Indefinite,
    /// A non-finite iterate or a step that cannot move.
    NumericalError,
}

impl QpStatus {
    /// `Solved` or `AlmostSolved`.
    pub fn is_success(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }
}

/// Statistics of the last solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpInfo {
    /// Interior-point iterations.
    pub iterations: usize,
    /// Largest stationarity residual at the end.
    pub stationarity: f64,
    /// Largest dynamics residual at the end.
    pub equality: f64,
    /// Largest inequality residual at the end.
    pub inequality: f64,
    /// Largest complementarity product `λ_i t_i` at the end.
    pub complementarity: f64,
    /// The shift `δ` of the last Newton system (0 when the solution's
    /// reduced Hessian, barrier terms included, is positive definite: a
    /// strict local minimum of the QP).
    pub regularisation: f64,
    /// The largest shift of any Newton system of the solve.
    pub max_regularisation: f64,
}

/// The primal-dual solution of one stage.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StageSolution {
    /// `v = (u, x)`.
    pub v: Vec<f64>,
    /// The multiplier `π_k` of the dynamics `x_k = A x_{k−1} + …` that lead
    /// into this stage (empty at stage 0), in the convention
    /// `∇(cost) = Σ Eᵀπ + Σ Dᵀλ` (it equals `∇V_k(x_k)`, the gradient of the
    /// cost to go).
    pub pi: Vec<f64>,
    /// Multipliers of `v >= lb` (non-negative; 0 where the bound is infinite).
    pub lam_lb: Vec<f64>,
    /// Multipliers of `v <= ub`.
    pub lam_ub: Vec<f64>,
    /// Multipliers of `C v >= lg`.
    pub lam_lg: Vec<f64>,
    /// Multipliers of `C v <= ug`.
    pub lam_ug: Vec<f64>,
    /// A soft row's violation of `C v >= lg` (`s_l`; 0 for a hard row).
    pub slack_lg: Vec<f64>,
    /// A soft row's violation of `C v <= ug` (`s_u`).
    pub slack_ug: Vec<f64>,
}
