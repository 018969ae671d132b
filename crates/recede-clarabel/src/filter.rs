//! The filter of Fletcher and Leyffer, in the line-search form of Wächter
//! and Biegler (Ipopt's): a trial point is accepted if it improves either
//! the constraint violation `θ` or the objective `f` enough, and is not
//! dominated by a point the filter remembers.

/// Margins and exponents of Wächter & Biegler (2006), Ipopt's defaults.
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_F: f64 = 1e-5;
const S_THETA: f64 = 1.1;
const S_F: f64 = 2.3;
const DELTA: f64 = 1.0;
const ETA_F: f64 = 1e-4;

/// The filter and its bounds on `θ`.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// `(θ_j, f_j)` with their margins applied; a trial is refused if some
    /// entry has both `θ_j ≤ θ` and `f_j ≤ f`.
    entries: Vec<(f64, f64)>,
    theta_max: f64,
    theta_min: f64,
}

/// How a trial point was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Refused.
    Rejected,
    /// Accepted by the Armijo test on `f` (an "f-type" step): the filter
    /// is left as it is.
    Objective,
    /// Accepted by sufficient decrease of `θ` or `f`: the current point
    /// goes into the filter.
    Violation,
}

impl Filter {
    /// Empties the filter for a solve starting with violation `theta0`.
    pub fn reset(&mut self, theta0: f64) {
        self.entries.clear();
        self.theta_max = 1e4 * theta0.max(1.0);
        self.theta_min = 1e-4 * theta0.max(1.0);
    }

    /// Judges the trial `(theta_t, f_t)` at step length `alpha` from the
    /// current `(theta, f)` along a direction with `∇fᵀd = slope`.
    pub fn judge(
        &self,
        theta: f64,
        f: f64,
        slope: f64,
        alpha: f64,
        theta_t: f64,
        f_t: f64,
    ) -> Verdict {
        if theta_t > self.theta_max
            || self
                .entries
                .iter()
                .any(|&(tj, fj)| theta_t >= tj && f_t >= fj)
        {
            return Verdict::Rejected;
        }
        let switching = slope < 0.0 && alpha * (-slope).powf(S_F) > DELTA * theta.powf(S_THETA);
        if switching && theta <= self.theta_min {
            return if f_t <= f + ETA_F * alpha * slope {
                Verdict::Objective
            } else {
                Verdict::Rejected
            };
        }
        if theta_t <= (1.0 - GAMMA_THETA) * theta || f_t <= f - GAMMA_F * theta {
            Verdict::Violation
        } else {
            Verdict::Rejected
        }
    }

    /// Remembers `(theta, f)` (with margins), dropping entries it dominates.
    pub fn add(&mut self, theta: f64, f: f64) {
        let entry = ((1.0 - GAMMA_THETA) * theta, f - GAMMA_F * theta);
        self.entries
            .retain(|&(tj, fj)| !(entry.0 <= tj && entry.1 <= fj));
        self.entries.push(entry);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dominated_points_are_refused_and_improvements_accepted() {
        let mut filter = Filter::default();
        filter.reset(1.0);
        filter.add(1.0, 5.0);
        // Worse in both: refused; better violation: accepted.
        assert_eq!(
            filter.judge(0.5, 4.0, -1.0, 1.0, 1.2, 6.0),
            Verdict::Rejected
        );
        assert_eq!(
            filter.judge(0.5, 4.0, 1.0, 1.0, 0.4, 4.5),
            Verdict::Violation
        );
        // Nearly feasible with a descent direction: the Armijo test on f.
        assert_eq!(
            filter.judge(1e-9, 4.0, -1.0, 1.0, 1e-9, 3.0),
            Verdict::Objective
        );
        assert_eq!(
            filter.judge(1e-9, 4.0, -1.0, 1.0, 1e-10, 4.1),
            Verdict::Rejected
        );
        // A dominating entry replaces the ones it dominates.
        filter.add(0.1, 1.0);
        assert_eq!(filter.entries.len(), 1);
    }
}
