//! Prints the SQP's iterations on a named test problem:
//! `cargo run -p recede-clarabel --example trace -- hs010 [bfgs]`
//! (problem names: see `recede_testkit::named`).

use recede_clarabel::{HessianModel, SqpSettings, SqpSolver};
use recede_nlp::Solver;

use recede_testkit::named;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("hs071", String::as_str);
    let model = if args.iter().any(|a| a == "bfgs") {
        HessianModel::DampedBfgs
    } else {
        HessianModel::Exact
    };
    // FILTER=1 picks the filter line search, L1=1 the l1 merit.
    let mut settings = SqpSettings::default().hessian(model);
    if std::env::var("FILTER").is_ok() {
        settings = settings.globalisation(recede_clarabel::Globalisation::Filter);
    }
    if std::env::var("L1").is_ok() {
        settings = settings.globalisation(recede_clarabel::Globalisation::L1MeritLineSearch);
    }
    let mut solver = SqpSolver::new(settings)?;
    let sol = named::with_named_problem(name, |nlp| solver.solve(nlp, None))??;
    println!(
        "iter  objective          infeas   stat     comp     step     alpha    penalty  qp  E S mod rho   shift"
    );
    for h in solver.history() {
        println!(
            "{:4}  {:+.10e}  {:.1e}  {:.1e}  {:.1e}  {:.1e}  {:.1e}  {:.1e}  {:3} {} {} {} {:.0e} {:.0e}",
            h.iteration,
            h.objective,
            h.infeasibility,
            h.stationarity,
            h.complementarity,
            h.step_norm,
            h.step_length,
            h.penalty,
            h.qp_iterations,
            u8::from(h.elastic),
            u8::from(h.second_order_correction),
            h.modified_eigenvalues,
            h.augmentation,
            h.hessian_shift
        );
    }
    println!("{:?} f = {} at {:?}", sol.status, sol.objective, sol.z);
    Ok(())
}
