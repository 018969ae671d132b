//! Every way an Ipopt solve can end — solved, infeasible, a NaN from a
//! callback, a panicking callback, an unknown option, a time limit, a
//! cancellation, a malformed problem — each checked to leave no Ipopt
//! problem alive. `tests/no_leaks.rs` runs it; `cargo xtask reliability`
//! runs it under valgrind's leak checker.
//! `cargo run --release -p recede-ipopt --example every_path`

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use recede_ipopt::{IpoptSettings, IpoptSolver, OptionValue, live_problems};
use recede_nlp::{EvalError, Nlp, NlpDims, Solver, WarmStart};

/// One variable, two constraint rows; its callbacks fail on demand (also
/// the test problem of `tests/suite/basics.rs`).
#[derive(Default)]
pub struct Flaky {
    /// Objective evaluations so far.
    pub calls: usize,
    /// The objective returns a NaN error after this many calls.
    pub nan_after: Option<usize>,
    /// The objective panics after this many calls.
    pub panic_after: Option<usize>,
    /// The objective raises this cancel flag after this many calls.
    pub cancel_after: Option<(usize, Arc<AtomicBool>)>,
    /// `z ∈ [2, 3]` and `z ∈ [−1, 1]`.
    pub infeasible: bool,
    /// The variable's bounds are `[1, −1]`.
    pub inverted: bool,
    /// Each objective evaluation sleeps 5 ms.
    pub slow: bool,
}

impl Nlp for Flaky {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: 1,
            m: 2,
            nnz_jacobian: 2,
            nnz_hessian: 1,
        }
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        (l[0], u[0]) = if self.inverted {
            (1.0, -1.0)
        } else {
            (-5.0, 5.0)
        };
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        // Infeasible: z in [2, 3] and in [-1, 1].
        let (l0, u0) = if self.infeasible {
            (2.0, 3.0)
        } else {
            (-1.0, 1.0)
        };
        l.copy_from_slice(&[l0, -1.0]);
        u.copy_from_slice(&[u0, 1.0]);
    }
    fn initial_point(&self, z: &mut [f64]) {
        z[0] = 0.5;
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        r.copy_from_slice(&[0, 1]);
        c.copy_from_slice(&[0, 0]);
    }
    fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        (r[0], c[0]) = (0, 0);
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        self.calls += 1;
        if self.nan_after.is_some_and(|k| self.calls > k) {
            return Err(EvalError::NonFinite {
                what: "objective",
                index: 0,
                value: f64::NAN,
            });
        }
        assert!(
            self.panic_after.is_none_or(|k| self.calls <= k),
            "the model blew up at call {}",
            self.calls
        );
        if let Some((k, flag)) = &self.cancel_after {
            if self.calls > *k {
                flag.store(true, Ordering::Relaxed);
            }
        }
        if self.slow {
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok((z[0] - 0.2).powi(2) + (3.0 * z[0]).sin())
    }
    fn gradient(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        g[0] = 2.0 * (z[0] - 0.2) + 3.0 * (3.0 * z[0]).cos();
        Ok(())
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        g.copy_from_slice(&[z[0], z[0]]);
        Ok(())
    }
    fn jacobian_values(&mut self, _z: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        v.copy_from_slice(&[1.0, 1.0]);
        Ok(())
    }
    fn hessian_values(
        &mut self,
        z: &[f64],
        s: f64,
        _l: &[f64],
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        v[0] = s * (2.0 - 9.0 * (3.0 * z[0]).sin());
        Ok(())
    }
}

/// Solves `nlp` once with `solver`, which is dropped (with the Ipopt
/// problem it keeps) before the result is returned.
fn once(
    solver: Result<IpoptSolver, recede_nlp::SolveError>,
    nlp: &mut Flaky,
    warm: Option<&WarmStart>,
) -> String {
    match solver.and_then(|mut s| s.solve(nlp, warm)) {
        Ok(s) => format!("{:?}", s.status),
        Err(e) => format!("error: {e}"),
    }
}

/// Runs every path; returns `(path, how it ended, live problems after)`.
#[allow(dead_code)] // tests/suite/basics.rs uses only Flaky
pub fn run_every_path() -> Vec<(&'static str, String, usize)> {
    let mut out = Vec::new();
    let mut record = |path: &'static str, ended: String| out.push((path, ended, live_problems()));
    let quiet = || Ok(IpoptSolver::default());
    record("solved", once(quiet(), &mut Flaky::default(), None));
    let warm = WarmStart {
        z: vec![0.1],
        lambda: Some(vec![0.0, 0.0]),
        bound_multipliers: Some((vec![0.0], vec![0.0])),
    };
    record(
        "solved from a warm start",
        once(quiet(), &mut Flaky::default(), Some(&warm)),
    );
    let mut nlp = Flaky {
        infeasible: true,
        ..Flaky::default()
    };
    record("infeasible", once(quiet(), &mut nlp, None));
    let mut nlp = Flaky {
        nan_after: Some(2),
        ..Flaky::default()
    };
    record("NaN from a callback", once(quiet(), &mut nlp, None));
    let mut nlp = Flaky {
        panic_after: Some(2),
        ..Flaky::default()
    };
    record("panicking callback", once(quiet(), &mut nlp, None));
    let bad_option =
        IpoptSolver::new(IpoptSettings::default().option("no_such_option", OptionValue::Int(1)));
    record(
        "unknown option",
        once(bad_option, &mut Flaky::default(), None),
    );
    let mut limited = IpoptSolver::default();
    limited.settings_mut().time_limit = Some(Duration::from_millis(20));
    let mut nlp = Flaky {
        slow: true,
        ..Flaky::default()
    };
    record("time limit", once(Ok(limited), &mut nlp, None));
    let solver = IpoptSolver::default();
    let mut nlp = Flaky {
        cancel_after: Some((2, solver.cancel_handle())),
        ..Flaky::default()
    };
    record("cancelled", once(Ok(solver), &mut nlp, None));
    let mut nlp = Flaky {
        inverted: true,
        ..Flaky::default()
    };
    record("inverted bounds", once(quiet(), &mut nlp, None));
    // A solver kept across solves holds one problem, reused, and frees it
    // when dropped.
    let mut kept = IpoptSolver::default();
    let first = kept.solve(&mut Flaky::default(), None).map(|s| s.status);
    let second = kept
        .solve(&mut Flaky::default(), Some(&warm))
        .map(|s| s.status);
    let live_while_kept = live_problems();
    // Other NLPs through the same solver: a problem each, at most four,
    // the least recently used freed first.
    let mut nlp = Flaky {
        infeasible: true,
        ..Flaky::default()
    };
    let other = kept.solve(&mut nlp, None).map(|s| s.status);
    let live_with_two = live_problems();
    let mut statuses = Vec::new();
    for mut p in recede_nlp::examples::hock_schittkowski()
        .into_iter()
        .take(5)
    {
        statuses.push(kept.solve(&mut p, None).map(|s| s.status));
    }
    let live_at_most = live_problems();
    drop(kept);
    record(
        "kept across two solves",
        format!("{first:?} {second:?}, {live_while_kept} alive while kept"),
    );
    record(
        "kept for several NLPs",
        format!(
            "{other:?}, {live_with_two} alive with two NLPs, {live_at_most} after five more, all solved: {}",
            statuses
                .iter()
                .all(|s| matches!(s, Ok(recede_nlp::Status::Solved)))
        ),
    );
    out
}

/// `every_path [repeats]`: the paths, `repeats` times (memory still
/// reachable at exit must not grow with it).
#[allow(dead_code)] // the test includes this file as a module
fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1);
    for round in 0..repeats {
        for (path, ended, live) in run_every_path() {
            if round == 0 {
                println!("{path:28} {ended:60.60} live Ipopt problems: {live}");
            }
        }
    }
}
