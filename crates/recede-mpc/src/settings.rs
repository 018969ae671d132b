use recede_models::integrate::DormandPrinceSettings;
use recede_ocp::Transcription;

use crate::error::MpcError;

/// Settings of the closed loop.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    /// Inter-sampling time δ (`0 < δ <= T`).
    pub delta: f64,
    /// Stop when the time reaches this.
    pub duration: f64,
    /// Stop once `‖x‖ <= stop_radius` (angles wrapped), if set.
    pub stop_radius: Option<f64>,
    /// How each OCP is transcribed.
    pub transcription: Transcription,
    /// Time budget of one step's solves as a fraction of δ (so the loop is
    /// real time), shared by the branches; `None` for no limit.
    pub budget_fraction: Option<f64>,
    /// Solve the first step without the budget: the initialisation a
    /// controller computes before it starts (the cold step tries every
    /// manoeuvre on every branch).
    pub warm_up: bool,
    /// With `warm_up`, a limit on the first step's solves in seconds
    /// (`None`, the default: none) — the controller's start-up bounded.
    pub warm_up_limit: Option<f64>,
    /// Real-time iteration: on a step with a candidate, cap each solve at
    /// this many iterations (1 = one QP per step for the SQP), the plan
    /// usable if feasible and no worse than the candidate; cold steps solve
    /// to convergence. `None` (default) for full solves. An iterate the
    /// acceptance rule refuses is where the next step's iteration starts
    /// (and, with [`MpcSettings::retry_refused_iterate`], where this step
    /// solves again).
    pub iterations_per_step: Option<usize>,
    /// Real-time iteration in two phases, with `iterations_per_step =
    /// Some(1)` and a backend that splits it
    /// ([`recede_nlp::Solver::splits_real_time_iteration`]): between steps
    /// [`crate::Controller::prepare`] evaluates the Hessian at the next
    /// step's candidate (the previous plan shifted to the predicted state),
    /// and the warm step's solve is the feedback phase alone — first
    /// derivatives at the measured state and one QP. [`crate::Mpc`]
    /// prepares between its steps; a plant loop calls `prepare` itself.
    pub prepared_feedback: bool,
    /// Real-time iteration: when the acceptance rule refuses a step's
    /// capped iterate (its violation above the candidate's slack), solve
    /// from that iterate to convergence within what is left of the step's
    /// budget before falling back (default on): the rare step that needs
    /// it costs a full solve, the others stay one capped iteration. The
    /// next step's iteration starts from the refused iterate either way.
    pub retry_refused_iterate: bool,
    /// Plant integrator tolerances.
    pub plant: DormandPrinceSettings,
    /// Slack of the acceptance rule and of the Lyapunov-decrease check,
    /// relative to `1 + V`.
    pub value_tolerance: f64,
    /// Feasibility threshold for a solved plan (constraint violation).
    pub feasibility_tolerance: f64,
    /// Feasibility threshold for the shifted candidate, which the
    /// acceptance rule compares against. Looser than for solved plans: the
    /// candidate's tail follows the auxiliary strategy only as well as
    /// piecewise-constant controls on the grid can (a switch inside an
    /// interval is averaged).
    pub candidate_tolerance: f64,
    /// Pass the previous solve's multipliers (unshifted) with the shifted
    /// candidate: a primal-dual warm start.
    pub dual_warm_start: bool,
    /// Within this radius of the origin (`‖x‖`, angles wrapped) a step
    /// whose solves all fail, once the solved part of the shifted plan has
    /// run out, applies the rest control instead of the auxiliary strategy
    /// (whose manoeuvres, such as the unicycle's turn to face the origin,
    /// can leave the ball): the state stays where it is. `None` for the
    /// auxiliary strategy everywhere.
    pub rest_radius: Option<f64>,
    /// Solve the terminal branches side by side, one backend per branch,
    /// when the backend can fork (the pure-Rust ones; Ipopt cannot).
    pub parallel_branches: bool,
}

impl Default for MpcSettings {
    /// δ = 0.1, 10 s, no stop radius, multiple shooting, budget 0.5 δ
    /// (the first step too),
    /// plant tolerances 1e-10, value tolerance 1e-6, feasibility 1e-6,
    /// candidate feasibility 1e-2, primal-dual warm starts, rest radius
    /// 0.05, branches in parallel where the backend allows it.
    fn default() -> Self {
        Self {
            delta: 0.1,
            duration: 10.0,
            stop_radius: None,
            transcription: Transcription::MultipleShooting,
            budget_fraction: Some(0.5),
            warm_up: false,
            warm_up_limit: None,
            iterations_per_step: None,
            prepared_feedback: false,
            retry_refused_iterate: true,
            plant: DormandPrinceSettings::default(),
            value_tolerance: 1e-6,
            feasibility_tolerance: 1e-6,
            candidate_tolerance: 1e-2,
            dual_warm_start: true,
            rest_radius: Some(0.05),
            parallel_branches: true,
        }
    }
}

impl MpcSettings {
    /// Checks the settings against the horizon `T` of the OCP.
    pub fn validate(&self, horizon: f64) -> Result<(), MpcError> {
        let bad = |name: &'static str, value: f64, reason: &'static str| {
            Err(MpcError::InvalidSetting {
                name,
                value,
                reason,
            })
        };
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return bad("delta", self.delta, "must be finite and > 0");
        }
        if self.delta > horizon {
            return bad("delta", self.delta, "must not exceed the horizon T");
        }
        if !(self.duration.is_finite() && self.duration >= 0.0) {
            return bad("duration", self.duration, "must be finite and >= 0");
        }
        if let Some(r) = self.stop_radius {
            if !(r.is_finite() && r >= 0.0) {
                return bad("stop_radius", r, "must be finite and >= 0");
            }
        }
        if let Some(r) = self.rest_radius {
            if !(r.is_finite() && r >= 0.0) {
                return bad("rest_radius", r, "must be finite and >= 0");
            }
        }
        if let Some(s) = self.warm_up_limit {
            if !(s.is_finite() && s > 0.0) {
                return bad("warm_up_limit", s, "must be finite and > 0 (seconds)");
            }
        }
        if let Some(f) = self.budget_fraction {
            if !(f.is_finite() && f > 0.0) {
                return bad("budget_fraction", f, "must be finite and > 0");
            }
        }
        for (name, v) in [
            ("value_tolerance", self.value_tolerance),
            ("feasibility_tolerance", self.feasibility_tolerance),
            ("candidate_tolerance", self.candidate_tolerance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "must be finite and >= 0");
            }
        }
        if self.iterations_per_step == Some(0) {
            return bad("iterations_per_step", 0.0, "must be >= 1");
        }
        if self.prepared_feedback && self.iterations_per_step != Some(1) {
            return bad(
                "prepared_feedback",
                1.0,
                "needs iterations_per_step = 1 (one QP per step)",
            );
        }
        self.transcription.validate().map_err(MpcError::Ocp)?;
        self.plant.validate().map_err(MpcError::Model)
    }
}
