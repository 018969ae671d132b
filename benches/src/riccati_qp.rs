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

/// Writes `qp` as text for programs outside Rust (the HPIPM comparison,
/// `benches/hpipm`): a header line `recede-ocp-qp 1`, the horizon `N`, a
/// line `nx nu ng` per stage, then per stage its data in the order and
/// layout of [`recede_riccati::StageData`] (row-major, `v = (u, x)`): `A`,
/// `B`, `b`, `H`, `g`, `C`, `lg`, `ug`, `lb`, `ub`, the penalties; each
/// number in Rust's shortest round-trip form (`inf`, `-inf` for infinite
/// bounds), then, with `solution`, a line `solution` and each stage's
/// `v_k`.
pub fn write_text(
    qp: &OcpQp,
    solution: Option<&[Vec<f64>]>,
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    let dims = qp.dims();
    let n = dims.horizon();
    writeln!(out, "recede-ocp-qp 1")?;
    writeln!(out, "{n}")?;
    for k in 0..=n {
        writeln!(out, "{} {} {}", dims.nx(k), dims.nu(k), dims.ng(k))?;
    }
    let line = |out: &mut dyn std::io::Write, values: &[f64]| -> std::io::Result<()> {
        let text: Vec<String> = values.iter().map(|x| format!("{x:e}")).collect();
        writeln!(out, "{}", text.join(" "))
    };
    for k in 0..=n {
        let s = qp.stage(k);
        for values in [
            &s.a, &s.b, &s.c, &s.h, &s.g, &s.d, &s.lg, &s.ug, &s.lb, &s.ub, &s.penalty,
        ] {
            line(out, values)?;
        }
    }
    if let Some(v) = solution {
        writeln!(out, "solution")?;
        for vk in v {
            line(out, vk)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The text holds every number of the QP in the documented order, and
    /// each reads back to the same `f64`.
    #[test]
    fn the_text_form_reads_back_to_the_same_numbers() {
        let qp = unicycle_qp(4);
        let solution = vec![vec![0.25, -1.0 / 3.0]; 5];
        let mut text = Vec::new();
        write_text(&qp, Some(&solution), &mut text).expect("write");
        let text = String::from_utf8(text).expect("utf-8");
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("recede-ocp-qp 1"));
        assert_eq!(lines.next(), Some("4"));
        let dims: Vec<&str> = lines.by_ref().take(5).collect();
        assert_eq!(dims, ["0 2 0", "3 2 0", "3 2 0", "3 2 0", "3 0 2"]);
        let mut expected = Vec::new();
        for k in 0..=4 {
            let s = qp.stage(k);
            for values in [
                &s.a, &s.b, &s.c, &s.h, &s.g, &s.d, &s.lg, &s.ug, &s.lb, &s.ub, &s.penalty,
            ] {
                expected.push(values.clone());
            }
        }
        expected.push(Vec::new());
        expected.extend(solution);
        let read: Vec<Vec<f64>> = lines
            .map(|l| {
                if l == "solution" {
                    Vec::new()
                } else {
                    l.split_whitespace()
                        .map(|x| x.parse().expect("a number"))
                        .collect()
                }
            })
            .collect();
        assert_eq!(read.len(), expected.len());
        for (r, e) in read.iter().zip(&expected) {
            assert_eq!(r.len(), e.len());
            for (a, b) in r.iter().zip(e) {
                assert!(a == b, "{a} read back, {b} written");
            }
        }
        assert!(text.contains("-inf") && text.contains(" inf"));
    }
}
