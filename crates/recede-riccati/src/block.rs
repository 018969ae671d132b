//! A stage's vectors and matrices, and a copy of its QP data, in one block
//! of memory at offsets its shape fixes.
//!
//! A pass over a stage touches some twenty short vectors. Kept apart, each
//! is a pointer and a length to load and a bound to check; in one block,
//! cut at offsets that are constants for the compiled shapes
//! ([`crate::shape`]), they are one base pointer and one check per pass.
//! The first four parts (`π`, `p`, `Δπ`, `P`) depend on the states alone,
//! so the previous stage finds them knowing only its successor's size.

use crate::dense::Dim;
use crate::shape::Shape;

/// The number of parts of a block.
const PARTS: usize = 20;

/// The parts' lengths, in their order in the block (the order of
/// [`Parts`]' fields).
#[inline(always)]
fn lengths(nu: usize, nx: usize, nx1: usize) -> [usize; PARTS] {
    let nv = nu + nx;
    [
        nx,       // pi
        nx,       // pv
        nx,       // dpi
        nx * nx,  // p
        nv,       // v
        nv,       // dv
        nv,       // rv
        nv,       // gg
        nu,       // yv
        nx1,      // rb
        nx1,      // m
        nu * nu,  // l
        nu * nx,  // y
        nx1 * nx, // pa
        nx1 * nu, // pb
        nv * nv,  // h
        nv,       // g
        nx1 * nx, // a
        nx1 * nu, // b
        nx1,      // c
    ]
}

/// The length of the block of a stage with `nu` controls, `nx` states and
/// `nx1` next states.
pub(crate) fn block_len(nu: usize, nx: usize, nx1: usize) -> usize {
    lengths(nu, nx, nx1).iter().sum()
}

/// A stage's block cut into its parts.
pub(crate) struct Parts<'a> {
    /// The dynamics multiplier `π_k` (of `x_k = A x_{k−1} + …`).
    pub pi: &'a mut [f64],
    /// The recursion's vector `p_k` (`Δπ_k = P_k Δx_k + p_k`).
    pub pv: &'a mut [f64],
    /// `Δπ_k`.
    pub dpi: &'a mut [f64],
    /// The recursion's matrix `P_k`.
    pub p: &'a mut [f64],
    /// The variables `v = (u, x)`.
    pub v: &'a mut [f64],
    /// `Δv`.
    pub dv: &'a mut [f64],
    /// The stationarity residual `r_v`.
    pub rv: &'a mut [f64],
    /// The condensed gradient `ĝ = r_v + Dᵀq`.
    pub gg: &'a mut [f64],
    /// `y = L⁻¹(r̃ + Bᵀ m)`.
    pub yv: &'a mut [f64],
    /// The dynamics residual `r_b`.
    pub rb: &'a mut [f64],
    /// `m = p_{k+1} − P_{k+1} r_b`.
    pub m: &'a mut [f64],
    /// The Cholesky factor `L` of `R̃`.
    pub l: &'a mut [f64],
    /// `Y = L⁻¹ S̃`.
    pub y: &'a mut [f64],
    /// `P_{k+1} A`.
    pub pa: &'a mut [f64],
    /// `P_{k+1} B`.
    pub pb: &'a mut [f64],
    /// The QP's `H`, `g`, `A`, `B`, `c` (copied in at the start of a solve).
    pub h: &'a mut [f64],
    pub g: &'a mut [f64],
    pub a: &'a mut [f64],
    pub b: &'a mut [f64],
    pub c: &'a mut [f64],
}

/// The first `n` values of `rest`, `rest` moved past them.
#[inline(always)]
fn cut<'a>(rest: &mut &'a mut [f64], n: usize) -> &'a mut [f64] {
    let (head, tail) = std::mem::take(rest).split_at_mut(n);
    *rest = tail;
    head
}

/// The parts of `block`, a stage of shape `sh`'s.
#[inline(always)]
pub(crate) fn parts<S: Shape>(sh: S, block: &mut [f64]) -> Parts<'_> {
    let len = lengths(sh.u().n(), sh.x().n(), sh.x1().n());
    let total: usize = len.iter().sum();
    let mut rest = &mut block[..total];
    let r = &mut rest;
    Parts {
        pi: cut(r, len[0]),
        pv: cut(r, len[1]),
        dpi: cut(r, len[2]),
        p: cut(r, len[3]),
        v: cut(r, len[4]),
        dv: cut(r, len[5]),
        rv: cut(r, len[6]),
        gg: cut(r, len[7]),
        yv: cut(r, len[8]),
        rb: cut(r, len[9]),
        m: cut(r, len[10]),
        l: cut(r, len[11]),
        y: cut(r, len[12]),
        pa: cut(r, len[13]),
        pb: cut(r, len[14]),
        h: cut(r, len[15]),
        g: cut(r, len[16]),
        a: cut(r, len[17]),
        b: cut(r, len[18]),
        c: cut(r, len[19]),
    }
}

/// Where a stage's `x` and `Δx` start in its block (`nu` controls, `nx`
/// states).
#[inline(always)]
fn state_offsets(nu: usize, nx: usize) -> (usize, usize) {
    let v = 3 * nx + nx * nx;
    (v + nu, v + nu + nx + nu)
}

/// What a stage reads of its successor (of `n1` states, `nu1` controls).
pub(crate) struct Link<'a> {
    pub pi: &'a [f64],
    pub pv: &'a [f64],
    pub p: &'a [f64],
    /// The successor's states.
    pub x: &'a [f64],
}

/// [`Link`] of the successor's `block`.
#[inline(always)]
pub(crate) fn link<N: Dim>(n1: N, nu1: usize, block: &[f64]) -> Link<'_> {
    let n = n1.n();
    let (x, _) = state_offsets(nu1, n);
    let head = &block[..3 * n + n * n];
    Link {
        pi: &head[..n],
        pv: &head[n..2 * n],
        p: &head[3 * n..],
        x: &block[x..x + n],
    }
}

/// What the forward sweep writes of its successor: `Δx`, `Δπ` (from `P`
/// and `p`).
pub(crate) struct LinkMut<'a> {
    pub pv: &'a [f64],
    pub dpi: &'a mut [f64],
    pub p: &'a [f64],
    pub dx: &'a mut [f64],
}

/// [`LinkMut`] of the successor's `block`.
#[inline(always)]
pub(crate) fn link_mut<N: Dim>(n1: N, nu1: usize, block: &mut [f64]) -> LinkMut<'_> {
    let n = n1.n();
    let (_, dx) = state_offsets(nu1, n);
    let (head, tail) = block.split_at_mut(3 * n + n * n);
    let (_, head) = head.split_at_mut(n);
    let (pv, head) = head.split_at_mut(n);
    let (dpi, p) = head.split_at_mut(n);
    let dx = &mut tail[dx - (3 * n + n * n)..][..n];
    LinkMut { pv, dpi, p, dx }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::DynamicShape;

    /// The parts tile the block in order, and the links find the parts
    /// the previous stage uses.
    #[test]
    fn parts_tile_the_block_and_links_find_them() {
        for (nu, nx, nx1) in [(2, 3, 3), (0, 3, 0), (2, 0, 3), (1, 4, 2), (3, 2, 0)] {
            let n = block_len(nu, nx, nx1);
            let mut block: Vec<f64> = (0..n).map(|i| i as f64).collect();
            let sh = DynamicShape {
                u: nu,
                x: nx,
                x1: nx1,
            };
            let p = parts(sh, &mut block);
            let all = [
                &*p.pi, &*p.pv, &*p.dpi, &*p.p, &*p.v, &*p.dv, &*p.rv, &*p.gg, &*p.yv, &*p.rb,
                &*p.m, &*p.l, &*p.y, &*p.pa, &*p.pb, &*p.h, &*p.g, &*p.a, &*p.b, &*p.c,
            ];
            let flat: Vec<f64> = all.iter().flat_map(|s| s.iter().copied()).collect();
            assert_eq!(flat, (0..n).map(|i| i as f64).collect::<Vec<_>>());
            let (pi, pv, pp, x) = (
                p.pi.to_vec(),
                p.pv.to_vec(),
                p.p.to_vec(),
                p.v[nu..].to_vec(),
            );
            let (dpi, dx) = (p.dpi.to_vec(), p.dv[nu..].to_vec());
            let l = link(crate::dense::Dynamic(nx), nu, &block);
            assert_eq!((l.pi, l.pv, l.p, l.x), (&pi[..], &pv[..], &pp[..], &x[..]));
            let l = link_mut(crate::dense::Dynamic(nx), nu, &mut block);
            assert_eq!(
                (l.pv, &*l.dpi, l.p, &*l.dx),
                (&pv[..], &dpi[..], &pp[..], &dx[..])
            );
        }
    }
}
