//! Solving an OCP whose terminal set is a union: one NLP per branch, the
//! best feasible one kept.

use std::time::Instant;

use recede_models::design::{Design, TerminalSet};
use recede_nlp::{Solution, Solver};

use crate::error::{BranchOutcome, OcpError};
use crate::nlp::{OcpNlp, Trajectory};
use crate::ocp::Ocp;
use crate::transcription::Transcription;

/// The best feasible branch's solution, and what happened on every branch.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpSolution {
    /// The branch kept.
    pub branch: usize,
    /// Its NLP solution.
    pub solution: Solution,
    /// Its decoded trajectory.
    pub trajectory: Trajectory,
    /// One entry per branch, in index order.
    pub outcomes: Vec<BranchOutcome>,
}

/// Solves `P(t0, x0, T)` of `ocp`: one NLP per terminal branch (from each
/// NLP's default guess), keeping the lowest objective among the solutions
/// whose status is a success and whose violation is within
/// `max(constraint_tolerance, terminal_tolerance)`.
pub fn solve_ocp<D: Design>(
    ocp: &Ocp<D>,
    transcription: Transcription,
    t0: f64,
    x0: &[f64],
    solver: &mut dyn Solver,
) -> Result<OcpSolution, OcpError> {
    let tol = solver
        .settings()
        .constraint_tolerance
        .max(ocp.terminal_tolerance());
    let mut outcomes = Vec::with_capacity(ocp.branch_count());
    let mut best: Option<(usize, Solution, Trajectory)> = None;
    for branch in 0..ocp.branch_count() {
        let mut nlp = OcpNlp::new(ocp, transcription, branch, t0, x0)?;
        let start = Instant::now();
        let sol = solver.solve(&mut nlp, None)?;
        outcomes.push(BranchOutcome {
            branch,
            name: ocp.design().terminal_set().branches()[branch].name,
            status: Some(sol.status),
            objective: sol.objective,
            max_violation: sol.max_violation,
            solve_time: start.elapsed(),
        });
        let feasible = sol.status.is_success() && sol.max_violation <= tol;
        if feasible
            && best
                .as_ref()
                .is_none_or(|(_, b, _)| sol.objective < b.objective)
        {
            let trajectory = nlp.trajectory(&sol.z)?;
            best = Some((branch, sol, trajectory));
        }
    }
    match best {
        Some((branch, solution, trajectory)) => Ok(OcpSolution {
            branch,
            solution,
            trajectory,
            outcomes,
        }),
        None => Err(OcpError::NoFeasibleBranch { outcomes }),
    }
}
