//! Fault injection: make chosen branch solves of the closed loop fail, stall
//! or return garbage — to test that the loop survives what real solvers do
//! (the run completes, every step is recorded, fallbacks are marked).
//!
//! ```
//! use std::time::Duration;
//! use recede_mpc::faults::{Fault, at_rate, at_steps};
//! // Steps 3 to 6 fail outright; 20 % of all solves (reproducibly, seed 7)
//! // stall for 5 ms.
//! let mut a = at_steps(3..=6, Fault::Error);
//! assert_eq!(a(4, 0), Some(Fault::Error));
//! assert_eq!(a(7, 0), None);
//! let mut b = at_rate(0.2, 7, Fault::Stall(Duration::from_millis(5)));
//! let hits = (0..1000).filter(|&s| b(s, 0).is_some()).count();
//! assert!((150..250).contains(&hits), "{hits}");
//! ```

use std::ops::RangeBounds;
use std::time::Duration;

/// What an injected fault does to one branch solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// The solve is not run (the solver could not start).
    Skip,
    /// The solver runs and then reports an error (a crash, a numerical
    /// failure inside the backend).
    Error,
    /// The solve starts this much later (a stalled or pre-empted solver):
    /// with a budget, the step's time runs out.
    Stall(Duration),
    /// The solver reports success with a NaN in its plan (a backend bug):
    /// the loop must not apply it.
    Corrupt,
}

impl Fault {
    /// The name used in records.
    pub fn name(self) -> &'static str {
        match self {
            Self::Skip => "skip",
            Self::Error => "error",
            Self::Stall(_) => "stall",
            Self::Corrupt => "corrupt",
        }
    }
}

/// Decides, per `(step, branch)`, whether and how that solve fails.
pub type FaultInjector = Box<dyn FnMut(usize, usize) -> Option<Fault> + Send>;

/// `fault` on every branch solve of the steps in `steps`.
pub fn at_steps(steps: impl RangeBounds<usize> + Send + 'static, fault: Fault) -> FaultInjector {
    Box::new(move |step, _| steps.contains(&step).then_some(fault))
}

/// `fault` on a pseudo-random fraction `rate` of the `(step, branch)`
/// solves: a hash of `(seed, step, branch)`, so a run is reproducible and
/// independent of timing.
pub fn at_rate(rate: f64, seed: u64, fault: Fault) -> FaultInjector {
    Box::new(move |step, branch| (unit_hash(seed, step, branch) < rate).then_some(fault))
}

/// A uniform number in `[0, 1)` from `(seed, step, branch)` (SplitMix64).
pub fn unit_hash(seed: u64, step: usize, branch: usize) -> f64 {
    let mut h = seed
        .wrapping_add((step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add((branch as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
    h ^= h >> 30;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    (h >> 11) as f64 / (1u64 << 53) as f64
}
