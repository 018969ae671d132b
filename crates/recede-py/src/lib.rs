//! Python bindings of `recede` (module `recede._recede`, wrapped by the
//! `recede` package in `python/`): the paper's OCPs solved by a backend
//! picked by name, the controller's step, the simulated closed loop and the
//! Theorem 1 checker, with numpy arrays out and Python exceptions for every
//! error.
//!
//! Arguments are checked by the facade's scenario resolver, so a bad value
//! raises `ValueError` naming the argument and the value, as `recede run`
//! names the field. Solves and closed loops run with the GIL released. A
//! panic inside a solve is caught by the backends' guards and comes back
//! as an error; PyO3 turns any other into Python's `PanicException`, so
//! none unwinds into the interpreter.

use std::sync::Mutex;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use recede::models::Dynamics;
use recede::models::check::{CheckReport, CheckSettings, check_design};
use recede::models::design::{CarDesign, UnicycleDesign};
use recede::mpc::{ControlStep, Controller, MpcError, MpcSettings, StepRecord};
use recede::ocp::{Ocp, OcpError, solve_ocp};
use recede::scenario::{DesignName, ModelName, ResolvedScenario, RunFile, Scenario, System};

pyo3::create_exception!(
    _recede,
    SolveError,
    PyRuntimeError,
    "A solve or a closed loop that could not go on (the solver's own error, not bad input)."
);

fn value_error(e: impl ToString) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn solve_error(e: impl ToString) -> PyErr {
    SolveError::new_err(e.to_string())
}

/// Bad states, settings and dimensions are the caller's; the rest is the
/// solve's.
fn mpc_error(e: MpcError) -> PyErr {
    match e {
        MpcError::InvalidSetting { .. } | MpcError::Model(_) => value_error(e),
        MpcError::Ocp(ref o) if is_bad_input(o) => value_error(e),
        _ => solve_error(e),
    }
}

fn is_bad_input(e: &OcpError) -> bool {
    matches!(
        e,
        OcpError::InvalidParameter { .. }
            | OcpError::DimensionMismatch { .. }
            | OcpError::NonFinite { .. }
            | OcpError::UnknownName { .. }
            | OcpError::UnknownBranch { .. }
            | OcpError::Model(_)
    )
}

fn ocp_error(e: OcpError) -> PyErr {
    if is_bad_input(&e) {
        value_error(e)
    } else {
        solve_error(e)
    }
}

fn parse<T: clap::ValueEnum>(argument: &str, value: &str) -> PyResult<T> {
    T::from_str(value, false).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value().map(|p| p.get_name().to_string()))
            .collect();
        PyValueError::new_err(format!(
            "{argument} = {value:?}: must be one of {}",
            names.join(", ")
        ))
    })
}

fn parse_transcription(value: &str) -> PyResult<recede::ocp::Transcription> {
    recede::ocp::Transcription::from_name(value)
        .map_err(|e| PyValueError::new_err(format!("transcription = {value:?}: {e}")))
}

/// Rows of one width as a 2-D array (`n × width`, also when `n` is 0).
fn rows<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    width: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), width])
}

/// One of the paper's optimal-control problems: `model` (`"unicycle"` or
/// `"car"`), its terminal `design`, `intervals` N of the horizon's grid and,
/// for the paper's unicycle costs, their `smoothing`.
#[pyclass(module = "recede", name = "Ocp", frozen)]
struct PyOcp {
    scenario: Scenario,
    system: System,
}

impl PyOcp {
    /// This OCP's scenario with the call's fields over it.
    fn given(&self, over: Scenario) -> Scenario {
        self.scenario.clone().overridden_by(over)
    }

    fn with(&self, over: Scenario) -> PyResult<ResolvedScenario> {
        self.given(over).resolve().map_err(value_error)
    }
}

fn dims(system: &System) -> (usize, usize) {
    match system {
        System::Unicycle(o) => (o.model().nx(), o.model().nu()),
        System::Car(o) => (o.model().nx(), o.model().nu()),
    }
}

#[pymethods]
impl PyOcp {
    #[new]
    #[pyo3(signature = (model = "unicycle", *, design = None, intervals = 20, smoothing = None))]
    fn new(
        model: &str,
        design: Option<&str>,
        intervals: usize,
        smoothing: Option<f64>,
    ) -> PyResult<Self> {
        let scenario = Scenario {
            model: Some(parse::<ModelName>("model", model)?),
            design: design
                .map(|d| parse::<DesignName>("design", d))
                .transpose()?,
            intervals: Some(intervals),
            smoothing,
            ..Scenario::default()
        };
        let system = scenario.resolve().map_err(value_error)?.system;
        Ok(Self { scenario, system })
    }

    /// `"unicycle"` or `"car"`.
    #[getter]
    fn model(&self) -> &'static str {
        match self.system {
            System::Unicycle(_) => "unicycle",
            System::Car(_) => "car",
        }
    }

    /// The design's description: its terminal cost, set and auxiliary law.
    #[getter]
    fn design(&self) -> String {
        self.system.describe()
    }

    /// The horizon T in seconds.
    #[getter]
    fn horizon(&self) -> f64 {
        self.system.horizon()
    }

    /// The grid step T/N.
    #[getter]
    fn interval_length(&self) -> f64 {
        self.system.interval_length()
    }

    /// N.
    #[getter]
    fn intervals(&self) -> usize {
        self.scenario.intervals.unwrap_or(20)
    }

    /// The state's dimension.
    #[getter]
    fn nx(&self) -> usize {
        dims(&self.system).0
    }

    /// The control's dimension.
    #[getter]
    fn nu(&self) -> usize {
        dims(&self.system).1
    }

    fn __repr__(&self) -> String {
        format!(
            "Ocp(model={:?}, intervals={}, design={:?})",
            self.model(),
            self.intervals(),
            self.design()
        )
    }

    /// Solves P(t0, x0, T) with the backend `solver` (a name of
    /// `solver_names()`; default Ipopt) through `transcription`
    /// (`"multiple-shooting"`, `"single-shooting"`, `"collocation"`,
    /// `"collocation-radau<d>"`): one NLP per terminal branch, the best
    /// success kept. Raises `SolveError` when no branch is solved.
    #[pyo3(signature = (x0, *, solver = None, transcription = "multiple-shooting", t0 = 0.0))]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        x0: Vec<f64>,
        solver: Option<&str>,
        transcription: &str,
        t0: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let resolved = self.with(Scenario {
            x0: Some(x0),
            solver: solver
                .map(|s| parse::<recede::scenario::SolverName>("solver", s))
                .transpose()?,
            transcription: Some(parse_transcription(transcription)?),
            ..Scenario::default()
        })?;
        if !t0.is_finite() {
            return Err(value_error(format!("t0 = {t0}: must be finite")));
        }
        let mut backend = recede::solver(&resolved.solver).map_err(value_error)?;
        let x0 = resolved.x0.clone();
        let t = resolved.settings.transcription;
        let solved = py.detach(|| match &resolved.system {
            System::Unicycle(o) => solve_ocp(o, t, t0, &x0, backend.as_mut()),
            System::Car(o) => solve_ocp(o, t, t0, &x0, backend.as_mut()),
        });
        let sol = solved.map_err(ocp_error)?;
        let (nx, nu) = dims(&resolved.system);
        let out = PyDict::new(py);
        out.set_item(
            "times",
            PyArray1::from_vec(py, sol.trajectory.times.clone()),
        )?;
        out.set_item("states", rows(py, &sol.trajectory.states, nx)?)?;
        out.set_item("controls", rows(py, &sol.trajectory.controls, nu)?)?;
        out.set_item("value", sol.solution.objective)?;
        out.set_item("status", format!("{:?}", sol.solution.status))?;
        out.set_item("success", sol.solution.status.is_success())?;
        out.set_item("iterations", sol.solution.stats.iterations)?;
        out.set_item("solve_time", sol.solution.stats.solve_time.as_secs_f64())?;
        out.set_item("max_violation", sol.solution.max_violation)?;
        out.set_item("branch", sol.branch)?;
        out.set_item("solver", resolved.solver)?;
        Ok(out)
    }
}

/// Settings of a loop, as keyword arguments: the scenario fields of
/// `recede run`.
#[allow(clippy::too_many_arguments)]
fn loop_scenario(
    solver: Option<&str>,
    transcription: Option<&str>,
    delta: Option<f64>,
    duration: Option<f64>,
    stop_radius: Option<f64>,
    budget: Option<f64>,
    rest_radius: Option<f64>,
    warm_up: Option<bool>,
    iterations_per_step: Option<usize>,
    prepared_feedback: Option<bool>,
    retry_refused_iterate: Option<bool>,
) -> PyResult<Scenario> {
    Ok(Scenario {
        solver: solver
            .map(|s| parse::<recede::scenario::SolverName>("solver", s))
            .transpose()?,
        transcription: transcription.map(parse_transcription).transpose()?,
        delta,
        duration,
        stop_radius,
        budget,
        rest_radius,
        warm_up,
        iterations_per_step,
        prepared_feedback,
        retry_refused_iterate,
        ..Scenario::default()
    })
}

type UnicycleController<'a> = Controller<'a, UnicycleDesign>;
type CarController<'a> = Controller<'a, CarDesign>;

self_cell::self_cell!(
    /// A controller with the OCP it borrows.
    struct OwnedUnicycleController {
        owner: Ocp<UnicycleDesign>,
        #[not_covariant]
        dependent: UnicycleController,
    }
);

self_cell::self_cell!(
    /// A controller with the OCP it borrows.
    struct OwnedCarController {
        owner: Ocp<CarDesign>,
        #[not_covariant]
        dependent: CarController,
    }
);

enum AnyController {
    Unicycle(OwnedUnicycleController),
    Car(OwnedCarController),
}

impl AnyController {
    fn step(&mut self, t: f64, x: &[f64]) -> Result<ControlStep, MpcError> {
        match self {
            AnyController::Unicycle(c) => c.with_dependent_mut(|_, c| c.step(t, x)),
            AnyController::Car(c) => c.with_dependent_mut(|_, c| c.step(t, x)),
        }
    }

    fn reset(&mut self) {
        match self {
            AnyController::Unicycle(c) => c.with_dependent_mut(|_, c| c.reset()),
            AnyController::Car(c) => c.with_dependent_mut(|_, c| c.reset()),
        }
    }

    fn prepare(&mut self) -> Option<f64> {
        match self {
            AnyController::Unicycle(c) => c.with_dependent_mut(|_, c| c.prepare()),
            AnyController::Car(c) => c.with_dependent_mut(|_, c| c.prepare()),
        }
    }
}

/// The MPC controller for a plant of the caller's: call `step(t, x)` at
/// each sampling instant with the measured state, apply the returned
/// control until the next one (every `delta` seconds).
#[pyclass(module = "recede", name = "Controller", frozen)]
struct PyController {
    inner: Mutex<AnyController>,
    settings: MpcSettings,
    solver: String,
    nx: usize,
}

impl PyController {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, AnyController>> {
        self.inner
            .lock()
            .map_err(|_| solve_error("an earlier step panicked; build a new Controller"))
    }
}

#[pymethods]
impl PyController {
    /// `solver`: a name of `solver_names()` (default Ipopt); `delta`: the
    /// sampling interval (default 0.1 for the unicycle, the grid step for
    /// the car); `budget`: time per step as a fraction of δ, 0 for none
    /// (default 0.5); `warm_up`: solve the first step without the budget;
    /// `iterations_per_step`: real-time iteration; `prepared_feedback`:
    /// with one iteration per step, in two phases (`prepare()` between
    /// steps); `retry_refused_iterate`: solve from a refused real-time
    /// iterate within the budget before falling back (default True).
    #[new]
    #[pyo3(signature = (ocp, *, solver = None, transcription = None, delta = None, budget = None, rest_radius = None, warm_up = None, iterations_per_step = None, prepared_feedback = None, retry_refused_iterate = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        ocp: &PyOcp,
        solver: Option<&str>,
        transcription: Option<&str>,
        delta: Option<f64>,
        budget: Option<f64>,
        rest_radius: Option<f64>,
        warm_up: Option<bool>,
        iterations_per_step: Option<usize>,
        prepared_feedback: Option<bool>,
        retry_refused_iterate: Option<bool>,
    ) -> PyResult<Self> {
        let resolved = ocp.with(loop_scenario(
            solver,
            transcription,
            delta,
            None,
            None,
            budget,
            rest_radius,
            warm_up,
            iterations_per_step,
            prepared_feedback,
            retry_refused_iterate,
        )?)?;
        let backend = recede::solver(&resolved.solver).map_err(value_error)?;
        let settings = resolved.settings.clone();
        let (nx, _) = dims(&resolved.system);
        let inner = match resolved.system {
            System::Unicycle(o) => AnyController::Unicycle(
                OwnedUnicycleController::try_new(o, |o| Controller::new(o, backend, settings))
                    .map_err(mpc_error)?,
            ),
            System::Car(o) => AnyController::Car(
                OwnedCarController::try_new(o, |o| Controller::new(o, backend, settings))
                    .map_err(mpc_error)?,
            ),
        };
        Ok(Self {
            inner: Mutex::new(inner),
            settings: resolved.settings,
            solver: resolved.solver,
            nx,
        })
    }

    /// The sampling interval δ.
    #[getter]
    fn delta(&self) -> f64 {
        self.settings.delta
    }

    /// The backend's name.
    #[getter]
    fn solver(&self) -> &str {
        &self.solver
    }

    /// The control for `[t, t + δ)` from the measured state `x`: a dict
    /// with `control` (the control to apply), `segments` (the piecewise
    /// constant controls over the step, `(duration, control)`),
    /// `predicted_state` (the model's state at `t + δ`, or None) and
    /// `record` (the step's record, as in `run.json`).
    fn step<'py>(&self, py: Python<'py>, t: f64, x: Vec<f64>) -> PyResult<Bound<'py, PyDict>> {
        if x.len() != self.nx {
            return Err(value_error(format!(
                "x = {x:?}: the state has {} components",
                self.nx
            )));
        }
        let mut guard = self.lock()?;
        let controller: &mut AnyController = &mut guard;
        let step = py.detach(|| controller.step(t, &x)).map_err(mpc_error)?;
        let out = PyDict::new(py);
        out.set_item("control", PyArray1::from_vec(py, step.control().to_vec()))?;
        let segments: Vec<(f64, Bound<'py, PyArray1<f64>>)> = step
            .segments
            .iter()
            .map(|s| (s.duration, PyArray1::from_vec(py, s.control.clone())))
            .collect();
        out.set_item("segments", segments)?;
        out.set_item(
            "predicted_state",
            step.predicted_state
                .clone()
                .map(|p| PyArray1::from_vec(py, p)),
        )?;
        out.set_item("source", step.source().name())?;
        out.set_item("record", record(py, &step.record)?)?;
        Ok(out)
    }

    /// The next step's preparation (with `prepared_feedback`), to call
    /// after applying a step's control while the plant moves: its time in
    /// milliseconds, or None when there was nothing to prepare.
    fn prepare(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        let mut guard = self.lock()?;
        let controller: &mut AnyController = &mut guard;
        Ok(py.detach(|| controller.prepare()))
    }

    /// Forgets the previous plan: the next step starts cold.
    fn reset(&self) -> PyResult<()> {
        let mut guard = self.lock()?;
        guard.reset();
        Ok(())
    }
}

/// A step's record as a Python dict: the keys and values of `run.json`'s
/// steps, converted from its serde form without a JSON text in between.
fn record<'py>(py: Python<'py>, r: &StepRecord) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, r).map_err(|e| solve_error(e.to_string()))
}

/// The closed loop from `x0` with the plant simulated by the adaptive
/// Dormand–Prince integrator: a dict of arrays (`t`, `states`, `controls`,
/// `values` with NaN where a step has none, `step_ms`, `solve_ms`,
/// `preparation_ms` (NaN where a step was not prepared), `iterations`),
/// `sources`, `fallbacks`, `final_time`, `final_state`,
/// `time_to_ball` (at `stop_radius`, else 0.05; None if never) and `json`,
/// the text `recede run` writes as `run.json`.
#[pyfunction]
#[pyo3(signature = (ocp, x0, *, solver = None, transcription = None, delta = None, duration = None, stop_radius = None, budget = None, rest_radius = None, warm_up = None, iterations_per_step = None, prepared_feedback = None, retry_refused_iterate = None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    ocp: &PyOcp,
    x0: Vec<f64>,
    solver: Option<&str>,
    transcription: Option<&str>,
    delta: Option<f64>,
    duration: Option<f64>,
    stop_radius: Option<f64>,
    budget: Option<f64>,
    rest_radius: Option<f64>,
    warm_up: Option<bool>,
    iterations_per_step: Option<usize>,
    prepared_feedback: Option<bool>,
    retry_refused_iterate: Option<bool>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut over = loop_scenario(
        solver,
        transcription,
        delta,
        duration,
        stop_radius,
        budget,
        rest_radius,
        warm_up,
        iterations_per_step,
        prepared_feedback,
        retry_refused_iterate,
    )?;
    over.x0 = Some(x0);
    let given = ocp.given(over);
    let resolved = given.resolve().map_err(value_error)?;
    let backend = recede::solver(&resolved.solver).map_err(value_error)?;
    let settings = resolved.settings.clone();
    let x0 = resolved.x0.clone();
    let ran = py.detach(|| match &resolved.system {
        System::Unicycle(o) => recede::mpc::Mpc::new(o, backend, settings)?.run(&x0),
        System::Car(o) => recede::mpc::Mpc::new(o, backend, settings)?.run(&x0),
    });
    let run = ran.map_err(mpc_error)?;
    let (nx, nu) = dims(&resolved.system);
    let file = RunFile {
        status: "complete",
        error: None,
        scenario: &given,
        design: resolved.system.describe(),
        horizon: resolved.system.horizon(),
        run: &run,
    };
    let json = serde_json::to_string_pretty(&file).map_err(solve_error)?;
    let out = PyDict::new(py);
    let column = |f: &dyn Fn(&StepRecord) -> f64| run.steps.iter().map(f).collect::<Vec<f64>>();
    out.set_item("t", PyArray1::from_vec(py, column(&|s| s.t)))?;
    let states: Vec<Vec<f64>> = run.steps.iter().map(|s| s.state.clone()).collect();
    let controls: Vec<Vec<f64>> = run.steps.iter().map(|s| s.control.clone()).collect();
    out.set_item("states", rows(py, &states, nx)?)?;
    out.set_item("controls", rows(py, &controls, nu)?)?;
    out.set_item(
        "values",
        PyArray1::from_vec(py, column(&|s| s.value.unwrap_or(f64::NAN))),
    )?;
    out.set_item("step_ms", PyArray1::from_vec(py, column(&|s| s.step_ms)))?;
    out.set_item("solve_ms", PyArray1::from_vec(py, column(&|s| s.solve_ms)))?;
    out.set_item(
        "preparation_ms",
        PyArray1::from_vec(py, column(&|s| s.preparation_ms.unwrap_or(f64::NAN))),
    )?;
    out.set_item(
        "iterations",
        PyArray1::from_vec(py, column(&|s| s.iterations as f64)),
    )?;
    let sources: Vec<&str> = run.steps.iter().map(|s| s.source.name()).collect();
    out.set_item("sources", sources)?;
    out.set_item("fallbacks", run.fallbacks())?;
    out.set_item("final_time", run.final_time)?;
    out.set_item(
        "final_state",
        PyArray1::from_vec(py, run.final_state.clone()),
    )?;
    out.set_item("final_norm", run.final_norm())?;
    out.set_item(
        "time_to_ball",
        run.time_to_ball(resolved.settings.stop_radius.unwrap_or(0.05)),
    )?;
    out.set_item("solver", resolved.solver)?;
    out.set_item("json", json)?;
    Ok(out)
}

fn report<'py>(py: Python<'py>, r: &CheckReport) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("design", &r.design)?;
    let conditions = r
        .conditions
        .iter()
        .map(|c| {
            let d = PyDict::new(py);
            d.set_item("condition", c.condition.to_string())?;
            d.set_item("holds", c.passed())?;
            d.set_item("points", c.points)?;
            d.set_item("worst_margin", c.worst_margin)?;
            d.set_item("worst_state", c.worst_state.clone())?;
            d.set_item("tolerance", c.tolerance)?;
            d.set_item("note", c.note)?;
            Ok(d)
        })
        .collect::<PyResult<Vec<_>>>()?;
    out.set_item("conditions", conditions)?;
    out.set_item("all_hold", r.all_passed())?;
    Ok(out)
}

/// Theorem 1's sufficient conditions checked on sampled points for the
/// design of `ocp`: a dict with `design`, `conditions` (each with
/// `condition`, `holds`, `worst_margin`, `worst_state`, …) and `all_hold`.
/// The checker samples implicit terminal sets: the car's curvature form
/// (a parametrised set) raises `ValueError`; its `design="paper"` has the
/// same set in the paper's branches.
#[pyfunction]
fn check<'py>(py: Python<'py>, ocp: &PyOcp) -> PyResult<Bound<'py, PyDict>> {
    let settings = CheckSettings::default();
    let checked = py.detach(|| match &ocp.system {
        System::Unicycle(o) => check_design(o.design(), &settings),
        System::Car(o) => check_design(o.design(), &settings),
    });
    report(py, &checked.map_err(value_error)?)
}

/// The backends compiled in, by the names `solver=` takes.
#[pyfunction]
fn solver_names() -> Vec<&'static str> {
    recede::solver_names()
}

#[pymodule]
fn _recede(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyOcp>()?;
    m.add_class::<PyController>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(solver_names, m)?)?;
    m.add("SolveError", m.py().get_type::<SolveError>())?;
    Ok(())
}
