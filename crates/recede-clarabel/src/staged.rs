//! The SQP's QP in the stage form of [`recede_riccati`]: built once from an
//! NLP's [`StageStructure`], values rewritten every iteration, solved by
//! the Riccati interior point.
//!
//! For a step `d` from `z`, the dynamics row `g_r = c_i x_{k+1,i} − F_i`
//! linearised, `c_i d_{x_{k+1,i}} + J_{r,k} d_k = gl_r − g_r`, becomes
//! `d_{x_{k+1}} = A_k d_x + B_k d_u + b_k` with `A_k, B_k = −J_{r,k}/c_i` and
//! `b_k = (gl_r − g_r)/c_i`; a stage's own rows become `C_k`,
//! `gl − g ≤ C_k d_k ≤ gu − g`; variable bounds `zl − z ≤ d ≤ zu − z`. The
//! Hessian blocks go in unchanged: the recursion needs only each stage's
//! reduced Hessian positive definite.

use recede_nlp::{NlpProblemData, StageStructure};
use recede_riccati::{
    OcpQp, OcpQpDims, QpError, QpStatus, RiccatiSettings, RiccatiSolver, WarmStartSettings,
};

use crate::blocks::BlockHessian;

/// The warm start of a feedback's QP from its prediction's solution:
/// slacks and multipliers lifted to 1e-6 only (the active set rarely
/// changes with the initial state), at most 6 iterations before a cold
/// start. Measured on the quadratic unicycle (N = 20, δ = 0.1, from
/// (1, 1, 0) and (2, −1, π)): floor 1e-2 takes 4–6 iterations, 1e-4 three,
/// 1e-6 two, 1e-8 one or two with more failed warm starts; a warm start
/// that fails within 6 does not within 12 either.
const FEEDBACK_WARM_START: WarmStartSettings = WarmStartSettings {
    floor: 1e-6,
    max_iterations: Some(6),
};

/// Where a Jacobian entry goes.
#[derive(Debug, Clone, Copy)]
enum JacTarget {
    /// `−J/c` into `A_k` or `B_k` (row `row` of stage `stage`, local
    /// column; `nlp_row` the NLP's row, whose coupling `c` divides).
    Dynamics {
        stage: usize,
        row: usize,
        col: usize,
        nlp_row: usize,
    },
    /// The coefficient `c_i` of the next state (row `r`'s entry).
    Coupling,
    /// `C_k[row][col]`.
    Constraint {
        stage: usize,
        row: usize,
        col: usize,
    },
}

/// What a constraint row is.
#[derive(Debug, Clone, Copy)]
enum RowKind {
    Dynamics { stage: usize, component: usize },
    Constraint { stage: usize, row: usize },
}

/// The staged QP and its solver.
pub struct StagedQp {
    qp: OcpQp,
    solver: RiccatiSolver,
    /// Per variable: (stage, index in `v = (u, x)`).
    place: Vec<(usize, usize)>,
    jac: Vec<JacTarget>,
    rows: Vec<RowKind>,
    /// Per dynamics row: its coupling coefficient this iteration.
    coupling: Vec<f64>,
    /// Per dynamics row: the Jacobian triplet of its coupling entry.
    coupling_entry: Vec<usize>,
    /// Per block member pair: (stage, a, b, block slot).
    hessian: Vec<(usize, usize, usize, usize)>,
    /// The trust region on the controls' steps, `|d_u| ≤ radius`
    /// (infinite: none).
    radius: f64,
    /// Per variable: its lower and upper bound in the QP last laid out are
    /// the trust region's, not the NLP's.
    trust_bound: Vec<(bool, bool)>,
    /// The last nonzero convexity shift (the next search starts below it).
    last_shift: f64,
    /// Riccati iterations of the last solve.
    pub iterations: u32,
}

impl StagedQp {
    /// Lays out the QP of `data` with stages `stages` (validated) and the
    /// Hessian blocks `blocks`.
    pub fn new(
        data: &NlpProblemData,
        stages: &StageStructure,
        blocks: &BlockHessian,
        settings: RiccatiSettings,
    ) -> Result<Self, String> {
        stages.validate(data).map_err(|e| e.to_string())?;
        let (n, m) = (data.dims.n, data.dims.m);
        let s = &stages.stages;
        let mut place = vec![(0, 0); n];
        for (k, st) in s.iter().enumerate() {
            for (i, &j) in st.controls.iter().chain(&st.states).enumerate() {
                place[j] = (k, i);
            }
        }
        let mut rows = vec![RowKind::Constraint { stage: 0, row: 0 }; m];
        for (k, st) in s.iter().enumerate() {
            for (i, &r) in st.dynamics.iter().enumerate() {
                rows[r] = RowKind::Dynamics {
                    stage: k,
                    component: i,
                };
            }
            for (j, &r) in st.constraints.iter().enumerate() {
                rows[r] = RowKind::Constraint { stage: k, row: j };
            }
        }
        let mut coupling_entry = vec![usize::MAX; m];
        let jac = data
            .jac_rows
            .iter()
            .zip(&data.jac_cols)
            .enumerate()
            .map(|(t, (&r, &c))| {
                let (kc, col) = place[c];
                match rows[r] {
                    RowKind::Dynamics { stage, component } if kc == stage => JacTarget::Dynamics {
                        stage,
                        row: component,
                        col,
                        nlp_row: r,
                    },
                    RowKind::Dynamics { .. } => {
                        coupling_entry[r] = t;
                        JacTarget::Coupling
                    }
                    RowKind::Constraint { stage, row } => JacTarget::Constraint { stage, row, col },
                }
            })
            .collect();
        let mut hessian = Vec::new();
        for members in &blocks.members {
            for &a in members {
                for &b in members {
                    let ((ka, la), (_, lb)) = (place[a], place[b]);
                    hessian.push((ka, la, lb, blocks.slot(a, b)));
                }
            }
        }
        let nx = s.iter().map(|st| st.states.len()).collect();
        let nu = s.iter().map(|st| st.controls.len()).collect();
        let ng = s.iter().map(|st| st.constraints.len()).collect();
        let dims = OcpQpDims::new(nx, nu, ng).map_err(|e| e.to_string())?;
        let solver = RiccatiSolver::new(&dims, settings).map_err(|e| e.to_string())?;
        Ok(Self {
            qp: OcpQp::new(dims),
            solver,
            radius: f64::INFINITY,
            trust_bound: vec![(false, false); place.len()],
            place,
            jac,
            rows,
            coupling: vec![1.0; m],
            coupling_entry,
            hessian,
            last_shift: 0.0,
            iterations: 0,
        })
    }

    /// Writes the Hessian (from `blocks`), gradient and Jacobian; `false`
    /// when a coupling coefficient is zero here (no stage form at this
    /// point).
    pub fn set_matrices(&mut self, blocks: &BlockHessian, grad: &[f64], jac: &[f64]) -> bool {
        let n = self.qp.dims().horizon();
        for k in 0..=n {
            let s = self.qp.stage_mut(k);
            s.h.fill(0.0);
            s.a.fill(0.0);
            s.b.fill(0.0);
            s.d.fill(0.0);
        }
        for &(k, a, b, slot) in &self.hessian {
            let nv = self.qp.dims().nv(k);
            self.qp.stage_mut(k).h[a * nv + b] = blocks.values[slot];
        }
        for (j, &(k, i)) in self.place.iter().enumerate() {
            self.qp.stage_mut(k).g[i] = grad[j];
        }
        for (r, &t) in self.coupling_entry.iter().enumerate() {
            if t != usize::MAX {
                self.coupling[r] = jac[t];
                if !(jac[t].is_finite() && jac[t] != 0.0) {
                    return false;
                }
            }
        }
        for (t, target) in self.jac.iter().enumerate() {
            match *target {
                JacTarget::Dynamics {
                    stage,
                    row,
                    col,
                    nlp_row,
                } => {
                    let c = self.coupling[nlp_row];
                    let dims = self.qp.dims();
                    let (nu, nx) = (dims.nu(stage), dims.nx(stage));
                    let s = self.qp.stage_mut(stage);
                    if col < nu {
                        s.b[row * nu + col] = -jac[t] / c;
                    } else {
                        s.a[row * nx + (col - nu)] = -jac[t] / c;
                    }
                }
                JacTarget::Coupling => {}
                JacTarget::Constraint { stage, row, col } => {
                    let nv = self.qp.dims().nv(stage);
                    self.qp.stage_mut(stage).d[row * nv + col] = jac[t];
                }
            }
        }
        true
    }

    /// Sets the trust region on the controls' steps for the next
    /// [`StagedQp::set_rhs`]: `|d_u|∞ ≤ radius` (`f64::INFINITY`: none).
    pub fn set_radius(&mut self, radius: f64) {
        self.radius = radius;
    }

    /// Variable `j` is a control (or a terminal parameter) of its stage:
    /// one of the first `nu` entries of its stage's `v = (u, x)`.
    fn is_control(&self, j: usize) -> bool {
        let (k, i) = self.place[j];
        i < self.qp.dims().nu(k)
    }

    /// The largest control step `|d_u|∞` of `d`.
    pub fn control_step(&self, d: &[f64]) -> f64 {
        d.iter()
            .enumerate()
            .filter(|&(j, _)| self.is_control(j))
            .fold(0.0, |m, (_, d)| m.max(d.abs()))
    }

    /// Writes the right-hand sides for a step from `z` with constraint
    /// values `g` (the controls' bounds within the trust region, where it
    /// meets them).
    pub fn set_rhs(&mut self, data: &NlpProblemData, z: &[f64], g: &[f64]) {
        let r = self.radius;
        for (j, (&zj, (&zl, &zu))) in z.iter().zip(data.zl.iter().zip(&data.zu)).enumerate() {
            let (lb, ub) = (zl - zj, zu - zj);
            let (trust_lb, trust_ub) = ((-r).max(lb), r.min(ub));
            let trusted = self.is_control(j) && trust_lb <= trust_ub;
            self.trust_bound[j] = (trusted && -r > lb, trusted && r < ub);
            let (lb, ub) = if trusted {
                (trust_lb, trust_ub)
            } else {
                (lb, ub)
            };
            let (k, i) = self.place[j];
            let s = self.qp.stage_mut(k);
            s.lb[i] = lb;
            s.ub[i] = ub;
        }
        for (r, kind) in self.rows.iter().enumerate() {
            match *kind {
                RowKind::Dynamics { stage, component } => {
                    self.qp.stage_mut(stage).c[component] = (data.gl[r] - g[r]) / self.coupling[r];
                }
                RowKind::Constraint { stage, row } => {
                    let s = self.qp.stage_mut(stage);
                    s.lg[row] = data.gl[r] - g[r];
                    s.ug[row] = data.gu[r] - g[r];
                }
            }
        }
    }

    /// Makes every stage row (the NLP's constraint rows other than the
    /// dynamics) soft at the l1 penalty `rho` (`f64::INFINITY`: hard again)
    /// for the solves that follow: the elastic QP of an inconsistent
    /// linearisation. The dynamics stay hard and the states free, so with
    /// no bounds on the states the elastic QP is always feasible.
    pub fn set_soft(&mut self, rho: f64) {
        for kind in &self.rows {
            if let RowKind::Constraint { stage, row } = *kind {
                self.qp.stage_mut(stage).penalty[row] = rho;
            }
        }
    }

    /// `Σ (s_l + s_u)` over the stage rows after the last solve: the
    /// linearised l1 violation an elastic step leaves (0 with hard rows).
    pub fn soft_violation(&self) -> f64 {
        self.rows
            .iter()
            .map(|kind| match *kind {
                RowKind::Constraint { stage, row } => {
                    let sol = self.solver.solution(stage);
                    sol.slack_lg[row] + sol.slack_ug[row]
                }
                RowKind::Dynamics { .. } => 0.0,
            })
            .sum()
    }

    /// Forgets the last convexity shift, so a solve does not depend on the
    /// ones before it.
    pub fn reset(&mut self) {
        self.last_shift = 0.0;
    }

    /// Adds to every stage's Hessian the smallest `δ I` (Ipopt's sequence,
    /// from a third of the last nonzero one since the last
    /// [`StagedQp::reset`]) that makes the QP strictly
    /// convex on the dynamics' null space, and returns `δ`; `None` when
    /// none does or the data are invalid.
    pub fn convexify(&mut self) -> Option<f64> {
        let delta = self
            .solver
            .convexity_shift(&self.qp, self.last_shift)
            .ok()
            .flatten()?;
        if delta > 0.0 {
            self.last_shift = delta;
            let n = self.qp.dims().horizon();
            for k in 0..=n {
                let nv = self.qp.dims().nv(k);
                let s = self.qp.stage_mut(k);
                for i in 0..nv {
                    s.h[i * nv + i] += delta;
                }
            }
        }
        Some(delta)
    }

    /// Solves the QP with the data set: cold, or with `warm` from the last
    /// solve's solution when this QP differs from that one by little (a
    /// prepared real-time iteration's feedback against its prediction),
    /// and cold again should the warm start not solve it in
    /// [`FEEDBACK_WARM_START`]'s iterations. Between SQP iterations the
    /// QPs differ by more: warm starts from the previous iteration's QP
    /// were measured worse there (median step 7–10 ms against 1.5 ms,
    /// quadratic unicycle from (2, −1, π) without budget).
    pub fn solve(&mut self, warm: bool) -> Result<QpStatus, QpError> {
        let mut iterations = 0;
        if warm {
            let status = self
                .solver
                .solve_warm_with(&self.qp, &FEEDBACK_WARM_START)?;
            iterations = self.solver.info().iterations as u32;
            if status == QpStatus::Solved {
                self.iterations = iterations;
                return Ok(status);
            }
        }
        let status = self.solver.solve(&self.qp)?;
        self.iterations = iterations + self.solver.info().iterations as u32;
        Ok(status)
    }

    /// The shift of the last Newton system of the last solve (0 when the
    /// solution is a strict local minimum of the QP).
    pub fn regularisation(&self) -> f64 {
        self.solver.info().regularisation
    }

    /// The step `d` alone.
    pub fn read_step(&self, d: &mut [f64]) {
        for (j, &(k, i)) in self.place.iter().enumerate() {
            d[j] = self.solver.solution(k).v[i];
        }
    }

    /// The step `d` and the multipliers in the NLP's convention. A bound
    /// the trust region set is not the NLP's: its multiplier is not read
    /// as a bound multiplier (0). (Read as one, the multipliers of the
    /// inactive trust-box rows, up to the QP's tolerance over the radius,
    /// held a converged step's complementarity at 1e-3 for 170 SQP
    /// iterations at a radius of 2e-8.)
    pub fn read(&self, d: &mut [f64], lambda: &mut [f64], lower: &mut [f64], upper: &mut [f64]) {
        for (j, &(k, i)) in self.place.iter().enumerate() {
            let sol = self.solver.solution(k);
            let (trust_lower, trust_upper) = self.trust_bound[j];
            d[j] = sol.v[i];
            lower[j] = if trust_lower { 0.0 } else { sol.lam_lb[i] };
            upper[j] = if trust_upper { 0.0 } else { sol.lam_ub[i] };
        }
        for (r, kind) in self.rows.iter().enumerate() {
            lambda[r] = match *kind {
                RowKind::Dynamics { stage, component } => {
                    -self.solver.solution(stage + 1).pi[component] / self.coupling[r]
                }
                RowKind::Constraint { stage, row } => {
                    let sol = self.solver.solution(stage);
                    sol.lam_ug[row] - sol.lam_lg[row]
                }
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use recede_nlp::Nlp;
    use recede_ocp::{OcpNlp, Transcription, paper};

    /// The quadratic unicycle's staged QP at its first point from
    /// (0.02, 0.01, 0) (N = 5, the identity as Hessian), whose step moves
    /// a control by 0.82, solved again with a radius of 0.05, where the
    /// box binds: the trust box's multipliers are the QP's, not the NLP's
    /// bound multipliers.
    #[test]
    fn a_trust_box_multiplier_is_not_read_as_a_bound_multiplier() {
        let ocp = paper::unicycle_quadratic(5).expect("ocp");
        let x0 = [0.02, 0.01, 0.0];
        let mut nlp = OcpNlp::new(&ocp, Transcription::MultipleShooting, 0, 0.0, &x0).expect("nlp");
        let data = NlpProblemData::read(&nlp).expect("data");
        let stages = nlp.stages().expect("stages");
        let z = data.z0.clone();
        let (n, m) = (data.dims.n, data.dims.m);
        let (mut grad, mut g) = (vec![0.0; n], vec![0.0; m]);
        let mut jac = vec![0.0; data.jac_rows.len()];
        nlp.gradient(&z, &mut grad).expect("gradient");
        nlp.constraints(&z, &mut g).expect("constraints");
        nlp.jacobian_values(&z, &mut jac).expect("jacobian");
        let mut blocks = BlockHessian::new(n, &data.hess_rows, &data.hess_cols);
        blocks.set_identity(1.0);
        let mut qp =
            StagedQp::new(&data, &stages, &blocks, RiccatiSettings::default()).expect("staged QP");
        let (mut d, mut lambda) = (vec![0.0; n], vec![0.0; m]);
        let (mut lower, mut upper) = (vec![0.0; n], vec![0.0; n]);
        let radius = 0.05;
        for r in [f64::INFINITY, radius] {
            qp.set_radius(r);
            assert!(qp.set_matrices(&blocks, &grad, &jac));
            qp.set_rhs(&data, &z, &g);
            assert_eq!(qp.solve(false).expect("valid"), QpStatus::Solved);
            qp.read(&mut d, &mut lambda, &mut lower, &mut upper);
            let step = qp.control_step(&d);
            if r.is_infinite() {
                assert!(step > 10.0 * radius, "{step}");
                continue;
            }
            assert!((step - radius).abs() < 1e-9, "{step}");
            let mut binding = 0;
            for j in (0..n).filter(|&j| qp.is_control(j)) {
                let (k, i) = qp.place[j];
                let sol = qp.solver.solution(k);
                // A side where the box is inside the NLP's bound.
                if z[j] - radius > data.zl[j] {
                    assert_eq!(lower[j], 0.0, "control {j}");
                    binding += usize::from(sol.lam_lb[i] > 1e-6);
                }
                if z[j] + radius < data.zu[j] {
                    assert_eq!(upper[j], 0.0, "control {j}");
                    binding += usize::from(sol.lam_ub[i] > 1e-6);
                }
            }
            assert!(binding > 0, "no trust-box row binds");
        }
    }
}
