//! Small numerical helpers shared by the designs.

/// Minimum of `f` on `[a, b]`: the grid of `n` points locates the discrete
/// local minima, and golden-section search refines the eight lowest of them
/// between their neighbours. Robust for the smooth, few-minima 1-D functions
/// met in distance computations (a single refined cell is not: the lowest
/// grid value can sit in the wrong basin).
pub(crate) fn minimize_1d(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    argmin_1d(f, a, b, n).1
}

/// [`minimize_1d`] with the minimiser: `(argmin, min)`. The grid is
/// walked with a window of three values and the lowest local minima kept
/// in a fixed array, so that a closed loop's distance checks allocate
/// nothing.
pub(crate) fn argmin_1d(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> (f64, f64) {
    const REFINED: usize = 8;
    let n = n.max(3);
    let step = (b - a) / (n - 1) as f64;
    let at = |k: usize| a + step * k as f64;
    // The lowest local minima by grid value, ties in grid order.
    let mut minima = [(0usize, f64::INFINITY); REFINED];
    let mut count = 0;
    let mut best = (a, f64::INFINITY);
    let (mut left, mut here) = (f64::INFINITY, f(at(0)));
    for k in 0..n {
        let right = if k + 1 == n {
            f64::INFINITY
        } else {
            f(at(k + 1))
        };
        if here < best.1 {
            best = (at(k), here);
        }
        if here <= left && here <= right {
            let slot = minima[..count].partition_point(|m| m.1.total_cmp(&here).is_le());
            if slot < REFINED {
                minima.copy_within(slot..REFINED - 1, slot + 1);
                minima[slot] = (k, here);
                count = (count + 1).min(REFINED);
            }
        }
        (left, here) = (here, right);
    }
    for &(k, _) in &minima[..count] {
        let lo = at(k.saturating_sub(1));
        let hi = at(k + 1).min(b);
        let c = golden(&f, lo, hi);
        if c.1 < best.1 {
            best = c;
        }
    }
    best
}

/// Golden-section search on `[lo, hi]`: the best point seen and its value.
fn golden(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    [(x1, f1), (x2, f2), (lo, f(lo)), (hi, f(hi))]
        .into_iter()
        .fold((x1, f64::INFINITY), |m, c| if c.1 < m.1 { c } else { m })
}

/// A radius in `[0, r]`: uniform half of the time, log-uniform over four
/// decades the other half, so that points near the origin are sampled.
pub(crate) fn sample_radius(rng: &mut dyn rand::RngCore, r: f64) -> f64 {
    use rand::Rng;
    if rng.random_bool(0.5) {
        r * rng.random::<f64>()
    } else {
        r * 10f64.powf(-4.0 * rng.random::<f64>())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn finds_a_minimum_whose_cell_is_not_the_lowest_grid_value() {
        // Grid point 0 has f = 1e-6, but the true minimum 0 lies mid-cell elsewhere.
        let f = |x: f64| {
            if x < 0.5 {
                (x + 1e-3).powi(2)
            } else {
                (x - 0.7003).powi(2)
            }
        };
        let m = super::minimize_1d(f, 0.0, 1.0, 11);
        assert!(m < 1e-15, "{m}");
    }

    #[test]
    fn finds_the_minimum_of_a_quartic() {
        let m = super::minimize_1d(|x| (x - 0.3).powi(4) + 2.0, -1.0, 1.0, 11);
        assert!((m - 2.0).abs() < 1e-12);
    }

    #[test]
    fn finds_the_lowest_of_more_local_minima_than_it_refines() {
        // Twenty local minima of different depths, the deepest near 0.83.
        let f = |x: f64| (40.0 * x).cos() - 0.5 * (-(x - 0.83).powi(2) / 0.01).exp();
        let (x, m) = super::argmin_1d(f, 0.0, 1.0, 101);
        let brute = (0..=100_000)
            .map(|k| f(k as f64 / 100_000.0))
            .fold(f64::INFINITY, f64::min);
        assert!(m <= brute + 1e-12, "{m} against {brute}");
        assert!((f(x) - m).abs() < 1e-15 && (x - 0.83).abs() < 0.1, "{x}");
    }
}
