//! The records of `cargo xtask bench`, in the schema of `DESIGN.md`
//! ("Benchmarks and results"): field names are kept as written there,
//! because other tools read them.

use serde::{Deserialize, Serialize};

/// Everything one bench run wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Results {
    /// Where it ran.
    pub machine: Machine,
    /// `git rev-parse --short HEAD` (with `-dirty` if the tree had changes).
    pub commit: String,
    /// UTC time the run started (RFC 3339).
    pub started: String,
    /// What it ran with.
    pub settings: BenchSettings,
    /// One record per configuration.
    pub records: Vec<Record>,
}

/// The machine, as `/proc/cpuinfo` and the standard library see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model name.
    pub cpu: String,
    /// Logical cores available to the process.
    pub cores: usize,
    /// `std::env::consts::OS`/`ARCH`.
    pub os: String,
    /// The version of the Ipopt library the `ipopt` rows ran on.
    #[serde(default)]
    pub ipopt: Option<String>,
}

/// The settings every record shares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchSettings {
    /// The `--quick` subset.
    pub quick: bool,
    /// Most solves per open-loop configuration (fewer once 2 s are spent).
    pub max_repeats: usize,
    /// KKT and constraint tolerance of every backend.
    pub tolerance: f64,
    /// Time limit of one open-loop solve (s).
    pub solve_time_limit_s: f64,
    /// Closed loop: sampling interval δ (s).
    pub delta: f64,
    /// Closed loop: simulated duration (s).
    pub duration_s: f64,
    /// Closed loop: solve budget per step as a fraction of δ.
    pub budget_fraction: f64,
    /// Radius of the ball for `time_to_ball_s` and `converged`.
    pub ball_radius: f64,
    /// How timing runs are isolated.
    pub isolation: String,
}

/// One configuration and what was measured on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// `unicycle` or `car`.
    pub model: String,
    /// The design: `full-state` (the project's corrected paper design),
    /// `quadratic` (L = W = x² + y² + θ², the paper's terminal set), or
    /// `paper` (the car's design).
    pub variant: String,
    /// Transcription name.
    pub transcription: String,
    /// Backend name (`recede::solver`'s).
    pub solver: String,
    /// Intervals N.
    pub n_intervals: usize,
    /// Initial state.
    pub x0: Vec<f64>,
    /// Terminal-set branch of an open-loop record (`None`: closed loop,
    /// all branches).
    pub branch: Option<String>,
    /// `cold` (the NLP's default guess) or `warm` (re-targeted one
    /// interval along the cold plan, primal-dual warm start from it) for
    /// open loop; `closed-loop` otherwise.
    pub start: String,
    /// One OCP solve.
    pub ocp: Option<OcpRecord>,
    /// One closed-loop run.
    pub closed_loop: Option<ClosedLoopRecord>,
}

/// One OCP solved (the last of the repeats) and its time over repeats.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OcpRecord {
    /// Final status.
    pub status: String,
    /// Objective at the returned point.
    pub objective: f64,
    /// Largest bound or constraint violation there.
    pub max_violation: f64,
    /// Backend iterations.
    pub iterations: usize,
    /// Median solve time over the repeats (ms).
    pub solve_ms_median: f64,
    /// 95th percentile (nearest rank) of the solve times (ms).
    pub solve_ms_p95: f64,
    /// Solves timed.
    pub repeats: usize,
}

/// One closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopRecord {
    /// The final state is in the ball.
    pub converged: bool,
    /// `‖x(end)‖`, angles wrapped.
    pub final_state_norm: f64,
    /// First time in the ball, `None` if never.
    pub time_to_ball_s: Option<f64>,
    /// `Σ ∫ L dt` along the plant.
    pub total_cost: f64,
    /// Sampling steps.
    pub steps: usize,
    /// Median wall time of a step's solves (ms).
    pub step_ms_median: f64,
    /// 95th percentile (ms).
    pub step_ms_p95: f64,
    /// Worst step (ms).
    pub step_ms_max: f64,
    /// Steps whose solves failed or ran out of budget (a fallback applied).
    pub failed_solves: usize,
    /// This run's sampling interval δ in seconds (the car samples at T/N,
    /// not at the settings' δ); absent in files written before it was kept.
    #[serde(default)]
    pub delta_s: Option<f64>,
    /// Median wall time of a whole step (candidate, solves, decision) from
    /// the first step in the ball on (ms); absent in older files.
    #[serde(default)]
    pub in_ball_step_ms_median: Option<f64>,
    /// Fallback steps from the first step in the ball on.
    #[serde(default)]
    pub in_ball_fallbacks: Option<usize>,
    /// Steps after the warm-up whose solves took longer than the budget;
    /// absent in older files.
    #[serde(default)]
    pub over_budget: Option<usize>,
    /// The longest step after the warm-up (ms); absent in older files.
    #[serde(default)]
    pub step_ms_max_after_warm_up: Option<f64>,
    /// Median wall time of the preparations of the steps whose solve was a
    /// prepared feedback (ms), before their measurement; `None` without.
    #[serde(default)]
    pub preparation_ms_median: Option<f64>,
}

/// Median and nearest-rank 95th percentile of `v` (sorted in place).
pub fn median_p95(v: &mut [f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let p95 = ((0.95 * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    (v[v.len() / 2], v[p95])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let mut v: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        assert_eq!(median_p95(&mut v), (11.0, 19.0));
        assert_eq!(median_p95(&mut [3.0]), (3.0, 3.0));
        assert!(median_p95(&mut []).0.is_nan());
    }
}
