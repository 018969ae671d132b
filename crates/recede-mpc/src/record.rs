use recede_nlp::Status;
use serde::Serialize;

/// Where the control applied at a step came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlanSource {
    /// A plan solved at this step, no worse than the shifted candidate.
    Solved,
    /// The candidate — the previous plan shifted by δ, or on the first step
    /// a feasible default guess (the auxiliary plan where x is in S) — was
    /// kept: a solved plan was worse (the proof's bound forbids it).
    CandidateKept,
    /// The candidate was applied without a solve: it is feasible and its
    /// value is within the value tolerance of 0, the least any plan can
    /// have (`L, W >= 0`) — at rest at the target.
    CandidateOptimal,
    /// Fallback: every solve failed, the shifted previous plan was applied
    /// (only while the part of it that was solved lasts).
    FallbackShifted,
    /// Fallback: every solve failed and no solved plan covered the step;
    /// the auxiliary strategy from the measured state was applied (x in S).
    FallbackAuxiliary,
    /// Fallback: every solve failed, no solved plan covered the step and
    /// the state is within the rest radius; the rest control was applied,
    /// so the state stays where it is.
    FallbackRest,
    /// Fallback: nothing else was available; the input was held at the
    /// zero-clamped value.
    FallbackHold,
}

impl PlanSource {
    /// The name used in records (kebab case, as serialised).
    pub fn name(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::CandidateKept => "candidate-kept",
            Self::CandidateOptimal => "candidate-optimal",
            Self::FallbackShifted => "fallback-shifted",
            Self::FallbackAuxiliary => "fallback-auxiliary",
            Self::FallbackRest => "fallback-rest",
            Self::FallbackHold => "fallback-hold",
        }
    }

    /// Whether this is one of the fallbacks.
    pub fn is_fallback(self) -> bool {
        matches!(
            self,
            Self::FallbackShifted
                | Self::FallbackAuxiliary
                | Self::FallbackRest
                | Self::FallbackHold
        )
    }
}

/// One sampling step of the closed loop.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepRecord {
    /// Step index `i`.
    pub step: usize,
    /// `t_i`.
    pub t: f64,
    /// The measured state `x(t_i)`.
    pub state: Vec<f64>,
    /// The first control applied on `[t_i, t_i + δ)`.
    pub control: Vec<f64>,
    /// Where it came from.
    pub source: PlanSource,
    /// The kept plan's terminal branch (`None` for the auxiliary or hold
    /// fallbacks).
    pub branch: Option<usize>,
    /// Status of the best branch solve, or of the first when none gave a
    /// usable plan (`None` when no solve returned).
    pub status: Option<Status>,
    /// The first solve error of the step, if any (the backend's message).
    pub solver_error: Option<String>,
    /// Iterations of all solves of the step.
    pub iterations: usize,
    /// Wall time of all solves of the step, in milliseconds.
    pub solve_ms: f64,
    /// Wall time of the preparation of this step's real-time iteration,
    /// before its measurement ([`crate::Controller::prepare`]), in
    /// milliseconds; `None` when the step's solve was not a prepared
    /// feedback.
    pub preparation_ms: Option<f64>,
    /// Wall time of the whole step (candidate, solves, decision), in
    /// milliseconds: what a real plant waits for.
    pub step_ms: f64,
    /// The value `V(t_i)` of the applied plan (`None` for the auxiliary or
    /// hold fallbacks).
    pub value: Option<f64>,
    /// The value of the shifted candidate, when there was one.
    pub candidate_value: Option<f64>,
    /// The shifted candidate's constraint violation.
    pub candidate_violation: Option<f64>,
    /// `∫ L dt` over `[t_i, t_i + δ)`: along the plant trajectory in a
    /// simulation, along the controller's prediction otherwise.
    pub running_cost: f64,
    /// Whether `V(t_i) <= V(t_{i−1}) − ∫ L` over the previous step (`∫ L`
    /// along the controller's prediction from the measured state, the
    /// plant's trajectory when the model is exact), within the value
    /// tolerance (`None` on the first step or after a fallback).
    pub lyapunov_decrease: Option<bool>,
    /// `V(t_{i−1}) − ∫ L − V(t_i)`: the decrease beyond the required one
    /// (negative where it falls short).
    pub lyapunov_margin: Option<f64>,
    /// Solves skipped by an injected fault at this step.
    pub injected_faults: usize,
    /// Terminal branches not solved because they are out of reach within
    /// the horizon ([`recede_models::design::Design::branch_reachable`]).
    pub pruned_branches: usize,
    /// What the disturbance changed in the plant's state at the end of the
    /// step (empty without one).
    pub disturbance: Vec<f64>,
}

/// A whole closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MpcRun {
    /// One record per step.
    pub steps: Vec<StepRecord>,
    /// The time at the end.
    pub final_time: f64,
    /// The state at the end.
    pub final_state: Vec<f64>,
    /// Indices of the state that are angles (wrapped in norms).
    pub angle_states: Vec<usize>,
}

/// `‖x‖` with the states in `angles` wrapped to `(−π, π]`.
pub(crate) fn wrapped_norm(x: &[f64], angles: &[usize]) -> f64 {
    x.iter()
        .enumerate()
        .map(|(i, &v)| {
            if angles.contains(&i) {
                v.sin().atan2(v.cos())
            } else {
                v
            }
        })
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
}

impl MpcRun {
    /// `‖x‖` with angles wrapped to `(−π, π]`.
    pub fn norm(&self, x: &[f64]) -> f64 {
        wrapped_norm(x, &self.angle_states)
    }

    /// Norm of the final state.
    pub fn final_norm(&self) -> f64 {
        self.norm(&self.final_state)
    }

    /// The first sampling time with `‖x‖ <= radius`, or the final time if
    /// only the end reached it.
    pub fn time_to_ball(&self, radius: f64) -> Option<f64> {
        self.steps
            .iter()
            .find(|s| self.norm(&s.state) <= radius)
            .map(|s| s.t)
            .or_else(|| (self.final_norm() <= radius).then_some(self.final_time))
    }

    /// Number of fallback steps.
    pub fn fallbacks(&self) -> usize {
        self.steps.iter().filter(|s| s.source.is_fallback()).count()
    }

    /// Sum of the running cost over the run.
    pub fn total_cost(&self) -> f64 {
        self.steps.iter().map(|s| s.running_cost).sum()
    }
}
