//! Small dense kernels on row-major slices, for the stage blocks (sizes
//! 1–20): plain loops, no allocation, no dispatch. A Riccati stage of the
//! unicycle (`nx = 3`, `nu = 2`) is a few hundred flops; at that size the
//! fixed cost of a general kernel would dominate.

/// `c[m×n] (+)= a[m×k] · b[k×n]`; `accumulate` adds to `c` instead of
/// overwriting it.
#[inline]
pub fn gemm_nn(
    m: usize,
    n: usize,
    k: usize,
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    accumulate: bool,
) {
    for i in 0..m {
        let row = &mut c[i * n..(i + 1) * n];
        if !accumulate {
            row.fill(0.0);
        }
        for l in 0..k {
            let ail = a[i * k + l];
            if ail != 0.0 {
                let brow = &b[l * n..(l + 1) * n];
                for (cj, &bj) in row.iter_mut().zip(brow) {
                    *cj += ail * bj;
                }
            }
        }
    }
}

/// `c[m×n] += aᵀ · b` with `a` stored `k×m` and `b` stored `k×n`.
#[inline]
pub fn gemm_tn_acc(m: usize, n: usize, k: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    for l in 0..k {
        let arow = &a[l * m..(l + 1) * m];
        let brow = &b[l * n..(l + 1) * n];
        for (i, &ali) in arow.iter().enumerate() {
            if ali != 0.0 {
                let row = &mut c[i * n..(i + 1) * n];
                for (cj, &bj) in row.iter_mut().zip(brow) {
                    *cj += ali * bj;
                }
            }
        }
    }
}

/// `y[m] (+)= a[m×n] · x`.
#[inline]
pub fn gemv_n(m: usize, n: usize, a: &[f64], x: &[f64], y: &mut [f64], accumulate: bool) {
    for (i, yi) in y.iter_mut().enumerate().take(m) {
        let s: f64 = a[i * n..(i + 1) * n]
            .iter()
            .zip(x)
            .map(|(p, q)| p * q)
            .sum();
        *yi = if accumulate { *yi + s } else { s };
    }
}

/// `y[n] += a[m×n]ᵀ · x`.
#[inline]
pub fn gemv_t_acc(m: usize, n: usize, a: &[f64], x: &[f64], y: &mut [f64]) {
    for (i, &xi) in x.iter().enumerate().take(m) {
        if xi != 0.0 {
            for (yj, &aij) in y.iter_mut().zip(&a[i * n..(i + 1) * n]) {
                *yj += aij * xi;
            }
        }
    }
}

/// Cholesky factorisation in place: the strict lower triangle of `a` (n×n)
/// becomes that of `L` with `L Lᵀ = a`, its diagonal holds `1 / L_jj` (the
/// solves below multiply: a division costs a dozen multiplications), the
/// strict upper triangle is zeroed. Fails (returns
/// `false`, `a` partly overwritten) when a pivot is not above
/// `relative_floor · max(1, a_jj)`: relative to its own diagonal entry, so
/// that rows scaled up by an interior point's barrier terms do not make the
/// others look singular.
#[inline]
pub fn cholesky(n: usize, a: &mut [f64], relative_floor: f64) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        let floor = relative_floor * d.max(1.0);
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= floor {
            return false;
        }
        let inv = 1.0 / d.sqrt();
        a[j * n + j] = inv;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s * inv;
        }
        for k in j + 1..n {
            a[j * n + k] = 0.0;
        }
    }
    true
}

/// Solves `L y = b` in place (`L` from [`cholesky`]: inverse diagonal).
#[inline]
pub fn solve_lower(n: usize, l: &[f64], b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s * l[i * n + i];
    }
}

/// Solves `Lᵀ x = b` in place (`L` from [`cholesky`]).
#[inline]
pub fn solve_lower_transposed(n: usize, l: &[f64], b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s * l[i * n + i];
    }
}

/// `Y = L⁻¹ S` in place for `S` stored n×m (each column solved; `L` from
/// [`cholesky`]).
#[inline]
pub fn solve_lower_matrix(n: usize, m: usize, l: &[f64], s: &mut [f64]) {
    for i in 0..n {
        let d = l[i * n + i];
        for k in 0..i {
            let lik = l[i * n + k];
            if lik != 0.0 {
                for j in 0..m {
                    s[i * m + j] -= lik * s[k * m + j];
                }
            }
        }
        for j in 0..m {
            s[i * m + j] *= d;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system() {
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let mut l = a;
        assert!(cholesky(3, &mut l, 0.0));
        let x = [1.0, -2.0, 0.5];
        let mut b = [0.0; 3];
        gemv_n(3, 3, &a, &x, &mut b, false);
        solve_lower(3, &l, &mut b);
        solve_lower_transposed(3, &l, &mut b);
        for (p, q) in b.iter().zip(&x) {
            assert!((p - q).abs() < 1e-14);
        }
    }

    #[test]
    fn cholesky_refuses_an_indefinite_matrix() {
        let mut a = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(2, &mut a, 0.0));
    }

    #[test]
    fn products_agree_with_their_definitions() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]; // 2×3
        let b = [1.0, 0.0, -1.0, 2.0, 0.5, 1.0]; // 3×2
        let mut c = [0.0; 4];
        gemm_nn(2, 2, 3, &a, &b, &mut c, false);
        assert_eq!(c, [1.0 - 2.0 + 1.5, 4.0 + 3.0, 4.0 - 5.0 + 3.0, 10.0 + 6.0]);
        // aᵀ a (3×3) from a stored 2×3.
        let mut g = [0.0; 9];
        gemm_tn_acc(3, 3, 2, &a, &a, &mut g);
        assert_eq!(g[0], 1.0 + 16.0);
        assert_eq!(g[5], 2.0 * 3.0 + 5.0 * 6.0);
        let mut y = [1.0, 1.0, 1.0];
        gemv_t_acc(2, 3, &a, &[1.0, -1.0], &mut y);
        assert_eq!(y, [1.0 - 3.0, 1.0 - 3.0, 1.0 - 3.0]);
    }
}
