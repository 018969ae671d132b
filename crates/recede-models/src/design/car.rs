//! The paper's car-like vehicle design (Section 4.2), with the terminal set
//! completed by the lower family of semicircles and the terminal cost
//! derived again (see `docs/src/paper/car-terminal-cost.md`).

use std::f64::consts::{FRAC_PI_2, PI};

use rand::{Rng, RngCore};

use crate::design::{BranchInfo, Design, PlanBuffer, Segment, TerminalSet};
use crate::error::{ModelError, check_vector};
use crate::models::CarLike;
use crate::scalar::{Scalar, wrap, wrap_angle};
use crate::util::{argmin_1d, sample_radius};

/// The branches of the car's terminal set `S = S1 ∪ S2 ∪ S3`, with `S2` and
/// `S3` split by the sign of `y` so that every branch is smooth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CarBranch {
    /// `S1`: the negative x axis heading east, `(x ≤ 0, 0, 0)`.
    S1,
    /// `S2` upper: semicircles of radius `r ≥ Rmin` centred at `(0, r)`,
    /// left half-plane, driven anticlockwise (`c = +1/r`), `θ ∈ [−π, 0]`.
    S2Upper,
    /// `S2` lower: centred at `(0, −r)`, driven clockwise (`c = −1/r`),
    /// `θ ∈ [0, π]`. Missing from the paper's printed equation.
    S2Lower,
    /// `S3` upper: `x ≥ 0`, `y ≥ 2 Rmin`, heading west (`θ = π`).
    S3Upper,
    /// `S3` lower: `x ≥ 0`, `y ≤ −2 Rmin`, heading west.
    S3Lower,
}

impl CarBranch {
    /// All branches in index order.
    pub const ALL: [CarBranch; 5] = [
        CarBranch::S1,
        CarBranch::S2Upper,
        CarBranch::S2Lower,
        CarBranch::S3Upper,
        CarBranch::S3Lower,
    ];

    /// The branch's index in [`TerminalSet::branches`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The branch with index `i`.
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }
}

/// How the car's terminal set is split into smooth branches for the NLPs.
/// Both forms describe the same set with the same `W`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum CarTerminalForm {
    /// The five implicit branches of [`CarBranch`] (the paper's split).
    /// S2's heading equality has a vanishing gradient at the origin, where
    /// many plans end (LICQ fails there).
    #[default]
    Branches,
    /// `S1 ∪ S2` as one branch, the image of the arcs through the origin:
    /// terminal parameters the remaining turning angle `u = κ s ∈ [−π, π]`
    /// and arc length `s >= 0` with `|u| <= s/Rmin` (curvature within
    /// `1/Rmin`), `x = Γ(u, s)` (`u = 0` is S1); then S3 upper and S3
    /// lower. The equalities are `x − Γ(u, s) = 0` in effect, regular
    /// everywhere, and one branch replaces three.
    Curvature,
}

/// The branches of the curvature form, in index order.
const CURVATURE_BRANCHES: [BranchInfo; 3] = [
    BranchInfo {
        name: "S1+S2 (turn, arc length)",
        n_eq: 3,
        n_ineq: 3,
        n_param: 2,
    },
    CAR_BRANCHES[3],
    CAR_BRANCHES[4],
];

/// What a branch index of either form stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Piece {
    /// One of the paper's implicit branches.
    Implicit(CarBranch),
    /// The parametrised `S1 ∪ S2`.
    Arcs,
}

const CAR_BRANCHES: [BranchInfo; 5] = [
    BranchInfo {
        name: "S1",
        n_eq: 2,
        n_ineq: 2,
        n_param: 0,
    },
    BranchInfo {
        name: "S2 upper",
        n_eq: 1,
        n_ineq: 4,
        n_param: 0,
    },
    BranchInfo {
        name: "S2 lower",
        n_eq: 1,
        n_ineq: 4,
        n_param: 0,
    },
    BranchInfo {
        name: "S3 upper",
        n_eq: 1,
        n_ineq: 3,
        n_param: 0,
    },
    BranchInfo {
        name: "S3 lower",
        n_eq: 1,
        n_ineq: 3,
        n_param: 0,
    },
];

/// The car's terminal set for a minimum turning radius `Rmin`.
///
/// Smooth constraints per branch (`ineq <= 0`), with `ρ² = x² + y²`:
/// - S1: `y = 0`, `sin θ = 0`; `x <= 0`, `−cos θ <= 0`.
/// - S2 (both): `(x² − y²) sin θ − 2xy cos θ = 0` (θ ≡ 2 atan2(y, x), the
///   tangent of the circle through the origin centred on the y axis);
///   `x <= 0`, `−((x² − y²) cos θ + 2xy sin θ) <= 0` (same direction),
///   `±2 Rmin y − ρ² <= 0` (radius ≥ Rmin), `∓y <= 0` (upper / lower).
/// - S3: `sin θ = 0`; `−x <= 0`, `2 Rmin ∓ y <= 0`, `cos θ <= 0`.
///
/// In the [`CarTerminalForm::Curvature`] form `S1 ∪ S2` is one branch with
/// parameters `p = (u, s)`, the remaining turning angle `u = κ s` and arc
/// length `s` of the arc of curvature κ into the origin:
/// `x + s sinc u = 0`, `y − s u h(u) = 0` (`h(u) = (1 − cos u)/u²`),
/// `sin(θ + u) = 0`; `−cos(θ + u) <= 0`, `±u − s/Rmin <= 0`; bounds
/// `|u| <= π`, `s >= 0`.
///
/// ```
/// use recede_models::design::{CarBranch, CarTerminalForm, CarTerminalSet, TerminalSet};
/// let set = CarTerminalSet::new(1.0).unwrap().with_form(CarTerminalForm::Curvature);
/// assert_eq!(set.branches().len(), 3);
/// assert_eq!(set.branch_of(CarBranch::S2Upper), 0);
/// // (0, 2, π): the top of the upper unit semicircle, half a turn to go.
/// let pi = std::f64::consts::PI;
/// let mut p = [0.0; 2];
/// set.parameters_at(0, &[0.0, 2.0, pi], &mut p);
/// assert!((p[0] - pi).abs() < 1e-6 && (p[1] - pi).abs() < 1e-6);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarTerminalSet {
    r_min: f64,
    form: CarTerminalForm,
}

impl CarTerminalSet {
    /// The set for turning radius `r_min > 0`, in the paper's five branches.
    pub fn new(r_min: f64) -> Result<Self, ModelError> {
        Ok(Self {
            r_min: crate::error::check_positive("r_min", r_min)?,
            form: CarTerminalForm::Branches,
        })
    }

    /// The same set split into branches as `form` says.
    pub fn with_form(mut self, form: CarTerminalForm) -> Self {
        self.form = form;
        self
    }

    /// Minimum turning radius.
    pub fn r_min(&self) -> f64 {
        self.r_min
    }

    /// How the set is split into branches.
    pub fn form(&self) -> CarTerminalForm {
        self.form
    }

    /// The index of the branch that contains the paper's branch `b`.
    pub fn branch_of(&self, b: CarBranch) -> usize {
        match (self.form, b) {
            (CarTerminalForm::Branches, b) => b.index(),
            (CarTerminalForm::Curvature, CarBranch::S3Upper) => 1,
            (CarTerminalForm::Curvature, CarBranch::S3Lower) => 2,
            (CarTerminalForm::Curvature, _) => 0,
        }
    }

    fn piece(&self, branch: usize) -> Option<Piece> {
        match (self.form, branch) {
            (CarTerminalForm::Branches, b) => CarBranch::from_index(b).map(Piece::Implicit),
            (CarTerminalForm::Curvature, 0) => Some(Piece::Arcs),
            (CarTerminalForm::Curvature, 1) => Some(Piece::Implicit(CarBranch::S3Upper)),
            (CarTerminalForm::Curvature, 2) => Some(Piece::Implicit(CarBranch::S3Lower)),
            _ => None,
        }
    }

    /// Distance from `x` to the paper's branch `b`.
    fn implicit_distance(&self, b: CarBranch, x: &[f64]) -> f64 {
        let (px, py, th) = (x[0], x[1], x[2]);
        let rm = self.r_min;
        match b {
            CarBranch::S1 => (px.max(0.0).powi(2) + py * py + wrap(th).powi(2)).sqrt(),
            CarBranch::S2Lower => nearest_s2_lower(rm, px, py, th).0,
            CarBranch::S2Upper => nearest_s2_lower(rm, px, -py, -th).0,
            CarBranch::S3Upper | CarBranch::S3Lower => {
                let sy = if b == CarBranch::S3Upper { py } else { -py };
                (px.min(0.0).powi(2) + (sy - 2.0 * rm).min(0.0).powi(2) + wrap(th - PI).powi(2))
                    .sqrt()
            }
        }
    }

    /// The paper's branch nearest `x` and its distance (either form: the
    /// auxiliary strategy is defined per paper branch).
    fn nearest_implicit(&self, x: &[f64]) -> (CarBranch, f64) {
        CarBranch::ALL
            .iter()
            .map(|&b| (b, self.implicit_distance(b, x)))
            .fold((CarBranch::S1, f64::INFINITY), |a, c| {
                if c.1 < a.1 { c } else { a }
            })
    }

    /// A lower bound on the planar distance from `(px, py)` to the positions
    /// of `piece`: exact for S1 and S3; for S2 (and the arcs) the distance to
    /// the half-plane `x <= 0` outside the discs of radius Rmin centred on
    /// `(0, ±Rmin)`, or 0 on S1's axis.
    fn planar_distance(&self, piece: Piece, px: f64, py: f64) -> f64 {
        let rm = self.r_min;
        let outside_discs = |px: f64, py: f64| {
            if px > 0.0 {
                return px;
            }
            let c = if py >= 0.0 { rm } else { -rm };
            (rm - px.hypot(py - c)).max(0.0)
        };
        match piece {
            Piece::Implicit(CarBranch::S1) => px.max(0.0).hypot(py),
            Piece::Implicit(CarBranch::S2Upper) => {
                if py < 0.0 {
                    px.max(0.0).hypot(py)
                } else {
                    outside_discs(px, py)
                }
            }
            Piece::Implicit(CarBranch::S2Lower) => {
                if py > 0.0 {
                    px.max(0.0).hypot(py)
                } else {
                    outside_discs(px, py)
                }
            }
            Piece::Arcs => outside_discs(px, py).min(px.max(0.0).hypot(py)),
            Piece::Implicit(b @ (CarBranch::S3Upper | CarBranch::S3Lower)) => {
                let sy = if b == CarBranch::S3Upper { py } else { -py };
                (-px).max(0.0).hypot((2.0 * rm - sy).max(0.0))
            }
        }
    }

    /// `(κ, s)` of the arc point nearest `x` among S1, S2 upper, S2 lower.
    fn arc_parameters(&self, x: &[f64]) -> (f64, f64) {
        let (px, py, th) = (x[0], x[1], x[2]);
        let s1 = self.implicit_distance(CarBranch::S1, x);
        let (dl, rl, bl) = nearest_s2_lower(self.r_min, px, py, th);
        let (du, ru, bu) = nearest_s2_lower(self.r_min, px, -py, -th);
        if s1 <= dl.min(du) || (rl * bl == 0.0 && ru * bu == 0.0) {
            (0.0, (-px).max(0.0))
        } else if dl <= du {
            (-1.0 / rl, rl * bl)
        } else {
            (1.0 / ru, ru * bu)
        }
    }
}

/// The point of the lower S2 family nearest `(x, y, θ)`: points
/// `r (−sin β, cos β − 1)` with heading β, `β ∈ [0, π]`, `r ≥ Rmin`; for
/// fixed β the best `r` is a clamped projection, then minimise over β.
/// Returns `(distance, r, β)`.
fn nearest_s2_lower(r_min: f64, x: f64, y: f64, th: f64) -> (f64, f64, f64) {
    let radius = |b: f64| {
        let (wx, wy) = (-b.sin(), b.cos() - 1.0);
        let w2 = wx * wx + wy * wy;
        if w2 > 0.0 {
            ((x * wx + y * wy) / w2).max(r_min)
        } else {
            0.0
        }
    };
    let (b, d2) = argmin_1d(
        |b| {
            let (wx, wy) = (-b.sin(), b.cos() - 1.0);
            let r = radius(b);
            let da = wrap(th - b);
            (x - r * wx).powi(2) + (y - r * wy).powi(2) + da * da
        },
        0.0,
        PI,
        721,
    );
    (d2.sqrt(), radius(b), b)
}

/// `sin u / u`, by its Taylor series near 0.
fn sinc<S: Scalar>(u: S) -> S {
    if u.value().abs() < 0.1 {
        let u2 = u * u;
        S::one()
            - u2 * (S::cst(1.0 / 6.0)
                - u2 * (S::cst(1.0 / 120.0) - u2 * (S::cst(1.0 / 5040.0) - u2 / 362_880.0)))
    } else {
        u.sin() / u
    }
}

/// `(u − sin u) / u³`, by its Taylor series near 0 (even in `u`).
fn g_arc<S: Scalar>(u: S) -> S {
    if u.value().abs() < 0.1 {
        let u2 = u * u;
        S::cst(1.0 / 6.0)
            - u2 * (S::cst(1.0 / 120.0)
                - u2 * (S::cst(1.0 / 5040.0) - u2 * (S::cst(1.0 / 362_880.0) - u2 / 39_916_800.0)))
    } else {
        (u - u.sin()) / (u * u * u)
    }
}

/// The arc constraints of the curvature form at `x` with `p = (u, s)`:
/// `u = κ s` the remaining turning angle, `s` the remaining arc length.
/// With `u` rather than κ as the parameter nothing is undetermined at the
/// origin: `|κ| <= 1/Rmin` becomes `|u| <= s/Rmin`, which forces `u = 0` at
/// `s = 0` (κ would be free there, a flat direction of the NLP).
fn arc_constraints<S: Scalar>(r_min: f64, x: &[S], p: &[S], eq: &mut [S], ineq: &mut [S]) {
    let (u, s) = (p[0], p[1]);
    let half = sinc(u * 0.5);
    // x = −sin(u)/κ = −s sinc u; y = (1 − cos u)/κ = s u h(u), with
    // h(u) = (1 − cos u)/u² = sinc(u/2)²/2 (no cancellation).
    eq[0] = x[0] + s * sinc(u);
    eq[1] = x[1] - s * u * half * half * 0.5;
    let a = x[2] + u;
    eq[2] = a.sin();
    ineq[0] = -a.cos();
    ineq[1] = u - s / r_min;
    ineq[2] = -u - s / r_min;
}

/// `W` on the arc with remaining turning angle `u` and length `s`:
/// `∫ (x² + y² + θ²) dt` at speed `V`, `= (6 s³ g(u) + s u²) / (3V)` with
/// `g(u) = (u − sin u)/u³`; `s³/(3V) = −x³/(3V)` on S1 (`u = 0`).
fn w_arc<S: Scalar>(vmax: f64, u: S, s: S) -> S {
    let s = if s.value() > 0.0 { s } else { S::zero() };
    (s * s * s * g_arc(u) * 6.0 + s * u * u) / (3.0 * vmax)
}

impl TerminalSet for CarTerminalSet {
    fn branches(&self) -> &[BranchInfo] {
        match self.form {
            CarTerminalForm::Branches => &CAR_BRANCHES,
            CarTerminalForm::Curvature => &CURVATURE_BRANCHES,
        }
    }

    fn branch_constraints<S: Scalar>(
        &self,
        branch: usize,
        x: &[S],
        p: &[S],
        eq: &mut [S],
        ineq: &mut [S],
    ) {
        let (px, py) = (x[0], x[1]);
        let (s, c) = x[2].sin_cos();
        let rm = self.r_min;
        match self.piece(branch) {
            Some(Piece::Arcs) => arc_constraints(rm, x, p, eq, ineq),
            Some(Piece::Implicit(CarBranch::S1)) => {
                eq[0] = py;
                eq[1] = s;
                ineq[0] = px;
                ineq[1] = -c;
            }
            Some(Piece::Implicit(b @ (CarBranch::S2Upper | CarBranch::S2Lower))) => {
                let sign = if b == CarBranch::S2Upper { 1.0 } else { -1.0 };
                let a = px * px - py * py;
                let b2 = px * py * 2.0;
                eq[0] = a * s - b2 * c;
                ineq[0] = px;
                ineq[1] = -(a * c + b2 * s);
                ineq[2] = py * (2.0 * rm * sign) - (px * px + py * py);
                ineq[3] = -py * sign;
            }
            Some(Piece::Implicit(b @ (CarBranch::S3Upper | CarBranch::S3Lower))) => {
                let sign = if b == CarBranch::S3Upper { 1.0 } else { -1.0 };
                eq[0] = s;
                ineq[0] = -px;
                ineq[1] = S::cst(2.0 * rm) - py * sign;
                ineq[2] = c;
            }
            None => {}
        }
    }

    fn parameter_bounds(&self, _branch: usize, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&[-PI, 0.0]);
        upper.copy_from_slice(&[PI, f64::INFINITY]);
    }

    fn parameters_at(&self, branch: usize, x: &[f64], p: &mut [f64]) {
        if self.piece(branch) == Some(Piece::Arcs) {
            let (kappa, s) = self.arc_parameters(x);
            p.copy_from_slice(&[kappa * s, s]);
        }
    }

    fn branch_distance(&self, branch: usize, x: &[f64]) -> f64 {
        match self.piece(branch) {
            Some(Piece::Implicit(b)) => self.implicit_distance(b, x),
            Some(Piece::Arcs) => [CarBranch::S1, CarBranch::S2Upper, CarBranch::S2Lower]
                .iter()
                .map(|&b| self.implicit_distance(b, x))
                .fold(f64::INFINITY, f64::min),
            None => f64::INFINITY,
        }
    }

    fn sample(&self, rng: &mut dyn RngCore, radius: f64) -> Vec<f64> {
        let rm = self.r_min;
        if rng.random_bool(0.05) {
            return vec![0.0, 0.0, 0.0];
        }
        match rng.random_range(0..5) {
            0 => vec![-sample_radius(rng, radius), 0.0, 0.0],
            k @ (1 | 2) => {
                let r = rm + (0.5 * radius - rm).max(0.0) * rng.random::<f64>();
                let b = if rng.random_bool(0.3) {
                    PI * 10f64.powf(-3.0 * rng.random::<f64>())
                } else {
                    PI * rng.random::<f64>()
                };
                let (x, y) = (-r * b.sin(), r * (b.cos() - 1.0));
                if k == 2 {
                    vec![x, y, b]
                } else {
                    vec![x, -y, wrap(-b)]
                }
            }
            k => {
                let x = radius * rng.random::<f64>();
                let y = 2.0 * rm + (radius - 2.0 * rm).max(0.0) * rng.random::<f64>();
                vec![x, if k == 3 { y } else { -y }, PI]
            }
        }
    }
}

/// `β − sin β`, by its Taylor series for small β (no cancellation).
fn beta_minus_sin<S: Scalar>(b: S) -> S {
    if b.value().abs() < 0.1 {
        let b2 = b * b;
        b * b2
            * (S::cst(1.0 / 6.0)
                - b2 * (S::cst(1.0 / 120.0) - b2 * (S::cst(1.0 / 5040.0) - b2 / 362_880.0)))
    } else {
        b - b.sin()
    }
}

/// Design parameters for the [`CarLike`] vehicle: `T = 2π Rmin / vmax`,
/// [`CarTerminalSet`], `L = x² + y² + θ²` (θ wrapped to `[−π, π]`), and `W`
/// the cost-to-go of the auxiliary strategy (full speed along the arcs and
/// lines of Fig. 3), in closed form per branch (`V = vmax`):
/// - S1: `W = −x³ / (3V)`;
/// - S2: `W = r (6 r² (β − sin β) + β³) / (3V)`, `r = ρ² / (2|y|)`, β the
///   remaining turning angle (`θ` on the lower family, `−θ` on the upper);
///   equal to the paper's formula (2) on the lower family;
/// - S3: `W = (x³ + 3x (y² + π²) + 6π r³ + π³ r) / (3V)`, `r = |y| / 2`
///   (the paper's S3 formula is wrong as printed).
///
/// ```
/// use recede_models::design::{CarBranch, CarDesign, Design};
/// use recede_models::CarLike;
/// let d = CarDesign::new(CarLike::unit());
/// // On S1 at x = −3: ∫ x² dt while driving in at unit speed.
/// let w = d.terminal_cost(CarBranch::S1.index(), 0.0, &[-3.0, 0.0, 0.0], &[]);
/// assert!((w - 9.0).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CarDesign {
    model: CarLike,
    horizon: f64,
    set: CarTerminalSet,
    membership_tol: f64,
}

impl CarDesign {
    /// The paper's design for `model`.
    pub fn new(model: CarLike) -> Self {
        let r_min = model.r_min();
        Self {
            horizon: 2.0 * PI * r_min / model.vmax(),
            set: CarTerminalSet {
                r_min,
                form: CarTerminalForm::Branches,
            },
            model,
            membership_tol: 1e-6,
        }
    }

    /// Sets the horizon `T > 0`.
    pub fn with_horizon(mut self, horizon: f64) -> Result<Self, ModelError> {
        self.horizon = crate::error::check_positive("horizon", horizon)?;
        Ok(self)
    }

    /// Splits the terminal set into NLP branches as `form` says (the set and
    /// `W` are the same).
    pub fn with_terminal_form(mut self, form: CarTerminalForm) -> Self {
        self.set.form = form;
        self
    }

    /// Sets how far from `S` a state may be for the auxiliary strategy to
    /// accept it (default 1e-6).
    pub fn with_membership_tolerance(mut self, tol: f64) -> Result<Self, ModelError> {
        self.membership_tol = crate::error::check_positive("membership_tol", tol)?;
        Ok(self)
    }
}

/// `W` on the lower S2 family at `(x, y, θ)` (zero at and above the x axis,
/// where the family has only the origin).
fn w_s2_lower<S: Scalar>(vmax: f64, x: S, y: S, th: S) -> S {
    let yy = -y;
    if yy.value() <= 0.0 {
        return S::zero();
    }
    let r = (x * x + y * y) / (yy * 2.0);
    // β ∈ [0, π] on the branch. Off it β may be negative, where the formula
    // is odd in β and would run to −∞ as r grows; |β| keeps W >= 0 (and is
    // C² there: W ~ |β|³ near β = 0), so an NLP cannot exploit it.
    let b = (wrap_angle(th - FRAC_PI_2) + FRAC_PI_2).abs();
    r * (r * r * beta_minus_sin(b) * 6.0 + b * b * b) / (3.0 * vmax)
}

/// `W` on the upper S3 branch (`y >= 2 Rmin`): drive west to the y axis,
/// then the upper semicircle of radius `y / 2`.
fn w_s3_upper<S: Scalar>(vmax: f64, x: S, y: S) -> S {
    let r = y * 0.5;
    (x * x * x + x * (y * y + PI * PI) * 3.0 + r * r * r * (6.0 * PI) + r * PI.powi(3))
        / (3.0 * vmax)
}

impl Design for CarDesign {
    type Model = CarLike;
    type Set = CarTerminalSet;

    fn describe(&self) -> String {
        match self.set.form {
            CarTerminalForm::Branches => "car/paper (exact, W derived again)".to_string(),
            CarTerminalForm::Curvature => {
                "car/curvature (paper's S and W, S1+S2 parametrised by turning angle and arc length)"
                    .to_string()
            }
        }
    }

    fn model(&self) -> &CarLike {
        &self.model
    }

    fn horizon(&self) -> f64 {
        self.horizon
    }

    fn terminal_set(&self) -> &CarTerminalSet {
        &self.set
    }

    fn running_cost<S: Scalar>(&self, _t: S, x: &[S], _u: &[S]) -> S {
        let th = wrap_angle(x[2]);
        x[0] * x[0] + x[1] * x[1] + th * th
    }

    fn terminal_cost<S: Scalar>(&self, branch: usize, _t: S, x: &[S], p: &[S]) -> S {
        let v = self.model.vmax();
        let paper = match self.set.piece(branch) {
            Some(Piece::Arcs) => return w_arc(v, p[0], p[1]),
            Some(Piece::Implicit(b)) => Some(b),
            None => None,
        };
        match paper {
            Some(CarBranch::S1) => {
                let m = -x[0];
                if m.value() > 0.0 {
                    m * m * m / (3.0 * v)
                } else {
                    S::zero()
                }
            }
            Some(CarBranch::S2Lower) => w_s2_lower(v, x[0], x[1], x[2]),
            Some(CarBranch::S2Upper) => w_s2_lower(v, x[0], -x[1], -x[2]),
            Some(CarBranch::S3Upper) => w_s3_upper(v, x[0], x[1]),
            Some(CarBranch::S3Lower) => w_s3_upper(v, x[0], -x[1]),
            None => S::cst(f64::NAN),
        }
    }

    /// At rest the car keeps its curvature: `(0, c_last)`.
    fn rest_control(&self, last: &[f64], u: &mut [f64]) {
        u[0] = 0.0;
        u[1] = last.get(1).copied().unwrap_or(0.0);
    }

    /// The car moves at most `vmax · horizon` in the plane: a branch whose
    /// planar shadow is farther is out of reach.
    fn branch_reachable(&self, branch: usize, x: &[f64], horizon: f64) -> bool {
        let reach = self.model.vmax() * horizon;
        match self.set.piece(branch) {
            Some(piece) => self.set.planar_distance(piece, x[0], x[1]) <= reach * (1.0 + 1e-12),
            None => false,
        }
    }

    fn auxiliary_plan(&self, x: &[f64]) -> Result<Vec<Segment>, ModelError> {
        let mut plan = PlanBuffer::default();
        self.auxiliary_plan_into(x, &mut plan)?;
        Ok(plan.to_vec())
    }

    fn auxiliary_plan_into(&self, x: &[f64], plan: &mut PlanBuffer) -> Result<(), ModelError> {
        check_vector("state", x, 3)?;
        plan.clear();
        let v = self.model.vmax();
        let cmax = self.model.cmax();
        let (px, py) = (x[0], x[1]);
        let at_origin = px.hypot(py).hypot(wrap(x[2])) <= self.membership_tol;
        if at_origin {
            return Ok(());
        }
        let (branch, dist) = self.set.nearest_implicit(x);
        if dist > self.membership_tol {
            return Err(ModelError::OutOfDomain {
                what: "car auxiliary strategy",
                state: x.to_vec(),
                reason: format!(
                    "distance {dist:.3e} to S exceeds {:.1e}",
                    self.membership_tol
                ),
            });
        }
        // Segments of zero length are left out.
        let mut segment = |duration: f64, control: [f64; 2]| {
            if duration > 0.0 {
                plan.push(duration, &control);
            }
        };
        let arc = |r: f64, beta: f64, turn_left: bool| {
            let c = (if turn_left { 1.0 } else { -1.0 } / r).clamp(-cmax, cmax);
            (r * beta / v, [v, c])
        };
        let straight = |d: f64| (d.max(0.0) / v, [v, 0.0]);
        match branch {
            CarBranch::S1 => {
                let (d, u) = straight(-px);
                segment(d, u);
            }
            CarBranch::S2Lower => {
                let r = (px * px + py * py) / (-2.0 * py);
                let b = (wrap(x[2] - FRAC_PI_2) + FRAC_PI_2).clamp(0.0, PI);
                let (d, u) = arc(r, b, false);
                segment(d, u);
            }
            CarBranch::S2Upper => {
                let r = (px * px + py * py) / (2.0 * py);
                let b = (FRAC_PI_2 - wrap(x[2] + FRAC_PI_2)).clamp(0.0, PI);
                let (d, u) = arc(r, b, true);
                segment(d, u);
            }
            CarBranch::S3Upper | CarBranch::S3Lower => {
                let (d, u) = straight(px);
                segment(d, u);
                let (r, left) = match branch {
                    CarBranch::S3Upper => (0.5 * py, true),
                    _ => (-0.5 * py, false),
                };
                let (d, u) = arc(r, PI, left);
                segment(d, u);
            }
        }
        Ok(())
    }
}
