//! Bad input across the public API and the `recede` program:
//! every case must be rejected — an error, never a panic or a result — with
//! a message that names the offending field and value. The cases are
//! collected and checked together, so one run lists every defect; with
//! `RECEDE_RELIABILITY_REPORT` set, each case appends a JSON line (area,
//! input, message) to that file for the docs' reliability page.

#![allow(clippy::unwrap_used)] // tests fail by panicking
#![cfg(all(feature = "ipopt", feature = "clarabel", feature = "argmin"))]

use std::fmt::Display;
use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::process::Command;

use recede::argmin::{AugLagSettings, AugLagSolver};
use recede::clarabel::{SqpSettings, SqpSolver};
use recede::ipopt::{IpoptSettings, IpoptSolver, OptionValue};
use recede::models::design::{CarDesign, Design, QuadraticDesign, UnicycleDesign};
use recede::models::{BoxBounds, CarLike, Dynamics, KinematicBicycle, Unicycle};
use recede::mpc::{Mpc, MpcSettings};
use recede::nlp::examples::Hs071;
use recede::nlp::{EvalError, Nlp, NlpDims, Solver, WarmStart};
use recede::ocp::{Ocp, OcpNlp, Transcription, paper, solve_ocp};
use recede::scenario::Scenario;

/// What one case did.
struct Outcome {
    area: &'static str,
    input: String,
    message: Result<String, String>,
    expected: Vec<String>,
}

#[derive(Default)]
struct Catalogue {
    outcomes: Vec<Outcome>,
}

impl Catalogue {
    /// `f` must return an error whose message contains every `expected`.
    fn reject<T, E: Display>(
        &mut self,
        area: &'static str,
        input: impl Into<String>,
        expected: &[&str],
        f: impl FnOnce() -> Result<T, E>,
    ) {
        let message = match catch_unwind(AssertUnwindSafe(f)) {
            Ok(Ok(_)) => Err("accepted".to_string()),
            Ok(Err(e)) => Ok(e.to_string()),
            Err(p) => Err(format!(
                "panicked: {}",
                recede::nlp::guard::panic_message(&*p)
            )),
        };
        self.outcomes.push(Outcome {
            area,
            input: input.into(),
            message,
            expected: expected.iter().map(|s| s.to_string()).collect(),
        });
    }

    /// The `recede` program with `args` must fail with one line on stderr
    /// that contains every `expected`.
    fn reject_cli(&mut self, args: &[&str], expected: &[&str]) {
        let out = Command::new(env!("CARGO_BIN_EXE_recede"))
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
        let message = if out.status.success() {
            Err("accepted".to_string())
        } else if out.status.code() != Some(1) && out.status.code() != Some(2) {
            Err(format!("exit status {:?}: {stderr}", out.status))
        } else if stderr.lines().count() != 1 && !stderr.starts_with("error:") {
            Err(format!("not one line: {stderr}"))
        } else if stderr.contains("panicked") {
            Err(format!("panicked: {stderr}"))
        } else {
            // clap's usage errors add a usage block after a blank line.
            Ok(stderr.lines().next().unwrap_or_default().to_string())
        };
        self.outcomes.push(Outcome {
            area: "cli",
            input: format!("recede {}", args.join(" ")),
            message,
            expected: expected.iter().map(|s| s.to_string()).collect(),
        });
    }

    /// Fails listing every case that was accepted, panicked or gave a
    /// message without its field and value; writes the report.
    fn finish(self) {
        let mut defects = Vec::new();
        let report = std::env::var("RECEDE_RELIABILITY_REPORT").ok();
        let mut file = report.map(|p| {
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .unwrap()
        });
        for o in &self.outcomes {
            let ok = match &o.message {
                Ok(m) => o.expected.iter().all(|e| m.contains(e.as_str())),
                Err(_) => false,
            };
            if !ok {
                defects.push(format!(
                    "[{}] {}: {:?} (expected {:?})",
                    o.area, o.input, o.message, o.expected
                ));
            }
            if let Some(f) = file.as_mut() {
                let line = serde_json::json!({
                    "suite": "bad-inputs",
                    "area": o.area,
                    "input": o.input,
                    "message": match &o.message { Ok(m) | Err(m) => m },
                    "rejected_clearly": ok,
                });
                writeln!(f, "{line}").unwrap();
            }
        }
        println!("{} bad inputs tried", self.outcomes.len());
        assert!(defects.is_empty(), "{}", defects.join("\n"));
    }
}

/// Two variables, one constraint `z0 + z1`, one bound pair replaced.
struct Misbounded {
    variable: bool,
    lower: f64,
    upper: f64,
}

impl Nlp for Misbounded {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: 2,
            m: 1,
            nnz_jacobian: 2,
            nnz_hessian: 0,
        }
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(-1.0);
        u.fill(1.0);
        if self.variable {
            (l[1], u[1]) = (self.lower, self.upper);
        }
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        (l[0], u[0]) = if self.variable {
            (-1.0, 1.0)
        } else {
            (self.lower, self.upper)
        };
    }
    fn initial_point(&self, z: &mut [f64]) {
        z.fill(0.0);
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        r.copy_from_slice(&[0, 0]);
        c.copy_from_slice(&[0, 1]);
    }
    fn hessian_structure(&self, _r: &mut [usize], _c: &mut [usize]) {}
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        Ok(z[0] + z[1])
    }
    fn gradient(&mut self, _z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        g.fill(1.0);
        Ok(())
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        g[0] = z[0] + z[1];
        Ok(())
    }
    fn jacobian_values(&mut self, _z: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        v.fill(1.0);
        Ok(())
    }
    fn hessian_values(
        &mut self,
        _z: &[f64],
        _s: f64,
        _l: &[f64],
        _v: &mut [f64],
    ) -> Result<(), EvalError> {
        Ok(())
    }
}

fn primal(z: Vec<f64>) -> WarmStart {
    WarmStart {
        z,
        lambda: None,
        bound_multipliers: None,
    }
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("recede-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn models_and_designs_reject_bad_input_by_name() {
    let mut c = Catalogue::default();
    let u = Unicycle::paper();
    let mut dx = [0.0; 3];
    c.reject(
        "models",
        "unicycle state [NaN, 0, 0]",
        &["state", "NaN"],
        || u.evaluate(0.0, &[f64::NAN, 0.0, 0.0], &[0.0, 0.0], &mut dx),
    );
    c.reject(
        "models",
        "unicycle input [inf, 0]",
        &["input", "inf"],
        || u.evaluate(0.0, &[0.0; 3], &[f64::INFINITY, 0.0], &mut dx),
    );
    c.reject(
        "models",
        "unicycle state of length 2",
        &["state", "3", "2"],
        || u.evaluate(0.0, &[0.0; 2], &[0.0, 0.0], &mut dx),
    );
    c.reject("models", "unicycle time NaN", &["NaN"], || {
        u.evaluate(f64::NAN, &[0.0; 3], &[0.0, 0.0], &mut dx)
    });
    c.reject("models", "unicycle umax = -1", &["umax", "-1"], || {
        Unicycle::new(-1.0)
    });
    c.reject("models", "unicycle umax = NaN", &["umax", "NaN"], || {
        Unicycle::new(f64::NAN)
    });
    c.reject("models", "car vmax = 0", &["vmax", "0"], || {
        CarLike::new(0.0, 1.0)
    });
    c.reject("models", "car cmax = inf", &["cmax", "inf"], || {
        CarLike::new(1.0, f64::INFINITY)
    });
    c.reject(
        "models",
        "bicycle wheelbase = -2",
        &["wheelbase", "-2"],
        || KinematicBicycle::new(-2.0, 1.0, 0.5, 0.5),
    );
    c.reject(
        "models",
        "bicycle max_steer = 2 (> π/2)",
        &["max_steer", "2"],
        || KinematicBicycle::new(2.0, 1.0, 0.5, 2.0),
    );
    c.reject("models", "bounds [1] > [0] (inverted)", &["1", "0"], || {
        BoxBounds::new(vec![1.0], vec![0.0])
    });
    c.reject("models", "bounds with NaN", &["NaN"], || {
        BoxBounds::new(vec![f64::NAN], vec![0.0])
    });
    c.reject("models", "bounds of lengths 2 and 1", &["2", "1"], || {
        BoxBounds::new(vec![0.0, 0.0], vec![1.0])
    });
    c.reject(
        "designs",
        "quadratic design q of length 2 for 3 states",
        &["q", "3", "2"],
        || {
            QuadraticDesign::new(
                Unicycle::paper(),
                vec![1.0; 2],
                vec![1.0; 2],
                vec![1.0; 3],
                1.0,
            )
        },
    );
    c.reject(
        "designs",
        "quadratic design weight r = -1",
        &["r", "-1"],
        || {
            QuadraticDesign::new(
                Unicycle::paper(),
                vec![1.0; 3],
                vec![-1.0, 1.0],
                vec![1.0; 3],
                1.0,
            )
        },
    );
    c.reject(
        "designs",
        "quadratic design horizon = 0",
        &["horizon", "0"],
        || {
            QuadraticDesign::new(
                Unicycle::paper(),
                vec![1.0; 3],
                vec![1.0; 2],
                vec![1.0; 3],
                0.0,
            )
        },
    );
    c.reject("designs", "unicycle smoothing = -0.1", &["-0.1"], || {
        UnicycleDesign::paper(Unicycle::paper()).with_smoothing(-0.1)
    });
    let car = CarDesign::new(CarLike::unit());
    c.reject(
        "designs",
        "car auxiliary plan from [NaN, 0, 0]",
        &["NaN"],
        || car.auxiliary_plan(&[f64::NAN, 0.0, 0.0]),
    );
    c.reject(
        "designs",
        "car auxiliary plan from a state of length 2",
        &["3", "2"],
        || car.auxiliary_plan(&[0.0, 0.0]),
    );
    c.finish();
}

#[test]
fn ocps_and_transcriptions_reject_bad_input_by_name() {
    let mut c = Catalogue::default();
    let d = || UnicycleDesign::full_state(Unicycle::paper());
    c.reject("ocp", "N = 0", &["intervals", "0"], || Ocp::new(d(), 0));
    c.reject("ocp", "N = 10^9", &["intervals", "1000000000"], || {
        Ocp::new(d(), 1_000_000_000)
    });
    for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        c.reject(
            "ocp",
            format!("T = {t}"),
            &["horizon", &t.to_string()],
            || Ocp::new(d(), 10).and_then(|o| o.with_horizon(t)),
        );
    }
    c.reject("ocp", "substeps = 0", &["substeps", "0"], || {
        Ocp::new(d(), 10).and_then(|o| o.with_substeps(0))
    });
    for (name, expected) in [
        ("direct", &["transcription", "`direct`"][..]),
        ("", &["transcription", "``"]),
        ("collocation-radau0", &["collocation degree", "0"]),
        ("collocation-radau12", &["collocation degree", "12"]),
    ] {
        c.reject("ocp", format!("transcription `{name}`"), expected, || {
            Transcription::from_name(name)
        });
    }
    let ocp = paper::unicycle(10).unwrap();
    let ms = Transcription::MultipleShooting;
    c.reject(
        "ocp",
        "NLP from x0 = [0, inf, 0]",
        &["initial state", "inf"],
        || OcpNlp::new(&ocp, ms, 0, 0.0, &[0.0, f64::INFINITY, 0.0]),
    );
    c.reject(
        "ocp",
        "NLP from x0 of length 4",
        &["initial state", "3", "4"],
        || OcpNlp::new(&ocp, ms, 0, 0.0, &[0.0; 4]),
    );
    c.reject("ocp", "NLP at t0 = NaN", &["initial time", "NaN"], || {
        OcpNlp::new(&ocp, ms, 0, f64::NAN, &[0.0; 3])
    });
    c.reject(
        "ocp",
        "NLP on terminal branch 7 of 1",
        &["branch 7", "1"],
        || OcpNlp::new(&ocp, ms, 7, 0.0, &[1.0; 3]),
    );
    c.reject("ocp", "collocation of degree 0", &["degree", "0"], || {
        OcpNlp::new(
            &ocp,
            Transcription::Collocation { degree: 0 },
            0,
            0.0,
            &[1.0; 3],
        )
    });
    c.reject(
        "ocp",
        "solve from x0 = [NaN, 0, 0]",
        &["initial state", "NaN"],
        || {
            solve_ocp(
                &ocp,
                ms,
                0.0,
                &[f64::NAN, 0.0, 0.0],
                &mut IpoptSolver::default(),
            )
        },
    );
    let mut nlp = OcpNlp::new(&ocp, ms, 0, 0.0, &[1.0, 1.0, 0.0]).unwrap();
    c.reject(
        "ocp",
        "initial guess of length 3",
        &["initial guess", "3"],
        || nlp.set_initial_guess(&[0.0; 3]),
    );
    c.reject(
        "ocp",
        "re-targeted to x0 = [1, 1, -inf]",
        &["initial state", "inf"],
        || nlp.set_initial_state(0.0, &[1.0, 1.0, f64::NEG_INFINITY]),
    );
    c.finish();
}

#[test]
fn backends_reject_bad_settings_and_warm_starts_by_name() {
    let mut c = Catalogue::default();
    let backends: Vec<Box<dyn Fn() -> Box<dyn Solver>>> = vec![
        Box::new(|| Box::new(IpoptSolver::default())),
        Box::new(|| Box::new(SqpSolver::default())),
        Box::new(|| Box::new(AugLagSolver::default())),
    ];
    for make in &backends {
        let name = make().name();
        for (what, lower, upper, expected) in [
            ("variable", 1.0, -1.0, &["variable bounds[1]", "[1, -1]"]),
            ("variable", f64::NAN, 1.0, &["variable bounds[1]", "NaN"]),
            ("constraint", 2.0, 1.0, &["constraint bounds[0]", "[2, 1]"]),
        ] {
            c.reject(
                "backends",
                format!("{name}: {what} bounds [{lower}, {upper}]"),
                expected,
                || {
                    let mut nlp = Misbounded {
                        variable: what == "variable",
                        lower,
                        upper,
                    };
                    make().solve(&mut nlp, None)
                },
            );
        }
        for (field, value) in [
            ("tolerance", 0.0),
            ("tolerance", f64::NAN),
            ("constraint_tolerance", -1.0),
        ] {
            c.reject(
                "backends",
                format!("{name}: {field} = {value}"),
                &[field, &value.to_string()],
                || {
                    let mut s = make();
                    match field {
                        "tolerance" => s.settings_mut().tolerance = value,
                        _ => s.settings_mut().constraint_tolerance = value,
                    }
                    s.solve(&mut Hs071::new(), None)
                },
            );
        }
        c.reject(
            "backends",
            format!("{name}: max_iterations = 0"),
            &["max_iterations", "0"],
            || {
                let mut s = make();
                s.settings_mut().max_iterations = 0;
                s.solve(&mut Hs071::new(), None)
            },
        );
        c.reject(
            "backends",
            format!("{name}: warm start of length 2"),
            &["warm start z", "4", "2"],
            || make().solve(&mut Hs071::new(), Some(&primal(vec![1.0, 2.0]))),
        );
        c.reject(
            "backends",
            format!("{name}: warm start with NaN"),
            &["warm start z", "NaN"],
            || {
                make().solve(
                    &mut Hs071::new(),
                    Some(&primal(vec![1.0, f64::NAN, 1.0, 1.0])),
                )
            },
        );
    }
    c.reject(
        "backends",
        "ipopt option `no_such_option`",
        &["no_such_option"],
        || {
            let mut s = IpoptSolver::new(
                IpoptSettings::default().option("no_such_option", OptionValue::Int(1)),
            )?;
            s.solve(&mut Hs071::new(), None)
        },
    );
    c.reject(
        "backends",
        "ipopt option mu_init = -1",
        &["mu_init", "-1"],
        || {
            let mut s = IpoptSolver::new(
                IpoptSettings::default().option("mu_init", OptionValue::Num(-1.0)),
            )?;
            s.solve(&mut Hs071::new(), None)
        },
    );
    c.reject(
        "backends",
        "sqp qp_tolerance = 0",
        &["qp_tolerance", "0"],
        || SqpSolver::new(SqpSettings::default().qp_tolerance(0.0)),
    );
    c.reject("backends", "argmin memory = 0", &["memory", "0"], || {
        AugLagSolver::new(AugLagSettings::default().memory(0))
    });
    c.reject(
        "backends",
        "argmin penalty_growth = 0.5",
        &["penalty_growth", "0.5"],
        || AugLagSolver::new(AugLagSettings::default().penalty_growth(0.5)),
    );
    c.reject("facade", "solver `snopt`", &["snopt", "ipopt"], || {
        recede::solver("snopt")
    });
    c.finish();
}

#[test]
fn the_closed_loop_rejects_bad_settings_and_states_by_name() {
    let mut c = Catalogue::default();
    let ocp = paper::unicycle(10).unwrap();
    let horizon = ocp.horizon();
    let mpc = |s: MpcSettings| Mpc::new(&ocp, Box::new(IpoptSolver::default()), s);
    let base = || MpcSettings {
        budget_fraction: None,
        duration: 0.2,
        ..MpcSettings::default()
    };
    for delta in [0.0, -0.1, f64::NAN, horizon + 1.0] {
        c.reject(
            "mpc",
            format!("δ = {delta}"),
            &["delta", &delta.to_string()],
            || mpc(MpcSettings { delta, ..base() }),
        );
    }
    c.reject("mpc", "duration = -1", &["duration", "-1"], || {
        mpc(MpcSettings {
            duration: -1.0,
            ..base()
        })
    });
    c.reject("mpc", "duration = inf", &["duration", "inf"], || {
        mpc(MpcSettings {
            duration: f64::INFINITY,
            ..base()
        })
    });
    c.reject("mpc", "stop_radius = NaN", &["stop_radius", "NaN"], || {
        mpc(MpcSettings {
            stop_radius: Some(f64::NAN),
            ..base()
        })
    });
    c.reject(
        "mpc",
        "budget_fraction = 0",
        &["budget_fraction", "0"],
        || {
            mpc(MpcSettings {
                budget_fraction: Some(0.0),
                ..base()
            })
        },
    );
    c.reject(
        "mpc",
        "warm_up_limit = NaN",
        &["warm_up_limit", "NaN"],
        || {
            mpc(MpcSettings {
                warm_up: true,
                warm_up_limit: Some(f64::NAN),
                ..base()
            })
        },
    );
    c.reject(
        "mpc",
        "iterations_per_step = 0",
        &["iterations_per_step", "0"],
        || {
            mpc(MpcSettings {
                iterations_per_step: Some(0),
                ..base()
            })
        },
    );
    c.reject(
        "mpc",
        "prepared_feedback without one iteration per step",
        &["prepared_feedback", "iterations_per_step = 1"],
        || {
            mpc(MpcSettings {
                prepared_feedback: true,
                ..base()
            })
        },
    );
    c.reject(
        "mpc",
        "feasibility_tolerance = -1e-6",
        &["feasibility_tolerance", "-0.000001"],
        || {
            mpc(MpcSettings {
                feasibility_tolerance: -1e-6,
                ..base()
            })
        },
    );
    c.reject("mpc", "collocation of degree 10", &["degree", "10"], || {
        mpc(MpcSettings {
            transcription: Transcription::Collocation { degree: 10 },
            ..base()
        })
    });
    c.reject(
        "mpc",
        "run from x0 = [1, NaN, 0]",
        &["initial state", "NaN"],
        || mpc(base()).and_then(|mut m| m.run(&[1.0, f64::NAN, 0.0])),
    );
    c.reject(
        "mpc",
        "run from x0 of length 2",
        &["initial state", "3", "2"],
        || mpc(base()).and_then(|mut m| m.run(&[1.0, 1.0])),
    );
    let bicycle = KinematicBicycle::new(2.5, 2.0, 1.0, 0.6).unwrap();
    let quad = QuadraticDesign::new(
        bicycle.clone(),
        vec![1.0; 3],
        vec![0.1; 2],
        vec![1.0; 3],
        2.0,
    )
    .unwrap();
    let qocp = Ocp::new(quad, 10).unwrap();
    c.reject(
        "mpc",
        "plant model with the controller's dimensions but NaN state",
        &["initial state", "NaN"],
        || {
            Mpc::new(&qocp, Box::new(SqpSolver::default()), base())?
                .with_plant_model(bicycle.clone())?
                .run(&[f64::NAN, 0.0, 0.0])
        },
    );
    c.finish();
}

#[test]
fn scenarios_reject_bad_fields_by_name() {
    let mut c = Catalogue::default();
    let cases: &[(&str, &[&str])] = &[
        ("model = \"car\"\nx0 = [0.0, 2.0\n", &["line 2"]),
        ("modle = \"car\"\n", &["line 1", "modle"]),
        ("intervals = \"ten\"\n", &["line 1", "ten"]),
        ("intervals = -3\n", &["line 1", "-3"]),
        (
            "duration = [1.0]\n",
            &["line 1", "duration = [1.0]", "sequence"],
        ),
        ("model = \"bus\"\n", &["model", "bus"]),
        (
            "model = \"car\"\ndesign = \"full-state\"\n",
            &["design", "full-state"],
        ),
        ("design = \"curvature\"\n", &["design", "curvature"]),
        ("x0 = [1.0, 2.0]\n", &["x0", "[1.0, 2.0]"]),
        ("x0 = [1.0, nan, 0.0]\n", &["x0", "NaN"]),
        ("x0 = [1.0, inf, 0.0]\n", &["x0", "inf"]),
        ("transcription = \"direct\"\n", &["transcription", "direct"]),
        ("solver = \"snopt\"\n", &["solver", "snopt"]),
        ("intervals = 0\n", &["intervals", "0"]),
        ("intervals = 1000000000\n", &["intervals", "1000000000"]),
        ("delta = 0.0\n", &["delta", "0"]),
        ("delta = -0.1\n", &["delta", "-0.1"]),
        ("delta = 100.0\n", &["delta", "100"]),
        ("delta = nan\n", &["delta", "NaN"]),
        ("duration = -1.0\n", &["duration", "-1"]),
        ("budget = -0.5\n", &["budget", "-0.5"]),
        ("budget = inf\n", &["budget", "inf"]),
        ("stop_radius = -1.0\n", &["stop_radius", "-1"]),
        ("iterations_per_step = 0\n", &["iterations_per_step", "0"]),
        (
            "prepared_feedback = true\niterations_per_step = 3\n",
            &["prepared_feedback", "iterations_per_step = 1"],
        ),
        (
            "warm_up = true\nwarm_up_limit = -2.0\n",
            &["warm_up_limit", "-2"],
        ),
        ("smoothing = 0.1\n", &["smoothing", "0.1"]),
        (
            "design = \"paper\"\nsmoothing = -0.1\n",
            &["smoothing", "-0.1"],
        ),
        ("warm_up = 3\n", &["line 1", "warm_up = 3"]),
    ];
    for (text, expected) in cases {
        c.reject("scenario", text.replace('\n', "; "), expected, || {
            Scenario::from_toml(text)?.resolve()
        });
    }
    c.finish();
}

#[test]
fn the_program_rejects_bad_flags_files_and_paths_in_one_line() {
    let mut c = Catalogue::default();
    let dir = temp("cli");
    let bad_toml = dir.join("bad.toml");
    std::fs::write(&bad_toml, "model = \"car\"\nx0 = [0.0, 2.0\n").unwrap();
    let typo = dir.join("typo.toml");
    std::fs::write(&typo, "modle = \"car\"\n").unwrap();
    let semantic = dir.join("semantic.toml");
    std::fs::write(&semantic, "model = \"car\"\ndelta = 9.0\n").unwrap();
    let a_file = dir.join("a-file");
    std::fs::write(&a_file, "").unwrap();
    let read_only = dir.join("read-only");
    std::fs::create_dir_all(&read_only).unwrap();
    let mut perms = std::fs::metadata(&read_only).unwrap().permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(&read_only, perms).unwrap();
    let out = dir.join("o");
    let out = out.to_str().unwrap();
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let (bad_toml, typo, semantic) = (s(&bad_toml), s(&typo), s(&semantic));
    let into_file = format!("{}/sub", s(&a_file));
    let into_read_only = format!("{}/sub", s(&read_only));
    let quick = ["--duration", "0.1", "--budget", "0"];
    let run = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = vec!["run".into()];
        v.extend(extra.iter().map(|s| s.to_string()));
        if !extra.contains(&"--out") {
            v.extend(["--out".to_string(), out.to_string()]);
        }
        v
    };
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (run(&["--model", "bus"]), vec!["model", "bus"]),
        (run(&["--design", "fancy"]), vec!["design", "fancy"]),
        (
            run(&["--model", "car", "--design", "quadratic"]),
            vec!["design", "quadratic"],
        ),
        (run(&["--solver", "snopt"]), vec!["solver", "snopt"]),
        (
            run(&["--transcription", "direct"]),
            vec!["transcription", "direct"],
        ),
        (run(&["--x0", "1,nan,0"]), vec!["x0", "NaN"]),
        (run(&["--x0", "1,1"]), vec!["x0", "[1.0, 1.0]"]),
        (run(&["--x0", "1,a,0"]), vec!["x0", "a"]),
        (run(&["--delta", "5"]), vec!["delta", "5"]),
        (run(&["--delta", "-1"]), vec!["delta", "-1"]),
        (run(&["--delta", "0"]), vec!["delta", "0"]),
        (run(&["--intervals", "0"]), vec!["intervals", "0"]),
        (run(&["--intervals", "-4"]), vec!["intervals", "-4"]),
        (
            run(&["--intervals", "99999999999"]),
            vec!["intervals", "99999999999"],
        ),
        (run(&["--duration", "inf"]), vec!["duration", "inf"]),
        (run(&["--budget", "-1"]), vec!["budget", "-1"]),
        (
            run(&["--iterations-per-step", "0"]),
            vec!["iterations_per_step", "0"],
        ),
        (
            run(&["--prepared-feedback"]),
            vec!["prepared_feedback", "iterations_per_step = 1"],
        ),
        (run(&["--stop-radius", "nan"]), vec!["stop_radius", "NaN"]),
        (run(&["--warm-up", "maybe"]), vec!["warm-up", "maybe"]),
        (run(&["--scenario", &bad_toml]), vec![&bad_toml, "line 2"]),
        (run(&["--scenario", &typo]), vec![&typo, "modle"]),
        (run(&["--scenario", &semantic]), vec!["delta", "9"]),
        (
            run(&["--scenario", "/nonexistent/s.toml"]),
            vec!["cannot read scenario", "/nonexistent/s.toml"],
        ),
        (run(&["--frobnicate"]), vec!["--frobnicate"]),
        (
            run(&[
                quick[0],
                quick[1],
                quick[2],
                quick[3],
                "--out",
                "/proc/recede-forbidden",
            ]),
            vec!["output directory", "/proc/recede-forbidden"],
        ),
        (
            run(&[quick[0], quick[1], quick[2], quick[3], "--out", &into_file]),
            vec!["output directory", &into_file],
        ),
        (vec!["frobnicate".into()], vec!["frobnicate"]),
        (
            vec!["feedback-map".into(), "--n".into(), "0".into()],
            vec!["n = 0"],
        ),
        (
            vec![
                "feedback-map".into(),
                "--x-min".into(),
                "2".into(),
                "--x-max".into(),
                "1".into(),
            ],
            vec!["empty grid", "[2, 1]"],
        ),
        (
            vec!["feedback-map".into(), "--model".into(), "bus".into()],
            vec!["model", "bus"],
        ),
        (
            vec!["feedback-map".into(), "--theta".into(), "nan".into()],
            vec!["theta = NaN"],
        ),
        (
            vec!["feedback-map".into(), "--design".into(), "x".into()],
            vec!["design", "x"],
        ),
        (
            vec![
                "feedback-map".into(),
                "--turning-point".into(),
                "inf".into(),
            ],
            vec!["turning_point = inf"],
        ),
        (
            vec![
                "turning-point".into(),
                "--lo".into(),
                "2".into(),
                "--hi".into(),
                "1".into(),
            ],
            vec!["bracket [2, 1]"],
        ),
        (
            vec!["paper".into(), "--solver".into(), "snopt".into()],
            vec!["snopt"],
        ),
        (
            vec!["feedback-map".into(), "--intervals".into(), "0".into()],
            vec!["intervals", "0"],
        ),
    ];
    // Root ignores permissions: the read-only case only means something
    // for other users.
    let root = std::fs::write(read_only.join("probe"), "").is_ok();
    let mut cases = cases;
    if !root {
        cases.push((
            run(&[
                quick[0],
                quick[1],
                quick[2],
                quick[3],
                "--out",
                &into_read_only,
            ]),
            vec!["output directory", &into_read_only],
        ));
    }
    for (args, expected) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        c.reject_cli(&args, expected);
    }
    let mut perms = std::fs::metadata(&read_only).unwrap().permissions();
    #[allow(clippy::permissions_set_readonly_false)] // our own temporary directory
    perms.set_readonly(false);
    std::fs::set_permissions(&read_only, perms).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    c.finish();
}

/// Without the system Ipopt the build stops with one line naming the
/// package to install (the -sys crate's build script, with pkg-config made
/// blind to the system's `.pc` files; its own target directory, so the
/// workspace's build is untouched).
#[test]
fn a_missing_system_ipopt_stops_the_build_with_the_package_to_install() {
    let mut c = Catalogue::default();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let target = std::env::temp_dir().join(format!("recede-missing-ipopt-{}", std::process::id()));
    c.reject(
        "build",
        "cargo build -p recede-ipopt-sys without Ipopt's pkg-config file",
        &["coinor-libipopt-dev", "pkg-config ipopt"],
        || {
            let out = Command::new(&cargo)
                .current_dir(&root)
                .args(["build", "--quiet", "-p", "recede-ipopt-sys", "--target-dir"])
                .arg(&target)
                .env("PKG_CONFIG_LIBDIR", "/nonexistent")
                .env("PKG_CONFIG_PATH", "")
                .output()
                .map_err(|e| e.to_string())?;
            let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
            if out.status.success() {
                Ok(())
            } else {
                Err(stderr
                    .lines()
                    .find(|l| l.contains("error"))
                    .unwrap_or(&stderr)
                    .to_string())
            }
        },
    );
    let _ = std::fs::remove_dir_all(&target);
    c.finish();
}
