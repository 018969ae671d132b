//! Small dense kernels on row-major slices, for the stage blocks: plain
//! loops, no allocation, each generic over the types of its sizes.
//!
//! A Riccati stage of the unicycle (`nx = 3`, `nu = 2`) is a few hundred
//! flops, and at that size a loop over run-time sizes spends more
//! instructions on its bounds, indices and calls than on the arithmetic.
//! So a size is a type: [`Fixed`] makes it a constant the compiler unrolls
//! and checks once, [`Dynamic`] keeps it a run-time value. The solver
//! picks the types once per stage ([`crate::shape`]), and every kernel
//! here inlines into that stage's code.

/// The type of a size: a constant ([`Fixed`]) or a run-time value
/// ([`Dynamic`]).
pub trait Dim: Copy {
    /// The size.
    fn n(self) -> usize;
}

/// A size known at compile time.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fixed<const N: usize>;

impl<const N: usize> Dim for Fixed<N> {
    #[inline(always)]
    fn n(self) -> usize {
        N
    }
}

/// A size known at run time.
#[derive(Debug, Clone, Copy)]
pub struct Dynamic(pub usize);

impl Dim for Dynamic {
    #[inline(always)]
    fn n(self) -> usize {
        self.0
    }
}

/// `Σ_l x(l) y(l)` over `l < k`, from the first product on (no `0 +`:
/// it is an instruction per product the compiler must keep, for the sign
/// of a zero).
#[inline(always)]
fn dot(k: usize, mut term: impl FnMut(usize) -> f64) -> f64 {
    if k == 0 {
        return 0.0;
    }
    let mut s = term(0);
    for l in 1..k {
        s += term(l);
    }
    s
}

/// `dst[..n] = src[..n]`.
#[inline(always)]
pub fn copy<N: Dim>(n: N, src: &[f64], dst: &mut [f64]) {
    let n = n.n();
    dst[..n].copy_from_slice(&src[..n]);
}

/// `c[m×n] (+)= a[m×k] · b[k×n]`; `accumulate` adds to `c` instead of
/// overwriting it.
#[inline(always)]
pub fn gemm_nn<M: Dim, N: Dim, K: Dim>(
    m: M,
    n: N,
    k: K,
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    accumulate: bool,
) {
    let (m, n, k) = (m.n(), n.n(), k.n());
    let (a, b, c) = (&a[..m * k], &b[..k * n], &mut c[..m * n]);
    for i in 0..m {
        for j in 0..n {
            let term = |l: usize| a[i * k + l] * b[l * n + j];
            c[i * n + j] = if accumulate {
                (0..k).fold(c[i * n + j], |s, l| s + term(l))
            } else {
                dot(k, term)
            };
        }
    }
}

/// `c[m×n] += alpha · aᵀ · b` with `a` stored `k×m` and `b` stored `k×n`.
#[inline(always)]
pub fn gemm_tn_acc<M: Dim, N: Dim, K: Dim>(
    m: M,
    n: N,
    k: K,
    alpha: f64,
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
) {
    let (m, n, k) = (m.n(), n.n(), k.n());
    let (a, b, c) = (&a[..k * m], &b[..k * n], &mut c[..m * n]);
    for i in 0..m {
        for j in 0..n {
            let s = dot(k, |l| a[l * m + i] * b[l * n + j]);
            c[i * n + j] += alpha * s;
        }
    }
}

/// `c[m×m] += alpha · aᵀ · b` for a product known to be symmetric (`aᵀb =
/// bᵀa`, as `Aᵀ(PA)` with `P` symmetric): the lower triangle computed,
/// the upper one mirrored from it; `a`, `b` stored `k×m`.
#[inline(always)]
pub fn gemm_tn_sym_acc<M: Dim, K: Dim>(
    m: M,
    k: K,
    alpha: f64,
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
) {
    let (m, k) = (m.n(), k.n());
    let (a, b, c) = (&a[..k * m], &b[..k * m], &mut c[..m * m]);
    for i in 0..m {
        for j in 0..=i {
            let s = dot(k, |l| a[l * m + i] * b[l * m + j]);
            c[i * m + j] += alpha * s;
        }
    }
    for i in 0..m {
        for j in i + 1..m {
            c[i * m + j] = c[j * m + i];
        }
    }
}

/// `y[m] (+)= alpha · a[m×n] · x`.
#[inline(always)]
pub fn gemv_n<M: Dim, N: Dim>(
    m: M,
    n: N,
    alpha: f64,
    a: &[f64],
    x: &[f64],
    y: &mut [f64],
    accumulate: bool,
) {
    let (m, n) = (m.n(), n.n());
    let (a, x, y) = (&a[..m * n], &x[..n], &mut y[..m]);
    for i in 0..m {
        let s = dot(n, |j| a[i * n + j] * x[j]);
        y[i] = if accumulate {
            y[i] + alpha * s
        } else {
            alpha * s
        };
    }
}

/// `y[n] += alpha · a[m×n]ᵀ · x`.
#[inline(always)]
pub fn gemv_t_acc<M: Dim, N: Dim>(m: M, n: N, alpha: f64, a: &[f64], x: &[f64], y: &mut [f64]) {
    let (m, n) = (m.n(), n.n());
    let (a, x, y) = (&a[..m * n], &x[..m], &mut y[..n]);
    for j in 0..n {
        let s = dot(m, |i| a[i * n + j] * x[i]);
        y[j] += alpha * s;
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
#[inline(always)]
pub fn cholesky<N: Dim>(n: N, a: &mut [f64], relative_floor: f64) -> bool {
    let n = n.n();
    let a = &mut a[..n * n];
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
#[inline(always)]
pub fn solve_lower<N: Dim>(n: N, l: &[f64], b: &mut [f64]) {
    let n = n.n();
    let (l, b) = (&l[..n * n], &mut b[..n]);
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s * l[i * n + i];
    }
}

/// Solves `Lᵀ x = b` in place (`L` from [`cholesky`]).
#[inline(always)]
pub fn solve_lower_transposed<N: Dim>(n: N, l: &[f64], b: &mut [f64]) {
    let n = n.n();
    let (l, b) = (&l[..n * n], &mut b[..n]);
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
#[inline(always)]
pub fn solve_lower_matrix<N: Dim, M: Dim>(n: N, m: M, l: &[f64], s: &mut [f64]) {
    let (n, m) = (n.n(), m.n());
    let (l, s) = (&l[..n * n], &mut s[..n * m]);
    for i in 0..n {
        let d = l[i * n + i];
        for k in 0..i {
            let lik = l[i * n + k];
            for j in 0..m {
                s[i * m + j] -= lik * s[k * m + j];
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

    /// The textbook definitions, for comparison.
    fn reference_nn(m: usize, n: usize, k: usize, a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|l| a[i * k + l] * b[l * n + j]).sum();
            }
        }
        c
    }

    fn close(p: &[f64], q: &[f64]) -> bool {
        p.iter()
            .zip(q)
            .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
    }

    #[test]
    fn cholesky_solves_a_spd_system() {
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        for fixed in [true, false] {
            let mut l = a;
            let x = [1.0, -2.0, 0.5];
            let mut b = [0.0; 3];
            if fixed {
                assert!(cholesky(Fixed::<3>, &mut l, 0.0));
                gemv_n(Fixed::<3>, Fixed::<3>, 1.0, &a, &x, &mut b, false);
                solve_lower(Fixed::<3>, &l, &mut b);
                solve_lower_transposed(Fixed::<3>, &l, &mut b);
            } else {
                assert!(cholesky(Dynamic(3), &mut l, 0.0));
                gemv_n(Dynamic(3), Dynamic(3), 1.0, &a, &x, &mut b, false);
                solve_lower(Dynamic(3), &l, &mut b);
                solve_lower_transposed(Dynamic(3), &l, &mut b);
            }
            for (p, q) in b.iter().zip(&x) {
                assert!((p - q).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn cholesky_refuses_an_indefinite_matrix() {
        let mut a = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(Fixed::<2>, &mut a, 0.0));
        let mut a = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(Dynamic(2), &mut a, 0.0));
    }

    /// Every kernel at every size from 1 to 5, with run-time sizes and
    /// with (some) constant ones, against the definitions.
    #[test]
    fn kernels_equal_their_definitions_at_every_size() {
        let value = |i: usize| ((i * 7919) % 13) as f64 - 6.0;
        for m in 1..=5 {
            for n in 1..=5 {
                for k in 1..=5 {
                    let a: Vec<f64> = (0..m * k).map(value).collect();
                    let b: Vec<f64> = (0..k * n).map(|i| value(i + 3)).collect();
                    let at: Vec<f64> = (0..k * m).map(|i| value(i + 5)).collect();
                    let start: Vec<f64> = (0..m * n).map(|i| value(i + 1)).collect();
                    let ab = reference_nn(m, n, k, &a, &b);
                    let mut c = start.clone();
                    gemm_nn(Dynamic(m), Dynamic(n), Dynamic(k), &a, &b, &mut c, false);
                    assert!(close(&c, &ab), "gemm_nn {m} {n} {k}");
                    let mut c = start.clone();
                    gemm_nn(Dynamic(m), Dynamic(n), Dynamic(k), &a, &b, &mut c, true);
                    let sum: Vec<f64> = ab.iter().zip(&start).map(|(p, q)| p + q).collect();
                    assert!(close(&c, &sum), "gemm_nn acc {m} {n} {k}");
                    // aᵀ stored k×m.
                    let mut a_of_at = vec![0.0; m * k];
                    for l in 0..k {
                        for i in 0..m {
                            a_of_at[i * k + l] = at[l * m + i];
                        }
                    }
                    let atb = reference_nn(m, n, k, &a_of_at, &b);
                    let mut c = start.clone();
                    gemm_tn_acc(Dynamic(m), Dynamic(n), Dynamic(k), -1.0, &at, &b, &mut c);
                    let want: Vec<f64> = start.iter().zip(&atb).map(|(p, q)| p - q).collect();
                    assert!(close(&c, &want), "gemm_tn {m} {n} {k}");
                }
                let a: Vec<f64> = (0..m * n).map(value).collect();
                let x: Vec<f64> = (0..n.max(m)).map(|i| value(i + 2)).collect();
                let ax = reference_nn(m, 1, n, &a, &x[..n]);
                let mut y = vec![1.5; m];
                gemv_n(Dynamic(m), Dynamic(n), 2.0, &a, &x, &mut y, true);
                let want: Vec<f64> = ax.iter().map(|p| 1.5 + 2.0 * p).collect();
                assert!(close(&y, &want), "gemv_n {m} {n}");
                let mut y = vec![0.5; n];
                gemv_t_acc(Dynamic(m), Dynamic(n), -1.0, &a, &x, &mut y);
                let want: Vec<f64> = (0..n)
                    .map(|j| 0.5 - (0..m).map(|i| a[i * n + j] * x[i]).sum::<f64>())
                    .collect();
                assert!(close(&y, &want), "gemv_t {m} {n}");
            }
        }
        // The symmetric product: aᵀ(P a) with P symmetric.
        for m in 1..=4 {
            for k in 1..=4 {
                let a: Vec<f64> = (0..k * m).map(|i| value(i + 2)).collect();
                let mut pk = vec![0.0; k * k];
                for i in 0..k {
                    for j in 0..k {
                        pk[i * k + j] = value(i + j) + if i == j { 7.0 } else { 0.0 };
                    }
                }
                let mut pa = vec![0.0; k * m];
                gemm_nn(Dynamic(k), Dynamic(m), Dynamic(k), &pk, &a, &mut pa, false);
                let start: Vec<f64> = (0..m * m).map(|i| value(i / m) + value(i % m)).collect();
                let (mut full, mut sym) = (start.clone(), start);
                gemm_tn_acc(Dynamic(m), Dynamic(m), Dynamic(k), -0.5, &a, &pa, &mut full);
                gemm_tn_sym_acc(Dynamic(m), Dynamic(k), -0.5, &a, &pa, &mut sym);
                assert!(close(&sym, &full), "gemm_tn_sym {m} {k}");
            }
        }
        // Constant sizes give the same numbers as run-time ones.
        let a: Vec<f64> = (0..15).map(value).collect();
        let b: Vec<f64> = (0..15).map(|i| value(i + 4)).collect();
        let (mut c1, mut c2) = (vec![0.3; 9], vec![0.3; 9]);
        gemm_nn(Fixed::<3>, Fixed::<3>, Fixed::<5>, &a, &b, &mut c1, true);
        gemm_nn(Dynamic(3), Dynamic(3), Dynamic(5), &a, &b, &mut c2, true);
        assert_eq!(c1, c2);
        let (mut c1, mut c2) = (vec![0.3; 6], vec![0.3; 6]);
        gemm_tn_acc(Fixed::<2>, Fixed::<3>, Fixed::<5>, 0.5, &a, &b, &mut c1);
        gemm_tn_acc(Dynamic(2), Dynamic(3), Dynamic(5), 0.5, &a, &b, &mut c2);
        assert_eq!(c1, c2);
        let (mut y1, mut y2) = (vec![0.3; 5], vec![0.3; 5]);
        gemv_t_acc(Fixed::<3>, Fixed::<5>, -1.0, &a, &b, &mut y1);
        gemv_t_acc(Dynamic(3), Dynamic(5), -1.0, &a, &b, &mut y2);
        assert_eq!(y1, y2);
    }

    #[test]
    fn triangular_matrix_solve_equals_column_solves() {
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let mut l = a;
        assert!(cholesky(Fixed::<3>, &mut l, 0.0));
        let s = [1.0, -1.0, 2.0, 0.5, 3.0, -2.0]; // 3×2
        let mut y = s;
        solve_lower_matrix(Fixed::<3>, Fixed::<2>, &l, &mut y);
        for j in 0..2 {
            let mut col = [s[j], s[2 + j], s[4 + j]];
            solve_lower(Dynamic(3), &l, &mut col);
            for i in 0..3 {
                assert!((col[i] - y[i * 2 + j]).abs() < 1e-14);
            }
        }
    }
}
