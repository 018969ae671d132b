//! The L-BFGS memory and its two-loop recursion restricted to the free
//! variables: `d_F = −H_F ∇_F`, `d_B = 0`, where every stored pair `(s, y)`
//! is used through its free components only and skipped when those have no
//! positive curvature. Storage is a ring of `m` pairs allocated once.

use crate::dot::{dot, masked_dot};
use crate::precondition::Preconditioner;

/// `m` pairs `(s_k, y_k)`, newest last.
pub(crate) struct Memory {
    n: usize,
    capacity: usize,
    s: Vec<f64>,
    y: Vec<f64>,
    len: usize,
    /// Slot of the oldest pair.
    first: usize,
    alpha: Vec<f64>,
    rho: Vec<f64>,
    mask: Vec<f64>,
    /// Per slot, `sᵀy` and `yᵀy` over every variable: the free set's
    /// products when no variable is fixed.
    sy: Vec<f64>,
    yy: Vec<f64>,
}

impl Memory {
    /// Room for `capacity` pairs of length `n`.
    pub(crate) fn new(n: usize, capacity: usize) -> Self {
        Self {
            n,
            capacity,
            s: vec![0.0; n * capacity],
            y: vec![0.0; n * capacity],
            len: 0,
            first: 0,
            alpha: vec![0.0; capacity],
            rho: vec![0.0; capacity],
            mask: vec![1.0; n],
            sy: vec![0.0; capacity],
            yy: vec![0.0; capacity],
        }
    }

    /// Forgets every pair (the function changed, or a step failed).
    pub(crate) fn clear(&mut self) {
        self.len = 0;
        self.first = 0;
    }

    /// Pairs stored.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    fn slot(&self, k: usize) -> usize {
        (self.first + k) % self.capacity
    }

    /// Stores `s = z⁺ − z`, `y = ∇⁺ − ∇` if `sᵀy > ε yᵀy` (L-BFGS-B's
    /// test; a pair without positive curvature would make `H` indefinite).
    /// Returns whether it was stored.
    pub(crate) fn push(&mut self, s: &[f64], y: &[f64]) -> bool {
        let (sy, yy) = (dot(s, y), dot(y, y));
        // Written to refuse NaN as well.
        if sy.partial_cmp(&(f64::EPSILON * yy)) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        let slot = if self.len < self.capacity {
            self.len += 1;
            self.slot(self.len - 1)
        } else {
            let oldest = self.first;
            self.first = (self.first + 1) % self.capacity;
            oldest
        };
        let range = slot * self.n..(slot + 1) * self.n;
        self.s[range.clone()].copy_from_slice(s);
        self.y[range].copy_from_slice(y);
        self.sy[slot] = sy;
        self.yy[slot] = yy;
        true
    }

    /// The newest pair `(s, y)`.
    pub(crate) fn newest(&self) -> Option<(&[f64], &[f64])> {
        let n = self.n;
        (self.len > 0).then(|| {
            let slot = self.slot(self.len - 1);
            (
                &self.s[slot * n..(slot + 1) * n],
                &self.y[slot * n..(slot + 1) * n],
            )
        })
    }

    /// `d = −H ∇` on the free set, zero elsewhere; `H` starts from
    /// `precond`'s `H₀` when given, else from the identity scaled by
    /// `sᵀy / yᵀy` of the newest usable pair, and is updated by every
    /// usable pair. Dot products run over the free set (a 0/1 mask, so the
    /// loops vectorise; with every variable free, plain products and each
    /// pair's `sᵀy`, `yᵀy` from when it was stored); updates run over every
    /// entry and the fixed ones are zeroed at the end.
    pub(crate) fn direction(
        &mut self,
        grad: &[f64],
        free: &[bool],
        d: &mut [f64],
        precond: Option<&mut Preconditioner>,
    ) {
        if free.iter().all(|&f| f) {
            self.two_loop::<false>(grad, free, d, precond);
        } else {
            self.two_loop::<true>(grad, free, d, precond);
        }
    }

    fn two_loop<const MASKED: bool>(
        &mut self,
        grad: &[f64],
        free: &[bool],
        d: &mut [f64],
        precond: Option<&mut Preconditioner>,
    ) {
        let n = self.n;
        if MASKED {
            for (m, &f) in self.mask.iter_mut().zip(free) {
                *m = if f { 1.0 } else { 0.0 };
            }
        }
        let mask = &self.mask;
        let product = |a: &[f64], b: &[f64]| -> f64 {
            if MASKED {
                masked_dot(a, b, mask)
            } else {
                dot(a, b)
            }
        };
        if MASKED {
            for ((dj, &gj), &m) in d.iter_mut().zip(grad).zip(mask) {
                *dj = gj * m;
            }
        } else {
            d.copy_from_slice(grad);
        }
        let mut gamma = 1.0;
        let mut have_scale = false;
        for k in (0..self.len).rev() {
            let slot = self.slot(k);
            let s = &self.s[slot * n..(slot + 1) * n];
            let y = &self.y[slot * n..(slot + 1) * n];
            let (sy, yy) = if MASKED {
                (product(s, y), product(y, y))
            } else {
                (self.sy[slot], self.yy[slot])
            };
            if !(sy > f64::EPSILON * yy && yy > 0.0) {
                self.rho[k] = 0.0;
                continue;
            }
            if !have_scale {
                gamma = sy / yy;
                have_scale = true;
            }
            self.rho[k] = 1.0 / sy;
            let a = self.rho[k] * product(s, d);
            self.alpha[k] = a;
            for (dj, &yj) in d.iter_mut().zip(y) {
                *dj -= a * yj;
            }
        }
        match precond {
            Some(p) => p.apply(d),
            None => {
                for dj in d.iter_mut() {
                    *dj *= gamma;
                }
            }
        }
        for k in 0..self.len {
            if self.rho[k] == 0.0 {
                continue;
            }
            let slot = self.slot(k);
            let s = &self.s[slot * n..(slot + 1) * n];
            let y = &self.y[slot * n..(slot + 1) * n];
            let c = self.alpha[k] - self.rho[k] * product(y, d);
            for (dj, &sj) in d.iter_mut().zip(s) {
                *dj += c * sj;
            }
        }
        if MASKED {
            for (dj, &m) in d.iter_mut().zip(mask) {
                *dj = -*dj * m;
            }
        } else {
            for dj in d.iter_mut() {
                *dj = -*dj;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a quadratic with Hessian A, n A-conjugate pairs `(s, A s)` make
    /// BFGS's inverse exactly `A⁻¹` (the hereditary secant property), so the
    /// two-loop recursion must return `−A⁻¹∇`.
    #[test]
    fn recovers_the_inverse_hessian_of_a_quadratic() {
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]];
        let mul = |v: &[f64; 3]| {
            let mut r = [0.0; 3];
            for i in 0..3 {
                for j in 0..3 {
                    r[i] += a[i][j] * v[j];
                }
            }
            r
        };
        let mut mem = Memory::new(3, 5);
        let s1 = [1.0, 0.0, 0.0];
        let y1 = mul(&s1);
        // s2 ⟂_A s1
        let s2 = [-1.0, 4.0, 0.0];
        let y2 = mul(&s2);
        // s3 ⟂_A s1, s2: the cross product of A s1 and A s2.
        let (u, v) = (y1, y2);
        let s3 = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let y3 = mul(&s3);
        for (s, y) in [(s1, y1), (s2, y2), (s3, y3)] {
            assert!(mem.push(&s, &y));
        }
        let grad = [1.0, -2.0, 0.5];
        let mut d = [0.0; 3];
        mem.direction(&grad, &[true; 3], &mut d, None);
        let ad = mul(&d);
        for i in 0..3 {
            assert!(
                (ad[i] + grad[i]).abs() < 1e-12,
                "A d = {ad:?}, ∇ = {grad:?}"
            );
        }
    }

    #[test]
    fn fixed_components_stay_zero_and_direction_descends() {
        let mut mem = Memory::new(3, 2);
        assert!(mem.push(&[1.0, 1.0, 0.0], &[2.0, 1.0, 0.1]));
        assert!(mem.push(&[0.0, 1.0, 1.0], &[0.2, 3.0, 1.0]));
        assert!(mem.push(&[1.0, 0.0, 1.0], &[1.0, 0.5, 2.0]));
        assert_eq!(mem.len(), 2);
        let grad = [1.0, 2.0, -3.0];
        let free = [true, false, true];
        let mut d = [9.0; 3];
        mem.direction(&grad, &free, &mut d, None);
        assert_eq!(d[1], 0.0);
        assert!(d.iter().zip(&grad).map(|(a, b)| a * b).sum::<f64>() < 0.0);
    }

    #[test]
    fn push_and_direction_do_not_allocate() {
        let mut mem = Memory::new(3, 2);
        let mut d = [0.0; 3];
        let n = recede_testkit::alloc::allocations_during(|| {
            for k in 0..5 {
                let s = [1.0, 0.5 * k as f64, 0.1];
                mem.push(&s, &[2.0, 1.0 + k as f64, 0.3]);
                mem.direction(&[1.0, -1.0, 0.5], &[true, k % 2 == 0, true], &mut d, None);
            }
        });
        assert_eq!(n, 0);
    }

    #[test]
    fn the_unmasked_recursion_is_the_masked_one_with_every_variable_free() {
        let mut mem = Memory::new(3, 3);
        assert!(mem.push(&[1.0, 0.5, 0.0], &[2.0, 1.0, 0.1]));
        assert!(mem.push(&[0.0, 1.0, 1.0], &[0.2, 3.0, 1.0]));
        let grad = [1.0, 2.0, -3.0];
        let (mut masked, mut plain) = ([0.0; 3], [0.0; 3]);
        mem.two_loop::<true>(&grad, &[true; 3], &mut masked, None);
        mem.two_loop::<false>(&grad, &[true; 3], &mut plain, None);
        assert_eq!(masked, plain);
        assert!(plain.iter().zip(&grad).map(|(a, b)| a * b).sum::<f64>() < 0.0);
    }

    #[test]
    fn pairs_without_curvature_are_refused() {
        let mut mem = Memory::new(2, 3);
        assert!(!mem.push(&[1.0, 0.0], &[-1.0, 0.0]));
        assert_eq!(mem.len(), 0);
        let mut d = [0.0; 2];
        mem.direction(&[1.0, -1.0], &[true, true], &mut d, None);
        assert_eq!(d, [-1.0, 1.0]);
    }
}
