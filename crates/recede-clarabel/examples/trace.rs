//! Prints the SQP's iterations on a named test problem:
//! `cargo run -p recede-clarabel --example trace -- hs010 [bfgs]`.

use recede_clarabel::{HessianModel, SqpSettings, SqpSolver};
use recede_nlp::examples::{Hs071, hock_schittkowski};
use recede_nlp::{Nlp, Solver};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("hs071", String::as_str);
    let model = if args.iter().any(|a| a == "bfgs") {
        HessianModel::DampedBfgs
    } else {
        HessianModel::Exact
    };
    let ocp = recede_ocp::paper::unicycle(20)?;
    // X0="0,1,0" picks the initial state of the unicycle problems.
    let x0: Vec<f64> = std::env::var("X0")
        .unwrap_or_else(|_| "1,1,0".to_string())
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let car = recede_ocp::paper::car(20)?;
    // BRANCH=k picks the terminal-set branch.
    let branch: usize = std::env::var("BRANCH").map_or(Ok(0), |b| b.parse())?;
    let transcription = match name.rsplit('-').next() {
        Some("ss") => Some(recede_ocp::Transcription::SingleShooting),
        Some("ms") => Some(recede_ocp::Transcription::MultipleShooting),
        Some("col") => Some(recede_ocp::Transcription::COLLOCATION),
        _ => None,
    };
    let mut nlp: Box<dyn Nlp + '_> = if let Some(t) = transcription {
        if name.starts_with("car") {
            Box::new(recede_ocp::OcpNlp::new(&car, t, branch, 0.0, &x0)?)
        } else {
            Box::new(recede_ocp::OcpNlp::new(&ocp, t, branch, 0.0, &x0)?)
        }
    } else if name == "hs071" {
        Box::new(Hs071::new())
    } else {
        let p = hock_schittkowski()
            .into_iter()
            .find(|p| p.name == name)
            .ok_or("unknown problem")?;
        Box::new(p)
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
    let sol = solver.solve(nlp.as_mut(), None)?;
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
