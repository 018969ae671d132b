//! An optional description of an NLP as stages, for backends that exploit
//! the structure of an optimal-control problem (a Riccati recursion).

use crate::problem::NlpProblemData;

/// One stage `k`: its state and control variables, the rows that couple it
/// to stage `k + 1`, and its own constraint rows.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Stage {
    /// Indices in `z` of the stage's state `x_k` (empty when `x_0` is fixed).
    pub states: Vec<usize>,
    /// Indices in `z` of the stage's controls `u_k` (at the terminal stage:
    /// its free parameters, if any).
    pub controls: Vec<usize>,
    /// Rows `g_r = c_i x_{k+1,i} − F_i(x_k, u_k)` with `gl_r = gu_r`, one per
    /// component `i` of the next stage's state: row `dynamics[i]` depends on
    /// the next stage only through `x_{k+1,i}`, with a constant nonzero
    /// Jacobian entry `c_i`. Empty at the terminal stage.
    pub dynamics: Vec<usize>,
    /// Rows that depend on this stage's variables only.
    pub constraints: Vec<usize>,
}

/// An NLP as stages `0..=N`: every variable and every row in exactly one
/// stage, the Lagrangian Hessian block diagonal by stage.
///
/// ```
/// use recede_nlp::{Stage, StageStructure};
/// // z = (u_0, x_1); g_0 = x_1 − F(u_0).
/// let s = StageStructure { stages: vec![
///     Stage { states: vec![], controls: vec![0], dynamics: vec![0], constraints: vec![] },
///     Stage { states: vec![1], controls: vec![], dynamics: vec![], constraints: vec![] },
/// ]};
/// assert_eq!(s.horizon(), 1);
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct StageStructure {
    /// The stages, first to terminal.
    pub stages: Vec<Stage>,
}

/// Why a stage description does not fit its NLP.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("stage structure: {0}")]
pub struct StageError(pub String);

impl StageStructure {
    /// `N`, the number of couplings.
    pub fn horizon(&self) -> usize {
        self.stages.len().saturating_sub(1)
    }

    /// Checks the description against the NLP's static data: a partition
    /// of variables and rows, dynamics rows equalities coupling only
    /// neighbours (the next stage through one state each), stage rows
    /// within their stage, Hessian entries within one stage.
    pub fn validate(&self, data: &NlpProblemData) -> Result<(), StageError> {
        let (n, m) = (data.dims.n, data.dims.m);
        if self.stages.len() < 2 {
            return Err(StageError(format!(
                "{} stage(s), at least 2 needed",
                self.stages.len()
            )));
        }
        let mut stage_of_var = vec![usize::MAX; n];
        for (k, s) in self.stages.iter().enumerate() {
            for &j in s.states.iter().chain(&s.controls) {
                if j >= n || stage_of_var[j] != usize::MAX {
                    return Err(StageError(format!(
                        "variable {j} (stage {k}) out of range or listed twice"
                    )));
                }
                stage_of_var[j] = k;
            }
        }
        if let Some(j) = stage_of_var.iter().position(|&k| k == usize::MAX) {
            return Err(StageError(format!("variable {j} is in no stage")));
        }
        // Row → (stage, Some(component) for dynamics rows).
        let mut row_of = vec![None; m];
        let last = self.stages.len() - 1;
        for (k, s) in self.stages.iter().enumerate() {
            let expected = if k == last {
                0
            } else {
                self.stages[k + 1].states.len()
            };
            if s.dynamics.len() != expected {
                return Err(StageError(format!(
                    "stage {k} has {} dynamics rows, the next stage {expected} states",
                    s.dynamics.len()
                )));
            }
            let rows = s.dynamics.iter().enumerate().map(|(i, &r)| (r, Some(i)));
            let rows = rows.chain(s.constraints.iter().map(|&r| (r, None)));
            for (r, component) in rows {
                if r >= m || row_of[r].is_some() {
                    return Err(StageError(format!(
                        "row {r} (stage {k}) out of range or listed twice"
                    )));
                }
                if component.is_some() && data.gl[r] != data.gu[r] {
                    return Err(StageError(format!("dynamics row {r} is not an equality")));
                }
                row_of[r] = Some((k, component));
            }
        }
        if let Some(r) = row_of.iter().position(Option::is_none) {
            return Err(StageError(format!("row {r} is in no stage")));
        }
        let mut coupled = vec![false; m];
        for (&r, &j) in data.jac_rows.iter().zip(&data.jac_cols) {
            let Some((k, component)) = row_of[r] else {
                continue;
            };
            let kj = stage_of_var[j];
            let fine = match component {
                _ if kj == k => true,
                Some(i) if kj == k + 1 => {
                    let own = self.stages[k + 1].states[i] == j;
                    coupled[r] |= own;
                    own
                }
                _ => false,
            };
            if !fine {
                return Err(StageError(format!(
                    "Jacobian entry ({r}, {j}) couples stage {k} to stage {kj}"
                )));
            }
        }
        for (k, s) in self.stages.iter().enumerate() {
            if let Some(&r) = s.dynamics.iter().find(|&&r| !coupled[r]) {
                return Err(StageError(format!(
                    "dynamics row {r} of stage {k} has no entry for its next state"
                )));
            }
        }
        for (&r, &c) in data.hess_rows.iter().zip(&data.hess_cols) {
            if stage_of_var[r] != stage_of_var[c] {
                return Err(StageError(format!(
                    "Hessian entry ({r}, {c}) couples stages {} and {}",
                    stage_of_var[c], stage_of_var[r]
                )));
            }
        }
        Ok(())
    }
}
