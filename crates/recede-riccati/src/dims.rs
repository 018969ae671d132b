//! The sizes of an OCP-structured QP, fixed at construction.

use crate::error::QpError;

/// Sizes of the stages `k = 0..=N`: states `nx[k]`, controls `nu[k]`,
/// general constraints `ng[k]`. Stage `k < N` is coupled to the next by
/// `x_{k+1} = A_k x_k + B_k u_k + b_k`. `nx[0] = 0` is a problem whose
/// initial state is eliminated (the usual MPC case); `nu[N] > 0` gives the
/// terminal stage free parameters of its own.
///
/// ```
/// use recede_riccati::OcpQpDims;
/// let dims = OcpQpDims::uniform(20, 3, 2, 0).unwrap();
/// assert_eq!(dims.horizon(), 20);
/// assert_eq!(dims.nv(20), 3); // the terminal stage has no control
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OcpQpDims {
    nx: Vec<usize>,
    nu: Vec<usize>,
    ng: Vec<usize>,
}

impl OcpQpDims {
    /// Stages from per-stage sizes (all three of length `N + 1`, `N >= 1`).
    pub fn new(nx: Vec<usize>, nu: Vec<usize>, ng: Vec<usize>) -> Result<Self, QpError> {
        let stages = nx.len();
        if stages < 2 {
            return Err(QpError::InvalidDimensions(format!(
                "{stages} stage(s): the horizon needs at least two (N >= 1)"
            )));
        }
        for (what, v) in [("nu", &nu), ("ng", &ng)] {
            if v.len() != stages {
                return Err(QpError::DimensionMismatch {
                    what,
                    expected: stages,
                    got: v.len(),
                });
            }
        }
        if let Some(k) = (0..stages).find(|&k| nx[k] + nu[k] == 0) {
            return Err(QpError::InvalidDimensions(format!(
                "stage {k} has no variable"
            )));
        }
        Ok(Self { nx, nu, ng })
    }

    /// `N` intervals with `nx` states, `nu` controls and `ng` general
    /// constraints per stage, `x_0` eliminated, no terminal control.
    pub fn uniform(n: usize, nx: usize, nu: usize, ng: usize) -> Result<Self, QpError> {
        let mut sx = vec![nx; n + 1];
        let mut su = vec![nu; n + 1];
        sx[0] = 0;
        su[n] = 0;
        Self::new(sx, su, vec![ng; n + 1])
    }

    /// `N`.
    pub fn horizon(&self) -> usize {
        self.nx.len() - 1
    }
    /// States of stage `k`.
    pub fn nx(&self, k: usize) -> usize {
        self.nx[k]
    }
    /// Controls of stage `k`.
    pub fn nu(&self, k: usize) -> usize {
        self.nu[k]
    }
    /// General constraints of stage `k`.
    pub fn ng(&self, k: usize) -> usize {
        self.ng[k]
    }
    /// Variables of stage `k` (`nu + nx`, ordered `(u, x)`).
    pub fn nv(&self, k: usize) -> usize {
        self.nu[k] + self.nx[k]
    }
    /// All variables.
    pub fn total_variables(&self) -> usize {
        (0..=self.horizon()).map(|k| self.nv(k)).sum()
    }
}
