//! Legendre–Gauss–Radau collocation on `[0, 1]` (right Radau points, the
//! last at 1): nodes, differentiation matrix and quadrature weights.

/// Collocation data of degree `d`: nodes `τ_1 < … < τ_d = 1`, the
/// differentiation matrix `D` (`d × (d + 1)`, columns for `τ_0 = 0, τ_1, …`)
/// with `Σ_j D_ij x(τ_j) = x'(τ_i)` for polynomials of degree ≤ d, and the
/// weights of `∫_0^1 g ≈ Σ w_i g(τ_i)` (exact to degree 2d − 2).
#[derive(Debug, Clone, PartialEq)]
pub struct Radau {
    /// Nodes `τ_1..τ_d`.
    pub nodes: Vec<f64>,
    /// Row-major `d × (d + 1)`.
    pub diff: Vec<f64>,
    /// Quadrature weights.
    pub weights: Vec<f64>,
}

/// Legendre polynomials `P_{n−1}(x)` and `P_n(x)`.
fn legendre_pair(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (0.0, 1.0);
    }
    for k in 1..n {
        let k = k as f64;
        let p2 = ((2.0 * k + 1.0) * x * p1 - k * p0) / (k + 1.0);
        p0 = p1;
        p1 = p2;
    }
    (p0, p1)
}

impl Radau {
    /// The scheme of degree `d >= 1` (1 is implicit Euler, 3 is the
    /// fifth-order Radau IIA).
    pub fn new(d: usize) -> Self {
        // Left LGR points on [−1, 1]: −1 and the roots of (P_{d−1} + P_d)
        // in (−1, 1), bracketed on a fine grid and bisected.
        let q = |x: f64| {
            let (a, b) = legendre_pair(d, x);
            a + b
        };
        let mut left = vec![-1.0];
        let grid = 4000 * d;
        let mut a = -1.0 + 1e-9;
        let mut fa = q(a);
        for k in 1..=grid {
            let b = -1.0 + 2.0 * k as f64 / grid as f64 - 1e-12;
            let fb = q(b);
            if fa * fb < 0.0 {
                let (mut lo, mut hi, mut flo) = (a, b, fa);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    let fm = q(mid);
                    if fm * flo <= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                        flo = fm;
                    }
                }
                left.push(0.5 * (lo + hi));
            }
            a = b;
            fa = fb;
        }
        // Right Radau on [0, 1]: τ = (1 − x) / 2, sorted ascending.
        let mut nodes: Vec<f64> = left.iter().map(|x| 0.5 * (1.0 - x)).collect();
        nodes.sort_by(f64::total_cmp);
        let mut all = vec![0.0];
        all.extend(&nodes);
        let m = all.len();
        // Barycentric differentiation on τ_0..τ_d.
        let c: Vec<f64> = (0..m)
            .map(|i| {
                (0..m)
                    .filter(|&k| k != i)
                    .map(|k| all[i] - all[k])
                    .product()
            })
            .collect();
        let mut diff = vec![0.0; d * m];
        for i in 1..m {
            for j in 0..m {
                diff[(i - 1) * m + j] = if i == j {
                    (0..m)
                        .filter(|&k| k != i)
                        .map(|k| 1.0 / (all[i] - all[k]))
                        .sum()
                } else {
                    c[i] / (c[j] * (all[i] - all[j]))
                };
            }
        }
        // Weights: Σ_i w_i τ_i^p = 1 / (p + 1), p < d (Vandermonde solve).
        let mut a_mat: Vec<Vec<f64>> = (0..d)
            .map(|p| {
                let mut row: Vec<f64> = nodes.iter().map(|t| t.powi(p as i32)).collect();
                row.push(1.0 / (p as f64 + 1.0));
                row
            })
            .collect();
        let weights = solve_augmented(&mut a_mat);
        Self {
            nodes,
            diff,
            weights,
        }
    }

    /// The degree.
    pub fn degree(&self) -> usize {
        self.nodes.len()
    }
}

/// Gaussian elimination with partial pivoting on `[A | b]`.
fn solve_augmented(a: &mut [Vec<f64>]) -> Vec<f64> {
    let n = a.len();
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap_or(col);
        a.swap(col, piv);
        let pivot_row = a[col].clone();
        for row in a.iter_mut().skip(col + 1) {
            let f = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (a[row][n] - s) / a[row][row];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degree_three_is_radau_iia() {
        let r = Radau::new(3);
        let s6 = 6f64.sqrt();
        let nodes = [(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0];
        let weights = [(16.0 - s6) / 36.0, (16.0 + s6) / 36.0, 1.0 / 9.0];
        for i in 0..3 {
            assert!((r.nodes[i] - nodes[i]).abs() < 1e-13, "{:?}", r.nodes);
            assert!((r.weights[i] - weights[i]).abs() < 1e-13, "{:?}", r.weights);
        }
    }

    #[test]
    fn differentiation_and_quadrature_are_exact_on_polynomials() {
        for d in 1..=7 {
            let r = Radau::new(d);
            assert_eq!(r.degree(), d);
            let mut all = vec![0.0];
            all.extend(&r.nodes);
            for p in 0..=d as i32 {
                for i in 0..d {
                    let deriv: f64 = (0..=d)
                        .map(|j| r.diff[i * (d + 1) + j] * all[j].powi(p))
                        .sum();
                    let exact = if p == 0 {
                        0.0
                    } else {
                        f64::from(p) * r.nodes[i].powi(p - 1)
                    };
                    assert!((deriv - exact).abs() < 1e-9, "d = {d}, p = {p}");
                }
            }
            for p in 0..=(2 * d as i32 - 2) {
                let q: f64 = r
                    .nodes
                    .iter()
                    .zip(&r.weights)
                    .map(|(t, w)| w * t.powi(p))
                    .sum();
                assert!(
                    (q - 1.0 / f64::from(p + 1)).abs() < 1e-12,
                    "d = {d}, p = {p}"
                );
            }
        }
    }
}
