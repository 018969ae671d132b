//! Every backend on the Hock–Schittkowski set (HS071 and the problems of
//! `recede_nlp::examples::hock_schittkowski`) from the standard starts:
//! status, objective, its error against the known optimum, iterations, and
//! what the solve reaches (`Solved` with violation at most 1e-8 and the
//! optimal value to 1e-7 relative to `1 + |f*|`, or the problem's
//! documented local minimum in the same terms), as a Markdown table with
//! the counts per backend.
//!
//! `cargo run --release -p recede-benches --bin hock_schittkowski`.

use recede_argmin::AugLagSolver;
use recede_clarabel::SqpSolver;
use recede_ipopt::IpoptSolver;
use recede_nlp::examples::{Hs071, hock_schittkowski, more_hock_schittkowski};
use recede_nlp::{Nlp, Solver, Status};

/// A backend by the name it has in the table.
type Named = (&'static str, Box<dyn Solver>);
/// A problem: name, NLP, optimal value, a documented local minimum's value.
type Problem = (&'static str, Box<dyn Nlp>, f64, Option<f64>);

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut backends: Vec<Named> = vec![
        ("ipopt", Box::new(IpoptSolver::default())),
        ("sqp", Box::new(SqpSolver::default())),
        ("argmin-lbfgs", Box::new(AugLagSolver::default())),
    ];
    let mut problems: Vec<Problem> =
        vec![("hs071", Box::new(Hs071::new()), Hs071::OPTIMAL_VALUE, None)];
    for p in hock_schittkowski()
        .into_iter()
        .chain(more_hock_schittkowski())
    {
        let (name, f, local) = (p.name, p.optimal_value, p.local_minimum.map(|l| l.0));
        problems.push((name, Box::new(p), f, local));
    }
    println!("| problem | backend | status | f | f − f* | iterations | reaches |");
    println!("|---|---|---|---:|---:|---:|:---:|");
    let mut passed = vec![(0usize, 0usize); backends.len()];
    for (name, nlp, optimum, local) in &mut problems {
        for (b, (backend, solver)) in backends.iter_mut().enumerate() {
            let close = |f: f64, v: f64| (f - v).abs() <= 1e-7 * (1.0 + v.abs());
            let (status, f, iterations, reaches) = match solver.solve(nlp.as_mut(), None) {
                Ok(sol) => {
                    let ok = sol.status == Status::Solved && sol.max_violation <= 1e-8;
                    let reaches = if ok && close(sol.objective, *optimum) {
                        "f*"
                    } else if ok && local.is_some_and(|v| close(sol.objective, v)) {
                        "local minimum"
                    } else {
                        "**no**"
                    };
                    (
                        format!("{:?}", sol.status),
                        sol.objective,
                        sol.stats.iterations,
                        reaches,
                    )
                }
                Err(e) => (format!("error: {e}"), f64::NAN, 0, "**no**"),
            };
            passed[b].0 += usize::from(reaches == "f*");
            passed[b].1 += usize::from(reaches == "local minimum");
            println!(
                "| {name} | {backend} | {status} | {f:.10} | {:.1e} | {iterations} | {reaches} |",
                f - *optimum,
            );
        }
    }
    println!();
    println!("| backend | f* reached | documented local minimum | of |");
    println!("|---|---:|---:|---:|");
    for ((backend, _), (global, local)) in backends.iter().zip(&passed) {
        println!("| {backend} | {global} | {local} | {} |", problems.len());
    }
    Ok(())
}
