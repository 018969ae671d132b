//! HPIPM, the Riccati interior point behind acados, on the Riccati bench's
//! QP (the linearised unicycle of `recede_benches::riccati_qp`), against
//! our solver in the same sitting: the HPIPM that CasADi's wheel ships
//! (its `libhpipm.so`, `libblasfeo.so` and headers), driven by a small C
//! program (`benches/hpipm/ocp_qp.c`) that reads the QP as our probe
//! writes it (`riccati_qp --write-qp`). Its table goes to
//! `hpipm-comparison.md` in the bench's output directory.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result};

/// HPIPM's modes (`hpipm_mode`), in its order.
const MODES: [&str; 4] = ["speed_abs", "speed", "balance", "robust"];

/// The tolerance both solvers run at in the timed rows: HPIPM's default
/// for its equality, inequality and complementarity residuals.
const TOLERANCE: &str = "1e-8";

/// How far HPIPM's robust mode at 1e-12 may be from our reference solution
/// (1e-12) for the two to count as one QP (they agree to about 2e-9).
const SAME_QP: f64 = 1e-7;

/// Alternated rounds of every solver; each row keeps its fastest.
const ROUNDS: usize = 3;

/// Batches within one run of a program (its fastest batch's mean is the
/// run's time).
const BATCHES: &str = "3";

/// One timed row: a solver's start at one horizon.
#[derive(Debug, Clone)]
struct Row {
    status: String,
    iterations: String,
    us: f64,
    error: f64,
}

/// Runs the comparison with the virtual environment's `python` and
/// CasADi's package directory `casadi` (the one holding `libhpipm.so`);
/// skipped with a note when the library, its headers or a C compiler is
/// missing. `command` names what ran it, for the page.
pub fn comparison(
    python: &Path,
    casadi: &Path,
    command: &str,
    quick: bool,
    out: &Path,
) -> Result<()> {
    let skip = |why: String| {
        eprintln!("xtask: HPIPM comparison skipped: {why}");
        Ok(())
    };
    let include = casadi.join("include");
    if !casadi.join("libhpipm.so").exists() || !include.join("hpipm_d_ocp_qp_ipm.h").exists() {
        return skip(format!(
            "no libhpipm.so with its headers in {}",
            casadi.display()
        ));
    }
    let work = PathBuf::from("target/hpipm");
    std::fs::create_dir_all(&work)
        .with_context(|| format!("could not create {}", work.display()))?;
    let harness = work.join("ocp_qp");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let mut compile = Command::new(&cc);
    compile
        .args(["-O2", "-std=c11", "benches/hpipm/ocp_qp.c", "-I"])
        .arg(&include)
        .arg("-L")
        .arg(casadi)
        .args(["-lhpipm", "-lblasfeo", "-lm"])
        .arg(format!("-Wl,-rpath,{}", casadi.display()))
        .arg("-o")
        .arg(&harness);
    if !compile.status().is_ok_and(|s| s.success()) {
        return skip(format!("{cc} could not build benches/hpipm/ocp_qp.c"));
    }
    let mut build = super::cargo();
    build.args([
        "build",
        "--quiet",
        "--release",
        "-p",
        "recede-benches",
        "--bin",
        "riccati_qp",
    ]);
    if !build.status().is_ok_and(|s| s.success()) {
        return skip("the probe riccati_qp did not build".into());
    }
    let target = std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| "target".into());
    let probe = Path::new(&target).join("release/riccati_qp");
    let horizons: &[usize] = if quick {
        &[20]
    } else {
        &[10, 20, 50, 100, 200]
    };
    let mut rows: BTreeMap<(usize, String, String), Row> = BTreeMap::new();
    // Each solver's instructions per cold + warm pair, by horizon and label.
    let mut counts: BTreeMap<(usize, String), u64> = BTreeMap::new();
    let mut labels: Vec<(usize, String)> = Vec::new();
    let mut refused = Vec::new();
    for &n in horizons {
        let qp = work.join(format!("qp{n}.txt"));
        let written = Command::new(&probe)
            .args([n.to_string().as_str(), "1", "--tsv", "--write-qp"])
            .arg(&qp)
            .output()
            .context("could not run the probe riccati_qp")?;
        if !written.status.success() {
            return skip(format!(
                "riccati_qp could not write the QP at N = {n}: {}",
                String::from_utf8_lossy(&written.stderr).trim()
            ));
        }
        let check = run_tsv(
            Command::new(&harness)
                .arg(&qp)
                .args(["1", "1", "3", "1e-12"]),
        )?;
        let difference = check
            .first()
            .and_then(|fields| fields.get(6))
            .and_then(|e| e.parse::<f64>().ok())
            .unwrap_or(f64::INFINITY);
        if difference.is_nan() || difference > SAME_QP {
            refused.push(format!(
                "N = {n}: HPIPM's solution at 1e-12 is {difference:.1e} from ours, not the same QP; left out"
            ));
            continue;
        }
        // About 20 ms a batch: ours takes about 2.5 µs a stage cold, HPIPM
        // (this build) about 15.
        let ours = (8000 / n).max(10).to_string();
        let theirs = (1300 / n).max(5).to_string();
        let contenders = contenders(&probe, &harness, &qp, n);
        for c in &contenders {
            labels.push((n, c.label.clone()));
        }
        for _ in 0..ROUNDS {
            for c in &contenders {
                let solves = if c.ours { &ours } else { &theirs };
                keep_fastest(
                    &mut rows,
                    n,
                    &c.label,
                    run_tsv(&mut c.command(solves, BATCHES))?,
                );
            }
        }
        for c in &contenders {
            let one = instructions(c.command("1", "1"));
            let two = instructions(c.command("2", "1"));
            if let (Some(one), Some(two)) = (one, two) {
                counts.insert((n, c.label.clone()), two.saturating_sub(one));
            }
        }
    }
    let mut table = String::from(
        "| solver | N | cold: iterations | µs | max abs(v − v*) | warm: iterations | µs | instructions, cold + warm |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (n, label) in labels {
        let get = |start: &str| rows.get(&(n, label.clone(), start.to_string()));
        let (Some(cold), Some(warm)) = (get("cold"), get("warm")) else {
            continue;
        };
        let its = |r: &Row| {
            if r.status == "Solved" || r.status == "0" {
                r.iterations.clone()
            } else {
                format!("{} ({})", r.iterations, status_name(&r.status))
            }
        };
        let count = counts
            .get(&(n, label.clone()))
            .map_or_else(|| "–".to_string(), |c| thousands(*c));
        table.push_str(&format!(
            "| {label} | {n} | {} | {:.1} | {:.1e} | {} | {:.1} | {count} |\n",
            its(cold),
            cold.us,
            cold.error,
            its(warm),
            warm.us,
        ));
    }
    for note in &refused {
        table.push_str(&format!("\n{note}\n"));
    }
    let text = format!(
        "HPIPM of CasADi {}'s wheel against recede's Riccati solver on the Riccati bench's QP, \
         measured by `{command}{}` at commit `{}` ({ROUNDS} alternated rounds, each row \
         its fastest; `v*` the solution to 1e-12, on which the two agree within {SAME_QP:e}):\n\n{table}",
        casadi_version(python),
        if quick { " --quick" } else { "" },
        super::short_commit(),
    );
    std::fs::create_dir_all(out).with_context(|| format!("could not create {}", out.display()))?;
    let page = out.join("hpipm-comparison.md");
    std::fs::write(&page, &text).with_context(|| format!("could not write {}", page.display()))?;
    print!("{table}");
    Ok(())
}

/// One solver of the table: its program and the arguments around the
/// solves per batch and the batches.
struct Contender {
    label: String,
    /// Our probe (`riccati_qp N SOLVES --batches B …`) or the harness
    /// (`ocp_qp FILE SOLVES B …`).
    ours: bool,
    program: PathBuf,
    head: Vec<String>,
    tail: Vec<String>,
}

impl Contender {
    fn command(&self, solves: &str, batches: &str) -> Command {
        let mut cmd = Command::new(&self.program);
        cmd.args(&self.head).arg(solves);
        if self.ours {
            cmd.arg("--batches");
        }
        cmd.arg(batches).args(&self.tail);
        cmd
    }
}

/// Our solver at its default tolerance and at [`TOLERANCE`], HPIPM in each
/// mode at [`TOLERANCE`], on the QP of horizon `n` (written to `qp`).
fn contenders(probe: &Path, harness: &Path, qp: &Path, n: usize) -> Vec<Contender> {
    let mut all = Vec::new();
    for tolerance in [None, Some(TOLERANCE)] {
        let mut tail = vec!["--tsv".to_string()];
        if let Some(t) = tolerance {
            tail.extend(["--tolerance".to_string(), t.to_string()]);
        }
        all.push(Contender {
            label: format!(
                "recede Riccati, tolerance {}",
                tolerance.unwrap_or("1e-10 (default)")
            ),
            ours: true,
            program: probe.to_path_buf(),
            head: vec![n.to_string()],
            tail,
        });
    }
    for (mode, name) in MODES.iter().enumerate() {
        all.push(Contender {
            label: format!("HPIPM {name}, tolerance {TOLERANCE}"),
            ours: false,
            program: harness.to_path_buf(),
            head: vec![qp.display().to_string()],
            tail: vec![mode.to_string(), TOLERANCE.to_string()],
        });
    }
    all
}

/// The instructions `cmd` executes, counted by callgrind; `None` without
/// valgrind or when the run fails.
fn instructions(cmd: Command) -> Option<u64> {
    let output = Command::new("valgrind")
        .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
        .arg(cmd.get_program())
        .args(cmd.get_args())
        .output()
        .ok()?;
    if !output.status.success() {
        return None;
    }
    String::from_utf8_lossy(&output.stderr)
        .lines()
        .find_map(|l| l.split("Collected :").nth(1))
        .and_then(|c| c.trim().parse().ok())
}

/// `1234567` as `1 234 567`.
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// Runs `cmd`, its output's lines split at tabs.
fn run_tsv(cmd: &mut Command) -> Result<Vec<Vec<String>>> {
    let output = cmd
        .output()
        .with_context(|| format!("could not run {cmd:?}"))?;
    if !output.status.success() {
        anyhow::bail!(
            "{cmd:?} failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|l| l.split('\t').map(String::from).collect())
        .collect())
}

/// Keeps, per horizon, solver and start, the fastest of the lines
/// `solver N start status iterations µs error`.
fn keep_fastest(
    rows: &mut BTreeMap<(usize, String, String), Row>,
    n: usize,
    label: &str,
    lines: Vec<Vec<String>>,
) {
    for fields in lines {
        let [_, _, start, status, iterations, us, error] = fields.as_slice() else {
            continue;
        };
        let Ok(us) = us.parse::<f64>() else { continue };
        let key = (n, label.to_string(), start.clone());
        if rows.get(&key).is_none_or(|r| us < r.us) {
            rows.insert(
                key,
                Row {
                    status: status.clone(),
                    iterations: iterations.clone(),
                    us,
                    error: error.parse().unwrap_or(f64::NAN),
                },
            );
        }
    }
}

/// HPIPM's `hpipm_status` by name.
fn status_name(code: &str) -> &str {
    match code {
        "0" => "success",
        "1" => "max iterations",
        "2" => "min step",
        "3" => "NaN",
        "4" => "inconsistent",
        other => other,
    }
}

/// CasADi's version, or `?` when it cannot be read.
fn casadi_version(python: &Path) -> String {
    Command::new(python)
        .args(["-c", "import casadi; print(casadi.__version__)"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "?".into())
}
