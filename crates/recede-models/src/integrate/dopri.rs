//! Adaptive Dormand–Prince 5(4) with FSAL and a standard step-size
//! controller, for simulating the plant far more precisely than any OCP grid.

use crate::error::{ModelError, check_finite};

/// Tolerances and limits of [`DormandPrince`].
#[derive(Debug, Clone, PartialEq)]
pub struct DormandPrinceSettings {
    /// Relative tolerance per component.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: f64,
    /// Largest step allowed (e.g. to resolve a disturbance).
    pub max_step: f64,
    /// Steps (accepted and rejected) before giving up on one call.
    pub max_steps: usize,
}

impl Default for DormandPrinceSettings {
    /// `rtol = atol = 1e-10`, unbounded step, 1e6 steps.
    fn default() -> Self {
        Self {
            rtol: 1e-10,
            atol: 1e-10,
            max_step: f64::INFINITY,
            max_steps: 1_000_000,
        }
    }
}

impl DormandPrinceSettings {
    /// Checks that the tolerances are positive and finite.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, v) in [("rtol", self.rtol), ("atol", self.atol)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::InvalidParameter {
                    name,
                    value: v,
                    reason: "tolerance must be finite and > 0",
                });
            }
        }
        if self.max_step.is_nan() || self.max_step <= 0.0 {
            return Err(ModelError::InvalidParameter {
                name: "max_step",
                value: self.max_step,
                reason: "must be > 0",
            });
        }
        Ok(())
    }
}

/// Counters of one [`DormandPrince::integrate`] call.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IntegrationStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub evaluations: usize,
}

/// The Dormand–Prince 5(4) integrator and its buffers (allocated for one
/// state dimension, reused across calls).
///
/// ```
/// use recede_models::integrate::{DormandPrince, DormandPrinceSettings};
/// let mut ode = DormandPrince::new(1, DormandPrinceSettings::default()).unwrap();
/// let mut x = [1.0];
/// ode.integrate(|_t, x, dx| dx[0] = -x[0], 0.0, 1.0, &mut x).unwrap();
/// assert!((x[0] - (-1.0f64).exp()).abs() < 1e-9);
/// ```
#[derive(Debug, Clone)]
pub struct DormandPrince {
    settings: DormandPrinceSettings,
    nx: usize,
    k: [Vec<f64>; 7],
    stage: Vec<f64>,
    next: Vec<f64>,
    last_step: Option<f64>,
}

const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// Fifth-order weights minus the embedded fourth-order ones.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

impl DormandPrince {
    /// An integrator for states of dimension `nx`.
    pub fn new(nx: usize, settings: DormandPrinceSettings) -> Result<Self, ModelError> {
        settings.validate()?;
        Ok(Self {
            settings,
            nx,
            k: std::array::from_fn(|_| vec![0.0; nx]),
            stage: vec![0.0; nx],
            next: vec![0.0; nx],
            last_step: None,
        })
    }

    /// The settings in force.
    pub fn settings(&self) -> &DormandPrinceSettings {
        &self.settings
    }

    /// Integrates `ẋ = f(t, x)` from `t0` to `t1 >= t0`, overwriting `x`.
    /// The last accepted step length seeds the next call.
    pub fn integrate<F>(
        &mut self,
        mut f: F,
        t0: f64,
        t1: f64,
        x: &mut [f64],
    ) -> Result<IntegrationStats, ModelError>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        if x.len() != self.nx {
            return Err(ModelError::DimensionMismatch {
                what: "state",
                expected: self.nx,
                got: x.len(),
            });
        }
        check_finite("state", x)?;
        if !(t0.is_finite() && t1.is_finite() && t1 >= t0) {
            return Err(ModelError::InvalidParameter {
                name: "t1",
                value: t1,
                reason: "integration interval must be finite with t1 >= t0",
            });
        }
        let mut stats = IntegrationStats::default();
        if t1 == t0 {
            return Ok(stats);
        }
        let span = t1 - t0;
        let s = &self.settings;
        let mut t = t0;
        f(t, x, &mut self.k[0]);
        stats.evaluations += 1;
        check_finite("model output", &self.k[0]).map_err(|_| ModelError::Integration {
            t,
            reason: "right-hand side is not finite",
        })?;
        let mut h = self.last_step.unwrap_or_else(|| {
            let d0 = rms(x);
            let d1 = rms(&self.k[0]);
            if d0 < 1e-5 || d1 < 1e-5 {
                1e-6
            } else {
                0.01 * d0 / d1
            }
        });
        h = h.min(s.max_step).min(span);
        let min_step = 16.0 * f64::EPSILON * t0.abs().max(t1.abs()).max(1.0);
        let nx = self.nx;
        while t < t1 {
            if stats.accepted + stats.rejected >= s.max_steps {
                return Err(ModelError::Integration {
                    t,
                    reason: "maximum number of steps reached",
                });
            }
            let last = t + h >= t1 - min_step;
            if last {
                h = t1 - t;
            }
            for st in 1..7 {
                for (i, (stage, &xi)) in self.stage.iter_mut().zip(x.iter()).enumerate() {
                    let incr: f64 = A[st][..st].iter().zip(&self.k).map(|(a, k)| a * k[i]).sum();
                    *stage = xi + h * incr;
                }
                f(t + C[st] * h, &self.stage, &mut self.k[st]);
                stats.evaluations += 1;
            }
            // Stage 7 was evaluated at the fifth-order solution (FSAL).
            self.next.copy_from_slice(&self.stage);
            let mut err2 = 0.0;
            for (i, (&xi, &ni)) in x.iter().zip(&self.next).enumerate() {
                let e: f64 = E.iter().zip(&self.k).map(|(ej, k)| ej * k[i]).sum();
                let sc = s.atol + s.rtol * xi.abs().max(ni.abs());
                err2 += (h * e / sc).powi(2);
            }
            let err = (err2 / nx.max(1) as f64).sqrt();
            if !err.is_finite() {
                if h <= min_step {
                    return Err(ModelError::Integration {
                        t,
                        reason: "right-hand side is not finite",
                    });
                }
                stats.rejected += 1;
                h *= 0.1;
                continue;
            }
            if err <= 1.0 {
                t = if last { t1 } else { t + h };
                x.copy_from_slice(&self.next);
                self.k.swap(0, 6);
                stats.accepted += 1;
                if !last {
                    self.last_step = Some(h);
                }
            } else {
                stats.rejected += 1;
                if h <= min_step {
                    return Err(ModelError::Integration {
                        t,
                        reason: "step size underflow",
                    });
                }
            }
            let factor = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            h = (h * factor).min(s.max_step).max(min_step);
        }
        Ok(stats)
    }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|a| a * a).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harmonic_oscillator_over_many_periods() {
        let mut ode = DormandPrince::new(2, DormandPrinceSettings::default()).unwrap();
        let mut x = [1.0, 0.0];
        let tf = 20.0 * std::f64::consts::PI + 0.3;
        let stats = ode
            .integrate(
                |_t, x, dx| {
                    dx[0] = x[1];
                    dx[1] = -x[0];
                },
                0.0,
                tf,
                &mut x,
            )
            .unwrap();
        assert!((x[0] - tf.cos()).abs() < 1e-8, "{x:?}");
        assert!((x[1] + tf.sin()).abs() < 1e-8, "{x:?}");
        assert!(stats.accepted > 10);
    }

    #[test]
    fn time_dependent_rhs_is_integrated_exactly_for_polynomials() {
        // ẋ = 5 t^4 has x(1) = 1; order 5 integrates it to round-off.
        let mut ode = DormandPrince::new(1, DormandPrinceSettings::default()).unwrap();
        let mut x = [0.0];
        ode.integrate(|t, _x, dx| dx[0] = 5.0 * t.powi(4), 0.0, 1.0, &mut x)
            .unwrap();
        assert!((x[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(
            DormandPrince::new(
                1,
                DormandPrinceSettings {
                    rtol: -1.0,
                    ..Default::default()
                }
            )
            .is_err()
        );
        let mut ode = DormandPrince::new(1, DormandPrinceSettings::default()).unwrap();
        let mut x = [f64::NAN];
        assert!(matches!(
            ode.integrate(|_, _, d| d[0] = 0.0, 0.0, 1.0, &mut x),
            Err(ModelError::NonFinite { .. })
        ));
        let mut x = [1.0];
        assert!(
            ode.integrate(|_, _, d| d[0] = 0.0, 1.0, 0.0, &mut x)
                .is_err()
        );
        assert!(
            ode.integrate(|_, _, d| d[0] = f64::NAN, 0.0, 1.0, &mut x)
                .is_err()
        );
        let mut y = [1.0, 2.0];
        assert!(
            ode.integrate(|_, _, d| d[0] = 0.0, 0.0, 1.0, &mut y)
                .is_err()
        );
    }
}
