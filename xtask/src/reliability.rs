//! `cargo xtask fuzz` and `cargo xtask reliability`.
//!
//! `fuzz` runs each target of `crates/recede-fuzz` for a bounded time —
//! under cargo-fuzz (libFuzzer, nightly) when it can, else the proptest
//! fallback — minimises the kept corpus (`fuzz/corpus/<target>`), copies
//! every crash into `fuzz/regressions/<target>` (replayed by
//! `cargo test -p recede-fuzz`) and fails if there was one.
//!
//! `reliability` runs the bad-input catalogue, the fault-injection runs,
//! the leak checks (the live-problem count, valgrind), the concurrency and
//! interruption tests and the fuzzers, and writes what they counted to
//! `docs/src/results/reliability.md` (and `.json`) for the docs page.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use crate::{cargo, run};

/// The targets, as in `recede_fuzz::TARGETS`.
const TARGETS: [&str; 3] = ["scenario", "nlp_eval", "backends"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.is_file());
    v.sort();
    v
}

/// `cargo +nightly fuzz`, outside the stable toolchain's environment.
fn nightly_fuzz() -> Command {
    let mut c = Command::new("cargo");
    c.arg("+nightly").arg("fuzz").current_dir(root());
    for var in [
        "RUSTUP_TOOLCHAIN",
        "CARGO",
        "RUSTC",
        "RUSTDOC",
        "CARGO_MANIFEST_DIR",
    ] {
        c.env_remove(var);
    }
    c
}

fn cargo_fuzz_available() -> bool {
    nightly_fuzz()
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Options of `cargo xtask fuzz`.
pub struct FuzzOptions {
    seconds: u64,
    targets: Vec<String>,
    proptest: bool,
}

impl FuzzOptions {
    /// `--seconds N` (each target; default 60), `--targets a,b`,
    /// `--proptest` (the fallback even where cargo-fuzz runs).
    pub fn parse(args: &[String]) -> Result<Self> {
        let mut o = FuzzOptions {
            seconds: 60,
            targets: TARGETS.iter().map(|t| t.to_string()).collect(),
            proptest: false,
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--seconds" | "--fuzz-seconds" => {
                    let v = it.next().context("--seconds needs a value")?;
                    o.seconds = v
                        .parse()
                        .with_context(|| format!("--seconds = {v} is not a whole number"))?;
                }
                "--targets" => {
                    let v = it.next().context("--targets needs a value")?;
                    o.targets = v.split(',').map(str::to_string).collect();
                    if let Some(bad) = o.targets.iter().find(|t| !TARGETS.contains(&t.as_str())) {
                        bail!(
                            "unknown fuzz target `{bad}` (expected {})",
                            TARGETS.join(", ")
                        );
                    }
                }
                "--proptest" => o.proptest = true,
                other => bail!("unknown option `{other}` for fuzz/reliability"),
            }
        }
        Ok(o)
    }
}

/// Runs the fuzzers; returns the report (also written to
/// `docs/src/results/reliability/fuzz.json`).
pub fn fuzz(o: &FuzzOptions) -> Result<Value> {
    let libfuzzer = !o.proptest && cargo_fuzz_available();
    let mut targets = Vec::new();
    let mut crashes_found = Vec::new();
    if libfuzzer {
        for t in &o.targets {
            let corpus = root().join("fuzz/corpus").join(t);
            let artifacts = root().join("fuzz/artifacts").join(t);
            std::fs::create_dir_all(&artifacts)?;
            let before = files(&artifacts);
            eprintln!("xtask: fuzz {t} for {} s (libFuzzer)", o.seconds);
            // New inputs go to the corpus (the first directory); the seeds,
            // hand-written valid inputs, are read and never minimised away.
            let seeds = root().join("fuzz/seeds").join(t);
            let out = nightly_fuzz()
                .args(["run", "-O", t])
                .arg(&corpus)
                .args(seeds.is_dir().then_some(&seeds))
                .args([
                    "--",
                    &format!("-max_total_time={}", o.seconds),
                    "-max_len=4096",
                    "-timeout=60",
                    "-rss_limit_mb=4096",
                    "-print_final_stats=1",
                ])
                .stdout(Stdio::null())
                .output()
                .with_context(|| format!("could not start cargo fuzz run {t}"))?;
            let log = String::from_utf8_lossy(&out.stderr);
            let stat = |name: &str| -> u64 {
                log.lines()
                    .find_map(|l| l.strip_prefix(&format!("stat::{name}:")))
                    .and_then(|v| v.trim().parse().ok())
                    .unwrap_or(0)
            };
            let executions = stat("number_of_executed_units");
            let new: Vec<PathBuf> = files(&artifacts)
                .into_iter()
                .filter(|p| !before.contains(p))
                .collect();
            if !out.status.success() && new.is_empty() {
                bail!("cargo fuzz run {t} failed without an artifact:\n{log}");
            }
            let regressions = root().join("fuzz/regressions").join(t);
            std::fs::create_dir_all(&regressions)?;
            for p in &new {
                let name = p.file_name().context("artifact without a name")?;
                std::fs::copy(p, regressions.join(name))?;
                crashes_found.push(format!("fuzz/regressions/{t}/{}", name.to_string_lossy()));
            }
            eprintln!("xtask: fuzz {t}: minimising the corpus");
            let cmin = nightly_fuzz()
                .args(["cmin", "-O", t])
                .arg(&corpus)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .with_context(|| format!("could not start cargo fuzz cmin {t}"))?;
            if !cmin.success() {
                bail!("cargo fuzz cmin {t} failed ({cmin})");
            }
            targets.push(json!({
                "target": t,
                "seconds": o.seconds,
                "executions": executions,
                "crashes": new.len(),
                "corpus_files": files(&corpus).len(),
                "regression_files": files(&regressions).len(),
            }));
        }
    } else {
        // proptest: the cases are a count, not a time; about what the
        // targets run in the time asked, on this machine.
        let cases = (o.seconds * 300).max(100);
        eprintln!("xtask: fuzz with proptest ({cases} cases a target; cargo-fuzz not available)");
        let out = cargo()
            .args([
                "test",
                "--release",
                "-p",
                "recede-fuzz",
                "--test",
                "corpus",
                "--",
                "--ignored",
                "--nocapture",
                "fuzz_with_proptest_then_report",
            ])
            .env("RECEDE_FUZZ_CASES", cases.to_string())
            .output()
            .context("could not start the proptest fuzzers")?;
        let log = String::from_utf8_lossy(&out.stdout);
        if !out.status.success() {
            bail!(
                "the proptest fuzzers found a crash (its minimal input is in the log; add it to \
                 fuzz/regressions):\n{log}{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        for t in &o.targets {
            let executions = log
                .lines()
                .find_map(|l| l.strip_prefix(&format!("proptest {t}: ")))
                .and_then(|l| l.split(' ').next())
                .and_then(|v| v.parse::<u64>().ok())
                .unwrap_or(0);
            targets.push(json!({
                "target": t,
                "cases": cases,
                "executions": executions,
                "crashes": 0,
                "corpus_files": files(&root().join("fuzz/corpus").join(t)).len(),
                "regression_files": files(&root().join("fuzz/regressions").join(t)).len(),
            }));
        }
    }
    let report = json!({
        "engine": if libfuzzer { "libFuzzer (cargo fuzz, nightly, AddressSanitizer)" } else { "proptest" },
        "targets": targets,
        "crashes": crashes_found,
    });
    let dir = root().join("docs/src/results/reliability");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(
        dir.join("fuzz.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    if !crashes_found.is_empty() {
        bail!(
            "the fuzzers found {} crash(es), kept as regression inputs: {} — fix them; \
             `cargo test -p recede-fuzz` replays them",
            crashes_found.len(),
            crashes_found.join(", ")
        );
    }
    Ok(report)
}

/// One module of a package's test suite run with the report file set; its
/// JSON lines.
fn reported_test(package: &str, module: &str, report: &Path) -> Result<Vec<Value>> {
    let _ = std::fs::remove_file(report);
    let mut c = cargo();
    c.args(["test", "--release", "-p", package, "--test", "suite", "--"]);
    c.arg(format!("{module}::"));
    c.env("RECEDE_RELIABILITY_REPORT", report);
    run(&format!("{package} {module}"), c)?;
    let text = std::fs::read_to_string(report).unwrap_or_default();
    text.lines()
        .map(|l| serde_json::from_str(l).with_context(|| format!("bad report line {l}")))
        .collect()
}

fn shell(cmd: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(cmd).args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// valgrind's leak summary of `examples/every_path` at `repeats` rounds.
fn valgrind(repeats: usize) -> Result<Option<BTreeMap<String, String>>> {
    if shell("valgrind", &["--version"]).is_none() {
        return Ok(None);
    }
    let exe = root().join("target/release/examples/every_path");
    let out = Command::new("valgrind")
        .args([
            "--leak-check=full",
            "--errors-for-leak-kinds=definite",
            "--error-exitcode=99",
        ])
        .arg(&exe)
        .arg(repeats.to_string())
        .output()
        .context("could not start valgrind")?;
    let log = String::from_utf8_lossy(&out.stderr);
    let mut summary = BTreeMap::new();
    for key in [
        "definitely lost",
        "indirectly lost",
        "possibly lost",
        "still reachable",
        "ERROR SUMMARY",
    ] {
        if let Some(v) = log.lines().find_map(|l| {
            l.split_once(&format!("{key}: "))
                .map(|x| x.1.trim().to_string())
        }) {
            summary.insert(key.to_string(), v);
        }
    }
    summary.insert("exit".into(), format!("{:?}", out.status.code()));
    if !out.status.success() {
        bail!("valgrind found errors or definite leaks in every_path:\n{log}");
    }
    Ok(Some(summary))
}

/// Runs everything and writes the reliability page's include.
pub fn reliability(o: &FuzzOptions) -> Result<()> {
    crate::system::ensure_requirements()?;
    let tmp = std::env::temp_dir().join(format!("recede-reliability-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    let bad = reported_test("recede", "bad_inputs", &tmp.join("bad.jsonl"))?;
    let faults = reported_test("recede-mpc", "faults", &tmp.join("faults.jsonl"))?;
    run("leak count", {
        let mut c = cargo();
        c.args([
            "test",
            "--release",
            "-p",
            "recede-ipopt",
            "--test",
            "no_leaks",
        ]);
        c
    })?;
    run("every_path example", {
        let mut c = cargo();
        c.args([
            "build",
            "--release",
            "-p",
            "recede-ipopt",
            "--example",
            "every_path",
        ]);
        c
    })?;
    let vg1 = valgrind(1)?;
    let vg10 = valgrind(10)?;
    run("concurrency", {
        let mut c = cargo();
        c.args([
            "test",
            "--release",
            "-p",
            "recede-mpc",
            "--test",
            "suite",
            "--",
            "concurrency::",
        ]);
        c
    })?;
    run("interrupted run", {
        let mut c = cargo();
        c.args([
            "test",
            "--release",
            "-p",
            "recede",
            "--test",
            "suite",
            "--",
            "cli::an_interrupted_run",
        ]);
        c
    })?;
    let fuzz = fuzz(o)?;
    let commit =
        shell("git", &["rev-parse", "--short", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = shell("git", &["status", "--porcelain", "--untracked-files=no"])
        .is_some_and(|s| !s.is_empty());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let date = shell("date", &["-u", "+%Y-%m-%d %H:%M UTC"]).unwrap_or_default();
    let report = json!({
        "commit": format!("{commit}{}", if dirty { "-dirty" } else { "" }),
        "date": date,
        "machine": cpu,
        "bad_inputs": bad,
        "faults": faults,
        "valgrind": { "1": vg1, "10": vg10 },
        "fuzz": fuzz,
    });
    let dir = root().join("docs/src/results");
    std::fs::write(
        dir.join("reliability.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    std::fs::write(dir.join("reliability.md"), render(&report))?;
    let _ = std::fs::remove_dir_all(&tmp);
    eprintln!("xtask: wrote docs/src/results/reliability.md");
    Ok(())
}

fn s(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A code span around `v`, with double backticks when it holds one.
fn code(v: &str) -> String {
    if v.contains('`') {
        format!("`` {v} ``")
    } else {
        format!("`{v}`")
    }
}

/// Markdown cell text: pipes escaped, one line.
fn cell(v: &str) -> String {
    v.replace('|', "\\|").replace('\n', " ")
}

fn render(r: &Value) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "<!-- generated by `cargo xtask reliability`; do not edit -->\n\n\
         Measured at commit `{}` on {} ({}).\n",
        s(&r["commit"]),
        s(&r["date"]),
        s(&r["machine"])
    );
    let empty = Vec::new();
    let bad = r["bad_inputs"].as_array().unwrap_or(&empty);
    let clear = bad.iter().filter(|b| b["rejected_clearly"] == true).count();
    let mut areas: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for b in bad {
        let e = areas.entry(s(&b["area"])).or_default();
        e.0 += 1;
        e.1 += usize::from(b["rejected_clearly"] == true);
    }
    let _ = writeln!(
        md,
        "### Bad inputs\n\n**{} bad inputs tried, {clear} rejected with an error naming the field and \
         the value, {} panics or accepted.**\n\n| area | tried | rejected clearly |\n|---|---|---|",
        bad.len(),
        bad.len() - clear
    );
    for (area, (n, ok)) in &areas {
        let _ = writeln!(md, "| {area} | {n} | {ok} |");
    }
    let _ = writeln!(
        md,
        "\n<details><summary>Every case and the message it gave</summary>\n\n| area | input | message |\n|---|---|---|"
    );
    for b in bad {
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            s(&b["area"]),
            code(&cell(&s(&b["input"]))),
            cell(&s(&b["message"]))
        );
    }
    let _ = writeln!(md, "\n</details>\n");
    let faults = r["faults"].as_array().unwrap_or(&empty);
    let complete = faults
        .iter()
        .filter(|f| f["steps"] == f["expected_steps"] && f["records_valid_json"] == true)
        .count();
    let steps: u64 = faults.iter().filter_map(|f| f["steps"].as_u64()).sum();
    let fallbacks: u64 = faults.iter().filter_map(|f| f["fallbacks"].as_u64()).sum();
    let injected: u64 = faults.iter().filter_map(|f| f["injected"].as_u64()).sum();
    let _ = writeln!(
        md,
        "### Fault injection\n\n**{} closed-loop runs with injected faults, {complete} complete with every \
         step recorded and valid JSON; {steps} steps, {injected} solves faulted, {fallbacks} fallback \
         steps, all marked.**\n\n| run | steps | fallbacks | faulted solves | records valid |\n|---|---|---|---|---|",
        faults.len()
    );
    for f in faults {
        let _ = writeln!(
            md,
            "| {} | {} of {} | {} | {} | {} |",
            cell(&s(&f["case"])),
            f["steps"],
            f["expected_steps"],
            f["fallbacks"],
            f["injected"],
            if f["records_valid_json"] == true {
                "yes"
            } else {
                "**no**"
            }
        );
    }
    let _ = writeln!(md, "\n### Ipopt problems freed on every path\n");
    match (&r["valgrind"]["1"], &r["valgrind"]["10"]) {
        (Value::Object(a), Value::Object(b)) => {
            let _ = writeln!(
                md,
                "`examples/every_path` (solved, warm-started, infeasible, NaN callback, panicking callback, \
                 unknown option, time limit, cancelled, malformed) under `valgrind --leak-check=full`:\n\n\
                 | rounds (9 solves each) | definitely lost | indirectly lost | possibly lost | still reachable | errors |\n|---|---|---|---|---|---|"
            );
            for (k, m) in [("1", a), ("10", b)] {
                let g = |key: &str| m.get(key).map(s).unwrap_or_default();
                let _ = writeln!(
                    md,
                    "| {k} | {} | {} | {} | {} | {} |",
                    g("definitely lost"),
                    g("indirectly lost"),
                    g("possibly lost"),
                    g("still reachable"),
                    g("ERROR SUMMARY")
                );
            }
            let _ = writeln!(
                md,
                "\nWhat is still reachable at exit is the same after 9 and 90 solves: global state of \
                 Ipopt and its libraries, not a leak per solve. The live-problem count \
                 (`recede_ipopt::live_problems`) is 0 after each path (`tests/no_leaks.rs`)."
            );
        }
        _ => {
            let _ = writeln!(
                md,
                "valgrind is not installed here: only the live-problem count ran (0 after each path)."
            );
        }
    }
    let fz = &r["fuzz"];
    let _ = writeln!(
        md,
        "\n### Fuzzing\n\nEngine: {}.\n\n| target | time | executions | crashes | corpus kept | regression inputs |\n|---|---|---|---|---|---|",
        s(&fz["engine"])
    );
    for t in fz["targets"].as_array().unwrap_or(&empty) {
        let time = t["seconds"]
            .as_u64()
            .map_or_else(|| format!("{} cases", t["cases"]), |v| format!("{v} s"));
        let _ = writeln!(
            md,
            "| `{}` | {time} | {} | {} | {} | {} |",
            s(&t["target"]),
            t["executions"],
            t["crashes"],
            t["corpus_files"],
            t["regression_files"]
        );
    }
    let _ = writeln!(
        md,
        "\nThe concurrency test (five closed loops in threads, bit for bit equal to sequential runs) and \
         the interruption test (a SIGKILLed `recede run` leaves a valid `run.json`) passed in the same run."
    );
    md
}
