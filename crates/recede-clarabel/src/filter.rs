//! The filter of Fletcher and Leyffer, in the line-search form of Wächter
//! and Biegler (Ipopt's): a trial point is accepted if it improves either
//! the constraint violation `θ` or the objective `f` enough, and is not
//! dominated by a point the filter remembers. With Ipopt's filter reset
//! heuristic: a filter whose entries keep refusing trial points is
//! emptied, so that an old entry cannot hold the iterates off the Newton
//! step for good.

/// Margins and exponents of Wächter & Biegler (2006), Ipopt's defaults.
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_F: f64 = 1e-5;
const S_THETA: f64 = 1.1;
const S_F: f64 = 2.3;
const DELTA: f64 = 1.0;
const ETA_F: f64 = 1e-4;
/// Ipopt's `filter_reset_trigger` and `max_filter_resets` defaults: the
/// entries are dropped after this many successive iterations whose line
/// search had a trial refused by them, at most this many times a solve.
const RESET_TRIGGER: usize = 5;
const MAX_RESETS: usize = 5;

/// The filter and its bounds on `θ`.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// `(θ_j, f_j)` with their margins applied; a trial is refused if some
    /// entry has both `θ_j ≤ θ` and `f_j ≤ f`.
    entries: Vec<(f64, f64)>,
    theta_max: f64,
    theta_min: f64,
    /// An entry refused a trial in this iteration's line search.
    refused: bool,
    /// Successive iterations in which one did.
    successive_refusals: usize,
    /// Resets so far in this solve.
    resets: usize,
}

/// How a trial point was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Refused: not enough progress, or beyond `θ_max`.
    Rejected,
    /// Refused by an entry of the filter.
    Dominated,
    /// Accepted by the Armijo test on `f` (an "f-type" step): the filter
    /// is left as it is.
    Objective,
    /// Accepted by sufficient decrease of `θ` or `f`: the current point
    /// goes into the filter.
    Violation,
}

impl Verdict {
    /// Whether the trial is taken.
    pub fn is_accepted(self) -> bool {
        matches!(self, Verdict::Objective | Verdict::Violation)
    }
}

impl Filter {
    /// Empties the filter for a solve starting with violation `theta0`.
    pub fn reset(&mut self, theta0: f64) {
        self.entries.clear();
        self.theta_max = 1e4 * theta0.max(1.0);
        self.theta_min = 1e-4 * theta0.max(1.0);
        self.refused = false;
        self.successive_refusals = 0;
        self.resets = 0;
    }

    /// Called once per iteration before its line search: empties the
    /// filter after [`RESET_TRIGGER`] successive iterations in which its
    /// entries refused a trial (at most [`MAX_RESETS`] times a solve);
    /// `true` when it did.
    pub fn start_iteration(&mut self) -> bool {
        let mut cleared = false;
        if self.refused {
            self.successive_refusals += 1;
            if self.successive_refusals >= RESET_TRIGGER {
                if self.resets < MAX_RESETS {
                    self.entries.clear();
                    self.resets += 1;
                    cleared = true;
                }
                self.successive_refusals = 0;
            }
        } else {
            self.successive_refusals = 0;
        }
        self.refused = false;
        cleared
    }

    /// Judges the trial `(theta_t, f_t)` at step length `alpha` from the
    /// current `(theta, f)` along a direction with `∇fᵀd = slope`.
    pub fn judge(
        &mut self,
        theta: f64,
        f: f64,
        slope: f64,
        alpha: f64,
        theta_t: f64,
        f_t: f64,
    ) -> Verdict {
        if theta_t > self.theta_max {
            return Verdict::Rejected;
        }
        if self
            .entries
            .iter()
            .any(|&(tj, fj)| theta_t >= tj && f_t >= fj)
        {
            self.refused = true;
            return Verdict::Dominated;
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
            Verdict::Dominated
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

    #[test]
    fn entries_that_keep_refusing_trials_are_dropped_a_bounded_number_of_times() {
        let mut filter = Filter::default();
        filter.reset(1.0);
        let blocked = |filter: &mut Filter| filter.judge(0.5, 4.0, 1.0, 1.0, 0.2, 4.5);
        let mut resets = 0;
        for _ in 0..100 {
            if filter.start_iteration() {
                resets += 1;
                assert_eq!(blocked(&mut filter), Verdict::Violation);
            }
            filter.add(0.1, 1.0);
            assert_eq!(blocked(&mut filter), Verdict::Dominated);
        }
        assert_eq!(resets, MAX_RESETS);
        // An iteration without a refusal starts the count again.
        filter.reset(1.0);
        for i in 0..3 * RESET_TRIGGER {
            assert!(!filter.start_iteration());
            filter.add(0.1, 1.0);
            if i % RESET_TRIGGER != RESET_TRIGGER - 1 {
                assert_eq!(blocked(&mut filter), Verdict::Dominated);
            }
        }
    }
}
