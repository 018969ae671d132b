//! The paper's examples: Theorem 1 checked numerically for each design, and
//! the unicycle and car OCPs solved through every transcription by every
//! backend compiled in. Run by `cargo xtask paper`.

use std::f64::consts::{FRAC_PI_2, PI};
use std::time::Instant;

use recede::models::check::{CheckSettings, check_design};
use recede::models::design::{CarDesign, Design, UnicycleDesign};
use recede::models::{CarLike, Unicycle};
use recede::ocp::{Ocp, Transcription, paper, solve_ocp};

fn solve_table<D: Design>(
    name: &str,
    ocp: &Ocp<D>,
    starts: &[[f64; 3]],
) -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "### {name}, N = {}, T = {:.4}\n",
        ocp.intervals(),
        ocp.horizon()
    );
    println!("| solver | transcription | x0 | status | branch | value | iterations | time (ms) |");
    println!("|---|---|---|---|---|---:|---:|---:|");
    for solver_name in recede::solver_names() {
        let mut solver = recede::solver(solver_name)?;
        for t in Transcription::ALL {
            for x0 in starts {
                let start = Instant::now();
                let row = match solve_ocp(ocp, t, 0.0, x0, solver.as_mut()) {
                    Ok(s) => format!(
                        "{:?} | {} | {:.6} | {}",
                        s.solution.status,
                        ocp.design().terminal_set_branch_name(s.branch),
                        s.solution.objective,
                        s.solution.stats.iterations
                    ),
                    Err(e) => format!("no feasible branch | – | – | – ({e})")
                        .chars()
                        .take(120)
                        .collect(),
                };
                println!(
                    "| {solver_name} | {} | ({:.2}, {:.2}, {:.2}) | {row} | {:.1} |",
                    t.name(),
                    x0[0],
                    x0[1],
                    x0[2],
                    start.elapsed().as_secs_f64() * 1e3
                );
            }
        }
    }
    println!();
    Ok(())
}

/// Branch names for the table.
trait BranchName {
    fn terminal_set_branch_name(&self, b: usize) -> &'static str;
}

impl<D: Design> BranchName for D {
    fn terminal_set_branch_name(&self, b: usize) -> &'static str {
        use recede::models::design::TerminalSet;
        self.terminal_set().branches()[b].name
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let settings = CheckSettings::default();
    println!(
        "## Theorem 1 checks ({} samples per condition, seed {})\n",
        settings.samples, settings.seed
    );
    let uni = Unicycle::paper();
    for report in [
        check_design(&UnicycleDesign::paper(uni.clone()), &settings)?,
        check_design(&UnicycleDesign::full_state(uni.clone()), &settings)?,
        check_design(&UnicycleDesign::quadratic(uni), &settings)?,
        check_design(&CarDesign::new(CarLike::unit()), &settings)?,
    ] {
        println!("{report}");
    }
    println!("## Open-loop OCPs (one solve per terminal branch, best feasible kept)\n");
    let unicycle_starts = [
        [1.0, 1.0, 0.0],
        [-1.0, 0.5, FRAC_PI_2],
        [0.0, 1.0, 0.0],
        [2.0, -1.0, PI],
        [0.5, 0.0, PI],
    ];
    solve_table(
        "unicycle (full-state design)",
        &paper::unicycle(20)?,
        &unicycle_starts,
    )?;
    let car_starts = [
        [0.0, 2.0, PI],
        [0.0, 0.5, PI],
        [2.0, 3.0, PI],
        [-1.0, -1.0, 0.5],
    ];
    solve_table("car", &paper::car(20)?, &car_starts)?;
    Ok(())
}
