//! The loop itself.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use recede_models::design::{
    Design, Segment, TerminalSet, plan_average, simulate_plan_with_cost_on, skip_plan,
    truncate_plan,
};
use recede_models::integrate::DormandPrince;
use recede_models::{Dynamics, ModelError};
use recede_nlp::guard::panic_message;
use recede_nlp::{Nlp, NlpProblemData, SolveError, Solver, Status, WarmStart};
use recede_ocp::{Ocp, OcpError, OcpNlp};
use thiserror::Error;

use crate::faults::{Fault, FaultInjector};
use crate::record::{MpcRun, PlanSource, StepRecord};
use crate::settings::MpcSettings;

/// Changes the plant's state at the end of each step, `(step, t_{i+1},
/// state)`: additive disturbances, measurement errors.
pub type Disturbance = Box<dyn FnMut(usize, f64, &mut [f64]) + Send>;

/// Why the loop cannot start or go on (a failed solve is not one of them).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MpcError {
    /// A setting out of range.
    #[error("invalid setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// Setting name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// From the OCP layer (e.g. a wrong initial-state dimension).
    #[error(transparent)]
    Ocp(#[from] OcpError),
    /// From the models (e.g. the plant integration failed).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A malformed problem (not a failed solve).
    #[error(transparent)]
    Nlp(#[from] recede_nlp::NlpError),
    /// The plant's model panicked while the plant was simulated.
    #[error("the plant model panicked: {0}")]
    PlantPanicked(String),
    /// The loop started but could not go on (the plant integration failed,
    /// a disturbance made the state non-finite, ...): `run` holds every
    /// step recorded before, with the state and time where it stopped.
    #[error("the closed loop stopped at step {step}: {cause}")]
    Aborted {
        /// The step that failed.
        step: usize,
        /// Why.
        cause: Box<MpcError>,
        /// The records up to the failure.
        run: Box<MpcRun>,
    },
}

impl MpcError {
    /// The steps recorded before the loop stopped, when it had started.
    pub fn partial_run(&self) -> Option<&MpcRun> {
        match self {
            Self::Aborted { run, .. } => Some(run),
            _ => None,
        }
    }
}

/// The plan kept at a step, for the next step's shifted candidate.
#[derive(Debug, Clone)]
struct Plan {
    branch: usize,
    z: Vec<f64>,
    t: f64,
    /// Multipliers of the solve that produced it (none for a kept candidate).
    duals: Option<Duals>,
}

/// Constraint and bound multipliers of a solution.
#[derive(Debug, Clone)]
struct Duals {
    lambda: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

/// The closed loop for one OCP and one solver.
pub struct Mpc<'a, D: Design> {
    ocp: &'a Ocp<D>,
    solver: Box<dyn Solver>,
    settings: MpcSettings,
    nlps: Vec<OcpNlp<'a, D>>,
    data: Vec<NlpProblemData>,
    previous: Option<Plan>,
    last_value: Option<(f64, f64)>,
    fault: Option<FaultInjector>,
    plant: DormandPrince,
    g: Vec<Vec<f64>>,
    /// The solver's own iteration limit, restored on cold steps.
    full_iterations: Option<usize>,
    /// The plant's model when it differs from the design's (mismatch).
    plant_model: Option<D::Model>,
    /// The manoeuvre guesses, built once ([`Mpc::manoeuvres`]).
    manoeuvres: Vec<Vec<Segment>>,
    disturbance: Option<Disturbance>,
}

impl<'a, D: Design> Mpc<'a, D> {
    /// A loop for `ocp` solved by `solver`; the NLPs (one per terminal
    /// branch) are built here, once.
    pub fn new(
        ocp: &'a Ocp<D>,
        solver: Box<dyn Solver>,
        settings: MpcSettings,
    ) -> Result<Self, MpcError> {
        settings.validate(ocp.horizon())?;
        let nx = ocp.model().nx();
        let zero = vec![0.0; nx];
        let nlps = (0..ocp.branch_count())
            .map(|b| OcpNlp::new(ocp, settings.transcription, b, 0.0, &zero))
            .collect::<Result<Vec<_>, _>>()?;
        let data = nlps
            .iter()
            .map(|n| NlpProblemData::read(n))
            .collect::<Result<Vec<_>, _>>()?;
        let g = data.iter().map(|d| vec![0.0; d.dims.m]).collect();
        Ok(Self {
            ocp,
            solver,
            plant: DormandPrince::new(nx + 1, settings.plant.clone())?,
            settings,
            nlps,
            data,
            previous: None,
            last_value: None,
            fault: None,
            g,
            full_iterations: None,
            plant_model: None,
            manoeuvres: Self::manoeuvres(ocp),
            disturbance: None,
        })
    }

    /// Installs a fault injector (see [`FaultInjector`]).
    pub fn with_fault_injector(mut self, fault: FaultInjector) -> Self {
        self.fault = Some(fault);
        self
    }

    /// Simulates the plant with `model` instead of the design's (model
    /// mismatch: the controller still plans with the design's model).
    pub fn with_plant_model(mut self, model: D::Model) -> Result<Self, MpcError> {
        let own = self.ocp.model();
        for (what, expected, got) in [
            ("plant model states", own.nx(), model.nx()),
            ("plant model inputs", own.nu(), model.nu()),
        ] {
            if expected != got {
                return Err(OcpError::DimensionMismatch {
                    what,
                    expected,
                    got,
                }
                .into());
            }
        }
        self.plant_model = Some(model);
        Ok(self)
    }

    /// Installs a disturbance applied to the plant's state at the end of
    /// every step (see [`Disturbance`]); what it changed is recorded.
    pub fn with_disturbance(mut self, disturbance: Disturbance) -> Self {
        self.disturbance = Some(disturbance);
        self
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// Runs the loop from `x0` at `t = 0` until the duration or the stop
    /// radius; forgets any previous run's plan first.
    pub fn run(&mut self, x0: &[f64]) -> Result<MpcRun, MpcError> {
        self.run_observed(x0, |_| {})
    }

    /// [`Mpc::run`], calling `observe` with each step's record as it is
    /// made (progress bars, live plots, logging).
    pub fn run_observed(
        &mut self,
        x0: &[f64],
        mut observe: impl FnMut(&StepRecord),
    ) -> Result<MpcRun, MpcError> {
        let model = self.ocp.model();
        if x0.len() != model.nx() {
            return Err(OcpError::DimensionMismatch {
                what: "initial state",
                expected: model.nx(),
                got: x0.len(),
            }
            .into());
        }
        if let Some(index) = x0.iter().position(|v| !v.is_finite()) {
            return Err(OcpError::NonFinite {
                what: "initial state",
                index,
                value: x0[index],
            }
            .into());
        }
        self.previous = None;
        self.last_value = None;
        let mut run = MpcRun {
            steps: Vec::new(),
            final_time: 0.0,
            final_state: x0.to_vec(),
            angle_states: model.angle_states().to_vec(),
        };
        let delta = self.settings.delta;
        let mut x = x0.to_vec();
        let mut i = 0usize;
        loop {
            let t = delta * i as f64;
            if t >= self.settings.duration - 1e-12 * delta {
                break;
            }
            if self.settings.stop_radius.is_some_and(|r| run.norm(&x) <= r) {
                break;
            }
            let (record, next) = match self.step(i, t, &x) {
                Ok(v) => v,
                Err(cause) => {
                    run.final_state = x;
                    run.final_time = t;
                    return Err(MpcError::Aborted {
                        step: i,
                        cause: Box::new(cause),
                        run: Box::new(run),
                    });
                }
            };
            observe(&record);
            run.steps.push(record);
            x = next;
            i += 1;
            run.final_time = delta * i as f64;
        }
        run.final_state = x;
        Ok(run)
    }

    fn violation(&mut self, branch: usize, z: &[f64]) -> f64 {
        match self.nlps[branch].constraints(z, &mut self.g[branch]) {
            Ok(()) => self.data[branch].max_violation(z, &self.g[branch]),
            Err(_) => f64::INFINITY,
        }
    }

    /// One sampling step from `(t, x)`: returns its record and `x(t + δ)`.
    fn step(&mut self, i: usize, t: f64, x: &[f64]) -> Result<(StepRecord, Vec<f64>), MpcError> {
        let design: &'a D = self.ocp.design();
        for nlp in &mut self.nlps {
            nlp.set_initial_state(t, x)?;
        }
        let tol = self.settings.feasibility_tolerance;

        // The feasible candidate of the proof: the previous plan shifted by
        // δ, completed by the auxiliary feedback (or its last control).
        let mut candidate: Option<(usize, Vec<f64>, f64)> = None;
        let mut candidate_duals: Option<Duals> = None;
        // The previous plan itself, applied where it left off when its shift
        // cannot be evaluated (a model that returned NaN along it) and every
        // solve fails.
        let previous = self.previous.take();
        if let Some(prev) = previous.as_ref() {
            candidate_duals = prev.duals.clone().filter(|_| self.settings.dual_warm_start);
            // The auxiliary plan from the old horizon's end state, averaged
            // over each new interval: sampling the feedback k_aux instead
            // would turn for a whole interval on a heading error at the
            // terminal tolerance and leave S.
            let h = self.ocp.interval_length();
            let mut aux_plan: Option<(f64, Vec<Segment>)> = None;
            let horizon = self.ocp.horizon();
            let mut tail = |t: f64, x: &[f64], u: &mut [f64]| {
                if aux_plan.is_none() {
                    aux_plan = design.auxiliary_plan(x).ok().map(|mut p| {
                        // Then rest: an interval across the plan's end
                        // averages the two.
                        if let Some(last) = p.last().map(|s| s.control.clone()) {
                            let mut rest = vec![0.0; last.len()];
                            design.rest_control(&last, &mut rest);
                            p.push(Segment {
                                duration: horizon,
                                control: rest,
                            });
                        }
                        (t, p)
                    });
                }
                if let Some((t_start, plan)) = &aux_plan {
                    plan_average(plan, t - t_start, t - t_start + h, u);
                }
            };
            let nlp = &self.nlps[prev.branch];
            if let Ok(z) = nlp.shifted_guess(&prev.z, t - prev.t, Some(&mut tail)) {
                // The auxiliary strategy keeps the state in S, not on one
                // branch (the car's S3 runs into S2): the candidate belongs
                // to the branch its end state lies on.
                let branch = self.branch_of_end(prev.branch, &z);
                let z = if branch == prev.branch {
                    Some(z)
                } else {
                    candidate_duals = None;
                    self.nlps[branch].from_sibling(&z).ok()
                };
                // The proof's candidate must be evaluable: a NaN from the
                // model along the shift leaves the step without one.
                if let Some(z) = z.filter(|z| z.iter().all(|v| v.is_finite())) {
                    if let Ok(v) = self.nlps[branch].objective(&z) {
                        if v.is_finite() {
                            candidate = Some((branch, z, v));
                        }
                    }
                }
            }
        }

        // Solve within the step's budget: every attempt gets what is left.
        let n_branches = self.nlps.len();
        let start = Instant::now();
        // The warm-up (the first step, when set) has its own limit, if any.
        let warm_up = self.settings.warm_up && i == 0;
        let deadline = if warm_up {
            self.settings.warm_up_limit
        } else {
            self.settings
                .budget_fraction
                .map(|f| f * self.settings.delta)
        }
        .map(|seconds| start + Duration::from_secs_f64(seconds));
        let mut best: Option<(usize, Vec<f64>, f64, String, Duals)> = None;
        let mut first_status: Option<String> = None;
        let (mut iterations, mut injected) = (0, 0);
        // First pass: each branch from the shifted candidate (its own
        // branch) or the default guess at the measured state. Further
        // passes try constant manoeuvres (the corners of U — full speed
        // turning left or right, ... — and its midpoint): on every branch
        // when there is no candidate (a cold start, where local minima bite),
        // otherwise only while nothing is feasible.
        let cold = candidate.is_none();
        if cold {
            candidate = self.feasible_default_guess();
        }
        // A guess bounds what is accepted, but is no fallback: with every
        // solve failed the exact auxiliary strategy applies, as always
        // without a previous plan.
        let candidate_is_guess = cold && candidate.is_some();
        // The candidate's branch first: with a budget the others are
        // challengers that get what is left.
        let own_branch = candidate.as_ref().map_or(0, |c| c.0);
        // Branches out of reach within T are hopeless: not solved, counted.
        let horizon = self.ocp.horizon();
        let order: Vec<usize> = std::iter::once(own_branch)
            .chain((0..n_branches).filter(|&b| b != own_branch))
            .filter(|&b| {
                candidate.as_ref().is_some_and(|c| c.0 == b)
                    || design.branch_reachable(b, x, horizon)
            })
            .collect();
        // Real-time iteration caps the warm solves only.
        let full_iterations = *self
            .full_iterations
            .get_or_insert(self.solver.settings().max_iterations);
        let rti = self.settings.iterations_per_step.is_some() && !cold;
        self.solver.settings_mut().max_iterations = match self.settings.iterations_per_step {
            Some(k) if rti => k,
            _ => full_iterations,
        };
        for pass in 0..=self.manoeuvres.len() {
            if (best.is_some() || (rti && pass > 0)) && !cold {
                break;
            }
            for &b in &order {
                if best.is_some() && pass > 0 && !cold {
                    break;
                }
                let fault = self.fault.as_mut().and_then(|f| f(i, b));
                match fault {
                    Some(Fault::Skip) => {
                        injected += 1;
                        continue;
                    }
                    Some(Fault::Stall(d)) => {
                        injected += 1;
                        std::thread::sleep(d);
                    }
                    Some(Fault::Error | Fault::Corrupt) => injected += 1,
                    None => {}
                }
                if let Some(d) = deadline {
                    let left = d.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        break;
                    }
                    self.solver.settings_mut().time_limit = Some(left);
                } else {
                    self.solver.settings_mut().time_limit = None;
                }
                let z = match (pass, candidate.as_ref()) {
                    (0, Some(c)) if c.0 == b => Ok(c.1.clone()),
                    (0, _) => self.nlps[b].default_guess(),
                    (p, _) => self.nlps[b].guess_from_plan(&self.manoeuvres[p - 1]),
                };
                // A guess built through a model that returned NaN is no
                // start point.
                let Some(z) = z.ok().filter(|z| z.iter().all(|v| v.is_finite())) else {
                    continue;
                };
                let own = pass == 0 && candidate.as_ref().is_some_and(|c| c.0 == b);
                let duals = candidate_duals.as_ref().filter(|_| own);
                let warm = WarmStart {
                    z,
                    lambda: duals.map(|d| d.lambda.clone()),
                    bound_multipliers: duals.map(|d| (d.lower.clone(), d.upper.clone())),
                };
                let result = match (self.solver.solve(&mut self.nlps[b], Some(&warm)), fault) {
                    (Ok(_), Some(Fault::Error)) => Err(SolveError::Backend {
                        backend: "fault-injection",
                        message: "injected solver error".into(),
                    }),
                    (Ok(mut sol), Some(Fault::Corrupt)) => {
                        if let Some(v) = sol.z.first_mut() {
                            *v = f64::NAN;
                        }
                        sol.status = Status::Solved;
                        Ok(sol)
                    }
                    (r, _) => r,
                };
                match result {
                    Ok(sol) => {
                        iterations += sol.stats.iterations;
                        let status = format!("{:?}", sol.status);
                        first_status.get_or_insert_with(|| status.clone());
                        // Suboptimal MPC: a feasible plan is usable even if the
                        // solver stopped at a limit (the acceptance rule still
                        // bounds its value by the candidate's).
                        let usable = sol.status.is_success()
                            || matches!(sol.status, Status::MaxIterations | Status::TimeLimit);
                        // A capped real-time iterate is not converged: it
                        // gets the candidate's feasibility slack.
                        let tol_here = if rti && sol.status == Status::MaxIterations {
                            self.settings.candidate_tolerance
                        } else {
                            tol
                        };
                        // A plan with a non-finite entry is never applied,
                        // whatever the backend says of it.
                        let feasible = usable
                            && sol.objective.is_finite()
                            && sol.max_violation <= tol_here
                            && sol.z.iter().all(|v| v.is_finite());
                        if feasible && best.as_ref().is_none_or(|bb| sol.objective < bb.2) {
                            let duals = Duals {
                                lambda: sol.lambda,
                                lower: sol.z_lower_multipliers,
                                upper: sol.z_upper_multipliers,
                            };
                            best = Some((b, sol.z, sol.objective, status, duals));
                        }
                    }
                    Err(SolveError::InvalidProblem(p)) => return Err(MpcError::Nlp(p)),
                    Err(e) => {
                        first_status.get_or_insert_with(|| format!("error: {e}"));
                    }
                }
            }
        }
        let solve_ms = start.elapsed().as_secs_f64() * 1e3;

        // Accept a plan only if it is no worse than the candidate.
        let value_tolerance = self.settings.value_tolerance;
        let vtol = |v: f64| value_tolerance * (1.0 + v.abs());
        let candidate_value = candidate.as_ref().map(|c| c.2);
        let candidate_violation = match &candidate {
            Some((b, z, _)) => {
                let (b, z) = (*b, z.clone());
                Some(self.violation(b, &z))
            }
            None => None,
        };
        let candidate_feasible =
            candidate_violation.is_some_and(|v| v <= self.settings.candidate_tolerance);
        let mut chosen_duals = None;
        let mut stale: Option<Plan> = None;
        let (source, chosen, status) = match (best, candidate) {
            (Some(bst), Some(c)) if candidate_feasible && bst.2 > c.2 + vtol(c.2) => (
                PlanSource::CandidateKept,
                Some((c.0, c.1, c.2)),
                Some(bst.3),
            ),
            (Some(bst), _) => {
                chosen_duals = Some(bst.4);
                (PlanSource::Solved, Some((bst.0, bst.1, bst.2)), Some(bst.3))
            }
            (None, Some(c)) if !candidate_is_guess => {
                (PlanSource::FallbackShifted, Some(c), first_status)
            }
            // No evaluable shift (and at most a guess): the previous plan
            // itself, where it left off.
            (None, _) if previous.is_some() => {
                stale = previous;
                (PlanSource::FallbackShifted, None, first_status)
            }
            (None, _) => {
                let src = if design.auxiliary_plan(x).is_ok() {
                    PlanSource::FallbackAuxiliary
                } else {
                    PlanSource::FallbackHold
                };
                (src, None, first_status)
            }
        };

        // The controls to apply on [t, t + δ).
        let delta = self.settings.delta;
        let segments: Vec<Segment> = match (&chosen, &stale) {
            (Some((b, z, _)), _) => {
                let h = self.ocp.interval_length();
                let traj = self.nlps[*b].trajectory(z)?;
                traj.controls
                    .iter()
                    .enumerate()
                    .take_while(|(k, _)| (*k as f64) * h < delta - 1e-12 * delta)
                    .map(|(k, u)| Segment {
                        duration: h.min(delta - k as f64 * h),
                        control: u.clone(),
                    })
                    .collect()
            }
            (None, Some(prev)) => {
                let traj = self.nlps[prev.branch].trajectory(&prev.z)?;
                let h = self.ocp.interval_length();
                let mut plan: Vec<Segment> = traj
                    .controls
                    .iter()
                    .map(|u| Segment {
                        duration: h,
                        control: u.clone(),
                    })
                    .collect();
                if let Some(last) = plan.last().map(|s| s.control.clone()) {
                    let mut rest = vec![0.0; last.len()];
                    design.rest_control(&last, &mut rest);
                    plan.push(Segment {
                        duration: delta + (t - prev.t),
                        control: rest,
                    });
                }
                truncate_plan(&skip_plan(&plan, t - prev.t), delta)
            }
            (None, None) => {
                let mut plan = design
                    .auxiliary_plan(x)
                    .map(|p| truncate_plan(&p, delta))
                    .unwrap_or_default();
                let used: f64 = plan.iter().map(|s| s.duration).sum();
                if used < delta {
                    let mut hold = vec![0.0; self.ocp.model().nu()];
                    self.ocp.model().input_bounds().clamp(&mut hold);
                    plan.push(Segment {
                        duration: delta - used,
                        control: hold,
                    });
                }
                plan
            }
        };

        let (mut next, running_cost) = self.simulate(t, x, &segments)?;
        let mut disturbance = Vec::new();
        if let Some(d) = self.disturbance.as_mut() {
            let before = next.clone();
            d(i, t + delta, &mut next);
            if let Some(index) = next.iter().position(|v| !v.is_finite()) {
                return Err(OcpError::NonFinite {
                    what: "disturbed plant state",
                    index,
                    value: next[index],
                }
                .into());
            }
            disturbance = next.iter().zip(&before).map(|(a, b)| a - b).collect();
        }
        let value = chosen.as_ref().map(|c| c.2);
        let lyapunov_margin = match (self.last_value, value, source.is_fallback()) {
            (Some((v_prev, l_prev)), Some(v), false) => Some(v_prev - l_prev - v),
            _ => None,
        };
        let lyapunov_decrease = lyapunov_margin
            .zip(self.last_value)
            .map(|(m, (v_prev, _))| m >= -vtol(v_prev));
        self.last_value = value
            .filter(|_| !source.is_fallback())
            .map(|v| (v, running_cost));
        let branch = chosen.as_ref().map(|c| c.0);
        // A stale plan stays the previous one: the next shift starts from it.
        self.previous = chosen
            .map(|(branch, z, _)| Plan {
                branch,
                z,
                t,
                duals: chosen_duals,
            })
            .or(stale);
        let record = StepRecord {
            step: i,
            t,
            state: x.to_vec(),
            control: segments
                .first()
                .map(|s| s.control.clone())
                .unwrap_or_default(),
            source,
            branch,
            status,
            iterations,
            solve_ms,
            value,
            candidate_value,
            candidate_violation,
            running_cost,
            lyapunov_decrease,
            lyapunov_margin,
            injected_faults: injected,
            pruned_branches: n_branches - order.len(),
            disturbance,
        };
        Ok((record, next))
    }

    /// Manoeuvres for the later passes, as plans over the horizon: each
    /// corner of the input box held (full speed turning left or right,
    /// ...), the box's midpoint, then each corner held for the first
    /// eighth and quarter of the horizon and mirrored in one input after
    /// (turn right, then left): the car's best plan from `(0, y < Rmin, π)`
    /// has that shape, and no constant control is in its basin.
    fn manoeuvres(ocp: &Ocp<D>) -> Vec<Vec<Segment>> {
        let b = ocp.model().input_bounds();
        let nu = b.len();
        let horizon = ocp.horizon();
        let finite = |v: f64| if v.is_finite() { v } else { v.signum() };
        let hold = |u: Vec<f64>| {
            vec![Segment {
                duration: horizon,
                control: u,
            }]
        };
        let mut corners = Vec::new();
        if nu <= 4 {
            for mask in 0..(1usize << nu) {
                corners.push(
                    (0..nu)
                        .map(|j| {
                            finite(if (mask >> j) & 1 == 1 {
                                b.upper()[j]
                            } else {
                                b.lower()[j]
                            })
                        })
                        .collect::<Vec<f64>>(),
                );
            }
        }
        let mid: Vec<f64> = (0..nu)
            .map(|j| 0.5 * (finite(b.lower()[j]) + finite(b.upper()[j])))
            .collect();
        let mut out: Vec<Vec<Segment>> = corners.iter().cloned().map(hold).collect();
        out.push(hold(mid));
        for fraction in [0.125, 0.25] {
            for corner in &corners {
                for j in 0..nu {
                    let mut mirrored = corner.clone();
                    mirrored[j] = finite(b.lower()[j]) + finite(b.upper()[j]) - corner[j];
                    if mirrored[j] == corner[j] {
                        continue;
                    }
                    out.push(vec![
                        Segment {
                            duration: fraction * horizon,
                            control: corner.clone(),
                        },
                        Segment {
                            duration: (1.0 - fraction) * horizon,
                            control: mirrored,
                        },
                    ]);
                }
            }
        }
        out
    }

    /// On a cold step, the best default guess that is feasible (within the
    /// candidate tolerance): where the auxiliary strategy is defined (x in
    /// S) its plan is the proof's candidate, and the solver, pushed off it
    /// into the interior, can end in a worse local minimum.
    fn feasible_default_guess(&mut self) -> Option<(usize, Vec<f64>, f64)> {
        let mut best: Option<(usize, Vec<f64>, f64)> = None;
        for b in 0..self.nlps.len() {
            let Ok(z) = self.nlps[b].default_guess() else {
                continue;
            };
            // NaN (a model that failed along the guess) is no feasibility.
            let violation = self.violation(b, &z);
            if violation.is_nan() || violation > self.settings.candidate_tolerance {
                continue;
            }
            if let Ok(v) = self.nlps[b].objective(&z) {
                if best.as_ref().is_none_or(|c| v < c.2) {
                    best = Some((b, z, v));
                }
            }
        }
        best
    }

    /// The branch nearest the end state of `z` (a point of branch
    /// `branch`'s NLP); `branch` itself when it is as near as any.
    fn branch_of_end(&self, branch: usize, z: &[f64]) -> usize {
        let Ok(traj) = self.nlps[branch].trajectory(z) else {
            return branch;
        };
        let Some(end) = traj.states.last() else {
            return branch;
        };
        let set = self.ocp.design().terminal_set();
        let own = set.branch_distance(branch, end);
        let (nearest, d) = set.nearest_branch(end);
        if d < own { nearest } else { branch }
    }

    /// The plant over the segments, with `∫ L dt` as an extra state.
    fn simulate(
        &mut self,
        t0: f64,
        x: &[f64],
        segments: &[Segment],
    ) -> Result<(Vec<f64>, f64), MpcError> {
        let design: &'a D = self.ocp.design();
        let model = self.plant_model.as_ref().unwrap_or(design.model());
        let plant = &mut self.plant;
        // A user model may panic; the run's records must survive it.
        match catch_unwind(AssertUnwindSafe(|| {
            simulate_plan_with_cost_on(model, design, plant, t0, x, segments)
        })) {
            Ok(r) => Ok(r?),
            Err(p) => Err(MpcError::PlantPanicked(panic_message(&*p))),
        }
    }
}
