//! Design parameters of the MPC framework (Fontes 2001): horizon `T`,
//! running cost `L`, terminal cost `W`, terminal set `S`, and the
//! auxiliary strategy used to prove stability (Theorem 1, SC1–SC5).
//!
//! Terminal sets are unions of *branches*, each described by smooth
//! constraints `eq(x) = 0`, `ineq(x) <= 0` (closed sets by construction), so
//! a transcription can solve one NLP per branch. The terminal cost may differ
//! per branch (the car's `W` does), so it takes the branch index.
//!
//! A branch may carry *terminal parameters* `p` (extra NLP variables within
//! bounds): a branch written as the image of a smooth map `p ↦ x` keeps its
//! constraints regular where an implicit description degenerates (the car's
//! arcs through the origin, parametrised by turning angle and arc length).

mod car;
mod plan;
mod quadratic;
mod unicycle;

pub use car::{CarBranch, CarDesign, CarTerminalForm, CarTerminalSet};
pub use plan::{
    PlanBuffer, Segment, plan_average, plan_cost, simulate_plan, simulate_plan_with_cost,
    simulate_plan_with_cost_into, simulate_plan_with_cost_on, skip_plan, truncate_plan,
};
pub use quadratic::{FreeTerminalSet, QuadraticDesign};
pub use unicycle::{UnicycleCost, UnicycleDesign, UnicycleTerminalSet, heading_error, phi};

use crate::dynamics::Dynamics;
use crate::error::ModelError;
use crate::scalar::Scalar;
use rand::RngCore;

/// Name and constraint counts of one smooth branch of a terminal set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BranchInfo {
    /// Human-readable name, e.g. `"S2 lower"`.
    pub name: &'static str,
    /// Number of equalities `eq(x) = 0`.
    pub n_eq: usize,
    /// Number of inequalities `ineq(x) <= 0`.
    pub n_ineq: usize,
    /// Number of terminal parameters `p` (0 for an implicit branch).
    pub n_param: usize,
}

/// A closed terminal set `S`, a finite union of smooth branches.
pub trait TerminalSet: Send + Sync {
    /// The branches, in index order.
    fn branches(&self) -> &[BranchInfo];

    /// Writes the branch's constraint values at `x` with terminal
    /// parameters `p` (`eq = 0`, `ineq <= 0`; `p` is empty when the branch
    /// has none).
    fn branch_constraints<S: Scalar>(
        &self,
        branch: usize,
        x: &[S],
        p: &[S],
        eq: &mut [S],
        ineq: &mut [S],
    );

    /// Bounds of the branch's terminal parameters (called only when it has
    /// some; unbounded by default).
    fn parameter_bounds(&self, _branch: usize, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
    }

    /// The terminal parameters of the branch's point nearest `x` (the guess
    /// an NLP starts them from; called only when the branch has some).
    fn parameters_at(&self, _branch: usize, _x: &[f64], p: &mut [f64]) {
        p.fill(0.0);
    }

    /// Euclidean distance from `x` to the branch, angle components taken
    /// modulo 2π.
    fn branch_distance(&self, branch: usize, x: &[f64]) -> f64;

    /// A random point of `S` whose position lies within `radius` of the
    /// origin (points close to the origin are over-represented).
    fn sample(&self, rng: &mut dyn RngCore, radius: f64) -> Vec<f64>;

    /// The nearest branch and its distance.
    fn nearest_branch(&self, x: &[f64]) -> (usize, f64) {
        (0..self.branches().len())
            .map(|b| (b, self.branch_distance(b, x)))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
    }

    /// Distance from `x` to `S`.
    fn distance(&self, x: &[f64]) -> f64 {
        self.nearest_branch(x).1
    }

    /// Whether `x` lies within `tol` of `S`.
    fn contains(&self, x: &[f64], tol: f64) -> bool {
        self.distance(x) <= tol
    }

    /// Largest constraint residual of `branch` at `x`: `max(|eq|, ineq⁺)`,
    /// with the parameters of [`TerminalSet::parameters_at`].
    fn constraint_violation(&self, branch: usize, x: &[f64]) -> f64 {
        let info = self.branches()[branch];
        let mut p = vec![0.0; info.n_param];
        if info.n_param > 0 {
            self.parameters_at(branch, x, &mut p);
        }
        let mut eq = vec![0.0; info.n_eq];
        let mut ineq = vec![0.0; info.n_ineq];
        self.branch_constraints(branch, x, &p, &mut eq, &mut ineq);
        eq.iter()
            .map(|v| v.abs())
            .chain(ineq.iter().map(|v| v.max(0.0)))
            .fold(0.0, f64::max)
    }
}

/// The design parameters of one MPC problem for one model.
pub trait Design: Send + Sync {
    /// The system.
    type Model: Dynamics;
    /// The terminal set's type.
    type Set: TerminalSet;

    /// A short description, naming any smoothing in force.
    fn describe(&self) -> String;
    /// The system.
    fn model(&self) -> &Self::Model;
    /// Prediction horizon `T`.
    fn horizon(&self) -> f64;
    /// Terminal set `S`.
    fn terminal_set(&self) -> &Self::Set;
    /// Running cost `L(t, x, u)`.
    fn running_cost<S: Scalar>(&self, t: S, x: &[S], u: &[S]) -> S;
    /// Terminal cost `W(t, x)` on terminal branch `branch`, given the
    /// branch's terminal parameters `p` (empty when it has none; on the
    /// branch, `p` is determined by `x`).
    fn terminal_cost<S: Scalar>(&self, branch: usize, t: S, x: &[S], p: &[S]) -> S;
    /// The auxiliary strategy from `x` as piecewise-constant controls with
    /// exact switching times; may be defined on `S` only (`OutOfDomain`
    /// elsewhere).
    fn auxiliary_plan(&self, x: &[f64]) -> Result<Vec<Segment>, ModelError>;

    /// [`Design::auxiliary_plan`] written into `plan`: the designs with an
    /// auxiliary strategy rebuild it there without allocating (a closed
    /// loop completes each shifted plan with it); by default a copy of
    /// [`Design::auxiliary_plan`]'s.
    fn auxiliary_plan_into(&self, x: &[f64], plan: &mut PlanBuffer) -> Result<(), ModelError> {
        plan.assign(&self.auxiliary_plan(x)?);
        Ok(())
    }

    /// The auxiliary feedback `k_aux(x)`: the first control of the plan
    /// (zero input when the plan is empty, i.e. at the origin).
    fn auxiliary_control(&self, x: &[f64], u: &mut [f64]) -> Result<(), ModelError> {
        let plan = self.auxiliary_plan(x)?;
        match plan.first() {
            Some(seg) => u.copy_from_slice(&seg.control),
            None => u.iter_mut().for_each(|v| *v = 0.0),
        }
        Ok(())
    }

    /// The control that holds the system at rest once a plan has ended,
    /// given the plan's last control (zero by default). A closed loop
    /// averages a plan over grid intervals; across the plan's end the
    /// average mixes the two, so a rest control that keeps, say, the car's
    /// curvature keeps its arc (`v c` averages exactly only while `c` is
    /// constant).
    fn rest_control(&self, _last: &[f64], u: &mut [f64]) {
        u.fill(0.0);
    }

    /// Whether terminal branch `branch` may be reachable from `x` within
    /// `horizon`: `false` only when it certainly is not (a cheap necessary
    /// condition, e.g. the distance at full speed), so a closed loop can skip
    /// a hopeless NLP. `true` by default.
    fn branch_reachable(&self, _branch: usize, _x: &[f64], _horizon: f64) -> bool {
        true
    }

    /// `W` at `x`, on the nearest terminal branch (with its parameters at
    /// `x`).
    fn terminal_cost_at(&self, t: f64, x: &[f64]) -> f64 {
        let set = self.terminal_set();
        let (b, _) = set.nearest_branch(x);
        let mut p = vec![0.0; set.branches()[b].n_param];
        if !p.is_empty() {
            set.parameters_at(b, x, &mut p);
        }
        self.terminal_cost(b, t, x, &p)
    }
}
