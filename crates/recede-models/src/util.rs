//! Small numerical helpers shared by the designs.

/// Minimum of `f` on `[a, b]`: the grid of `n` points locates the discrete
/// local minima, and golden-section search refines the eight lowest of them
/// between their neighbours. Robust for the smooth, few-minima 1-D functions
/// met in distance computations (a single refined cell is not: the lowest
/// grid value can sit in the wrong basin).
pub(crate) fn minimize_1d(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    argmin_1d(f, a, b, n).1
}

/// [`minimize_1d`] with the minimiser: `(argmin, min)`.
pub(crate) fn argmin_1d(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> (f64, f64) {
    let n = n.max(3);
    let step = (b - a) / (n - 1) as f64;
    let grid: Vec<f64> = (0..n).map(|k| f(a + step * k as f64)).collect();
    let mut minima: Vec<usize> = (0..n)
        .filter(|&k| {
            let left = if k == 0 { f64::INFINITY } else { grid[k - 1] };
            let right = if k + 1 == n {
                f64::INFINITY
            } else {
                grid[k + 1]
            };
            grid[k] <= left && grid[k] <= right
        })
        .collect();
    minima.sort_by(|&i, &j| grid[i].total_cmp(&grid[j]));
    let mut best = (0..n)
        .map(|k| (a + step * k as f64, grid[k]))
        .fold((a, f64::INFINITY), |m, c| if c.1 < m.1 { c } else { m });
    for &k in minima.iter().take(8) {
        let lo = a + step * k.saturating_sub(1) as f64;
        let hi = (a + step * (k + 1) as f64).min(b);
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
}
