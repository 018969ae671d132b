//! The three transcriptions and their variable layouts.

use crate::error::OcpError;

/// How an OCP becomes an NLP. Controls are piecewise constant on `N`
/// intervals in all three.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Transcription {
    /// Controls only; states by RK4 integration from `x_t`. Dense
    /// derivatives, fewest variables.
    SingleShooting,
    /// Controls and node states; RK4 over each interval, continuity
    /// constraints `x_{k+1} = F(x_k, u_k)`. Block-sparse.
    MultipleShooting,
    /// Legendre–Gauss–Radau collocation of the given degree (right Radau
    /// points, the last at the interval end; degree 3 is the fifth-order
    /// Radau IIA). Block-sparse.
    Collocation {
        /// Number of collocation points per interval, 1..=9.
        degree: usize,
    },
}

impl Transcription {
    /// Radau collocation of degree 3.
    pub const COLLOCATION: Transcription = Transcription::Collocation { degree: 3 };

    /// All three, collocation of degree 3.
    pub const ALL: [Transcription; 3] = [
        Transcription::SingleShooting,
        Transcription::MultipleShooting,
        Transcription::COLLOCATION,
    ];

    /// The name used in configs and results: `single-shooting`,
    /// `multiple-shooting`, `collocation` (degree 3) or `collocation-radau<d>`.
    pub fn name(&self) -> String {
        match self {
            Transcription::SingleShooting => "single-shooting".into(),
            Transcription::MultipleShooting => "multiple-shooting".into(),
            Transcription::Collocation { degree: 3 } => "collocation".into(),
            Transcription::Collocation { degree } => format!("collocation-radau{degree}"),
        }
    }

    /// Parses [`Transcription::name`] (also `ss`, `ms`).
    ///
    /// ```
    /// use recede_ocp::Transcription;
    /// assert_eq!(Transcription::from_name("ms").unwrap(), Transcription::MultipleShooting);
    /// assert_eq!(Transcription::from_name("collocation-radau5").unwrap(), Transcription::Collocation { degree: 5 });
    /// assert!(Transcription::from_name("shooting-star").is_err());
    /// ```
    pub fn from_name(name: &str) -> Result<Self, OcpError> {
        let t = match name {
            "single-shooting" | "ss" => Transcription::SingleShooting,
            "multiple-shooting" | "ms" => Transcription::MultipleShooting,
            "collocation" => Transcription::COLLOCATION,
            other => match other
                .strip_prefix("collocation-radau")
                .map(str::parse::<usize>)
            {
                Some(Ok(degree)) => Transcription::Collocation { degree },
                _ => {
                    return Err(OcpError::UnknownName {
                        what: "transcription",
                        name: name.to_string(),
                        expected: "single-shooting, multiple-shooting, collocation, collocation-radau<1..9>",
                    });
                }
            },
        };
        t.validate()?;
        Ok(t)
    }

    /// Checks the collocation degree.
    pub fn validate(&self) -> Result<(), OcpError> {
        match *self {
            Transcription::Collocation { degree } if !(1..=9).contains(&degree) => {
                Err(OcpError::InvalidParameter {
                    name: "collocation degree",
                    value: degree as f64,
                    reason: "must be in 1..=9",
                })
            }
            _ => Ok(()),
        }
    }
}

/// Where the variables of each interval sit in `z`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Layout {
    pub nx: usize,
    pub nu: usize,
    pub intervals: usize,
    /// Node states stored per interval (0, 1, or the degree).
    pub states_per_interval: usize,
}

impl Layout {
    pub fn new(t: Transcription, nx: usize, nu: usize, intervals: usize) -> Self {
        let states_per_interval = match t {
            Transcription::SingleShooting => 0,
            Transcription::MultipleShooting => 1,
            Transcription::Collocation { degree } => degree,
        };
        Self {
            nx,
            nu,
            intervals,
            states_per_interval,
        }
    }
    pub fn block(&self) -> usize {
        self.nu + self.states_per_interval * self.nx
    }
    pub fn n(&self) -> usize {
        self.intervals * self.block()
    }
    /// Index of `u_k`.
    pub fn control(&self, k: usize) -> usize {
        k * self.block()
    }
    /// Index of the `i`-th state (0-based) stored in interval `k`.
    pub fn state(&self, k: usize, i: usize) -> usize {
        k * self.block() + self.nu + i * self.nx
    }
    /// Index of node state `x_{k+1}` (the last state of interval `k`).
    pub fn node(&self, k: usize) -> usize {
        self.state(k, self.states_per_interval - 1)
    }
}
