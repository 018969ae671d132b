//! Box bounds `lower <= u <= upper` on the inputs.

use crate::error::{ModelError, check_vector};

/// A box `{u : lower[i] <= u[i] <= upper[i]}`; infinite ends are allowed,
/// NaN and inverted or empty boxes are not.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxBounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl BoxBounds {
    /// Creates a box, rejecting NaN entries, mismatched lengths and
    /// `lower > upper`.
    ///
    /// ```
    /// use recede_models::BoxBounds;
    /// let b = BoxBounds::new(vec![0.0, -1.0], vec![1.0, 1.0]).unwrap();
    /// assert!(b.contains(&[0.5, 0.0]));
    /// assert!(BoxBounds::new(vec![1.0], vec![0.0]).is_err());
    /// ```
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, ModelError> {
        if lower.len() != upper.len() {
            return Err(ModelError::DimensionMismatch {
                what: "upper bounds",
                expected: lower.len(),
                got: upper.len(),
            });
        }
        for (i, (&l, &u)) in lower.iter().zip(&upper).enumerate() {
            if l.is_nan() || u.is_nan() {
                return Err(ModelError::NonFinite {
                    what: if l.is_nan() {
                        "lower bounds"
                    } else {
                        "upper bounds"
                    },
                    index: i,
                    value: f64::NAN,
                });
            }
            if l > u || l == f64::INFINITY || u == f64::NEG_INFINITY {
                return Err(ModelError::EmptyBounds {
                    index: i,
                    lower: l,
                    upper: u,
                });
            }
        }
        Ok(Self { lower, upper })
    }

    /// The symmetric box `[-m, m]^n`.
    pub fn symmetric(n: usize, m: f64) -> Result<Self, ModelError> {
        Self::new(vec![-m; n], vec![m; n])
    }

    /// Number of components.
    pub fn len(&self) -> usize {
        self.lower.len()
    }

    /// True for a zero-dimensional box.
    pub fn is_empty(&self) -> bool {
        self.lower.is_empty()
    }

    /// Lower ends.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper ends.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Whether `u` lies in the box (NaN never does).
    pub fn contains(&self, u: &[f64]) -> bool {
        u.len() == self.len()
            && u.iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(&v, (&l, &h))| v >= l && v <= h)
    }

    /// Checks the length and finiteness of `u` and that it lies in the box.
    pub fn check(&self, what: &'static str, u: &[f64]) -> Result<(), ModelError> {
        check_vector(what, u, self.len())?;
        match u
            .iter()
            .zip(self.lower.iter().zip(&self.upper))
            .position(|(&v, (&l, &h))| v < l || v > h)
        {
            Some(i) => Err(ModelError::InvalidParameter {
                name: what,
                value: u[i],
                reason: "input outside its bounds",
            }),
            None => Ok(()),
        }
    }

    /// Projects `u` onto the box in place.
    pub fn clamp(&self, u: &mut [f64]) {
        for (v, (&l, &h)) in u.iter_mut().zip(self.lower.iter().zip(&self.upper)) {
            *v = v.clamp(l, h);
        }
    }
}
