//! OpEn (`optimization_engine` 0.12: PANOC inside an augmented Lagrangian
//! or a quadratic penalty) in the closed loop of the bench's like-for-like
//! rows: the quadratic unicycle, single shooting, N = 20, δ = 0.1 s, 8 s
//! from (1, 1, 0) and (2, −1, π), each solve limited to 0.5 δ (and, for
//! reference, without a limit). The NLP is recede's own (`OcpNlp`: cost,
//! adjoint gradient, terminal rows and their Jacobian), so only the
//! algorithms differ from recede's `argmin-lbfgs` rows.
//!
//! OpEn's two forms of the terminal rows `gl ≤ g(u) ≤ gu` are both run:
//! `ALM` (`F1 = g ∈ C = [gl, gu]`, multipliers carried from step to step)
//! and `PM` (`F2 = g − Π_C(g) = 0`, a penalty without multipliers).
//!
//! Each step: the previous plan shifted by δ (its last control repeated)
//! warm-starts the solve from the measured state; the plan's first δ is
//! applied to the plant (RK4, 1 ms steps) whatever the solve's status,
//! unless the solve ended in an error (then the shifted plan it started
//! from). Printed per form and tolerance setting: median and p95 step
//! time, solves not converged, time to the 0.05 ball (angles wrapped) and
//! the final ‖x‖, as Markdown table rows.
//!
//! OpEn's default tolerances (ε = 1e-6 on the fixed-point residual,
//! δ = 1e-4 on the infeasibility) and recede's (1e-8, 1e-8); its other
//! settings are its defaults, with L-BFGS memory 10.
//!
//! `cargo run --release --manifest-path benches/open/Cargo.toml [-- --quick]`
//! (`--quick`: OpEn's default tolerances with the budget only).

use std::cell::RefCell;
use std::time::{Duration, Instant};

use optimization_engine::SolverError;
use optimization_engine::alm::{
    AlmCache, AlmFactory, AlmOptimizer, AlmProblem, NO_JACOBIAN_MAPPING, NO_MAPPING, NO_SET,
};
use optimization_engine::constraints::Rectangle;
use optimization_engine::core::ExitStatus;
use optimization_engine::panoc::PANOCCache;
use recede_models::Dynamics;
use recede_models::integrate::rk4_steps;
use recede_models::scalar::wrap;
use recede_nlp::{Nlp, NlpProblemData};
use recede_ocp::{OcpNlp, Transcription, paper};

const DELTA: f64 = 0.1;
const DURATION: f64 = 8.0;
const BALL: f64 = 0.05;
const MEMORY: usize = 10;

/// One closed-loop run's summary.
struct Run {
    step_ms: Vec<f64>,
    not_converged: usize,
    ball_at: Option<f64>,
    final_norm: f64,
    inner_median: usize,
}

fn norm(x: &[f64]) -> f64 {
    (x[0] * x[0] + x[1] * x[1] + wrap(x[2]).powi(2)).sqrt()
}

fn fail(what: &'static str) -> SolverError {
    SolverError::Cost(what)
}

/// OpEn's two ways to impose the terminal rows `gl ≤ g(u) ≤ gu`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Form {
    /// The augmented Lagrangian: `F1(u) = g(u) ∈ C = [gl, gu]`.
    Alm,
    /// The quadratic penalty: `F2(u) = g(u) − Π_[gl, gu](g(u)) = 0`.
    Penalty,
}

impl Form {
    fn name(self) -> &'static str {
        match self {
            Form::Alm => "ALM",
            Form::Penalty => "PM",
        }
    }
}

/// What one solve reports to the loop.
struct Outcome {
    converged: bool,
    inner: usize,
}

fn run(
    x0: [f64; 3],
    form: Form,
    epsilon: f64,
    delta_tol: f64,
    budget: bool,
) -> Result<Run, Box<dyn std::error::Error>> {
    let ocp = paper::unicycle_quadratic(20)?;
    let nlp = RefCell::new(OcpNlp::new(
        &ocp,
        Transcription::SingleShooting,
        0,
        0.0,
        &x0,
    )?);
    let data = NlpProblemData::read(&*nlp.borrow())?;
    let (n, m) = (data.dims.n, data.dims.m);
    let (gl, gu) = (data.gl.clone(), data.gu.clone());
    let (zl, zu) = (data.zl.clone(), data.zu.clone());
    let jac_buf = RefCell::new(vec![0.0; data.dims.nnz_jacobian]);
    let g_buf = RefCell::new(vec![0.0; m]);
    let (rows, cols) = (data.jac_rows.clone(), data.jac_cols.clone());

    let f = |u: &[f64], cost: &mut f64| -> Result<(), SolverError> {
        *cost = nlp
            .borrow_mut()
            .objective(u)
            .map_err(|_| fail("objective"))?;
        Ok(())
    };
    let df = |u: &[f64], grad: &mut [f64]| -> Result<(), SolverError> {
        nlp.borrow_mut()
            .gradient(u, grad)
            .map_err(|_| fail("gradient"))
    };
    let f1 = |u: &[f64], out: &mut [f64]| -> Result<(), SolverError> {
        nlp.borrow_mut()
            .constraints(u, out)
            .map_err(|_| fail("constraints"))
    };
    // `J(u)ᵀ d` over the rows `keep` admits.
    let jacobian_t = |u: &[f64], d: &[f64], out: &mut [f64], keep: &dyn Fn(usize) -> bool| {
        let mut jac = jac_buf.borrow_mut();
        nlp.borrow_mut()
            .jacobian_values(u, &mut jac)
            .map_err(|_| fail("jacobian"))?;
        out.fill(0.0);
        for ((&r, &c), &v) in rows.iter().zip(&cols).zip(jac.iter()) {
            if keep(r) {
                out[c] += v * d[r];
            }
        }
        Ok(())
    };
    let jf1t = |u: &[f64], d: &[f64], out: &mut [f64]| -> Result<(), SolverError> {
        jacobian_t(u, d, out, &|_| true)
    };
    let f2 = |u: &[f64], out: &mut [f64]| -> Result<(), SolverError> {
        f1(u, out)?;
        for ((o, &l), &h) in out.iter_mut().zip(&gl).zip(&gu) {
            *o -= o.clamp(l, h);
        }
        Ok(())
    };
    // F2's Jacobian is g's on the rows outside [gl, gu], zero inside.
    let jf2t = |u: &[f64], d: &[f64], out: &mut [f64]| -> Result<(), SolverError> {
        let mut g = g_buf.borrow_mut();
        f1(u, &mut g)?;
        jacobian_t(u, d, out, &|r| g[r] < gl[r] || g[r] > gu[r])
    };
    let set_c = Rectangle::new(Some(&gl), Some(&gu));
    let bounds = Rectangle::new(Some(&zl), Some(&zu));
    let (y_lo, y_hi) = (vec![-1e12; m], vec![1e12; m]);
    let set_y = Rectangle::new(Some(&y_lo), Some(&y_hi));
    let limit = |i: usize| (i > 0 && budget).then(|| Duration::from_secs_f64(0.5 * DELTA));

    match form {
        Form::Alm => {
            let factory = AlmFactory::new(
                f,
                df,
                Some(f1),
                Some(jf1t),
                NO_MAPPING,
                NO_JACOBIAN_MAPPING,
                Some(set_c),
                0,
            );
            let mut cache = AlmCache::new(PANOCCache::new(n, epsilon, MEMORY), m, 0);
            closed_loop(&ocp, &nlp, x0, m, |i, u, y| {
                let problem = AlmProblem::new(
                    bounds,
                    Some(set_c),
                    Some(set_y),
                    |u: &[f64], xi: &[f64], cost: &mut f64| factory.psi(u, xi, cost),
                    |u: &[f64], xi: &[f64], grad: &mut [f64]| factory.d_psi(u, xi, grad),
                    Some(f1),
                    NO_MAPPING,
                    m,
                    0,
                );
                let mut optimizer = AlmOptimizer::new(&mut cache, problem)
                    .with_epsilon_tolerance(epsilon)
                    .with_delta_tolerance(delta_tol)
                    .with_initial_lagrange_multipliers(y);
                if let Some(d) = limit(i) {
                    optimizer = optimizer.with_max_duration(d);
                }
                optimizer.solve(u).map(|s| {
                    // Multipliers that are not finite would poison every
                    // later solve: the next starts from zero instead.
                    match s.lagrange_multipliers() {
                        Some(l) if l.iter().all(|v| v.is_finite()) => y.copy_from_slice(l),
                        _ => y.fill(0.0),
                    }
                    Outcome {
                        converged: s.exit_status() == ExitStatus::Converged,
                        inner: s.num_inner_iterations(),
                    }
                })
            })
        }
        Form::Penalty => {
            let factory = AlmFactory::new(
                f,
                df,
                NO_MAPPING,
                NO_JACOBIAN_MAPPING,
                Some(f2),
                Some(jf2t),
                NO_SET,
                m,
            );
            let mut cache = AlmCache::new(PANOCCache::new(n, epsilon, MEMORY), 0, m);
            closed_loop(&ocp, &nlp, x0, m, |i, u, _| {
                let problem = AlmProblem::new(
                    bounds,
                    NO_SET,
                    NO_SET,
                    |u: &[f64], xi: &[f64], cost: &mut f64| factory.psi(u, xi, cost),
                    |u: &[f64], xi: &[f64], grad: &mut [f64]| factory.d_psi(u, xi, grad),
                    NO_MAPPING,
                    Some(f2),
                    0,
                    m,
                );
                let mut optimizer = AlmOptimizer::new(&mut cache, problem)
                    .with_epsilon_tolerance(epsilon)
                    .with_delta_tolerance(delta_tol);
                if let Some(d) = limit(i) {
                    optimizer = optimizer.with_max_duration(d);
                }
                optimizer.solve(u).map(|s| Outcome {
                    converged: s.exit_status() == ExitStatus::Converged,
                    inner: s.num_inner_iterations(),
                })
            })
        }
    }
}

/// The closed loop: step `i` solves from the shifted plan `u` (and the
/// multipliers `y`, which `solve` may update) with `solve(i, u, y)`.
fn closed_loop<D: recede_models::design::Design>(
    ocp: &recede_ocp::Ocp<D>,
    nlp: &RefCell<OcpNlp<'_, D>>,
    x0: [f64; 3],
    m: usize,
    mut solve: impl FnMut(usize, &mut [f64], &mut [f64]) -> Result<Outcome, SolverError>,
) -> Result<Run, Box<dyn std::error::Error>> {
    let model = ocp.model();
    let (nu, h) = (model.nu(), ocp.interval_length());
    let mut x = x0.to_vec();
    let mut u = nlp.borrow().current_guess().to_vec();
    let mut y = vec![0.0; m];
    let steps = (DURATION / DELTA).round() as usize;
    let (mut step_ms, mut inner) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let (mut not_converged, mut ball_at) = (0, None);
    let mut scratch = vec![0.0; 4 * model.nx() + model.nx()];
    for i in 0..steps {
        let t = i as f64 * DELTA;
        if ball_at.is_none() && norm(&x) <= BALL {
            ball_at = Some(t);
        }
        if i > 0 {
            let mut nlp = nlp.borrow_mut();
            nlp.set_initial_state(t, &x)?;
            u = nlp.shifted_guess(&u, DELTA, None)?;
        }
        let start = Instant::now();
        let shifted = u.clone();
        // The first step is the controller's initialisation (no budget),
        // as in recede's runs.
        let status = solve(i, &mut u, &mut y);
        step_ms.push(start.elapsed().as_secs_f64() * 1e3);
        match status {
            Ok(s) => {
                if !s.converged {
                    not_converged += 1;
                }
                inner.push(s.inner);
            }
            // A solve that ends in an error leaves its iterate anywhere
            // (a non-finite line-search candidate is not projected on the
            // box): the shifted plan is applied instead, as a user
            // checking the status would.
            Err(_) => {
                not_converged += 1;
                u.copy_from_slice(&shifted);
            }
        }
        // Apply the plan's first δ: interval by interval, RK4 at 1 ms.
        let mut elapsed = 0.0;
        while elapsed < DELTA - 1e-12 {
            let k = ((elapsed + 1e-12) / h).floor() as usize;
            let until = ((k + 1) as f64 * h).min(DELTA);
            let span = until - elapsed;
            let substeps = (span / 1e-3).ceil().max(1.0) as usize;
            let uk = &u[k * nu..(k + 1) * nu];
            rk4_steps(
                model,
                t + elapsed,
                span / substeps as f64,
                substeps,
                &mut x,
                uk,
                &mut scratch,
            );
            elapsed = until;
        }
    }
    inner.sort_unstable();
    Ok(Run {
        step_ms,
        not_converged,
        ball_at,
        final_norm: norm(&x),
        inner_median: inner.get(inner.len() / 2).copied().unwrap_or(0),
    })
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "| tool | tolerances (ε, δ) | budget | x0 | median ms | p95 ms | not converged | 0.05 ball at | final ‖x‖ | inner iterations (median) |"
    );
    println!("|---|---|---|---|---:|---:|---:|---:|---:|---:|");
    let quick = std::env::args().any(|a| a == "--quick");
    let settings: &[(f64, f64, bool)] = if quick {
        &[(1e-6, 1e-4, true)]
    } else {
        &[(1e-6, 1e-4, true), (1e-8, 1e-8, true), (1e-6, 1e-4, false)]
    };
    for form in [Form::Alm, Form::Penalty] {
        for &(epsilon, delta_tol, budget) in settings {
            for x0 in [[1.0, 1.0, 0.0], [2.0, -1.0, std::f64::consts::PI]] {
                let mut r = run(x0, form, epsilon, delta_tol, budget)?;
                let (med, p95) = (
                    percentile(&mut r.step_ms, 0.5),
                    percentile(&mut r.step_ms, 0.95),
                );
                println!(
                    "| OpEn 0.12 {} + PANOC | ({epsilon:.0e}, {delta_tol:.0e}) | {} | ({}, {}, {:.2}) | {med:.2} | {p95:.2} | {} / {} | {} | {:.1e} | {} |",
                    form.name(),
                    if budget { "0.5 δ" } else { "none" },
                    x0[0],
                    x0[1],
                    x0[2],
                    r.not_converged,
                    r.step_ms.len(),
                    r.ball_at
                        .map_or("never".to_string(), |t| format!("{t:.1} s")),
                    r.final_norm,
                    r.inner_median,
                );
            }
        }
    }
    Ok(())
}
