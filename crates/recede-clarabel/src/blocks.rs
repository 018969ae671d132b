//! The Hessian as dense diagonal blocks: the connected components of its
//! sparsity graph. A transcribed OCP's Lagrangian is separable across
//! intervals (multiple shooting: one block per `(x_k, u_k)`), so its blocks
//! are small; making each positive definite, or updating each by BFGS, keeps
//! the QP's sparsity and is exact per block because the Lagrangian's
//! gradient splits the same way.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::{MatMut, MatRef, Par};

/// Dense symmetric blocks over a partition of the variables, stored
/// column-major one after another.
pub struct BlockHessian {
    /// Variables of each block, ascending.
    pub members: Vec<Vec<usize>>,
    /// For each variable: its block and position in it.
    pub place: Vec<(usize, usize)>,
    /// Start of each block's storage in `values`.
    pub offset: Vec<usize>,
    /// The block entries.
    pub values: Vec<f64>,
    /// Per Hessian triplet: the storage indices of `(r, c)` and `(c, r)`.
    triplet_slots: Vec<(usize, usize)>,
    /// Eigen-decomposition workspace, sized for the largest block.
    evd: EvdWork,
}

struct EvdWork {
    copy: Vec<f64>,
    vectors: Vec<f64>,
    eigenvalues: Vec<f64>,
    scratch: Vec<f64>,
    stack: MemBuffer,
}

/// What convexifying the exact Hessian changed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Convexified {
    /// Eigenvalues raised or mirrored to make the blocks positive definite.
    pub modified_eigenvalues: usize,
    /// The smallest eigenvalue before the change (over all blocks).
    pub min_eigenvalue: f64,
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl BlockHessian {
    /// Blocks of the `n × n` lower-triangle pattern `rows`, `cols`.
    pub fn new(n: usize, rows: &[usize], cols: &[usize]) -> Self {
        let mut parent: Vec<usize> = (0..n).collect();
        for (&r, &c) in rows.iter().zip(cols) {
            let (a, b) = (find(&mut parent, r), find(&mut parent, c));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
        let mut block_of_root = vec![usize::MAX; n];
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut place = vec![(0, 0); n];
        for (j, slot) in place.iter_mut().enumerate() {
            let root = find(&mut parent, j);
            if block_of_root[root] == usize::MAX {
                block_of_root[root] = members.len();
                members.push(Vec::new());
            }
            let b = block_of_root[root];
            *slot = (b, members[b].len());
            members[b].push(j);
        }
        let mut offset = Vec::with_capacity(members.len());
        let mut total = 0;
        for m in &members {
            offset.push(total);
            total += m.len() * m.len();
        }
        let mut this = Self {
            members,
            place,
            offset,
            values: vec![0.0; total],
            triplet_slots: Vec::new(),
            evd: EvdWork::new(2),
        };
        this.triplet_slots = rows
            .iter()
            .zip(cols)
            .map(|(&r, &c)| (this.slot(r, c), this.slot(c, r)))
            .collect();
        let largest = this.members.iter().map(Vec::len).max().unwrap_or(0);
        // faer's scratch computation needs a dimension of at least 2.
        this.evd = EvdWork::new(largest.max(2));
        this
    }

    /// Storage index of entry `(r, c)`; both must be in the same block.
    pub fn slot(&self, r: usize, c: usize) -> usize {
        let (b, i) = self.place[r];
        let (_, j) = self.place[c];
        self.offset[b] + j * self.members[b].len() + i
    }

    /// Whether `r` and `c` share a block.
    pub fn same_block(&self, r: usize, c: usize) -> bool {
        self.place[r].0 == self.place[c].0
    }

    /// Loads the lower-triangle triplet values `hess` (both halves are set).
    pub fn load(&mut self, hess: &[f64]) {
        self.values.fill(0.0);
        for (&(a, b), &v) in self.triplet_slots.iter().zip(hess) {
            self.values[a] = v;
            self.values[b] = v;
        }
    }

    /// `xᵀ B x` over all blocks.
    pub fn quadratic_form(&self, x: &[f64]) -> f64 {
        let mut total = 0.0;
        for (b, m) in self.members.iter().enumerate() {
            let k = m.len();
            let block = &self.values[self.offset[b]..self.offset[b] + k * k];
            for (j, &cj) in m.iter().enumerate() {
                let col: f64 = m
                    .iter()
                    .enumerate()
                    .map(|(i, &ri)| block[j * k + i] * x[ri])
                    .sum();
                total += x[cj] * col;
            }
        }
        total
    }

    /// Sets every block to `scale · I`.
    pub fn set_identity(&mut self, scale: f64) {
        self.values.fill(0.0);
        for (b, m) in self.members.iter().enumerate() {
            let k = m.len();
            for i in 0..k {
                self.values[self.offset[b] + i * k + i] = scale;
            }
        }
    }

    /// Makes every block positive definite: blocks whose smallest eigenvalue
    /// is at least `floor` are kept; in the others each eigenvalue `λ`
    /// becomes `max(|λ|, floor)`.
    pub fn convexify(&mut self, floor: f64) -> Convexified {
        let mut report = Convexified {
            modified_eigenvalues: 0,
            min_eigenvalue: f64::INFINITY,
        };
        for b in 0..self.members.len() {
            let k = self.members[b].len();
            let start = self.offset[b];
            let block = &mut self.values[start..start + k * k];
            if k == 1 {
                report.min_eigenvalue = report.min_eigenvalue.min(block[0]);
                if block[0] < floor {
                    block[0] = block[0].abs().max(floor);
                    report.modified_eigenvalues += 1;
                }
                continue;
            }
            let w = &mut self.evd;
            w.copy[..k * k].copy_from_slice(block);
            let ok = {
                let a = MatRef::from_column_major_slice(&w.copy[..k * k], k, k);
                let u = MatMut::from_column_major_slice_mut(&mut w.vectors[..k * k], k, k);
                let s = faer::diag::DiagMut::from_slice_mut(&mut w.eigenvalues[..k]);
                evd::self_adjoint_evd(
                    a,
                    s,
                    Some(u),
                    Par::Seq,
                    MemStack::new(&mut w.stack),
                    Default::default(),
                )
                .is_ok()
            };
            let lambda = &mut w.eigenvalues[..k];
            if !ok {
                // Not expected for finite symmetric input; fall back to a
                // diagonal shift large enough by Gershgorin.
                let shift = gershgorin_shift(block, k, floor);
                for i in 0..k {
                    block[i * k + i] += shift;
                }
                report.modified_eigenvalues += k;
                report.min_eigenvalue = report.min_eigenvalue.min(-shift);
                continue;
            }
            report.min_eigenvalue = report.min_eigenvalue.min(lambda[0]);
            if lambda[0] >= floor {
                continue;
            }
            for l in lambda.iter_mut() {
                if *l < floor {
                    *l = l.abs().max(floor);
                    report.modified_eigenvalues += 1;
                }
            }
            // block = U diag(λ) Uᵀ
            let u = &w.vectors[..k * k];
            for c in 0..k {
                for r in 0..k {
                    let mut acc = 0.0;
                    for (e, &l) in lambda.iter().enumerate() {
                        acc += u[e * k + r] * l * u[e * k + c];
                    }
                    block[c * k + r] = acc;
                }
            }
        }
        if report.min_eigenvalue == f64::INFINITY {
            report.min_eigenvalue = 0.0;
        }
        report
    }

    /// Damped (Powell) BFGS update of every block with the pieces of the
    /// step `s` and gradient change `y` on its variables. Blocks whose step
    /// is negligible are left alone. Returns how many blocks were damped.
    pub fn bfgs_update(&mut self, s: &[f64], y: &[f64]) -> usize {
        let mut damped = 0;
        let w = &mut self.evd;
        for (b, members) in self.members.iter().enumerate() {
            let k = members.len();
            let start = self.offset[b];
            let block = &mut self.values[start..start + k * k];
            let (sb, rest) = w.scratch.split_at_mut(k);
            let (bs, rest) = rest.split_at_mut(k);
            let r = &mut rest[..k];
            let mut ss = 0.0;
            for (i, &j) in members.iter().enumerate() {
                sb[i] = s[j];
                ss += s[j] * s[j];
            }
            if ss <= f64::EPSILON * f64::EPSILON {
                continue;
            }
            let mut sbs = 0.0;
            for i in 0..k {
                bs[i] = (0..k).map(|c| block[c * k + i] * sb[c]).sum();
                sbs += sb[i] * bs[i];
            }
            let sy: f64 = members.iter().enumerate().map(|(i, &j)| sb[i] * y[j]).sum();
            if sbs <= 0.0 {
                continue;
            }
            let theta = if sy >= 0.2 * sbs {
                1.0
            } else {
                damped += 1;
                0.8 * sbs / (sbs - sy)
            };
            let mut sr = 0.0;
            for (i, &j) in members.iter().enumerate() {
                r[i] = theta * y[j] + (1.0 - theta) * bs[i];
                sr += sb[i] * r[i];
            }
            if sr <= 0.0 {
                continue;
            }
            for c in 0..k {
                for i in 0..k {
                    block[c * k + i] += r[i] * r[c] / sr - bs[i] * bs[c] / sbs;
                }
            }
        }
        damped
    }
}

/// Clears the upper halves of the vector registers after faer's kernels.
///
/// faer picks AVX-512 kernels at run time; code compiled for SSE that runs
/// while the upper state is dirty (Debian's Ipopt, MUMPS and BLAS, in the
/// same process) pays a false dependency on every instruction. Measured on
/// this Intel Xeon: Ipopt's multiple-shooting unicycle solve took 15.6 ms
/// alone and 53 ms after an exact-Hessian SQP solve in the same process.
pub fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX (checked above), which is all
            // `vzeroupper` needs; it only zeroes bits 128 and up of the
            // vector registers, which no live Rust value occupies between
            // calls.
            unsafe { zero_upper() }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn zero_upper() {
    std::arch::x86_64::_mm256_zeroupper();
}

/// A diagonal shift that makes the `k × k` block at least `floor` on its
/// Gershgorin discs.
fn gershgorin_shift(block: &[f64], k: usize, floor: f64) -> f64 {
    let mut lowest = f64::INFINITY;
    for i in 0..k {
        let off: f64 = (0..k)
            .filter(|&c| c != i)
            .map(|c| block[c * k + i].abs())
            .sum();
        lowest = lowest.min(block[i * k + i] - off);
    }
    (floor - lowest).max(0.0)
}

impl EvdWork {
    fn new(k: usize) -> Self {
        let req = evd::self_adjoint_evd_scratch::<f64>(
            k,
            ComputeEigenvectors::Yes,
            Par::Seq,
            Default::default(),
        );
        Self {
            copy: vec![0.0; k * k],
            vectors: vec![0.0; k * k],
            eigenvalues: vec![0.0; k],
            scratch: vec![0.0; 3 * k],
            stack: MemBuffer::new(req),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense(h: &BlockHessian, n: usize) -> Vec<Vec<f64>> {
        let mut m = vec![vec![0.0; n]; n];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                if h.same_block(r, c) {
                    *v = h.values[h.slot(r, c)];
                }
            }
        }
        m
    }

    #[test]
    fn blocks_are_the_connected_components() {
        // 0–2 coupled, 1 alone, 3–4 coupled.
        let h = BlockHessian::new(5, &[0, 2, 1, 4, 3], &[0, 0, 1, 3, 3]);
        assert_eq!(h.members, vec![vec![0, 2], vec![1], vec![3, 4]]);
        assert!(h.same_block(0, 2) && !h.same_block(0, 1));
    }

    #[test]
    fn convexify_keeps_definite_blocks_and_mirrors_negative_eigenvalues() {
        // Block [[2, 1], [1, 2]] (eigenvalues 1, 3) is kept; [[0, 2], [2, 0]]
        // (eigenvalues −2, 2) becomes 2·I.
        let mut h = BlockHessian::new(4, &[0, 1, 1, 2, 3, 3], &[0, 0, 1, 2, 2, 3]);
        h.load(&[2.0, 1.0, 2.0, 0.0, 2.0, 0.0]);
        let report = h.convexify(1e-8);
        assert_eq!(report.modified_eigenvalues, 1);
        assert!((report.min_eigenvalue + 2.0).abs() < 1e-12);
        let m = dense(&h, 4);
        assert_eq!(m[0][..2], [2.0, 1.0]);
        for (r, row) in m.iter().enumerate().skip(2) {
            for (c, &v) in row.iter().enumerate().skip(2) {
                let want = if r == c { 2.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-12, "{m:?}");
            }
        }
    }

    #[test]
    fn damped_bfgs_keeps_the_secant_condition_and_definiteness() {
        let mut h = BlockHessian::new(2, &[1], &[0]);
        h.set_identity(1.0);
        // Positive curvature: B⁺ s = y exactly.
        let (s, y) = ([1.0, 0.5], [3.0, 1.0]);
        assert_eq!(h.bfgs_update(&s, &y), 0);
        let m = dense(&h, 2);
        for i in 0..2 {
            let bs = m[i][0] * s[0] + m[i][1] * s[1];
            assert!((bs - y[i]).abs() < 1e-12, "{m:?}");
        }
        // Negative curvature is damped and B stays positive definite.
        assert_eq!(h.bfgs_update(&[1.0, 0.0], &[-1.0, 0.0]), 1);
        let m = dense(&h, 2);
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        assert!(m[0][0] > 0.0 && det > 0.0, "{m:?}");
    }
}
