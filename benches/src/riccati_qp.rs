//! The QP of a linearised unicycle, for the Riccati solver's benchmarks.

use recede_riccati::{OcpQp, OcpQpDims};

/// The unicycle linearised along a circular arc: `x⁺ = x + h (v cos θ, v sin θ, ω)`,
/// cost `h (|x|² + 0.01 |u|²)`, `|v| ≤ 1`, `|ω| ≤ 1`, terminal rows on
/// `(x, y)` within ±1e-3 of the target of 0.2 in x.
pub fn unicycle_qp(n: usize) -> OcpQp {
    let h = std::f64::consts::FRAC_PI_2 / n as f64;
    let dims = OcpQpDims::new(
        std::iter::once(0)
            .chain(std::iter::repeat_n(3, n))
            .collect(),
        std::iter::repeat_n(2, n)
            .chain(std::iter::once(0))
            .collect(),
        std::iter::repeat_n(0, n)
            .chain(std::iter::once(2))
            .collect(),
    )
    .expect("dims");
    let mut qp = OcpQp::new(dims);
    for k in 0..=n {
        let theta = 0.5 + 0.6 * k as f64 / n as f64;
        let v = 0.6;
        let s = qp.stage_mut(k);
        if k < n {
            s.b.copy_from_slice(&[h * theta.cos(), 0.0, h * theta.sin(), 0.0, 0.0, h]);
            for i in 0..2 {
                s.lb[i] = -1.0 - 0.1 * i as f64;
                s.ub[i] = 1.0;
            }
        }
        if k == 0 {
            s.c.copy_from_slice(&[1.0, 1.0, 0.0]);
            s.h[0] = 0.01 * h;
            s.h[3] = 0.01 * h;
        } else {
            let nv = if k < n { 5 } else { 3 };
            let off = nv - 3;
            if k < n {
                s.a.copy_from_slice(&[
                    1.0,
                    0.0,
                    -h * v * theta.sin(),
                    0.0,
                    1.0,
                    h * v * theta.cos(),
                    0.0,
                    0.0,
                    1.0,
                ]);
                s.h[0] = 0.01 * h;
                s.h[nv + 1] = 0.01 * h;
            }
            for i in 0..3 {
                s.h[(off + i) * nv + off + i] = h;
            }
        }
        if k == n {
            s.d.copy_from_slice(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
            s.lg.copy_from_slice(&[0.199, -0.001]);
            s.ug.copy_from_slice(&[0.201, 0.001]);
            s.h.iter_mut().step_by(4).for_each(|x| *x *= 10.0);
        }
    }
    qp
}
