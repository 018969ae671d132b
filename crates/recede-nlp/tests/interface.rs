//! The derivative checker passes on exact derivatives and fails on planted
//! errors; malformed problems and settings are typed errors.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_nlp::examples::Hs071;
use recede_nlp::{
    CheckOptions, CommonSettings, EvalError, Nlp, NlpDims, NlpError, NlpProblemData,
    ProblemDataCache, SolveError, check_derivatives, validate,
};

/// HS071 with changes planted: a wrong Jacobian value, a Hessian entry
/// dropped from the structure, or broken static data.
#[derive(Default)]
struct Planted {
    inner: Hs071,
    wrong_jacobian: bool,
    drop_hessian_entry: bool,
    inverted_bound: bool,
    upper_triangle: bool,
    duplicate: bool,
    nan_start: bool,
}

impl Nlp for Planted {
    fn dims(&self) -> NlpDims {
        let mut d = self.inner.dims();
        if self.drop_hessian_entry {
            d.nnz_hessian -= 1;
        }
        d
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.inner.variable_bounds(l, u);
        if self.inverted_bound {
            l[2] = 6.0;
        }
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.inner.constraint_bounds(l, u);
    }
    fn initial_point(&self, z: &mut [f64]) {
        self.inner.initial_point(z);
        if self.nan_start {
            z[1] = f64::NAN;
        }
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        self.inner.jacobian_structure(r, c);
        if self.duplicate {
            c[1] = c[0];
        }
    }
    fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        let mut rr = [0; 10];
        let mut cc = [0; 10];
        self.inner.hessian_structure(&mut rr, &mut cc);
        if self.upper_triangle {
            std::mem::swap(&mut rr[1], &mut cc[1]);
        }
        // Dropping entry 4, (2, 1), hides λ1 x1 x4.
        let keep = (0..10).filter(|&k| !(self.drop_hessian_entry && k == 4));
        for (slot, k) in keep.enumerate() {
            r[slot] = rr[k];
            c[slot] = cc[k];
        }
    }
    fn objective(&mut self, z: &[f64]) -> Result<f64, EvalError> {
        self.inner.objective(z)
    }
    fn gradient(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.inner.gradient(z, g)
    }
    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.inner.constraints(z, g)
    }
    fn jacobian_values(&mut self, z: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        self.inner.jacobian_values(z, v)?;
        if self.wrong_jacobian {
            v[5] *= 1.01;
        }
        Ok(())
    }
    fn hessian_values(
        &mut self,
        z: &[f64],
        s: f64,
        l: &[f64],
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        let mut full = [0.0; 10];
        self.inner.hessian_values(z, s, l, &mut full)?;
        let keep = (0..10).filter(|&k| !(self.drop_hessian_entry && k == 4));
        for (slot, k) in keep.enumerate() {
            v[slot] = full[k];
        }
        Ok(())
    }
}

const Z: [f64; 4] = [1.3, 4.1, 3.7, 1.9];
const LAMBDA: [f64; 2] = [0.4, -1.1];

#[test]
fn exact_derivatives_pass() {
    let r = check_derivatives(&mut Hs071::new(), &Z, &LAMBDA, &CheckOptions::default()).unwrap();
    assert!(r.passed(), "{r}");
    assert!(
        r.jacobian.unwrap().error < 1e-8 && r.hessian.unwrap().error < 1e-8,
        "{r}"
    );
}

#[test]
fn a_planted_wrong_jacobian_entry_is_reported() {
    let mut p = Planted {
        wrong_jacobian: true,
        ..Default::default()
    };
    let r = check_derivatives(&mut p, &Z, &LAMBDA, &CheckOptions::default()).unwrap();
    assert!(!r.passed(), "{r}");
    let e = r.jacobian.unwrap();
    assert_eq!((e.row, e.col), (1, 1)); // entry 5 is dg2/dx2
    assert!(r.to_string().contains("FAILED"));
}

#[test]
fn a_nonzero_outside_the_declared_sparsity_is_reported() {
    let mut p = Planted {
        drop_hessian_entry: true,
        ..Default::default()
    };
    let r = check_derivatives(&mut p, &Z, &LAMBDA, &CheckOptions::default()).unwrap();
    assert!(!r.passed(), "{r}");
    assert_eq!(r.hessian_missing.len(), 1, "{r}");
    assert_eq!((r.hessian_missing[0].row, r.hessian_missing[0].col), (2, 1));
}

#[test]
fn malformed_problems_are_rejected() {
    type Expect = fn(&NlpError) -> bool;
    let cases: [(Planted, Expect); 4] = [
        (
            Planted {
                inverted_bound: true,
                ..Default::default()
            },
            |e| matches!(e, NlpError::InvalidBounds { index: 2, .. }),
        ),
        (
            Planted {
                upper_triangle: true,
                ..Default::default()
            },
            |e| {
                matches!(
                    e,
                    NlpError::InvalidStructure {
                        what: "Hessian",
                        ..
                    }
                )
            },
        ),
        (
            Planted {
                duplicate: true,
                ..Default::default()
            },
            |e| {
                matches!(
                    e,
                    NlpError::InvalidStructure {
                        what: "Jacobian",
                        index: 1,
                        ..
                    }
                )
            },
        ),
        (
            Planted {
                nan_start: true,
                ..Default::default()
            },
            |e| {
                matches!(
                    e,
                    NlpError::NonFinite {
                        what: "initial point",
                        index: 1,
                        value,
                    } if value.is_nan()
                )
            },
        ),
    ];
    for (p, expected) in cases {
        let e = validate(&p).unwrap_err();
        assert!(expected(&e), "{e}");
        assert!(!e.to_string().is_empty());
    }
    assert!(validate(&Hs071::new()).is_ok());
    malformed_problems_are_rejected_by_a_cache_that_held_a_good_one();
    let e = check_derivatives(
        &mut Hs071::new(),
        &Z[..3],
        &LAMBDA,
        &CheckOptions::default(),
    )
    .unwrap_err();
    assert_eq!(
        e,
        NlpError::DimensionMismatch {
            what: "z",
            expected: 4,
            got: 3
        }
    );
}

#[test]
fn max_violation_measures_bounds_and_constraints() {
    let data = NlpProblemData::read(&Hs071::new()).unwrap();
    let mut g = [0.0; 2];
    let z = [1.0, 5.0, 5.0, 1.0];
    Hs071::new().constraints(&z, &mut g).unwrap();
    // g = (25, 52): the equality Σx² = 40 is off by 12.
    assert!((data.max_violation(&z, &g) - 12.0).abs() < 1e-12);
    assert!((data.max_violation(&[0.5, 5.0, 5.0, 1.0], &[25.0, 40.0]) - 0.5).abs() < 1e-12);
}

#[test]
fn invalid_common_settings_are_rejected_by_name() {
    assert!(CommonSettings::default().validate().is_ok());
    let e = CommonSettings::default()
        .with_tolerance(-1.0)
        .validate()
        .unwrap_err();
    assert!(
        matches!(&e, SolveError::InvalidSetting { name, .. } if name == "tolerance"),
        "{e}"
    );
    assert!(
        CommonSettings::default()
            .with_max_iterations(0)
            .validate()
            .is_err()
    );
    assert!(
        CommonSettings {
            tolerance: f64::NAN,
            ..Default::default()
        }
        .validate()
        .is_err()
    );
}

#[test]
fn hs071_optimum_is_consistent() {
    let mut nlp = Hs071::new();
    let x = Hs071::MINIMISER;
    let f = nlp.objective(&x).unwrap();
    assert!((f - Hs071::OPTIMAL_VALUE).abs() < 1e-6, "{f}");
    let mut g = [0.0; 2];
    nlp.constraints(&x, &mut g).unwrap();
    assert!(
        (g[0] - 25.0).abs() < 1e-5 && (g[1] - 40.0).abs() < 1e-5,
        "{g:?}"
    );
}

/// A cache refreshed with one problem after another reports each broken
/// one as `validate` does (a changed structure of the same size is checked
/// again), and holds exactly what `NlpProblemData::read` reads of the good
/// ones.
fn malformed_problems_are_rejected_by_a_cache_that_held_a_good_one() {
    let mut cache = ProblemDataCache::default();
    let good = Planted::default();
    let read = NlpProblemData::read(&good).unwrap();
    assert_eq!(cache.refresh(&good).unwrap(), &read);
    let broken = [
        Planted {
            inverted_bound: true,
            ..Default::default()
        },
        Planted {
            upper_triangle: true,
            ..Default::default()
        },
        Planted {
            duplicate: true,
            ..Default::default()
        },
        Planted {
            nan_start: true,
            ..Default::default()
        },
    ];
    for p in &broken {
        assert_eq!(
            p.dims(),
            good.dims(),
            "same sizes: only the contents differ"
        );
        let e = cache.refresh(p).unwrap_err();
        assert_eq!(e.to_string(), validate(p).unwrap_err().to_string());
        assert_eq!(cache.refresh(&good).unwrap(), &read);
    }
}
