//! The paper's two OCPs, ready-made (with the corrections of the
//! foundation: the full-state unicycle design, the car's completed terminal
//! set and derived-again `W`).

use recede_models::design::{CarDesign, CarTerminalForm, UnicycleDesign};
use recede_models::{CarLike, Unicycle};

use crate::error::OcpError;
use crate::ocp::Ocp;
#[cfg(all(feature = "shared-instances", not(test)))]
use crate::{OcpSolution, Transcription, solve_ocp};

/// The unicycle (`umax = 1`, `T = π/2`) with the full-state design
/// (`L = x² + y² + θ²`, `W` the auxiliary cost-to-go), on `intervals`.
pub fn unicycle(intervals: usize) -> Result<Ocp<UnicycleDesign>, OcpError> {
    Ocp::new(UnicycleDesign::full_state(Unicycle::paper()), intervals)
}

/// The unicycle with the paper's printed `L` and `W`, smoothed with `eps`
/// (0 = exact) — fails SC2; for comparison.
pub fn unicycle_printed(intervals: usize, eps: f64) -> Result<Ocp<UnicycleDesign>, OcpError> {
    Ocp::new(
        UnicycleDesign::paper(Unicycle::paper()).with_smoothing(eps)?,
        intervals,
    )
}

/// The unicycle with `L = W = x² + y² + θ²` and the paper's `S` (the
/// like-for-like comparison with other tools).
pub fn unicycle_quadratic(intervals: usize) -> Result<Ocp<UnicycleDesign>, OcpError> {
    Ocp::new(UnicycleDesign::quadratic(Unicycle::paper()), intervals)
}

/// The car with `vmax = 1`, `cmax = 1` (`Rmin = 1`, `T = 2π`), five terminal
/// branches, terminal equalities to 1e-6.
pub fn car(intervals: usize) -> Result<Ocp<CarDesign>, OcpError> {
    Ocp::new(CarDesign::new(CarLike::unit()), intervals)
}

/// The car as [`car`], with `S1 ∪ S2` as one branch parametrised by
/// turning angle and arc length ([`CarTerminalForm::Curvature`]): the same set
/// and `W`, three branches, terminal constraints regular at the origin.
///
/// ```
/// let ocp = recede_ocp::paper::car_curvature(20).unwrap();
/// assert_eq!(ocp.branch_count(), 3);
/// ```
pub fn car_curvature(intervals: usize) -> Result<Ocp<CarDesign>, OcpError> {
    Ocp::new(
        CarDesign::new(CarLike::unit()).with_terminal_form(CarTerminalForm::Curvature),
        intervals,
    )
}

/// [`solve_ocp`] for one design, as a function pointer.
#[cfg(all(feature = "shared-instances", not(test)))]
type SolveFn<D> = fn(
    &Ocp<D>,
    Transcription,
    f64,
    &[f64],
    &mut dyn recede_nlp::Solver,
) -> Result<OcpSolution, OcpError>;

/// The branch solve of the paper's two designs, and with it their NLPs'
/// evaluations and derivatives (the bulk of the workspace's generic code),
/// compiled in this crate (feature `shared-instances`). At opt-level 0 and
/// 1 rustc links a dependency's instance of a generic function where it
/// has one, so the crates that use these designs stop compiling copies of
/// their own: about a third of the workspace crates' compile time in the
/// test build. (Not in this crate's own unit-test build, which no other
/// crate links.)
#[cfg(all(feature = "shared-instances", not(test)))]
#[doc(hidden)]
pub static SHARED_INSTANCES: (SolveFn<UnicycleDesign>, SolveFn<CarDesign>) =
    (solve_ocp::<UnicycleDesign>, solve_ocp::<CarDesign>);
