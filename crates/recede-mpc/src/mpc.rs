//! The closed-loop simulation: a [`Controller`] driving a simulated plant.

use std::panic::{AssertUnwindSafe, catch_unwind};

use recede_models::Dynamics;
use recede_models::design::{Design, Segment, simulate_plan_with_cost_into};
use recede_models::integrate::DormandPrince;
use recede_nlp::Solver;
use recede_nlp::guard::panic_message;
use recede_ocp::{Ocp, OcpError};

use crate::controller::Controller;
use crate::error::{MpcError, check_state};
use crate::faults::FaultInjector;
use crate::record::{MpcRun, StepRecord, wrapped_norm};
use crate::settings::MpcSettings;

/// Changes the plant's state at the end of each step, `(step, t_{i+1},
/// state)`: additive disturbances, measurement errors.
pub type Disturbance = Box<dyn FnMut(usize, f64, &mut [f64]) + Send>;

/// A closed-loop simulation: at each sampling instant `t_i = i δ` the
/// [`Controller`] gets the plant's state and returns the controls for
/// `[t_i, t_i + δ)`, which the adaptive Dormand–Prince integrator applies
/// to the plant model (the design's, or another for model mismatch), with
/// disturbances and injected faults if installed.
pub struct Mpc<'a, D: Design> {
    controller: Controller<'a, D>,
    plant: DormandPrince,
    /// The plant's model when it differs from the design's (mismatch).
    plant_model: Option<D::Model>,
    disturbance: Option<Disturbance>,
}

impl<'a, D: Design> Mpc<'a, D> {
    /// A closed loop for `ocp` solved by `solver` (its controller built
    /// here, with the NLPs of every terminal branch).
    pub fn new(
        ocp: &'a Ocp<D>,
        solver: Box<dyn Solver>,
        settings: MpcSettings,
    ) -> Result<Self, MpcError> {
        Self::with_controller(Controller::new(ocp, solver, settings)?)
    }

    /// A closed loop around `controller`, the plant simulated with its
    /// settings' integrator tolerances.
    pub fn with_controller(controller: Controller<'a, D>) -> Result<Self, MpcError> {
        let nx = controller.ocp().model().nx();
        let plant = DormandPrince::new(nx + 1, controller.settings().plant.clone())?;
        Ok(Self {
            controller,
            plant,
            plant_model: None,
            disturbance: None,
        })
    }

    /// Installs a fault injector in the controller (see [`FaultInjector`]).
    pub fn with_fault_injector(mut self, fault: FaultInjector) -> Self {
        self.controller = self.controller.with_fault_injector(fault);
        self
    }

    /// Simulates the plant with `model` instead of the design's (model
    /// mismatch: the controller still plans with the design's model).
    pub fn with_plant_model(mut self, model: D::Model) -> Result<Self, MpcError> {
        let own = self.controller.ocp().model();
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
        self.controller.settings()
    }

    /// The controller.
    pub fn controller(&self) -> &Controller<'a, D> {
        &self.controller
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
        let ocp = self.controller.ocp();
        let model = ocp.model();
        check_state("initial state", x0, model.nx())?;
        self.controller.reset();
        let mut run = MpcRun {
            steps: Vec::new(),
            final_time: 0.0,
            final_state: x0.to_vec(),
            angle_states: model.angle_states().to_vec(),
        };
        let settings = self.controller.settings().clone();
        let delta = settings.delta;
        let mut x = x0.to_vec();
        let mut i = 0usize;
        loop {
            let t = delta * i as f64;
            if t >= settings.duration - 1e-12 * delta {
                break;
            }
            if settings
                .stop_radius
                .is_some_and(|r| wrapped_norm(&x, &run.angle_states) <= r)
            {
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

    /// One sampling step: the controller's, then the plant over `δ`.
    fn step(&mut self, i: usize, t: f64, x: &[f64]) -> Result<(StepRecord, Vec<f64>), MpcError> {
        let control = self.controller.step(t, x)?;
        let mut record = control.record;
        let design: &'a D = self.controller.ocp().design();
        let model = self.plant_model.as_ref().unwrap_or(design.model());
        let mut next = Vec::with_capacity(x.len() + 1);
        let running_cost = simulate_guarded_into(
            model,
            design,
            &mut self.plant,
            t,
            x,
            &control.segments,
            &mut next,
        )?;
        record.running_cost = running_cost;
        if let Some(d) = self.disturbance.as_mut() {
            let before = next.clone();
            d(i, t + self.controller.settings().delta, &mut next);
            if let Some(index) = next.iter().position(|v| !v.is_finite()) {
                return Err(OcpError::NonFinite {
                    what: "disturbed plant state",
                    index,
                    value: next[index],
                }
                .into());
            }
            record.disturbance = next.iter().zip(&before).map(|(a, b)| a - b).collect();
        }
        // While the plant moves: the next step's preparation (when set).
        self.controller.prepare();
        Ok((record, next))
    }
}

/// `model` from `x` over `segments`, with `∫ L dt` as an extra state: the
/// final state into `state`, the cost returned; a panic of the (user's)
/// model becomes an error, so the run's records survive it.
pub(crate) fn simulate_guarded_into<D: Design>(
    model: &D::Model,
    design: &D,
    integrator: &mut DormandPrince,
    t0: f64,
    x: &[f64],
    segments: &[Segment],
    state: &mut Vec<f64>,
) -> Result<f64, MpcError> {
    match catch_unwind(AssertUnwindSafe(|| {
        simulate_plan_with_cost_into(model, design, integrator, t0, x, segments, state)
    })) {
        Ok(r) => Ok(r?),
        Err(p) => Err(MpcError::PlantPanicked(panic_message(&*p))),
    }
}
