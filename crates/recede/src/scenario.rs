//! Scenarios: one closed-loop run of the paper's unicycle or car, described
//! by a TOML file or the `recede run` flags (the same fields), checked
//! field by field before anything is built — a wrong field is an error that
//! names it and its value, never a panic or a silently replaced default.
//!
//! ```
//! use recede::scenario::{Scenario, System};
//! let sc = Scenario::from_toml("model = \"car\"\nx0 = [0.0, 2.0, 3.14159]\nduration = 5.0\n").unwrap();
//! let resolved = sc.resolve().unwrap();
//! // The car samples at the grid step T/N by default.
//! let System::Car(ocp) = &resolved.system else { panic!("not the car") };
//! assert_eq!(resolved.settings.delta, ocp.interval_length());
//!
//! let err = Scenario::from_toml("model = \"car\"\nintervals = 0\n").unwrap().resolve().unwrap_err();
//! assert_eq!(err.to_string(), "scenario field intervals = 0: N must be in 1..=100000");
//! let err = Scenario::from_toml("modle = \"car\"\n").unwrap_err();
//! assert!(err.to_string().starts_with("scenario line 1 (`modle = \"car\"`): unknown field `modle`"), "{err}");
//! ```

use clap::{Args, ValueEnum};
use recede_models::design::{CarDesign, CarTerminalForm, Design, UnicycleDesign};
use recede_models::{CarLike, Unicycle};
use recede_mpc::{MpcError, MpcRun, MpcSettings};
use recede_ocp::{Ocp, OcpError, Transcription};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The system a scenario runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelName {
    /// The paper's unicycle.
    Unicycle,
    /// The paper's car-like vehicle.
    Car,
}

/// A design of the chosen system's terminal cost and set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DesignName {
    /// Unicycle: `L` and `W` in the full state (the unicycle's default).
    FullState,
    /// Unicycle: the paper's printed costs; car: the paper's five implicit
    /// branches, whose S2 heading equality degenerates at the origin.
    Paper,
    /// Unicycle: quadratic costs with the paper's auxiliary strategy.
    Quadratic,
    /// Car: S1 ∪ S2 as one branch parametrised by turning angle and arc
    /// length (the car's default).
    Curvature,
}

impl DesignName {
    /// The name as written in a scenario.
    pub fn name(self) -> &'static str {
        match self {
            DesignName::FullState => "full-state",
            DesignName::Paper => "paper",
            DesignName::Quadratic => "quadratic",
            DesignName::Curvature => "curvature",
        }
    }
}

/// A solver backend, by the name [`crate::solver`] takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverName {
    /// Ipopt (feature `ipopt`).
    Ipopt,
    /// The SQP, its QPs by the Riccati solver on multiple shooting, else
    /// Clarabel (feature `clarabel`).
    Sqp,
    /// The SQP with Clarabel's QPs.
    SqpClarabel,
    /// The SQP with the Riccati QPs (multiple shooting).
    SqpRiccati,
    /// The augmented-Lagrangian L-BFGS backend (feature `argmin`).
    ArgminLbfgs,
}

impl SolverName {
    /// The default backend: Ipopt where it is compiled in, else the SQP,
    /// else the augmented-Lagrangian L-BFGS.
    pub fn default_available() -> SolverName {
        if cfg!(feature = "ipopt") {
            SolverName::Ipopt
        } else if cfg!(feature = "clarabel") {
            SolverName::Sqp
        } else {
            SolverName::ArgminLbfgs
        }
    }

    /// The name [`crate::solver`] takes.
    pub fn name(self) -> &'static str {
        match self {
            SolverName::Ipopt => "ipopt",
            SolverName::Sqp => "sqp",
            SolverName::SqpClarabel => "sqp-clarabel",
            SolverName::SqpRiccati => "sqp-riccati",
            SolverName::ArgminLbfgs => "argmin-lbfgs",
        }
    }
}

/// A scenario: every field optional (defaults below), flags override the
/// file.
#[derive(Args, Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The system (default unicycle).
    #[arg(long, value_enum)]
    pub model: Option<ModelName>,
    /// Unicycle design: `full-state` (default), `paper` or `quadratic`; car:
    /// `curvature` (default) or `paper`.
    #[arg(long, value_enum)]
    pub design: Option<DesignName>,
    /// Smoothing parameter of the paper's unicycle costs (0 = exact).
    #[arg(long, allow_hyphen_values = true)]
    pub smoothing: Option<f64>,
    /// Initial state, comma-separated (`x,y,theta`; default 1,1,0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub x0: Option<Vec<f64>>,
    /// `single-shooting`, `multiple-shooting` (default), `collocation`,
    /// `collocation-radau<d>`.
    #[arg(long, value_parser = parse_transcription)]
    #[serde(default, with = "transcription_by_name")]
    pub transcription: Option<Transcription>,
    /// Solver backend (default ipopt; sqp in a build without Ipopt).
    #[arg(long, value_enum)]
    pub solver: Option<SolverName>,
    /// Number of intervals N (default 20).
    #[arg(long, allow_hyphen_values = true)]
    pub intervals: Option<usize>,
    /// Sampling interval δ in seconds (default 0.1 for the unicycle, the
    /// grid step T/N for the car).
    #[arg(long, allow_hyphen_values = true)]
    pub delta: Option<f64>,
    /// Duration of the run in seconds (default 8).
    #[arg(long, allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Stop once ‖x‖ (angles wrapped) is at most this.
    #[arg(long, allow_hyphen_values = true)]
    pub stop_radius: Option<f64>,
    /// Time budget per step as a fraction of δ; 0 for none (default 0.5).
    #[arg(long, allow_hyphen_values = true)]
    pub budget: Option<f64>,
    /// Within this ‖x‖ (angles wrapped) a step whose solves all fail rests
    /// once the shifted plan has run out (default 0.05; 0 for never).
    #[arg(long, allow_hyphen_values = true)]
    pub rest_radius: Option<f64>,
    /// Solve the first step without the budget (the initialisation a
    /// controller computes before it starts).
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub warm_up: Option<bool>,
    /// With `warm_up`, a limit on the first step's solves in seconds (none
    /// by default).
    #[arg(long, allow_hyphen_values = true)]
    pub warm_up_limit: Option<f64>,
    /// Real-time iteration: cap each solve after the first at this many
    /// iterations (3 with `--solver sqp`: three QPs per step).
    #[arg(long, allow_hyphen_values = true)]
    pub iterations_per_step: Option<usize>,
    /// Real-time iteration in two phases (with `iterations_per_step` 1 and
    /// a backend that splits it, the SQP): the Hessian prepared between
    /// steps at the shifted plan, each warm step one QP from the measured
    /// state.
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub prepared_feedback: Option<bool>,
    /// Real-time iteration: solve from an iterate the acceptance rule
    /// refuses, within the step's budget, before falling back (default
    /// true; `--retry-refused-iterate false` falls back at once).
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub retry_refused_iterate: Option<bool>,
}

/// A scenario that cannot be read or does not make sense.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScenarioError {
    /// The TOML is malformed or has an unknown field or a wrong type.
    #[error("scenario line {line} (`{text}`): {message}")]
    Syntax {
        /// 1-based line of the offending text.
        line: usize,
        /// That line, trimmed: it names the field and the value.
        text: String,
        /// The parser's message.
        message: String,
    },
    /// A field's value is out of range or unknown.
    #[error("scenario field {field} = {value}: {reason}")]
    Invalid {
        /// The field, as in the file (snake_case).
        field: &'static str,
        /// Its value as given.
        value: String,
        /// What it must be.
        reason: String,
    },
}

fn invalid(field: &'static str, value: impl ToString, reason: impl ToString) -> ScenarioError {
    ScenarioError::Invalid {
        field,
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

/// The system a scenario runs: its OCP.
#[derive(Debug, Clone)]
pub enum System {
    /// The paper's unicycle.
    Unicycle(Ocp<UnicycleDesign>),
    /// The paper's car.
    Car(Ocp<CarDesign>),
}

impl System {
    /// The OCP's horizon T.
    pub fn horizon(&self) -> f64 {
        match self {
            System::Unicycle(o) => o.horizon(),
            System::Car(o) => o.horizon(),
        }
    }

    /// The grid step T/N.
    pub fn interval_length(&self) -> f64 {
        match self {
            System::Unicycle(o) => o.interval_length(),
            System::Car(o) => o.interval_length(),
        }
    }

    /// [`Design::describe`] of the OCP's design.
    pub fn describe(&self) -> String {
        match self {
            System::Unicycle(o) => o.design().describe(),
            System::Car(o) => o.design().describe(),
        }
    }
}

/// What a run's `run.json` holds: the scenario as given, the design, and
/// every step so far. `status` is `running` while a loop runs, then
/// `complete`, or `aborted` with the error; in a file that is not complete,
/// `final_state` and `final_time` are where the records end.
#[derive(Debug, Serialize)]
pub struct RunFile<'a> {
    /// `running`, `complete` or `aborted`.
    pub status: &'a str,
    /// The error that aborted the run.
    pub error: Option<String>,
    /// The scenario as given (unset fields are their defaults).
    pub scenario: &'a Scenario,
    /// [`Design::describe`] of the OCP's design.
    pub design: String,
    /// The OCP's horizon T.
    pub horizon: f64,
    /// The records.
    pub run: &'a MpcRun,
}

/// A checked scenario, ready to run.
#[derive(Debug, Clone)]
pub struct ResolvedScenario {
    /// The OCP.
    pub system: System,
    /// The initial state.
    pub x0: Vec<f64>,
    /// The loop's settings (validated against the horizon).
    pub settings: MpcSettings,
    /// The backend's name (one of [`crate::solver_names`]).
    pub solver: String,
}

impl Scenario {
    /// Parses TOML text; unknown fields and wrong types are errors with the
    /// line they are on.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        toml::from_str::<Scenario>(text).map_err(|e| {
            // The line the error starts on (1-based), counted in bytes: a
            // span need not fall on a character boundary.
            let start = e.span().map_or(0, |s| s.start.min(text.len()));
            let mut line = text.as_bytes()[..start]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            // An error found at the end of the text (an unclosed array)
            // belongs to the last line with something on it.
            let lines: Vec<&str> = text.lines().collect();
            while line > 1 && lines.get(line - 1).is_none_or(|l| l.trim().is_empty()) {
                line -= 1;
            }
            let line_text = lines.get(line - 1).map_or("", |l| l.trim());
            ScenarioError::Syntax {
                line,
                text: line_text.chars().take(80).collect(),
                message: e.message().trim().replace('\n', "; "),
            }
        })
    }

    /// `self` with the fields `over` sets replaced.
    pub fn overridden_by(self, over: Scenario) -> Scenario {
        Scenario {
            model: over.model.or(self.model),
            design: over.design.or(self.design),
            smoothing: over.smoothing.or(self.smoothing),
            x0: over.x0.or(self.x0),
            transcription: over.transcription.or(self.transcription),
            warm_up: over.warm_up.or(self.warm_up),
            warm_up_limit: over.warm_up_limit.or(self.warm_up_limit),
            iterations_per_step: over.iterations_per_step.or(self.iterations_per_step),
            prepared_feedback: over.prepared_feedback.or(self.prepared_feedback),
            retry_refused_iterate: over.retry_refused_iterate.or(self.retry_refused_iterate),
            solver: over.solver.or(self.solver),
            intervals: over.intervals.or(self.intervals),
            delta: over.delta.or(self.delta),
            duration: over.duration.or(self.duration),
            stop_radius: over.stop_radius.or(self.stop_radius),
            budget: over.budget.or(self.budget),
            rest_radius: over.rest_radius.or(self.rest_radius),
        }
    }

    /// Checks every field and builds the OCP and the loop's settings.
    pub fn resolve(&self) -> Result<ResolvedScenario, ScenarioError> {
        let n = self.intervals.unwrap_or(20);
        let system = match self.model.unwrap_or(ModelName::Unicycle) {
            ModelName::Unicycle => {
                let m = Unicycle::paper();
                let design = match self.design.unwrap_or(DesignName::FullState) {
                    DesignName::FullState => UnicycleDesign::full_state(m),
                    DesignName::Paper => {
                        let eps = self.smoothing.unwrap_or(0.0);
                        UnicycleDesign::paper(m)
                            .with_smoothing(eps)
                            .map_err(|e| invalid("smoothing", eps, e))?
                    }
                    DesignName::Quadratic => UnicycleDesign::quadratic(m),
                    other => {
                        return Err(invalid(
                            "design",
                            other.name(),
                            "unknown for the unicycle (expected full-state, paper, quadratic)",
                        ));
                    }
                };
                System::Unicycle(Ocp::new(design, n).map_err(|e| ocp_error(e, n))?)
            }
            ModelName::Car => {
                let form = match self.design.unwrap_or(DesignName::Curvature) {
                    DesignName::Curvature => CarTerminalForm::Curvature,
                    DesignName::Paper => CarTerminalForm::Branches,
                    other => {
                        return Err(invalid(
                            "design",
                            other.name(),
                            "unknown for the car (expected curvature, paper)",
                        ));
                    }
                };
                let design = CarDesign::new(CarLike::unit()).with_terminal_form(form);
                System::Car(Ocp::new(design, n).map_err(|e| ocp_error(e, n))?)
            }
        };
        let paper_unicycle =
            matches!(system, System::Unicycle(_)) && self.design == Some(DesignName::Paper);
        if self.smoothing.is_some() && !paper_unicycle {
            return Err(invalid(
                "smoothing",
                self.smoothing.unwrap_or_default(),
                "applies only to the unicycle's paper design",
            ));
        }
        // Both systems have the state (x, y, θ).
        let (horizon, h, nx) = (system.horizon(), system.interval_length(), 3);
        let x0 = self.x0.clone().unwrap_or_else(|| vec![1.0, 1.0, 0.0]);
        if x0.len() != nx {
            return Err(invalid(
                "x0",
                format!("{x0:?}"),
                format!("needs {nx} entries (x, y, theta)"),
            ));
        }
        if let Some(v) = x0.iter().find(|v| !v.is_finite()) {
            return Err(invalid(
                "x0",
                format!("{x0:?}"),
                format!("{v} is not finite"),
            ));
        }
        let solver = self
            .solver
            .unwrap_or_else(SolverName::default_available)
            .name();
        if !crate::solver_names().contains(&solver) {
            return Err(invalid(
                "solver",
                solver,
                format!(
                    "not compiled into this build (available: {})",
                    crate::solver_names().join(", ")
                ),
            ));
        }
        let transcription = self
            .transcription
            .unwrap_or(Transcription::MultipleShooting);
        let default_delta = match &system {
            // δ = T/N for the car: the shifted plan is then exactly the
            // proof's candidate (with δ = 0.1 the resampled candidate lets
            // the car postpone its manoeuvre at every step).
            System::Car(_) => h,
            System::Unicycle(_) => 0.1,
        };
        let budget_fraction = match self.budget {
            Some(0.0) => None,
            Some(b) if !(b.is_finite() && b > 0.0) => {
                return Err(invalid("budget", b, "must be finite and >= 0 (0 for none)"));
            }
            Some(b) => Some(b),
            None => Some(0.5),
        };
        let settings = MpcSettings {
            delta: self.delta.unwrap_or(default_delta),
            duration: self.duration.unwrap_or(8.0),
            stop_radius: self.stop_radius,
            transcription,
            budget_fraction,
            warm_up: self.warm_up.unwrap_or(false),
            warm_up_limit: self.warm_up_limit,
            iterations_per_step: self.iterations_per_step,
            prepared_feedback: self.prepared_feedback.unwrap_or(false),
            retry_refused_iterate: self
                .retry_refused_iterate
                .unwrap_or(MpcSettings::default().retry_refused_iterate),
            rest_radius: match self.rest_radius {
                Some(0.0) => None,
                Some(r) => Some(r),
                None => MpcSettings::default().rest_radius,
            },
            ..MpcSettings::default()
        };
        settings.validate(horizon).map_err(|e| match e {
            MpcError::InvalidSetting {
                name,
                value,
                reason,
            } => invalid(field_of(name), value, reason),
            other => invalid("settings", "", other),
        })?;
        Ok(ResolvedScenario {
            system,
            x0,
            settings,
            solver: solver.to_string(),
        })
    }
}

/// `--transcription`'s parser: [`Transcription::from_name`].
fn parse_transcription(name: &str) -> Result<Transcription, OcpError> {
    Transcription::from_name(name)
}

/// A transcription in a scenario file: by its name.
mod transcription_by_name {
    use recede_ocp::Transcription;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(t: &Option<Transcription>, s: S) -> Result<S::Ok, S::Error> {
        match t {
            Some(t) => s.serialize_some(&t.name()),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Transcription>, D::Error> {
        let name = String::deserialize(d)?;
        Transcription::from_name(&name)
            .map(Some)
            .map_err(serde::de::Error::custom)
    }
}

/// The scenario field a loop setting comes from.
fn field_of(setting: &'static str) -> &'static str {
    match setting {
        "budget_fraction" => "budget",
        other => other,
    }
}

fn ocp_error(e: OcpError, n: usize) -> ScenarioError {
    match e {
        OcpError::InvalidParameter {
            name: "intervals",
            reason,
            ..
        } => invalid("intervals", n, reason),
        other => invalid("intervals", n, other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_override_the_file_field_by_field() {
        let file = Scenario::from_toml("model = \"car\"\nduration = 3.0\n").unwrap();
        let flags = Scenario {
            duration: Some(1.0),
            ..Scenario::default()
        };
        let sc = file.overridden_by(flags);
        assert_eq!(sc.model, Some(ModelName::Car));
        assert_eq!(sc.duration, Some(1.0));
    }

    #[test]
    fn defaults_resolve_to_the_unicycle() {
        let r = Scenario::default().resolve().unwrap();
        assert!(matches!(r.system, System::Unicycle(_)));
        assert_eq!(r.x0, vec![1.0, 1.0, 0.0]);
        assert_eq!(r.settings.delta, 0.1);
        assert_eq!(r.settings.budget_fraction, Some(0.5));
        assert!(r.settings.retry_refused_iterate);
    }

    #[test]
    fn a_file_can_turn_the_retry_of_refused_iterates_off() {
        let file = Scenario::from_toml(
            "iterations_per_step = 1
retry_refused_iterate = false
",
        )
        .unwrap();
        let r = file.resolve().unwrap();
        assert_eq!(r.settings.iterations_per_step, Some(1));
        assert!(!r.settings.retry_refused_iterate);
    }
}
