//! The data of an OCP-structured QP: sizes fixed, values overwritten in
//! place between solves.

use crate::dims::OcpQpDims;
use crate::error::QpError;

/// One stage's data, row-major; `v = (u, x)`.
#[derive(Debug, Clone, PartialEq)]
pub struct StageData {
    /// `A_k` (`nx[k+1] × nx[k]`; empty at the terminal stage).
    pub a: Vec<f64>,
    /// `B_k` (`nx[k+1] × nu[k]`).
    pub b: Vec<f64>,
    /// `b_k` (`nx[k+1]`).
    pub c: Vec<f64>,
    /// The cost Hessian over `v` (`nv × nv`, symmetric, both triangles).
    pub h: Vec<f64>,
    /// The cost gradient over `v`.
    pub g: Vec<f64>,
    /// General constraint matrix `C_k` over `v` (`ng × nv`).
    pub d: Vec<f64>,
    /// Lower bounds of `C_k v` (`-∞` allowed).
    pub lg: Vec<f64>,
    /// Upper bounds of `C_k v` (`+∞` allowed).
    pub ug: Vec<f64>,
    /// Per row of `C_k`: the weight `ρ` of an l1 penalty on its violation
    /// (`lg − s_l ≤ C_k v ≤ ug + s_u`, `s ≥ 0`, cost `ρ (s_l + s_u)`);
    /// `+∞`, the default, keeps the row hard. A soft row cannot make the
    /// QP infeasible, and its multipliers stay within `[0, ρ]`.
    pub penalty: Vec<f64>,
    /// Lower bounds of `v` (`-∞` allowed).
    pub lb: Vec<f64>,
    /// Upper bounds of `v` (`+∞` allowed).
    pub ub: Vec<f64>,
}

/// A mutable view of one stage's data: the slices can be written, not
/// resized.
pub struct StageMut<'a> {
    /// See [`StageData::a`].
    pub a: &'a mut [f64],
    /// See [`StageData::b`].
    pub b: &'a mut [f64],
    /// See [`StageData::c`].
    pub c: &'a mut [f64],
    /// See [`StageData::h`].
    pub h: &'a mut [f64],
    /// See [`StageData::g`].
    pub g: &'a mut [f64],
    /// See [`StageData::d`].
    pub d: &'a mut [f64],
    /// See [`StageData::lg`].
    pub lg: &'a mut [f64],
    /// See [`StageData::ug`].
    pub ug: &'a mut [f64],
    /// See [`StageData::penalty`].
    pub penalty: &'a mut [f64],
    /// See [`StageData::lb`].
    pub lb: &'a mut [f64],
    /// See [`StageData::ub`].
    pub ub: &'a mut [f64],
}

/// `min Σ_k ½ v_kᵀ H_k v_k + g_kᵀ v_k` over `v_k = (u_k, x_k)`, subject to
/// `x_{k+1} = A_k x_k + B_k u_k + b_k`, `lb_k ≤ v_k ≤ ub_k` and
/// `lg_k ≤ C_k v_k ≤ ug_k`. Created with zero matrices and infinite bounds.
///
/// ```
/// use recede_riccati::{OcpQp, OcpQpDims};
/// let mut qp = OcpQp::new(OcpQpDims::uniform(10, 1, 1, 0).unwrap());
/// for k in 0..10 {
///     let s = qp.stage_mut(k);
///     s.b[0] = 1.0; // x_{k+1} = x_k + u_k (A below)
///     s.h[0] = 1.0; // ½ u²
///     if k > 0 {
///         s.a[0] = 1.0;
///         s.h[3] = 1.0; // ½ x²
///     }
/// }
/// assert!(qp.validate().is_ok());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    dims: OcpQpDims,
    stages: Vec<StageData>,
}

impl OcpQp {
    /// Zero data of the given sizes, bounds infinite.
    pub fn new(dims: OcpQpDims) -> Self {
        let n = dims.horizon();
        let stages = (0..=n)
            .map(|k| {
                let (nx, nu, nv, ng) = (dims.nx(k), dims.nu(k), dims.nv(k), dims.ng(k));
                let nx1 = if k < n { dims.nx(k + 1) } else { 0 };
                StageData {
                    a: vec![0.0; nx1 * nx],
                    b: vec![0.0; nx1 * nu],
                    c: vec![0.0; nx1],
                    h: vec![0.0; nv * nv],
                    g: vec![0.0; nv],
                    d: vec![0.0; ng * nv],
                    lg: vec![f64::NEG_INFINITY; ng],
                    ug: vec![f64::INFINITY; ng],
                    penalty: vec![f64::INFINITY; ng],
                    lb: vec![f64::NEG_INFINITY; nv],
                    ub: vec![f64::INFINITY; nv],
                }
            })
            .collect();
        Self { dims, stages }
    }

    /// The sizes.
    pub fn dims(&self) -> &OcpQpDims {
        &self.dims
    }

    /// Stage `k`'s data.
    pub fn stage(&self, k: usize) -> &StageData {
        &self.stages[k]
    }

    /// Stage `k`'s data, writable in place.
    pub fn stage_mut(&mut self, k: usize) -> StageMut<'_> {
        let s = &mut self.stages[k];
        StageMut {
            a: &mut s.a,
            b: &mut s.b,
            c: &mut s.c,
            h: &mut s.h,
            g: &mut s.g,
            d: &mut s.d,
            lg: &mut s.lg,
            ug: &mut s.ug,
            penalty: &mut s.penalty,
            lb: &mut s.lb,
            ub: &mut s.ub,
        }
    }

    /// Checks every value: matrices and vectors finite, bounds not NaN and
    /// not empty (`lower <= upper`, neither `+∞` below nor `−∞` above),
    /// penalties positive (`+∞` allowed).
    pub fn validate(&self) -> Result<(), QpError> {
        for (k, s) in self.stages.iter().enumerate() {
            let finite = [
                ("A", &s.a),
                ("B", &s.b),
                ("b", &s.c),
                ("H", &s.h),
                ("g", &s.g),
                ("C", &s.d),
            ];
            for (what, v) in finite {
                if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                    return Err(QpError::NonFinite {
                        what,
                        stage: k,
                        index,
                        value: v[index],
                    });
                }
            }
            if let Some(index) = s.penalty.iter().position(|&p| p.is_nan() || p <= 0.0) {
                return Err(QpError::InvalidPenalty {
                    stage: k,
                    index,
                    value: s.penalty[index],
                });
            }
            for (what, lo, hi) in [
                ("box bounds", &s.lb, &s.ub),
                ("constraint bounds", &s.lg, &s.ug),
            ] {
                for (index, (&l, &u)) in lo.iter().zip(hi.iter()).enumerate() {
                    if l.is_nan()
                        || u.is_nan()
                        || l > u
                        || l == f64::INFINITY
                        || u == f64::NEG_INFINITY
                    {
                        return Err(QpError::EmptyBounds {
                            what,
                            stage: k,
                            index,
                            lower: l,
                            upper: u,
                        });
                    }
                }
            }
        }
        Ok(())
    }
}
