//! Piecewise-constant control plans (the auxiliary strategies) and their
//! exact simulation with the adaptive integrator.

use crate::design::Design;
use crate::dynamics::Dynamics;
use crate::error::ModelError;
use crate::integrate::{DormandPrince, DormandPrinceSettings};

/// Apply `control` for `duration` seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Length of the segment, `>= 0`.
    pub duration: f64,
    /// The constant input on it.
    pub control: Vec<f64>,
}

/// A plan rebuilt in place: the segments in use and, past them, spares
/// whose control vectors keep their capacity, so that a closed loop that
/// rebuilds the auxiliary plan at every step allocates only while its
/// plans grow longer than any before.
///
/// ```
/// use recede_models::design::{PlanBuffer, Segment};
/// let mut plan = PlanBuffer::default();
/// plan.push(1.0, &[1.0, -1.0]);
/// plan.push(0.5, &[1.0, 1.0]);
/// plan.clear();
/// plan.push(2.0, &[0.0, 0.0]);
/// assert_eq!(plan.segments(), [Segment { duration: 2.0, control: vec![0.0, 0.0] }]);
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlanBuffer {
    segments: Vec<Segment>,
    len: usize,
}

impl PlanBuffer {
    /// The plan.
    pub fn segments(&self) -> &[Segment] {
        &self.segments[..self.len]
    }

    /// Empties the plan (the spares stay).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Appends `control` for `duration` seconds.
    pub fn push(&mut self, duration: f64, control: &[f64]) {
        match self.segments.get_mut(self.len) {
            Some(seg) => {
                seg.duration = duration;
                seg.control.clear();
                seg.control.extend_from_slice(control);
            }
            None => self.segments.push(Segment {
                duration,
                control: control.to_vec(),
            }),
        }
        self.len += 1;
    }

    /// Replaces the plan by `plan`.
    pub fn assign(&mut self, plan: &[Segment]) {
        self.clear();
        for seg in plan {
            self.push(seg.duration, &seg.control);
        }
    }

    /// The plan as an owned vector.
    pub fn to_vec(&self) -> Vec<Segment> {
        self.segments().to_vec()
    }
}

/// The first `horizon` seconds of `plan` (the last segment shortened); the
/// plan ends early if it is shorter.
pub fn truncate_plan(plan: &[Segment], horizon: f64) -> Vec<Segment> {
    let mut left = horizon;
    let mut out = Vec::new();
    for seg in plan {
        if left <= 0.0 {
            break;
        }
        let d = seg.duration.min(left);
        out.push(Segment {
            duration: d,
            control: seg.control.clone(),
        });
        left -= d;
    }
    out
}

/// `plan` from time `offset` on: its first `offset` seconds dropped (the
/// segment across `offset` shortened) — a plan picked up where it left off.
///
/// ```
/// use recede_models::design::{skip_plan, Segment};
/// let plan = [
///     Segment { duration: 1.0, control: vec![1.0] },
///     Segment { duration: 1.0, control: vec![-1.0] },
/// ];
/// let rest = skip_plan(&plan, 1.5);
/// assert_eq!(rest, vec![Segment { duration: 0.5, control: vec![-1.0] }]);
/// ```
pub fn skip_plan(plan: &[Segment], offset: f64) -> Vec<Segment> {
    let mut left = offset;
    let mut out = Vec::with_capacity(plan.len());
    for seg in plan {
        if left >= seg.duration {
            left -= seg.duration;
            continue;
        }
        out.push(Segment {
            duration: seg.duration - left,
            control: seg.control.clone(),
        });
        left = 0.0;
    }
    out
}

/// The time average of `plan`'s controls over `[from, to)` (times from
/// the plan's start), written into `u`; time past the plan's end counts as
/// zero input. For convex `U` the average is admissible.
///
/// ```
/// use recede_models::design::{plan_average, Segment};
/// let plan = [
///     Segment { duration: 1.0, control: vec![1.0] },
///     Segment { duration: 1.0, control: vec![-1.0] },
/// ];
/// let mut u = [0.0];
/// plan_average(&plan, 0.5, 1.5, &mut u);
/// assert_eq!(u, [0.0]);
/// ```
pub fn plan_average(plan: &[Segment], from: f64, to: f64, u: &mut [f64]) {
    u.iter_mut().for_each(|v| *v = 0.0);
    let len = to - from;
    if len.is_nan() || len <= 0.0 {
        return;
    }
    let mut start = 0.0;
    for seg in plan {
        let end = start + seg.duration;
        let overlap = (end.min(to) - start.max(from)).max(0.0);
        if overlap > 0.0 {
            for (v, &c) in u.iter_mut().zip(&seg.control) {
                *v += c * overlap / len;
            }
        }
        start = end;
    }
}

/// Simulates `plan` from `(t0, x0)` with Dormand–Prince (`settings`), one
/// integration per segment so switches fall exactly on step boundaries.
/// Returns the final state.
///
/// ```
/// use recede_models::design::{simulate_plan, Segment};
/// use recede_models::{integrate::DormandPrinceSettings, CarLike};
/// let car = CarLike::unit();
/// let plan = [Segment { duration: std::f64::consts::PI, control: vec![1.0, 1.0] }];
/// let x = simulate_plan(&car, 0.0, &[0.0, 0.0, 0.0], &plan, &DormandPrinceSettings::default()).unwrap();
/// assert!((x[1] - 2.0).abs() < 1e-8); // half a unit circle
/// ```
pub fn simulate_plan<D: Dynamics>(
    model: &D,
    t0: f64,
    x0: &[f64],
    plan: &[Segment],
    settings: &DormandPrinceSettings,
) -> Result<Vec<f64>, ModelError> {
    let mut ode = DormandPrince::new(model.nx(), settings.clone())?;
    let mut x = x0.to_vec();
    let mut t = t0;
    for seg in plan {
        model.input_bounds().check("plan control", &seg.control)?;
        ode.integrate(
            |t, x, dx| model.rhs(t, x, &seg.control, dx),
            t,
            t + seg.duration,
            &mut x,
        )?;
        t += seg.duration;
    }
    Ok(x)
}

/// `∫ L dt` along `plan` from `(t0, x0)`, by integrating the running cost as
/// an extra state with the same adaptive integrator (numerical quadrature
/// against which closed-form terminal costs are tested). Returns the final
/// state and the cost.
pub fn plan_cost<D: Design>(
    design: &D,
    t0: f64,
    x0: &[f64],
    plan: &[Segment],
    settings: &DormandPrinceSettings,
) -> Result<(Vec<f64>, f64), ModelError> {
    let mut ode = DormandPrince::new(design.model().nx() + 1, settings.clone())?;
    simulate_plan_with_cost(design, &mut ode, t0, x0, plan)
}

/// As [`plan_cost`], with a caller-owned integrator for states of dimension
/// `nx + 1` (the closed loop reuses one for every step).
pub fn simulate_plan_with_cost<D: Design>(
    design: &D,
    ode: &mut DormandPrince,
    t0: f64,
    x0: &[f64],
    plan: &[Segment],
) -> Result<(Vec<f64>, f64), ModelError> {
    simulate_plan_with_cost_on(design.model(), design, ode, t0, x0, plan)
}

/// As [`simulate_plan_with_cost`] with the dynamics of `model` (a plant
/// that differs from the design's model: model mismatch) and the design's
/// running cost.
pub fn simulate_plan_with_cost_on<M: Dynamics, D: Design>(
    model: &M,
    design: &D,
    ode: &mut DormandPrince,
    t0: f64,
    x0: &[f64],
    plan: &[Segment],
) -> Result<(Vec<f64>, f64), ModelError> {
    let mut state = Vec::with_capacity(x0.len() + 1);
    let cost = simulate_plan_with_cost_into(model, design, ode, t0, x0, plan, &mut state)?;
    Ok((state, cost))
}

/// As [`simulate_plan_with_cost_on`], the final state written into
/// `state` (resized to `x0`'s length; no allocation once its capacity is
/// one more than that); returns the cost.
pub fn simulate_plan_with_cost_into<M: Dynamics, D: Design>(
    model: &M,
    design: &D,
    ode: &mut DormandPrince,
    t0: f64,
    x0: &[f64],
    plan: &[Segment],
    state: &mut Vec<f64>,
) -> Result<f64, ModelError> {
    let nx = model.nx();
    state.clear();
    state.extend_from_slice(x0);
    state.push(0.0);
    let mut t = t0;
    for seg in plan {
        ode.integrate(
            |t, z, dz| {
                model.rhs(t, &z[..nx], &seg.control, &mut dz[..nx]);
                dz[nx] = design.running_cost(t, &z[..nx], &seg.control);
            },
            t,
            t + seg.duration,
            state,
        )?;
        t += seg.duration;
    }
    let cost = state[nx];
    state.truncate(nx);
    Ok(cost)
}
