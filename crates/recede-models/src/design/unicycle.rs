//! The paper's unicycle design (Section 4.1) and a full-state design that
//! satisfies Theorem 1.

use std::f64::consts::{FRAC_PI_2, PI};

use rand::{Rng, RngCore};

use crate::design::{BranchInfo, Design, PlanBuffer, Segment, TerminalSet};
use crate::error::{ModelError, check_vector};
use crate::models::Unicycle;
use crate::scalar::{Scalar, atan2, smooth_abs, smooth_norm2, wrap, wrap_angle};
use crate::util::{minimize_1d, sample_radius};

/// Heading errors at or below this (radians) count as zero in the
/// auxiliary plan, so round-off never schedules a spurious turn.
pub const HEADING_DEADBAND: f64 = 1e-12;

/// Positions within this distance of the origin count as the origin in the
/// auxiliary plan: turning to face the "direction" of a round-off-sized
/// offset and back would chatter forever (seen in the closed loop's
/// auxiliary fallback at |(x, y)| ~ 1e-17).
pub const POSITION_DEADBAND: f64 = 1e-9;

/// `φ(x, y) = atan2(−y, −x)`, the heading that points at the origin from
/// `(x, y)`; `φ(0, 0) = 0` as in the paper.
///
/// ```
/// use recede_models::design::phi;
/// assert_eq!(phi(0.0, 0.0), 0.0);
/// assert!((phi(-1.0, 0.0) - 0.0).abs() < 1e-15);
/// assert!((phi(0.0, 1.0) + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// ```
pub fn phi(x: f64, y: f64) -> f64 {
    if x == 0.0 && y == 0.0 {
        0.0
    } else {
        (-y).atan2(-x)
    }
}

/// The heading error `e = wrap(θ − φ(x, y))` in `(−π, π]`.
///
/// Computed without dividing by the distance as
/// `e = atan2(−(x sin θ − y cos θ), −(x cos θ + y sin θ))`. With `eps > 0`
/// the vector `eps (sin θ, cos θ)` is added to both arguments: then
/// `e → wrap(θ)` smoothly at the origin (where the paper sets `φ = 0`) and
/// the result differs from the exact one only within about `eps` of it.
pub fn heading_error<S: Scalar>(x: S, y: S, theta: S, eps: f64) -> S {
    let (s, c) = theta.sin_cos();
    if eps == 0.0 && x.value() == 0.0 && y.value() == 0.0 {
        return wrap_angle(theta);
    }
    let sin_e = -(x * s - y * c) + s * eps;
    let cos_e = -(x * c + y * s) + c * eps;
    atan2(sin_e, cos_e)
}

/// Which running and terminal costs a [`UnicycleDesign`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnicycleCost {
    /// As printed: `L = sqrt(x² + y²) + |θ − φ|`, `W = x² + y² + (θ − φ)²`.
    /// Satisfies SC5a but **not SC2**: `L = ε` at distance ε heading at the
    /// origin, whatever θ, so no positive definite `M(x, y, θ) <= L` exists and
    /// the closed loop may park at the origin with `θ ≠ 0`.
    Paper,
    /// `L = x² + y² + θ²` (θ wrapped), which satisfies SC2 with `M = L`, and
    /// `W` = the cost-to-go of the auxiliary strategy under this `L` from `S`:
    /// `W = (ρ³ + 3 ρ θ² + |θ|³) / (6 umax)` with `ρ = −(x cos θ + y sin θ)`,
    /// which is the distance to the origin on `S` (so SC5a holds with
    /// equality) and smooth everywhere (so SC3 holds, unlike with
    /// `sqrt(x² + y²)`, whose gradient is undefined at `(0, 0, θ ≠ 0)`).
    /// The project's default.
    FullState,
    /// `L = W = x² + y² + θ²`, the like-for-like comparison with other tools;
    /// no stability guarantee (SC5a fails far from the origin).
    Quadratic,
}

/// The unicycle terminal set: heading parallel to, and pointing at, the
/// origin, `x sin θ − y cos θ = 0`, `x cos θ + y sin θ <= 0`. One smooth
/// branch that also holds at the origin (any θ there).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UnicycleTerminalSet;

const UNICYCLE_BRANCHES: [BranchInfo; 1] = [BranchInfo {
    name: "heading at origin",
    n_eq: 1,
    n_ineq: 1,
    n_param: 0,
}];

impl TerminalSet for UnicycleTerminalSet {
    fn branches(&self) -> &[BranchInfo] {
        &UNICYCLE_BRANCHES
    }

    fn branch_constraints<S: Scalar>(
        &self,
        _b: usize,
        x: &[S],
        _p: &[S],
        eq: &mut [S],
        ineq: &mut [S],
    ) {
        let (s, c) = x[2].sin_cos();
        eq[0] = x[0] * s - x[1] * c;
        ineq[0] = x[0] * c + x[1] * s;
    }

    fn branch_distance(&self, _b: usize, x: &[f64]) -> f64 {
        // Points of S: ρ' (cos ψ, sin ψ) with heading ψ + π, ρ' >= 0. For a
        // fixed ψ the best ρ' is max(0, p·d(ψ)); minimise over ψ.
        let (px, py, th) = (x[0], x[1], x[2]);
        let p2 = px * px + py * py;
        let d2 = minimize_1d(
            |psi| {
                let (s, c) = psi.sin_cos();
                // Squared distance to the ray: the perpendicular part when
                // the projection is positive (no cancellation), else |p|².
                let ray = if px * c + py * s > 0.0 {
                    (px * s - py * c).powi(2)
                } else {
                    p2
                };
                let da = wrap(th - psi - PI);
                ray + da * da
            },
            // ψ is periodic: overlap the ends so a minimum at ±π is bracketed.
            -PI - 0.05,
            PI + 0.05,
            741,
        );
        d2.sqrt()
    }

    fn sample(&self, rng: &mut dyn RngCore, radius: f64) -> Vec<f64> {
        if rng.random_bool(0.15) {
            return vec![0.0, 0.0, rng.random_range(-PI..PI)];
        }
        let rho = sample_radius(rng, radius);
        let psi: f64 = rng.random_range(-PI..PI);
        vec![rho * psi.cos(), rho * psi.sin(), wrap(psi + PI)]
    }
}

/// Design parameters for the [`Unicycle`]: `T = π/2` (the time of a half
/// turn at full wheel speed), terminal set [`UnicycleTerminalSet`], costs by
/// [`UnicycleCost`], and the paper's auxiliary strategy (turn to face the
/// origin, drive to it, turn to θ = 0).
///
/// ```
/// use recede_models::design::{Design, UnicycleDesign};
/// use recede_models::Unicycle;
/// let d = UnicycleDesign::full_state(Unicycle::paper());
/// assert_eq!(d.horizon(), std::f64::consts::FRAC_PI_2);
/// // W is the cost-to-go from S: at (-1, 0, 0) drive 1 m at speed 2.
/// assert!((d.terminal_cost(0, 0.0, &[-1.0, 0.0, 0.0], &[]) - 1.0 / 6.0).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct UnicycleDesign {
    model: Unicycle,
    cost: UnicycleCost,
    smoothing: f64,
    horizon: f64,
    set: UnicycleTerminalSet,
}

impl UnicycleDesign {
    /// A design with the given costs, exact (unsmoothed), `T = π / (2 umax)`
    /// scaled to the model (π/2 for the paper's `umax = 1`).
    pub fn new(model: Unicycle, cost: UnicycleCost) -> Self {
        let horizon = FRAC_PI_2 / model.umax();
        Self {
            model,
            cost,
            smoothing: 0.0,
            horizon,
            set: UnicycleTerminalSet,
        }
    }

    /// The paper's printed design ([`UnicycleCost::Paper`]).
    pub fn paper(model: Unicycle) -> Self {
        Self::new(model, UnicycleCost::Paper)
    }

    /// The full-state design ([`UnicycleCost::FullState`]).
    pub fn full_state(model: Unicycle) -> Self {
        Self::new(model, UnicycleCost::FullState)
    }

    /// The quadratic comparison design ([`UnicycleCost::Quadratic`]).
    pub fn quadratic(model: Unicycle) -> Self {
        Self::new(model, UnicycleCost::Quadratic)
    }

    /// For the paper's costs: replaces `|·|` and `sqrt(x² + y²)` by
    /// `sqrt(· + ε²) − ε` and smooths the heading error at the origin
    /// ([`heading_error`]); `eps = 0` is exact. The other costs are smooth
    /// already (but for the kink of the wrapped θ² at θ = ±π) and ignore it.
    pub fn with_smoothing(mut self, eps: f64) -> Result<Self, ModelError> {
        if !(eps.is_finite() && eps >= 0.0) {
            return Err(ModelError::InvalidParameter {
                name: "smoothing",
                value: eps,
                reason: "must be finite and >= 0",
            });
        }
        self.smoothing = eps;
        Ok(self)
    }

    /// Sets the horizon `T > 0`.
    pub fn with_horizon(mut self, horizon: f64) -> Result<Self, ModelError> {
        self.horizon = crate::error::check_positive("horizon", horizon)?;
        Ok(self)
    }

    /// The cost choice.
    pub fn cost(&self) -> UnicycleCost {
        self.cost
    }

    /// The smoothing parameter (0 = exact).
    pub fn smoothing(&self) -> f64 {
        self.smoothing
    }
}

impl Design for UnicycleDesign {
    type Model = Unicycle;
    type Set = UnicycleTerminalSet;

    fn describe(&self) -> String {
        let cost = match self.cost {
            UnicycleCost::Paper => "paper",
            UnicycleCost::FullState => "full-state",
            UnicycleCost::Quadratic => "quadratic",
        };
        if self.smoothing == 0.0 {
            format!("unicycle/{cost} (exact)")
        } else {
            format!("unicycle/{cost} (smoothed, eps = {})", self.smoothing)
        }
    }

    fn model(&self) -> &Unicycle {
        &self.model
    }

    fn horizon(&self) -> f64 {
        self.horizon
    }

    fn terminal_set(&self) -> &UnicycleTerminalSet {
        &self.set
    }

    fn running_cost<S: Scalar>(&self, _t: S, x: &[S], _u: &[S]) -> S {
        let eps = self.smoothing;
        match self.cost {
            UnicycleCost::Paper => {
                smooth_norm2(x[0], x[1], eps)
                    + smooth_abs(heading_error(x[0], x[1], x[2], eps), eps)
            }
            UnicycleCost::FullState | UnicycleCost::Quadratic => {
                let th = wrap_angle(x[2]);
                x[0] * x[0] + x[1] * x[1] + th * th
            }
        }
    }

    fn terminal_cost<S: Scalar>(&self, _b: usize, _t: S, x: &[S], _p: &[S]) -> S {
        let eps = self.smoothing;
        match self.cost {
            UnicycleCost::Paper => {
                let e = heading_error(x[0], x[1], x[2], eps);
                x[0] * x[0] + x[1] * x[1] + e * e
            }
            UnicycleCost::FullState => {
                // ρ_S = −(x cos θ + y sin θ) equals ρ on S and is smooth, where
                // ρ itself is not differentiable at (0, 0, θ ≠ 0).
                let (s, c) = x[2].sin_cos();
                let rho = -(x[0] * c + x[1] * s);
                let th = wrap_angle(x[2]);
                let ath = th.abs();
                (rho * rho * rho + rho * th * th * 3.0 + ath * ath * ath)
                    / (6.0 * self.model.umax())
            }
            UnicycleCost::Quadratic => {
                let th = wrap_angle(x[2]);
                x[0] * x[0] + x[1] * x[1] + th * th
            }
        }
    }

    fn auxiliary_plan(&self, x: &[f64]) -> Result<Vec<Segment>, ModelError> {
        let mut plan = PlanBuffer::default();
        self.auxiliary_plan_into(x, &mut plan)?;
        Ok(plan.to_vec())
    }

    fn auxiliary_plan_into(&self, x: &[f64], plan: &mut PlanBuffer) -> Result<(), ModelError> {
        check_vector("state", x, 3)?;
        let u = self.model.umax();
        let rate = 2.0 * u; // |θ̇| when turning, speed when driving
        // θ̇ = u1 − u2: anticlockwise (u, −u) increases θ.
        let turn = |plan: &mut PlanBuffer, angle: f64| {
            let control = if angle > 0.0 { [u, -u] } else { [-u, u] };
            plan.push(angle.abs() / rate, &control);
        };
        plan.clear();
        let rho = x[0].hypot(x[1]);
        let mut heading = x[2];
        if rho > POSITION_DEADBAND {
            let e = wrap(x[2] - phi(x[0], x[1]));
            // A heading error at round-off level is no reason to turn.
            if e.abs() > HEADING_DEADBAND {
                turn(plan, -e);
                heading -= e;
            }
            plan.push(rho / rate, &[u, u]);
        }
        let final_turn = wrap(heading);
        if final_turn.abs() > HEADING_DEADBAND {
            turn(plan, -final_turn);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_error_matches_definition() {
        for &(x, y, th) in &[
            (1.0, 2.0, 0.3),
            (-1.0, 0.5, -2.9),
            (0.0, -3.0, 3.1),
            (2.0, 0.0, -0.1),
        ] {
            let e: f64 = heading_error(x, y, th, 0.0);
            assert!((e - wrap(th - phi(x, y))).abs() < 1e-12, "({x},{y},{th})");
        }
        assert!((heading_error(0.0, 0.0, 1.0, 0.0) - 1.0f64).abs() < 1e-15);
        assert!((heading_error(0.0, 0.0, 1.0, 0.1) - 1.0f64).abs() < 1e-15);
    }

    #[test]
    fn round_off_positions_count_as_the_origin() {
        let d = UnicycleDesign::full_state(Unicycle::paper());
        let plan = d.auxiliary_plan(&[6.9e-17, -5.6e-17, 2.4]).unwrap();
        assert_eq!(plan.len(), 1, "{plan:?}");
        assert_eq!(plan[0].control, vec![-1.0, 1.0]); // turn clockwise to θ = 0
    }

    #[test]
    fn distance_to_s_is_zero_on_s_and_positive_off_it() {
        let s = UnicycleTerminalSet;
        assert!(s.distance(&[-1.0, 0.0, 0.0]) < 1e-9);
        assert!(s.distance(&[0.0, 0.0, 2.0]) < 1e-9);
        assert!(s.distance(&[1.0, 1.0, wrap(phi(1.0, 1.0))]) < 1e-9);
        // Heading away from the origin at (1, 0): either turn by π or move
        // to the origin (distance 1) — the latter is nearer.
        assert!((s.distance(&[1.0, 0.0, 0.0]) - 1.0).abs() < 1e-6);
        // A small heading error δ at (−1, 0): the distance is below δ.
        let d = s.distance(&[-1.0, 0.0, 0.01]);
        assert!(d > 0.005 && d <= 0.01 + 1e-12, "{d}");
    }
}
