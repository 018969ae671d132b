//! An SQP backend that counts the controller's calls of it and records
//! its solves, for tests of what the controller asks of a backend.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::sync::{Arc, Mutex};

use recede_clarabel::SqpSolver;
use recede_nlp::{CommonSettings, Nlp, Solution, SolveError, SolveLimits, Solver, WarmStart};

/// Counts of solves, preparations and feedbacks.
pub type Calls = Arc<Mutex<[usize; 3]>>;
/// Each successful solve's start and result, in order.
pub type Solves = Arc<Mutex<Vec<(Vec<f64>, Vec<f64>)>>>;

/// The default SQP, counted and recorded.
pub struct Instrumented {
    inner: SqpSolver,
    calls: Calls,
    solves: Solves,
}

impl Instrumented {
    /// The backend, and handles on its counts and its record.
    pub fn new() -> (Self, Calls, Solves) {
        let (calls, solves) = (Calls::default(), Solves::default());
        let solver = Self {
            inner: SqpSolver::default(),
            calls: Arc::clone(&calls),
            solves: Arc::clone(&solves),
        };
        (solver, calls, solves)
    }
}

impl Solver for Instrumented {
    fn name(&self) -> &'static str {
        "instrumented-sqp"
    }
    fn settings(&self) -> &CommonSettings {
        self.inner.settings()
    }
    fn settings_mut(&mut self) -> &mut CommonSettings {
        self.inner.settings_mut()
    }
    fn solve_within(
        &mut self,
        nlp: &mut dyn Nlp,
        warm_start: Option<&WarmStart>,
        limits: SolveLimits,
    ) -> Result<Solution, SolveError> {
        self.calls.lock().unwrap()[0] += 1;
        let sol = self.inner.solve_within(nlp, warm_start, limits)?;
        let start = warm_start.map(|w| w.z.clone()).unwrap_or_default();
        self.solves.lock().unwrap().push((start, sol.z.clone()));
        Ok(sol)
    }
    fn splits_real_time_iteration(&self) -> bool {
        true
    }
    fn prepare(&mut self, nlp: &mut dyn Nlp, warm_start: &WarmStart) -> Result<(), SolveError> {
        self.calls.lock().unwrap()[1] += 1;
        self.inner.prepare(nlp, warm_start)
    }
    fn feedback(&mut self, nlp: &mut dyn Nlp) -> Result<Solution, SolveError> {
        self.calls.lock().unwrap()[2] += 1;
        self.inner.feedback(nlp)
    }
}
