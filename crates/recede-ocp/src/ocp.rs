//! The optimal-control problem `P(t, x_t, T)` of the paper.

use recede_models::Dynamics;
use recede_models::design::{Design, TerminalSet};

use crate::error::OcpError;

/// A circular obstacle on the planar position (state components 0 and 1):
/// the path constraint `(x − cx)² + (y − cy)² >= r²` at every grid node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre x.
    pub cx: f64,
    /// Centre y.
    pub cy: f64,
    /// Radius, > 0.
    pub radius: f64,
}

/// `minimise ∫_t^{t+T} L dt + W(x(t+T))` subject to the dynamics, `x(t) = x_t`,
/// `u ∈ U`, `x(t+T) ∈ S` and optional obstacles, on a grid of `N` intervals
/// with piecewise-constant controls. The design (`L`, `W`, `S`, model) comes
/// from a [`Design`]; the horizon defaults to the design's `T`.
///
/// ```
/// use recede_models::{design::CarDesign, CarLike};
/// use recede_ocp::Ocp;
/// let ocp = Ocp::new(CarDesign::new(CarLike::unit()), 40).unwrap();
/// assert!((ocp.horizon() - 2.0 * std::f64::consts::PI).abs() < 1e-12);
/// assert!(Ocp::new(CarDesign::new(CarLike::unit()), 0).is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Ocp<D> {
    design: D,
    intervals: usize,
    horizon: f64,
    substeps: usize,
    obstacles: Vec<Obstacle>,
    terminal_tolerance: f64,
}

impl<D: Design> Ocp<D> {
    /// The largest `N` accepted: beyond it the NLP's buffers would not fit
    /// a machine's memory, and no MPC horizon needs it.
    pub const MAX_INTERVALS: usize = 100_000;

    /// The OCP of `design` on `intervals` (1 to [`Ocp::MAX_INTERVALS`])
    /// intervals over the design's horizon, one RK4 step per interval,
    /// terminal equalities to 1e-6.
    pub fn new(design: D, intervals: usize) -> Result<Self, OcpError> {
        if intervals == 0 || intervals > Self::MAX_INTERVALS {
            return Err(OcpError::InvalidParameter {
                name: "intervals",
                value: intervals as f64,
                reason: "N must be in 1..=100000",
            });
        }
        let horizon = design.horizon();
        Ok(Self {
            design,
            intervals,
            horizon,
            substeps: 1,
            obstacles: Vec::new(),
            terminal_tolerance: 1e-6,
        })
    }

    /// Sets the horizon `T > 0`.
    pub fn with_horizon(mut self, horizon: f64) -> Result<Self, OcpError> {
        if !(horizon.is_finite() && horizon > 0.0) {
            return Err(OcpError::InvalidParameter {
                name: "horizon",
                value: horizon,
                reason: "T must be finite and > 0",
            });
        }
        self.horizon = horizon;
        Ok(self)
    }

    /// Sets the number of RK4 steps per interval (shooting methods).
    pub fn with_substeps(mut self, substeps: usize) -> Result<Self, OcpError> {
        if substeps == 0 || substeps > 1000 {
            return Err(OcpError::InvalidParameter {
                name: "substeps",
                value: substeps as f64,
                reason: "must be in 1..=1000",
            });
        }
        self.substeps = substeps;
        Ok(self)
    }

    /// Adds a circular obstacle (needs a planar position in states 0, 1).
    pub fn with_obstacle(mut self, obstacle: Obstacle) -> Result<Self, OcpError> {
        let Obstacle { cx, cy, radius } = obstacle;
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(OcpError::InvalidParameter {
                name: "obstacle centre",
                value: if cx.is_finite() { cy } else { cx },
                reason: "must be finite",
            });
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(OcpError::InvalidParameter {
                name: "obstacle radius",
                value: radius,
                reason: "must be finite and > 0",
            });
        }
        if self.design.model().nx() < 2 {
            return Err(OcpError::DimensionMismatch {
                what: "state (obstacles need x, y)",
                expected: 2,
                got: self.design.model().nx(),
            });
        }
        self.obstacles.push(obstacle);
        Ok(self)
    }

    /// Sets the tolerance `|eq| <= tol` of the terminal equalities (> 0; exact
    /// equalities are degenerate on the car's minimum-radius arcs).
    pub fn with_terminal_tolerance(mut self, tol: f64) -> Result<Self, OcpError> {
        if !(tol.is_finite() && tol >= 0.0) {
            return Err(OcpError::InvalidParameter {
                name: "terminal_tolerance",
                value: tol,
                reason: "must be finite and >= 0",
            });
        }
        self.terminal_tolerance = tol;
        Ok(self)
    }

    /// The design.
    pub fn design(&self) -> &D {
        &self.design
    }
    /// The model.
    pub fn model(&self) -> &D::Model {
        self.design.model()
    }
    /// Number of intervals `N`.
    pub fn intervals(&self) -> usize {
        self.intervals
    }
    /// Horizon `T`.
    pub fn horizon(&self) -> f64 {
        self.horizon
    }
    /// Interval length `T / N`.
    pub fn interval_length(&self) -> f64 {
        self.horizon / self.intervals as f64
    }
    /// RK4 steps per interval.
    pub fn substeps(&self) -> usize {
        self.substeps
    }
    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }
    /// Tolerance of the terminal equalities.
    pub fn terminal_tolerance(&self) -> f64 {
        self.terminal_tolerance
    }
    /// Number of terminal branches.
    pub fn branch_count(&self) -> usize {
        self.design.terminal_set().branches().len()
    }
}
