//! A numerical checker of Theorem 1's sufficient conditions that need no
//! optimisation: SC1, SC2, SC3, SC5a and SC5b, on sampled states.
//!
//! Each condition is turned into a *margin* that is `>= 0` where it holds,
//! and the report gives, per condition, how many points were tried, the
//! worst margin and where it occurred. A sampled check can refute a design
//! (a negative margin is a counterexample) but never prove it; SC4
//! (reachability of `S` within `T`) needs the optimal-control solver and is
//! not checked here.
//!
//! | condition | margin at a sample `x` |
//! |---|---|
//! | SC1 | `−dist(0, S)`; for samples of `S`: `−dist(x, S)` and `−violation` of the branch constraints |
//! | SC2 | `min_u L(0, x, u) − M(x)`, `M(x) = m · min(|x|, |x|²)`; and `−|L(0, 0, 0)|` |
//! | SC3 | `W(x)` on samples of `S` (finite value and gradient required); `1e-4 − mismatch` between the AD gradient and central differences (relative, per component: a kink or jump shows as an O(1) mismatch); `−|W(0)|` |
//! | SC5a | `−(W_t + ∇W · f(x, ũ) + L(x, ũ))` on samples of `S`, `ũ` the auxiliary control |
//! | SC5b | `−dist(x(s), S)` for `s ∈ (0, δ]` along the auxiliary plan |

use std::fmt;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::ad::{AdFunction, AdWorkspace};
use crate::design::{Design, TerminalSet, simulate_plan, truncate_plan};
use crate::dynamics::Dynamics;
use crate::error::{ModelError, check_positive};
use crate::integrate::DormandPrinceSettings;
use crate::scalar::{Scalar, wrap};

/// Sampling and tolerance settings of [`check_design`].
#[derive(Debug, Clone, PartialEq)]
pub struct CheckSettings {
    /// Samples per condition.
    pub samples: usize,
    /// Seed of the random sampler (reports are reproducible).
    pub seed: u64,
    /// Positions are sampled within this distance of the origin.
    pub radius: f64,
    /// Inter-sampling time δ for SC5b.
    pub delta: f64,
    /// A condition passes when its worst margin is `>= −tolerance`.
    pub tolerance: f64,
    /// `m` in the lower bound `M(x) = m · min(|x|, |x|²)` of SC2.
    pub m_scale: f64,
    /// Inputs tried per state when minimising `L` over `U` in SC2.
    pub input_samples: usize,
}

impl Default for CheckSettings {
    /// 2000 samples, seed 1, radius 4, δ = 0.1, tolerance 1e-7, m = 0.1,
    /// 16 inputs per state.
    fn default() -> Self {
        Self {
            samples: 2000,
            seed: 1,
            radius: 4.0,
            delta: 0.1,
            tolerance: 1e-7,
            m_scale: 0.1,
            input_samples: 16,
        }
    }
}

impl CheckSettings {
    /// Checks that the counts and lengths are positive.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.samples == 0 {
            return Err(ModelError::InvalidParameter {
                name: "samples",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        check_positive("radius", self.radius)?;
        check_positive("delta", self.delta)?;
        check_positive("tolerance", self.tolerance)?;
        check_positive("m_scale", self.m_scale)?;
        Ok(())
    }
}

/// One of Theorem 1's conditions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Condition {
    /// `S` closed, contains the origin.
    Sc1,
    /// `L(·, 0, 0) = 0`, `L >= M` positive definite.
    Sc2,
    /// `W` positive semi-definite and C¹.
    Sc3,
    /// `W_t + ∇W · f(x, ũ) <= −L(x, ũ)` on `S`.
    Sc5a,
    /// The auxiliary control keeps the state in `S` for δ.
    Sc5b,
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Condition::Sc1 => "SC1",
            Condition::Sc2 => "SC2",
            Condition::Sc3 => "SC3",
            Condition::Sc5a => "SC5a",
            Condition::Sc5b => "SC5b",
        })
    }
}

/// What the checker found for one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionReport {
    /// The condition.
    pub condition: Condition,
    /// Points tried.
    pub points: usize,
    /// The smallest margin seen (`>= 0` where the condition holds).
    pub worst_margin: f64,
    /// The state where it was seen.
    pub worst_state: Vec<f64>,
    /// Pass threshold: `worst_margin >= −tolerance`.
    pub tolerance: f64,
    /// What was and was not checked.
    pub note: &'static str,
}

impl ConditionReport {
    fn new(condition: Condition, tolerance: f64, note: &'static str) -> Self {
        Self {
            condition,
            points: 0,
            worst_margin: f64::INFINITY,
            worst_state: Vec::new(),
            tolerance,
            note,
        }
    }

    fn record(&mut self, margin: f64, x: &[f64]) {
        self.points += 1;
        // A NaN margin is a failure, never a silent pass.
        let margin = if margin.is_nan() {
            f64::NEG_INFINITY
        } else {
            margin
        };
        if margin < self.worst_margin {
            self.worst_margin = margin;
            self.worst_state = x.to_vec();
        }
    }

    /// Whether the worst margin is within tolerance of non-negative.
    pub fn passed(&self) -> bool {
        self.points > 0 && self.worst_margin >= -self.tolerance
    }
}

/// The checker's findings for one design.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    /// [`Design::describe`] of the design checked.
    pub design: String,
    /// One entry per condition checked.
    pub conditions: Vec<ConditionReport>,
}

impl CheckReport {
    /// The entry of `condition`.
    pub fn get(&self, condition: Condition) -> Option<&ConditionReport> {
        self.conditions.iter().find(|c| c.condition == condition)
    }

    /// Whether every condition passed.
    pub fn all_passed(&self) -> bool {
        self.conditions.iter().all(ConditionReport::passed)
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "design: {}", self.design)?;
        writeln!(
            f,
            "| condition | points | worst margin | at state | verdict |"
        )?;
        writeln!(f, "|---|---:|---:|---|---|")?;
        for c in &self.conditions {
            let state: Vec<String> = c.worst_state.iter().map(|&v| short(v)).collect();
            writeln!(
                f,
                "| {} | {} | {:.3e} | ({}) | {} |",
                c.condition,
                c.points,
                c.worst_margin,
                state.join(", "),
                if c.passed() {
                    "holds on samples"
                } else {
                    "VIOLATED"
                }
            )?;
        }
        Ok(())
    }
}

/// Four decimals, or three significant digits for tiny nonzero values.
fn short(v: f64) -> String {
    if v != 0.0 && v.abs() < 1e-3 {
        format!("{v:.2e}")
    } else {
        format!("{v:.4}")
    }
}

/// `(t, x) ↦ W(t, x)` on one branch, as an [`AdFunction`] of `(t, x)`.
struct TerminalCostFn<'a, D> {
    design: &'a D,
    branch: usize,
}

impl<D: Design> AdFunction for TerminalCostFn<'_, D> {
    fn n_in(&self) -> usize {
        1 + self.design.model().nx()
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<S: Scalar>(&self, z: &[S], out: &mut [S], _scratch: &mut [S]) {
        out[0] = self.design.terminal_cost(self.branch, z[0], &z[1..], &[]);
    }
}

fn state_norm<M: Dynamics>(model: &M, x: &[f64]) -> f64 {
    let angles = model.angle_states();
    x.iter()
        .enumerate()
        .map(|(i, &v)| if angles.contains(&i) { wrap(v) } else { v })
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
}

fn sample_state<D: Design>(design: &D, rng: &mut StdRng, radius: f64) -> Vec<f64> {
    let model = design.model();
    let angles = model.angle_states();
    match rng.random_range(0..3) {
        0 => design.terminal_set().sample(rng, radius),
        kind => (0..model.nx())
            .map(|i| {
                let scale = if angles.contains(&i) {
                    std::f64::consts::PI
                } else {
                    radius
                };
                let mag = if kind == 1 {
                    scale * rng.random::<f64>()
                } else {
                    scale * 10f64.powf(-4.0 * rng.random::<f64>())
                };
                if rng.random_bool(0.5) { mag } else { -mag }
            })
            .collect(),
    }
}

fn sample_input(lower: &[f64], upper: &[f64], k: usize, rng: &mut StdRng, u: &mut [f64]) {
    let finite = |v: f64, s: f64| if v.is_finite() { v } else { s * 10.0 };
    let nu = u.len();
    for (i, ui) in u.iter_mut().enumerate() {
        let (l, h) = (finite(lower[i], -1.0), finite(upper[i], 1.0));
        *ui = if nu <= 4 && k < (1 << nu) {
            // The corners of the box first.
            if (k >> i) & 1 == 1 { h } else { l }
        } else if nu <= 4 && k == (1 << nu) {
            0.5 * (l + h)
        } else {
            l + (h - l) * rng.random::<f64>()
        };
    }
}

/// Largest relative gap between an AD gradient and central differences of
/// `W` at which SC3's continuous differentiability still counts as holding.
pub const C1_THRESHOLD: f64 = 1e-4;

/// `max_j min_h |∂W/∂x_j (AD) − central difference with step h| / (1 + |∂W/∂x_j|)`
/// over steps `h = 1e-5 … 1e-8` (relative): truncation error shrinks with
/// `h`, a kink or jump within reach of every step does not.
fn gradient_mismatch<D: Design>(design: &D, branch: usize, x: &[f64], grad: &[f64]) -> f64 {
    let mut xp = x.to_vec();
    let mut worst = 0.0f64;
    for (j, &g) in grad.iter().enumerate() {
        let mut best = f64::INFINITY;
        for h in [1e-5, 1e-6, 1e-7, 1e-8] {
            let h = h * x[j].abs().max(1.0);
            xp[j] = x[j] + h;
            let wp = design.terminal_cost(branch, 0.0, &xp, &[]);
            xp[j] = x[j] - h;
            let wm = design.terminal_cost(branch, 0.0, &xp, &[]);
            let gap = ((wp - wm) / (2.0 * h) - g).abs() / (1.0 + g.abs());
            if gap < best {
                best = gap;
            }
        }
        xp[j] = x[j];
        worst = worst.max(best);
    }
    worst
}

/// Runs the checks of SC1, SC2, SC3, SC5a and SC5b on `design`.
///
/// ```
/// use recede_models::check::{check_design, CheckSettings, Condition};
/// use recede_models::design::UnicycleDesign;
/// use recede_models::Unicycle;
/// let s = CheckSettings { samples: 300, ..CheckSettings::default() };
/// let paper = check_design(&UnicycleDesign::paper(Unicycle::paper()), &s).unwrap();
/// assert!(!paper.get(Condition::Sc2).unwrap().passed()); // the printed L fails SC2
/// let full = check_design(&UnicycleDesign::full_state(Unicycle::paper()), &s).unwrap();
/// assert!(full.all_passed(), "{full}");
/// ```
pub fn check_design<D: Design>(
    design: &D,
    settings: &CheckSettings,
) -> Result<CheckReport, ModelError> {
    settings.validate()?;
    let model = design.model();
    let set = design.terminal_set();
    // SC3 and SC5a differentiate W(x) along the flow; a parametrised branch
    // gives W(x, p) with p implicit in x.
    if let Some(b) = set.branches().iter().find(|b| b.n_param > 0) {
        return Err(ModelError::Unsupported {
            what: "checking a design with terminal parameters",
            reason: format!(
                "branch `{}` has {} parameters; check the same set and W in implicit branches \
                 (e.g. CarTerminalForm::Branches)",
                b.name, b.n_param
            ),
        });
    }
    let (nx, nu) = (model.nx(), model.nu());
    let tol = settings.tolerance;
    let mut rng = StdRng::seed_from_u64(settings.seed);
    let origin = vec![0.0; nx];
    let zero_u = vec![0.0; nu];

    let mut sc1 = ConditionReport::new(
        Condition::Sc1,
        tol,
        "origin in S; samples of S satisfy their branch constraints (closed by construction)",
    );
    sc1.record(-set.distance(&origin), &origin);
    let mut sc2 = ConditionReport::new(
        Condition::Sc2,
        tol,
        "L(0,0,0) = 0 and L >= m·min(|x|,|x|²); convexity of the extended velocity set not checked",
    );
    sc2.record(-design.running_cost(0.0, &origin, &zero_u).abs(), &origin);
    let mut sc3 = ConditionReport::new(
        Condition::Sc3,
        tol,
        "W >= 0 on samples of S, AD gradient finite and equal to central differences (C¹), W(0) = 0",
    );
    let origin_branch = set.nearest_branch(&origin).0;
    sc3.record(
        -design.terminal_cost(origin_branch, 0.0, &origin, &[]).abs(),
        &origin,
    );
    let mut sc5a = ConditionReport::new(
        Condition::Sc5a,
        tol,
        "W_t + ∇W·f(x, ũ) + L(x, ũ) <= 0 on samples of S (AD directional derivative)",
    );
    let mut sc5b = ConditionReport::new(
        Condition::Sc5b,
        tol,
        "distance to S at δ/4, δ/2, 3δ/4, δ along the auxiliary plan",
    );

    let lower = model.input_bounds().lower().to_vec();
    let upper = model.input_bounds().upper().to_vec();
    let mut u = vec![0.0; nu];
    let mut f = vec![0.0; nx];
    let mut ws = AdWorkspace::default();
    let mut w_val = [0.0];
    let mut z = vec![0.0; nx + 1];
    let mut grad = vec![0.0; nx + 1];
    let sim = DormandPrinceSettings {
        rtol: 1e-12,
        atol: 1e-12,
        ..DormandPrinceSettings::default()
    };

    for _ in 0..settings.samples {
        // SC2 on states anywhere.
        let x = sample_state(design, &mut rng, settings.radius);
        let mut l_min = f64::INFINITY;
        for k in 0..settings.input_samples.max(1) {
            sample_input(&lower, &upper, k, &mut rng, &mut u);
            l_min = l_min.min(design.running_cost(0.0, &x, &u));
        }
        let n = state_norm(model, &x);
        sc2.record(l_min - settings.m_scale * n.min(n * n), &x);

        // SC1, SC3, SC5a, SC5b on states of S.
        let xs = set.sample(&mut rng, settings.radius);
        let (branch, dist) = set.nearest_branch(&xs);
        let viol = (0..set.branches().len())
            .map(|b| set.constraint_violation(b, &xs))
            .fold(f64::INFINITY, f64::min);
        sc1.record(-dist.max(viol), &xs);

        let fun = TerminalCostFn { design, branch };
        z[0] = 0.0;
        z[1..].copy_from_slice(&xs);
        let w = design.terminal_cost(branch, 0.0, &xs, &[]);
        ws.jacobian(&fun, &z, &mut w_val, &mut grad);
        let grad_ok = grad.iter().all(|g| g.is_finite());
        sc3.record(if grad_ok { w } else { f64::NEG_INFINITY }, &xs);
        sc3.record(
            C1_THRESHOLD - gradient_mismatch(design, branch, &xs, &grad[1..]),
            &xs,
        );

        design.auxiliary_control(&xs, &mut u)?;
        model.rhs(0.0, &xs, &u, &mut f);
        let w_dot_along = grad[0] + grad[1..].iter().zip(&f).map(|(g, fi)| g * fi).sum::<f64>();
        sc5a.record(-(w_dot_along + design.running_cost(0.0, &xs, &u)), &xs);

        let plan = design.auxiliary_plan(&xs)?;
        let mut worst = 0.0f64;
        for q in 1..=4 {
            let s = settings.delta * f64::from(q) / 4.0;
            let xe = simulate_plan(model, 0.0, &xs, &truncate_plan(&plan, s), &sim)?;
            worst = worst.max(set.distance(&xe));
        }
        sc5b.record(-worst, &xs);
    }

    Ok(CheckReport {
        design: design.describe(),
        conditions: vec![sc1, sc2, sc3, sc5a, sc5b],
    })
}
