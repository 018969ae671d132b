//! `solve_ocp` keeps the best feasible branch and reports every branch.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::time::Duration;

use recede_nlp::{
    CommonSettings, Nlp, NlpProblemData, Solution, SolveError, SolveLimits, Solver, SolverStats,
    Status, WarmStart,
};
use recede_ocp::{OcpError, Transcription, paper, solve_ocp};

/// A stand-in backend that returns the NLP's initial point with a scripted
/// status per call (branch) — enough to test the branch selection.
struct Scripted {
    settings: CommonSettings,
    statuses: Vec<Status>,
    calls: usize,
}

impl Solver for Scripted {
    fn name(&self) -> &'static str {
        "scripted"
    }
    fn settings(&self) -> &CommonSettings {
        &self.settings
    }
    fn settings_mut(&mut self) -> &mut CommonSettings {
        &mut self.settings
    }
    fn solve_within(
        &mut self,
        nlp: &mut dyn Nlp,
        _warm: Option<&WarmStart>,
        _limits: SolveLimits,
    ) -> Result<Solution, SolveError> {
        let d = NlpProblemData::read(nlp)?;
        let z = d.z0.clone();
        let mut g = vec![0.0; d.dims.m];
        nlp.constraints(&z, &mut g)
            .map_err(recede_nlp::NlpError::from)?;
        let status = self.statuses[self.calls % self.statuses.len()];
        self.calls += 1;
        Ok(Solution {
            status,
            objective: nlp.objective(&z).map_err(recede_nlp::NlpError::from)?,
            max_violation: 0.0,
            lambda: vec![0.0; d.dims.m],
            z_lower_multipliers: vec![0.0; d.dims.n],
            z_upper_multipliers: vec![0.0; d.dims.n],
            z,
            stats: SolverStats {
                iterations: 1,
                solve_time: Duration::ZERO,
                ..Default::default()
            },
        })
    }
}

#[test]
fn best_feasible_branch_is_kept() {
    let ocp = paper::car(10).unwrap();
    let x0 = [0.5, 2.5, 3.0];
    // Branch 0 and 3 "succeed"; the rest fail.
    let statuses = vec![
        Status::Solved,
        Status::Infeasible,
        Status::MaxIterations,
        Status::AlmostSolved,
        Status::NumericalError,
    ];
    let mut s = Scripted {
        settings: CommonSettings::default(),
        statuses,
        calls: 0,
    };
    let sol = solve_ocp(&ocp, Transcription::MultipleShooting, 0.0, &x0, &mut s).unwrap();
    assert_eq!(sol.outcomes.len(), 5);
    assert_eq!(s.calls, 5);
    let ok: Vec<_> = sol
        .outcomes
        .iter()
        .filter(|o| o.status.unwrap().is_success())
        .collect();
    let best = ok
        .iter()
        .min_by(|a, b| a.objective.total_cmp(&b.objective))
        .unwrap();
    assert_eq!(sol.branch, best.branch);
    assert!(sol.branch == 0 || sol.branch == 3);
    assert_eq!(sol.trajectory.states[0], x0.to_vec());
}

#[test]
fn no_feasible_branch_is_an_error_listing_every_branch() {
    let ocp = paper::car(10).unwrap();
    let mut s = Scripted {
        settings: CommonSettings::default(),
        statuses: vec![Status::Infeasible],
        calls: 0,
    };
    let e = solve_ocp(
        &ocp,
        Transcription::COLLOCATION,
        0.0,
        &[0.0, 0.5, 3.1],
        &mut s,
    )
    .unwrap_err();
    match &e {
        OcpError::NoFeasibleBranch { outcomes } => assert_eq!(outcomes.len(), 5),
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("S2 lower: Infeasible"), "{e}");
}
