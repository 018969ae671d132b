//! The backends side by side on the paper's OCPs: status, objective,
//! iterations and solve time (median of repeated cold solves) per start,
//! transcription and backend, as a Markdown table.
//!
//! `cargo run --release -p recede-benches --bin backends [-- --repeat K]`;
//! `BACKENDS=ipopt,sqp` keeps only those. A configuration is repeated up
//! to K times but stops repeating once it has taken 2 s (the
//! augmented-Lagrangian backend needs tens of seconds on collocation); the
//! `runs` column says how many solves the median is of.

use std::time::Duration;

use recede_argmin::{AugLagSettings, AugLagSolver, LineSearchMethod};
use recede_clarabel::{HessianModel, SqpSettings, SqpSolver};
use recede_ipopt::IpoptSolver;
use recede_models::design::{Design, TerminalSet};
use recede_nlp::{Solution, SolveError, Solver};
use recede_ocp::{Ocp, OcpNlp, Transcription, paper};

/// A backend by the name it has in the table.
type Named = (&'static str, Box<dyn Solver>);

fn backends() -> Result<Vec<Named>, SolveError> {
    Ok(vec![
        ("ipopt", Box::new(IpoptSolver::default())),
        ("sqp", Box::new(SqpSolver::default())),
        (
            "sqp-bfgs",
            Box::new(SqpSolver::new(
                SqpSettings::default().hessian(HessianModel::DampedBfgs),
            )?),
        ),
        ("argmin-lbfgs", Box::new(AugLagSolver::default())),
        (
            "argmin-lbfgs-hz",
            Box::new(AugLagSolver::new(
                AugLagSettings::default().line_search(LineSearchMethod::HagerZhang),
            )?),
        ),
    ])
}

/// Solves up to `repeat` times from the default guess (fewer once 2 s are
/// spent); the last solution, the median time and the number of solves.
fn measure<D: Design>(
    ocp: &Ocp<D>,
    t: Transcription,
    branch: usize,
    x0: &[f64],
    solver: &mut dyn Solver,
    repeat: usize,
) -> Result<(Solution, Duration, usize), Box<dyn std::error::Error>> {
    let mut times = Vec::with_capacity(repeat);
    let mut last = None;
    for _ in 0..repeat {
        let mut nlp = OcpNlp::new(ocp, t, branch, 0.0, x0)?;
        let sol = solver.solve(&mut nlp, None)?;
        times.push(sol.stats.solve_time);
        last = Some(sol);
        if times.iter().sum::<Duration>() > Duration::from_secs(2) {
            break;
        }
    }
    times.sort();
    let sol = last.ok_or("no solve ran")?;
    Ok((sol, times[times.len() / 2], times.len()))
}

fn table<D: Design>(
    label: &str,
    ocp: &Ocp<D>,
    starts: &[[f64; 3]],
    branches: &[usize],
    repeat: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    println!("\n### {label}\n");
    println!(
        "| start | transcription | branch | backend | status | objective | iterations | time (ms) | runs |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut solvers = backends()?;
    if let Ok(only) = std::env::var("BACKENDS") {
        solvers.retain(|(name, _)| only.split(',').any(|o| o == *name));
    }
    for x0 in starts {
        for t in Transcription::ALL {
            for &branch in branches {
                for (name, solver) in solvers.iter_mut() {
                    let (sol, time, runs) = measure(ocp, t, branch, x0, solver.as_mut(), repeat)?;
                    println!(
                        "| ({:.3}, {:.3}, {:.3}) | {} | {} | {} | {:?} | {:.8} | {} | {:.2} | {runs} |",
                        x0[0],
                        x0[1],
                        x0[2],
                        t.name(),
                        ocp.design().terminal_set().branches()[branch].name,
                        name,
                        sol.status,
                        sol.objective,
                        sol.stats.iterations,
                        time.as_secs_f64() * 1e3
                    );
                }
            }
        }
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let repeat = match args.iter().position(|a| a == "--repeat") {
        Some(i) => args.get(i + 1).ok_or("--repeat needs a number")?.parse()?,
        None => 5,
    };
    use std::f64::consts::{FRAC_PI_2, PI};
    table(
        "Unicycle, N = 20, full-state design",
        &paper::unicycle(20)?,
        &[
            [1.0, 1.0, 0.0],
            [-1.0, 0.5, FRAC_PI_2],
            [0.0, 1.0, 0.0],
            [2.0, -1.0, PI],
            [0.5, 0.0, PI],
        ],
        &[0],
        repeat,
    )?;
    table(
        "Car, N = 20 (branches S1, S2 upper, S2 lower)",
        &paper::car(20)?,
        &[[0.0, 2.0, PI], [2.0, 3.0, PI]],
        &[0, 1, 2],
        repeat,
    )?;
    Ok(())
}
