//! The car's two terminal-set forms through Ipopt: per start, transcription
//! and branch, the status, value and time from the default guess and from
//! the manoeuvre guesses (full left / right / straight at full speed).
//!
//! `cargo run --release -p recede-ipopt --example car_forms`

use std::f64::consts::PI;
use std::time::Instant;

use recede_ipopt::IpoptSolver;
use recede_models::design::{CarDesign, Design, TerminalSet};
use recede_nlp::{Solver, WarmStart};
use recede_ocp::{Ocp, OcpNlp, Transcription, paper};

fn run(ocp: &Ocp<CarDesign>, x0: &[f64], t: Transcription, solver: &mut IpoptSolver) {
    let set = ocp.design().terminal_set();
    for b in 0..ocp.branch_count() {
        let mut nlp = match OcpNlp::new(ocp, t, b, 0.0, x0) {
            Ok(n) => n,
            Err(e) => {
                println!("  {e}");
                return;
            }
        };
        let guesses = [
            ("default", nlp.default_guess()),
            ("left", nlp.constant_guess(&[1.0, 1.0])),
            ("right", nlp.constant_guess(&[1.0, -1.0])),
            ("straight", nlp.constant_guess(&[1.0, 0.0])),
        ];
        let mut line = format!("  {:<32}", set.branches()[b].name);
        for (name, z) in guesses {
            let Ok(z) = z else { continue };
            let start = Instant::now();
            let warm = WarmStart {
                z,
                lambda: None,
                bound_multipliers: None,
            };
            match solver.solve(&mut nlp, Some(&warm)) {
                Ok(s) => line.push_str(&format!(
                    " | {name}: {:?} {:.4} {:.0}ms it{}",
                    s.status,
                    s.objective,
                    start.elapsed().as_secs_f64() * 1e3,
                    s.stats.iterations
                )),
                Err(e) => line.push_str(&format!(" | {name}: {e}")),
            }
        }
        println!("{line}");
    }
}

fn main() {
    let mut solver = IpoptSolver::default();
    let starts = [
        [0.0, 2.0, PI],
        [0.0, 0.5, PI],
        [2.0, 3.0, PI],
        [-1.0, -1.0, 0.5],
        [1.0, 1.0, 0.0],
        [0.4, -0.2, 0.6],
    ];
    for (label, ocp) in [
        ("five branches", paper::car(20)),
        ("curvature", paper::car_curvature(20)),
    ] {
        let Ok(ocp) = ocp else { return };
        for t in [
            Transcription::MultipleShooting,
            Transcription::SingleShooting,
        ] {
            for x0 in &starts {
                println!("{label} {} from {x0:?}", t.name());
                run(&ocp, x0, t, &mut solver);
            }
        }
    }
}
