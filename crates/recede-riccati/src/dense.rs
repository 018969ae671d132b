//! Small dense kernels on row-major slices, for the stage blocks: plain
//! loops, no allocation. A Riccati stage of the unicycle (`nx = 3`,
//! `nu = 2`) is a few hundred flops, and at that size a loop over run-time
//! sizes spends more instructions on its bounds and indices than on the
//! arithmetic (callgrind: 19 instructions a flop in the Newton direction).
//! So the products dispatch sizes up to 8 (matrix–vector) and 4
//! (matrix–matrix) to copies with the sizes as
//! constants, which the compiler unrolls; other sizes take the general
//! loops.

/// Calls `$f::<M, N>$args` for `(m, n)` in 1..=8, else evaluates `$else`.
macro_rules! fixed2 {
    ($f:ident, $m:expr, $n:expr, $args:tt, $else:expr) => {
        fixed2!(@m $f, $m, $n, [1, 2, 3, 4, 5, 6, 7, 8], [1, 2, 3, 4, 5, 6, 7, 8], $args, $else)
    };
    (@m $f:ident, $m:expr, $n:expr, [$($mm:literal),*], $ns:tt, $args:tt, $else:expr) => {
        match $m {
            $( $mm => fixed2!(@n $f, $mm, $n, $ns, $args, $else), )*
            _ => $else,
        }
    };
    (@n $f:ident, $mm:literal, $n:expr, [$($nn:literal),*], $args:tt, $else:expr) => {
        match $n {
            $( $nn => $f::<$mm, $nn> $args, )*
            _ => $else,
        }
    };
}

/// Calls `$f::<M, N, K>$args` for `(m, n, k)` in 1..=4, else `$else`.
macro_rules! fixed3 {
    ($f:ident, $m:expr, $n:expr, $k:expr, $args:tt, $else:expr) => {
        fixed3!(@m $f, $m, $n, $k, [1, 2, 3, 4], $args, $else)
    };
    (@m $f:ident, $m:expr, $n:expr, $k:expr, [$($mm:literal),*], $args:tt, $else:expr) => {
        match $m {
            $( $mm => fixed3!(@n $f, $mm, $n, $k, [1, 2, 3, 4], $args, $else), )*
            _ => $else,
        }
    };
    (@n $f:ident, $mm:literal, $n:expr, $k:expr, [$($nn:literal),*], $args:tt, $else:expr) => {
        match $n {
            $( $nn => fixed3!(@k $f, $mm, $nn, $k, [1, 2, 3, 4], $args, $else), )*
            _ => $else,
        }
    };
    (@k $f:ident, $mm:literal, $nn:literal, $k:expr, [$($kk:literal),*], $args:tt, $else:expr) => {
        match $k {
            $( $kk => $f::<$mm, $nn, $kk> $args, )*
            _ => $else,
        }
    };
}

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
    if m == 0 || n == 0 {
        return;
    }
    fixed3!(
        gemm_nn_fixed,
        m,
        n,
        k,
        (a, b, c, accumulate),
        gemm_nn_any(m, n, k, a, b, c, accumulate)
    )
}

#[inline(always)]
fn gemm_nn_fixed<const M: usize, const N: usize, const K: usize>(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    accumulate: bool,
) {
    let (a, b, c) = (&a[..M * K], &b[..K * N], &mut c[..M * N]);
    for i in 0..M {
        for j in 0..N {
            let mut s = if accumulate { c[i * N + j] } else { 0.0 };
            for l in 0..K {
                s += a[i * K + l] * b[l * N + j];
            }
            c[i * N + j] = s;
        }
    }
}

/// `c[m×n] += alpha · aᵀ · b` with `a` stored `k×m` and `b` stored `k×n`.
#[inline]
pub fn gemm_tn_acc(m: usize, n: usize, k: usize, alpha: f64, a: &[f64], b: &[f64], c: &mut [f64]) {
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    fixed3!(
        gemm_tn_acc_fixed,
        m,
        n,
        k,
        (alpha, a, b, c),
        gemm_tn_acc_any(m, n, k, alpha, a, b, c)
    )
}

#[inline(always)]
fn gemm_tn_acc_fixed<const M: usize, const N: usize, const K: usize>(
    alpha: f64,
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
) {
    let (a, b, c) = (&a[..K * M], &b[..K * N], &mut c[..M * N]);
    for i in 0..M {
        for j in 0..N {
            let mut s = 0.0;
            for l in 0..K {
                s += a[l * M + i] * b[l * N + j];
            }
            c[i * N + j] += alpha * s;
        }
    }
}

/// `y[m] (+)= a[m×n] · x`.
#[inline]
pub fn gemv_n(m: usize, n: usize, a: &[f64], x: &[f64], y: &mut [f64], accumulate: bool) {
    if m == 0 {
        return;
    }
    if n == 0 {
        if !accumulate {
            y[..m].fill(0.0);
        }
        return;
    }
    fixed2!(
        gemv_n_fixed,
        m,
        n,
        (a, x, y, accumulate),
        gemv_n_any(m, n, a, x, y, accumulate)
    )
}

#[inline(always)]
fn gemv_n_fixed<const M: usize, const N: usize>(
    a: &[f64],
    x: &[f64],
    y: &mut [f64],
    accumulate: bool,
) {
    let (a, x, y) = (&a[..M * N], &x[..N], &mut y[..M]);
    for i in 0..M {
        let mut s = if accumulate { y[i] } else { 0.0 };
        for j in 0..N {
            s += a[i * N + j] * x[j];
        }
        y[i] = s;
    }
}

/// `y[n] += alpha · a[m×n]ᵀ · x`.
#[inline]
pub fn gemv_t_acc(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], y: &mut [f64]) {
    if m == 0 || n == 0 {
        return;
    }
    fixed2!(
        gemv_t_acc_fixed,
        m,
        n,
        (alpha, a, x, y),
        gemv_t_acc_any(m, n, alpha, a, x, y)
    )
}

#[inline(always)]
fn gemv_t_acc_fixed<const M: usize, const N: usize>(
    alpha: f64,
    a: &[f64],
    x: &[f64],
    y: &mut [f64],
) {
    let (a, x, y) = (&a[..M * N], &x[..M], &mut y[..N]);
    for j in 0..N {
        let mut s = 0.0;
        for i in 0..M {
            s += a[i * N + j] * x[i];
        }
        y[j] += alpha * s;
    }
}

/// [`gemm_nn`] for any size.
fn gemm_nn_any(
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

/// [`gemm_tn_acc`] for any size.
fn gemm_tn_acc_any(m: usize, n: usize, k: usize, alpha: f64, a: &[f64], b: &[f64], c: &mut [f64]) {
    for l in 0..k {
        let arow = &a[l * m..(l + 1) * m];
        let brow = &b[l * n..(l + 1) * n];
        for (i, &ali) in arow.iter().enumerate() {
            let ali = alpha * ali;
            if ali != 0.0 {
                let row = &mut c[i * n..(i + 1) * n];
                for (cj, &bj) in row.iter_mut().zip(brow) {
                    *cj += ali * bj;
                }
            }
        }
    }
}

/// [`gemv_n`] for any size.
fn gemv_n_any(m: usize, n: usize, a: &[f64], x: &[f64], y: &mut [f64], accumulate: bool) {
    for (i, yi) in y.iter_mut().enumerate().take(m) {
        let s: f64 = a[i * n..(i + 1) * n]
            .iter()
            .zip(x)
            .map(|(p, q)| p * q)
            .sum();
        *yi = if accumulate { *yi + s } else { s };
    }
}

/// [`gemv_t_acc`] for any size.
fn gemv_t_acc_any(m: usize, n: usize, alpha: f64, a: &[f64], x: &[f64], y: &mut [f64]) {
    for (i, &xi) in x.iter().enumerate().take(m) {
        let xi = alpha * xi;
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
    fn fixed_size_kernels_equal_the_general_loops() {
        let value = |i: usize| ((i * 7919) % 13) as f64 - 6.0;
        for m in 1..=6 {
            for n in 1..=6 {
                for k in 1..=6 {
                    let a: Vec<f64> = (0..m * k).map(value).collect();
                    let b: Vec<f64> = (0..k * n).map(|i| value(i + 3)).collect();
                    let at: Vec<f64> = (0..k * m).map(|i| value(i + 5)).collect();
                    let start: Vec<f64> = (0..m * n).map(|i| value(i + 1)).collect();
                    for acc in [false, true] {
                        let (mut c1, mut c2) = (start.clone(), start.clone());
                        gemm_nn(m, n, k, &a, &b, &mut c1, acc);
                        gemm_nn_any(m, n, k, &a, &b, &mut c2, acc);
                        assert_eq!(c1, c2, "gemm_nn {m} {n} {k}");
                    }
                    let (mut c1, mut c2) = (start.clone(), start.clone());
                    gemm_tn_acc(m, n, k, -1.0, &at, &b, &mut c1);
                    gemm_tn_acc_any(m, n, k, -1.0, &at, &b, &mut c2);
                    for (p, q) in c1.iter().zip(&c2) {
                        assert!(
                            (p - q).abs() <= 1e-12 * (1.0 + q.abs()),
                            "gemm_tn {m} {n} {k}"
                        );
                    }
                }
                let a: Vec<f64> = (0..m * n).map(value).collect();
                let x: Vec<f64> = (0..n.max(m)).map(|i| value(i + 2)).collect();
                for acc in [false, true] {
                    let (mut y1, mut y2) = (vec![1.5; m], vec![1.5; m]);
                    gemv_n(m, n, &a, &x, &mut y1, acc);
                    gemv_n_any(m, n, &a, &x, &mut y2, acc);
                    assert_eq!(y1, y2, "gemv_n {m} {n}");
                }
                let (mut y1, mut y2) = (vec![0.5; n], vec![0.5; n]);
                gemv_t_acc(m, n, -1.0, &a, &x, &mut y1);
                gemv_t_acc_any(m, n, -1.0, &a, &x, &mut y2);
                for (p, q) in y1.iter().zip(&y2) {
                    assert!((p - q).abs() <= 1e-12 * (1.0 + q.abs()), "gemv_t {m} {n}");
                }
            }
        }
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
        gemm_tn_acc(3, 3, 2, 1.0, &a, &a, &mut g);
        assert_eq!(g[0], 1.0 + 16.0);
        assert_eq!(g[5], 2.0 * 3.0 + 5.0 * 6.0);
        let mut y = [1.0, 1.0, 1.0];
        gemv_t_acc(2, 3, 1.0, &a, &[1.0, -1.0], &mut y);
        assert_eq!(y, [1.0 - 3.0, 1.0 - 3.0, 1.0 - 3.0]);
    }
}
