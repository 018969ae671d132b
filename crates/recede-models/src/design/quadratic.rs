//! A generic quadratic design for any model: weighted squared state and
//! input costs and no terminal constraint. No stability guarantee; it gives
//! every model (and linear-quadratic tests) an OCP.

use rand::{Rng, RngCore};

use crate::design::{BranchInfo, Design, Segment, TerminalSet};
use crate::dynamics::Dynamics;
use crate::error::{ModelError, check_positive};
use crate::scalar::{Scalar, wrap_angle};

/// The whole state space as a terminal "set": one branch, no constraints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FreeTerminalSet {
    nx: usize,
}

const FREE_BRANCHES: [BranchInfo; 1] = [BranchInfo {
    name: "free",
    n_eq: 0,
    n_ineq: 0,
    n_param: 0,
}];

impl TerminalSet for FreeTerminalSet {
    fn branches(&self) -> &[BranchInfo] {
        &FREE_BRANCHES
    }
    fn branch_constraints<S: Scalar>(
        &self,
        _b: usize,
        _x: &[S],
        _p: &[S],
        _eq: &mut [S],
        _ineq: &mut [S],
    ) {
    }
    fn branch_distance(&self, _b: usize, _x: &[f64]) -> f64 {
        0.0
    }
    fn sample(&self, rng: &mut dyn RngCore, radius: f64) -> Vec<f64> {
        (0..self.nx)
            .map(|_| rng.random_range(-radius..=radius))
            .collect()
    }
}

/// `L = Σ q_i x_i² + Σ r_j u_j²`, `W = Σ p_i x_i²`, angle states wrapped,
/// terminal set the whole space.
///
/// ```
/// use recede_models::design::{Design, QuadraticDesign};
/// use recede_models::DoubleIntegrator;
/// let m = DoubleIntegrator::new(f64::INFINITY).unwrap();
/// let d = QuadraticDesign::new(m, vec![1.0, 1.0], vec![0.1], vec![10.0, 10.0], 2.0).unwrap();
/// assert_eq!(d.running_cost(0.0, &[1.0, 2.0], &[3.0]), 1.0 + 4.0 + 0.9);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticDesign<M> {
    model: M,
    q: Vec<f64>,
    r: Vec<f64>,
    p: Vec<f64>,
    horizon: f64,
    set: FreeTerminalSet,
}

fn check_weights(name: &'static str, w: &[f64], len: usize) -> Result<(), ModelError> {
    if w.len() != len {
        return Err(ModelError::DimensionMismatch {
            what: name,
            expected: len,
            got: w.len(),
        });
    }
    match w.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        Some(&value) => Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "weights must be finite and >= 0",
        }),
        None => Ok(()),
    }
}

impl<M: Dynamics> QuadraticDesign<M> {
    /// Diagonal weights `q` (state), `r` (input), `p` (terminal), horizon `T`.
    pub fn new(
        model: M,
        q: Vec<f64>,
        r: Vec<f64>,
        p: Vec<f64>,
        horizon: f64,
    ) -> Result<Self, ModelError> {
        check_weights("q", &q, model.nx())?;
        check_weights("r", &r, model.nu())?;
        check_weights("p", &p, model.nx())?;
        Ok(Self {
            set: FreeTerminalSet { nx: model.nx() },
            model,
            q,
            r,
            p,
            horizon: check_positive("horizon", horizon)?,
        })
    }

    fn weighted<S: Scalar>(&self, w: &[f64], x: &[S]) -> S {
        let angles = self.model.angle_states();
        x.iter().enumerate().fold(S::zero(), |acc, (i, &v)| {
            let v = if angles.contains(&i) {
                wrap_angle(v)
            } else {
                v
            };
            acc + v * v * w[i]
        })
    }
}

impl<M: Dynamics> Design for QuadraticDesign<M> {
    type Model = M;
    type Set = FreeTerminalSet;

    fn describe(&self) -> String {
        format!("{}/quadratic (no terminal constraint)", self.model.name())
    }
    fn model(&self) -> &M {
        &self.model
    }
    fn horizon(&self) -> f64 {
        self.horizon
    }
    fn terminal_set(&self) -> &FreeTerminalSet {
        &self.set
    }
    fn running_cost<S: Scalar>(&self, _t: S, x: &[S], u: &[S]) -> S {
        let ur = u
            .iter()
            .zip(&self.r)
            .fold(S::zero(), |acc, (&v, &w)| acc + v * v * w);
        self.weighted(&self.q, x) + ur
    }
    fn terminal_cost<S: Scalar>(&self, _b: usize, _t: S, x: &[S], _p: &[S]) -> S {
        self.weighted(&self.p, x)
    }
    fn auxiliary_plan(&self, x: &[f64]) -> Result<Vec<Segment>, ModelError> {
        Err(ModelError::OutOfDomain {
            what: "quadratic design",
            state: x.to_vec(),
            reason: "it defines no auxiliary strategy".to_string(),
        })
    }
}
