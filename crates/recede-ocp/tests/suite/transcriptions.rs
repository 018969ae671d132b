//! The transcriptions agree with each other and with the model, guesses and
//! shifts do what the closed loop needs, and bad input is a typed error.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::PI;

use recede_models::design::{Design, QuadraticDesign, TerminalSet};
use recede_models::{BoxBounds, DoubleIntegrator, ModelError};
use recede_nlp::{EvalError, Nlp, NlpProblemData};
use recede_ocp::{Obstacle, Ocp, OcpError, OcpNlp, Transcription, paper};

fn objective_and_violation(nlp: &mut OcpNlp<'_, impl Design>, z: &[f64]) -> (f64, f64) {
    let d = NlpProblemData::read(nlp).unwrap();
    let mut g = vec![0.0; d.dims.m];
    nlp.constraints(z, &mut g).unwrap();
    // Violation of the dynamics rows only (terminal rows need not hold).
    let dyn_rows = (0..d.dims.m).filter(|&r| nlp.constraint_label(r).starts_with("co"));
    let v = dyn_rows.map(|r| g[r].abs()).fold(0.0, f64::max);
    (nlp.objective(z).unwrap(), v)
}

#[test]
fn shooting_transcriptions_agree_exactly_and_collocation_to_its_order() {
    let ocp = paper::car(40).unwrap();
    let x0 = [-1.0, 2.0, 0.5];
    let controls: Vec<f64> = (0..40)
        .flat_map(|k| [0.8, (k as f64 * 0.2).sin()])
        .collect();
    let mut ss = OcpNlp::new(&ocp, Transcription::SingleShooting, 0, 0.0, &x0).unwrap();
    let mut ms = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    let mut col = OcpNlp::new(&ocp, Transcription::COLLOCATION, 0, 0.0, &x0).unwrap();
    let (zs, zm, zc) = (
        ss.encode_controls(&controls).unwrap(),
        ms.encode_controls(&controls).unwrap(),
        col.encode_controls(&controls).unwrap(),
    );
    let (fs, _) = objective_and_violation(&mut ss, &zs);
    let (fm, vm) = objective_and_violation(&mut ms, &zm);
    let (fc, vc) = objective_and_violation(&mut col, &zc);
    // Same RK4 rollout: identical objective, continuity satisfied exactly.
    assert!((fs - fm).abs() <= 1e-12 * fs.abs(), "{fs} vs {fm}");
    assert!(vm < 1e-12, "{vm}");
    // Radau (order 5) against RK4 (order 4) on h = π/20: close, not equal.
    assert!((fc - fm).abs() < 1e-4 * fm.abs(), "{fc} vs {fm}");
    assert!(vc > 0.0 && vc < 1e-4, "{vc}");
    // The decoded trajectories coincide.
    let (ts, tm) = (ss.trajectory(&zs).unwrap(), ms.trajectory(&zm).unwrap());
    assert_eq!(ts, tm);
    assert_eq!(ts.states.len(), 41);
    assert!((ts.times[40] - 2.0 * PI).abs() < 1e-12);
    for t in [&ss, &ms, &col] {
        assert_eq!(
            t.first_control(if t.transcription() == Transcription::SingleShooting {
                &zs
            } else if t.transcription() == Transcription::MultipleShooting {
                &zm
            } else {
                &zc
            }),
            &controls[..2]
        );
    }
}

#[test]
fn rk4_substeps_converge_to_the_collocation_solution() {
    let x0 = [-1.0, 2.0, 0.5];
    let controls: Vec<f64> = (0..10)
        .flat_map(|k| [1.0, 0.3 * (k as f64).cos()])
        .collect();
    let end = |ocp: &Ocp<_>, t| {
        let nlp = OcpNlp::new(ocp, t, 0, 0.0, &x0).unwrap();
        let z = nlp.encode_controls(&controls).unwrap();
        nlp.trajectory(&z).unwrap().states[10].clone()
    };
    let fine = end(
        &paper::car(10).unwrap().with_substeps(64).unwrap(),
        Transcription::MultipleShooting,
    );
    let coarse = end(&paper::car(10).unwrap(), Transcription::MultipleShooting);
    let err = |a: &[f64]| {
        a.iter()
            .zip(&fine)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    };
    assert!(
        err(&coarse) > 1e-8 && err(&coarse) < 1e-2,
        "{}",
        err(&coarse)
    );
    // Controls are constant per interval, so the exact arc is reached by
    // refining RK4; the coarse error shrinks about 16× per halving.
    let half = end(
        &paper::car(10).unwrap().with_substeps(2).unwrap(),
        Transcription::MultipleShooting,
    );
    assert!(err(&half) < err(&coarse) / 8.0);
}

#[test]
fn shifted_guess_reuses_the_previous_plan() {
    let ocp = paper::unicycle(10).unwrap();
    let x0 = [1.0, 1.0, 0.0];
    let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).unwrap();
    let controls: Vec<f64> = (0..10).flat_map(|k| [0.5, -0.5 + 0.1 * k as f64]).collect();
    let z = nlp.encode_controls(&controls).unwrap();
    let plan = nlp.trajectory(&z).unwrap();
    let h = ocp.interval_length();
    // The plant followed the plan for one interval: measure x_1.
    nlp.set_initial_state(h, &plan.states[1]).unwrap();
    let mut tail = |_t: f64, _x: &[f64], u: &mut [f64]| u.copy_from_slice(&[1.0, 1.0]);
    let shifted = nlp.shifted_guess(&z, h, Some(&mut tail)).unwrap();
    let next = nlp.trajectory(&shifted).unwrap();
    for j in 0..9 {
        assert_eq!(next.controls[j], plan.controls[j + 1]);
        for c in 0..3 {
            assert!((next.states[j][c] - plan.states[j + 1][c]).abs() < 1e-12);
        }
    }
    assert_eq!(next.controls[9], vec![1.0, 1.0]);
    // Without a tail feedback the last control is repeated.
    let repeated = nlp
        .trajectory(&nlp.shifted_guess(&z, h, None).unwrap())
        .unwrap();
    assert_eq!(repeated.controls[9], plan.controls[9]);
    // A feedback guess clamps to U.
    let mut wild = |_t: f64, _x: &[f64], u: &mut [f64]| u.copy_from_slice(&[5.0, -5.0]);
    let g = nlp.trajectory(&nlp.guess_from_feedback(&mut wild)).unwrap();
    assert!(g.controls.iter().all(|u| u == &vec![1.0, -1.0]));
}

#[test]
fn re_targeting_keeps_the_structure() {
    let ocp = paper::car(8).unwrap();
    let mut nlp = OcpNlp::new(&ocp, Transcription::COLLOCATION, 3, 0.0, &[1.0, 3.0, PI]).unwrap();
    let dims = nlp.dims();
    nlp.set_initial_state(0.5, &[2.0, 2.5, 3.0]).unwrap();
    assert_eq!(nlp.dims(), dims);
    assert_eq!((nlp.t0(), nlp.x0()), (0.5, &[2.0, 2.5, 3.0][..]));
    assert_eq!(nlp.branch(), 3);
    assert!(
        nlp.constraint_label(dims.m - 1)
            .starts_with("terminal S3 upper ineq")
    );
    assert_eq!(nlp.constraint_label(0), "collocation[0][0].x");
}

/// Regression (found by the `nlp_eval` fuzzer, session 5): a callback given
/// a point or buffer of the wrong length indexed out of bounds and panicked;
/// it is an `EvalError::Length` naming the argument, in every transcription.
#[test]
fn callbacks_reject_buffers_of_the_wrong_length() {
    let ocp = paper::car(4).unwrap();
    for t in [
        Transcription::SingleShooting,
        Transcription::MultipleShooting,
        Transcription::COLLOCATION,
    ] {
        let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &[0.0, 2.0, PI]).unwrap();
        let d = NlpProblemData::read(&nlp).unwrap();
        let (n, m) = (d.dims.n, d.dims.m);
        let z = d.z0.clone();
        let length = |e: Result<(), EvalError>, what: &str| {
            assert!(
                matches!(e, Err(EvalError::Length { what: w, .. }) if w == what),
                "{t:?} {what}: {e:?}"
            );
        };
        length(nlp.objective(&z[..n - 1]).map(|_| ()), "z");
        length(nlp.gradient(&z, &mut vec![0.0; n + 1]), "gradient");
        length(
            nlp.constraints(&z, &mut vec![0.0; m.saturating_sub(1)]),
            "constraints",
        );
        length(
            nlp.jacobian_values(&z[..1], &mut vec![0.0; d.dims.nnz_jacobian]),
            "z",
        );
        length(nlp.jacobian_values(&z, &mut []), "jacobian");
        length(
            nlp.hessian_values(&z, 1.0, &[], &mut vec![0.0; d.dims.nnz_hessian]),
            "lambda",
        );
        length(
            nlp.hessian_values(&z, 1.0, &vec![0.0; m], &mut []),
            "hessian",
        );
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let ocp = paper::unicycle(10).unwrap();
    let t = Transcription::MultipleShooting;
    assert!(matches!(
        OcpNlp::new(&ocp, t, 0, 0.0, &[1.0, 1.0]),
        Err(OcpError::DimensionMismatch {
            what: "initial state",
            expected: 3,
            got: 2
        })
    ));
    assert!(matches!(
        OcpNlp::new(&ocp, t, 0, 0.0, &[1.0, f64::NAN, 0.0]),
        Err(OcpError::NonFinite {
            what: "initial state",
            index: 1,
            ..
        })
    ));
    assert!(matches!(
        OcpNlp::new(&ocp, t, 0, f64::INFINITY, &[1.0, 1.0, 0.0]),
        Err(OcpError::NonFinite { .. })
    ));
    assert!(matches!(
        OcpNlp::new(&ocp, t, 1, 0.0, &[1.0, 1.0, 0.0]),
        Err(OcpError::UnknownBranch {
            branch: 1,
            count: 1
        })
    ));
    for degree in [0, 10] {
        let e = OcpNlp::new(
            &ocp,
            Transcription::Collocation { degree },
            0,
            0.0,
            &[0.0; 3],
        )
        .err()
        .unwrap();
        assert!(
            matches!(
                e,
                OcpError::InvalidParameter {
                    name: "collocation degree",
                    ..
                }
            ),
            "{e}"
        );
    }
    assert!(matches!(
        paper::unicycle(0),
        Err(OcpError::InvalidParameter {
            name: "intervals",
            ..
        })
    ));
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = paper::car(10).unwrap().with_horizon(bad).unwrap_err();
        assert!(
            matches!(
                e,
                OcpError::InvalidParameter {
                    name: "horizon",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("horizon"));
        assert!(
            paper::car(10)
                .unwrap()
                .with_obstacle(Obstacle {
                    cx: 0.0,
                    cy: 0.0,
                    radius: bad
                })
                .is_err()
        );
    }
    assert!(paper::car(10).unwrap().with_substeps(0).is_err());
    assert!(
        paper::car(10)
            .unwrap()
            .with_terminal_tolerance(-1e-3)
            .is_err()
    );
    assert!(
        paper::car(10)
            .unwrap()
            .with_obstacle(Obstacle {
                cx: f64::NAN,
                cy: 0.0,
                radius: 1.0
            })
            .is_err()
    );
    // Inverted input bounds cannot even be built.
    assert!(matches!(
        BoxBounds::new(vec![1.0], vec![-1.0]),
        Err(ModelError::EmptyBounds { index: 0, .. })
    ));
    let di = DoubleIntegrator::new(1.0).unwrap();
    assert!(QuadraticDesign::new(di.clone(), vec![1.0], vec![1.0], vec![1.0, 1.0], 1.0).is_err());
    assert!(QuadraticDesign::new(di, vec![1.0, -1.0], vec![1.0], vec![1.0, 1.0], 1.0).is_err());
    assert!(matches!(
        Transcription::from_name("direct"),
        Err(OcpError::UnknownName { .. })
    ));

    let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &[1.0, 1.0, 0.0]).unwrap();
    assert!(nlp.set_initial_state(0.0, &[0.0; 4]).is_err());
    assert!(nlp.set_initial_guess(&[0.0; 3]).is_err());
    assert!(nlp.encode_controls(&[0.0; 3]).is_err());
    let z = nlp.current_guess().to_vec();
    assert!(nlp.shifted_guess(&z, -0.1, None).is_err());
    assert!(nlp.shifted_guess(&z[1..], 0.1, None).is_err());
    assert!(nlp.trajectory(&z[1..]).is_err());
}

#[test]
fn multiple_shooting_describes_itself_as_stages() {
    let with_obstacle = paper::unicycle(8)
        .unwrap()
        .with_obstacle(Obstacle {
            cx: 0.5,
            cy: 0.5,
            radius: 0.1,
        })
        .unwrap();
    let ocps = [paper::car(10).unwrap(), paper::car_curvature(10).unwrap()];
    for ocp in &ocps {
        for branch in 0..ocp.branch_count() {
            let nlp = OcpNlp::new(
                ocp,
                Transcription::MultipleShooting,
                branch,
                0.0,
                &[0.0, 2.0, PI],
            )
            .unwrap();
            let s = nlp.stages().expect("multiple shooting has stages");
            assert_eq!(s.horizon(), 10);
            s.validate(&NlpProblemData::read(&nlp).unwrap()).unwrap();
            // The terminal stage holds x_N and the branch's parameters.
            let info = ocp.design().terminal_set().branches()[branch];
            assert_eq!(s.stages[10].controls.len(), info.n_param);
            assert_eq!(s.stages[10].constraints.len(), info.n_eq + info.n_ineq);
        }
        for t in [Transcription::SingleShooting, Transcription::COLLOCATION] {
            assert!(
                OcpNlp::new(ocp, t, 0, 0.0, &[0.0, 2.0, PI])
                    .unwrap()
                    .stages()
                    .is_none()
            );
        }
    }
    let nlp = OcpNlp::new(
        &with_obstacle,
        Transcription::MultipleShooting,
        0,
        0.0,
        &[1.0, 1.0, 0.0],
    )
    .unwrap();
    let s = nlp.stages().unwrap();
    let data = NlpProblemData::read(&nlp).unwrap();
    s.validate(&data).unwrap();
    // One obstacle row at every node 1..=N.
    assert!((1..=8).all(|k| !s.stages[k].constraints.is_empty()));
    // A description that moves a dynamics row into a stage's own rows fails.
    let mut broken = s.clone();
    let r = broken.stages[3].dynamics.pop().unwrap();
    broken.stages[3].constraints.push(r);
    assert!(broken.validate(&data).is_err());
}
