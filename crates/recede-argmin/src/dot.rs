//! Dot products summed in eight interleaved partial sums. A single running
//! sum is a chain of dependent additions the compiler may not reorder (it
//! would change the rounding), so it runs at one addition per latency;
//! eight independent sums keep the vector units busy instead. The two-loop
//! recursion is dominated by such products (two to three per stored pair).

const LANES: usize = 8;

/// `aᵀb` over the common length.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut acc = [0.0; LANES];
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    fold(acc) + tail
}

/// `Σ a_i b_i m_i` over the common length (`m` a 0/1 mask).
#[inline]
pub(crate) fn masked_dot(a: &[f64], b: &[f64], m: &[f64]) -> f64 {
    let n = a.len().min(b.len()).min(m.len());
    let (a, b, m) = (&a[..n], &b[..n], &m[..n]);
    let (ca, cb, cm) = (
        a.chunks_exact(LANES),
        b.chunks_exact(LANES),
        m.chunks_exact(LANES),
    );
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .zip(cm.remainder())
        .map(|((x, y), w)| x * y * w)
        .sum();
    let mut acc = [0.0; LANES];
    for ((x, y), w) in ca.zip(cb).zip(cm) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l] * w[l];
        }
    }
    fold(acc) + tail
}

#[inline(always)]
fn fold(acc: [f64; LANES]) -> f64 {
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every length from 0 to 50 (whole chunks, remainders, both), against
    /// the plain sums; relative to the sum of magnitudes, which bounds
    /// either order's rounding.
    #[test]
    fn products_equal_the_plain_sums_at_every_length() {
        let value = |i: usize| ((i * 7919) % 23) as f64 / 7.0 - 1.5;
        for n in 0..=50 {
            let a: Vec<f64> = (0..n).map(value).collect();
            let b: Vec<f64> = (0..n).map(|i| value(i + 11)).collect();
            let m: Vec<f64> = (0..n).map(|i| (i % 3 != 1) as u8 as f64).collect();
            let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            let masked: f64 = a.iter().zip(&b).zip(&m).map(|((x, y), w)| x * y * w).sum();
            let scale: f64 = a.iter().zip(&b).map(|(x, y)| (x * y).abs()).sum::<f64>() + 1.0;
            assert!((dot(&a, &b) - plain).abs() <= 1e-15 * scale, "n = {n}");
            assert!(
                (masked_dot(&a, &b, &m) - masked).abs() <= 1e-15 * scale,
                "n = {n}"
            );
        }
        // Lengths differ: the common prefix.
        assert_eq!(dot(&[1.0, 2.0, 3.0], &[4.0, 5.0]), 14.0);
        assert_eq!(masked_dot(&[1.0, 2.0], &[4.0, 5.0], &[0.0, 1.0]), 10.0);
    }
}
