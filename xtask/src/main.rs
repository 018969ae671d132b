//! Project automation. `cargo xtask test` runs exactly what CI runs;
//! `cargo xtask paper` is the main job: the paper's designs checked and its
//! systems in closed loop, with an HTML report;
//! `cargo xtask bench` runs the bench matrix into `docs/src/results`;
//! `cargo xtask docs` builds the docs site with the API reference;
//! `cargo xtask fuzz` and `cargo xtask reliability` run the fuzzers and the
//! reliability counts.

use std::process::{Command, ExitCode};

use anyhow::{Context, Result, bail};

mod docs;
mod hpipm;
mod python;
mod reliability;
mod system;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("test") => test(args.iter().any(|a| a == "--no-ipopt")),
        Some("paper") => paper(&args[1..]),
        Some("bench") => bench(&args[1..]),
        Some("python-bench") => python::bench(&args[1..]),
        Some("hpipm-bench") => hpipm_bench(&args[1..]),
        Some("docs") => docs::build(args.iter().any(|a| a == "--check")),
        Some("fuzz") => reliability::FuzzOptions::parse(&args[1..])
            .and_then(|o| reliability::fuzz(&o))
            .map(|_| ()),
        Some("reliability") => {
            reliability::FuzzOptions::parse(&args[1..]).and_then(|o| reliability::reliability(&o))
        }
        Some("-h" | "--help") | None => {
            print_help();
            Ok(())
        }
        Some(other) => Err(anyhow::anyhow!(
            "unknown xtask command `{other}` (try `cargo xtask --help`)"
        )),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn print_help() {
    println!(
        "cargo xtask <command>\n\n\
         commands:\n  \
         test    what CI runs: system packages (Ipopt, Chromium), cargo fmt --check, clippy -D warnings,\n          \
         all tests (cargo-nextest where installed), doc tests, the Python package's pytest suite\n          \
         --no-ipopt: everything but the crates that link the system Ipopt\n  \
         paper   the main job (about a minute): Theorem 1's conditions checked for the designs, the\n          \
         unicycle and the car in closed loop from the paper's states, a summary table and an HTML\n          \
         report in target/paper (--out DIR); other options go to `recede paper` (--solver, --budget)\n          \
         --check: render the report in headless Chromium and fail on an image that does not decode\n          \
         --full: also the exhaustive open-loop sweep (every transcription and backend, ~10 min)\n  \
         bench   the bench matrix (models x transcriptions x backends x N x starts, open and\n          \
         closed loop) into docs/src/results: results.json, results.md, SVG plots; then OpEn\n          \
         (PANOC, ALM and penalty forms) on the like-for-like closed loop into open-comparison.md, and CasADi + Ipopt\n          \
         (pip-installed into target/casadi-venv; skipped with a note without it) into\n          \
         casadi-comparison.md, with our Ipopt backend built against CasADi's Ipopt beside it, and\n          \
         HPIPM (CasADi's build) on the Riccati bench's QP into hpipm-comparison.md\n          \
         --quick: the representative subset (well under a minute)\n          \
         --models, --solvers, --transcriptions: comma-separated filters; --out DIR; --repeat K\n  \
         hpipm-bench  the HPIPM comparison alone (--quick: N = 20 only; --out DIR)\n  \
         python-bench  the Python binding from a release build: the per-step overhead of Controller.step\n          \
         called from Python (--repeat K, --solver NAME) and the docs' closed-loop picture\n  \
         docs    the docs site: mdBook (docs/) into docs/book, the API reference (rustdoc) into\n          \
         docs/book/api; installs mdbook 0.4 with cargo install when it is missing\n          \
         --check: fail on broken local links or images, and render the results page in headless\n          \
         Chromium (installed when missing and possible) to docs/book/benchmarks.png\n  \
         fuzz    the fuzz targets (crates/recede-fuzz) for a bounded time: cargo-fuzz (libFuzzer) where\n          \
         nightly and cargo-fuzz are installed, else proptest; keeps and minimises fuzz/corpus, copies\n          \
         crashes to fuzz/regressions (replayed by the tests) and fails on one\n          \
         --seconds N (each target, default 60), --targets a,b, --proptest\n  \
         reliability  bad inputs, fault injection, leak checks (valgrind), concurrency, interruption and\n          \
         the fuzzers (same options), counted into docs/src/results/reliability.md"
    );
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string()))
}

fn run(step: &str, mut cmd: Command) -> Result<()> {
    eprintln!("xtask: {step}: {cmd:?}");
    let start = std::time::Instant::now();
    let status = cmd
        .status()
        .with_context(|| format!("could not start {step}"))?;
    let seconds = start.elapsed().as_secs_f64();
    if !status.success() {
        bail!("{step} failed ({status}) after {seconds:.0} s");
    }
    eprintln!("xtask: {step}: done in {seconds:.0} s");
    Ok(())
}

/// Crates that link the system Ipopt (left out by `--no-ipopt`, the
/// facade then tested on its own without the feature). The pure-Rust
/// backends and the loop compare with Ipopt only through their default
/// `ipopt-reference` feature, which `--no-ipopt` turns off.
const IPOPT_CRATES: [&str; 6] = [
    "recede-ipopt-sys",
    "recede-ipopt",
    "recede-benches",
    "recede-fuzz",
    "recede",
    "recede-py",
];

fn test(no_ipopt: bool) -> Result<()> {
    // The main job's report is rendered in Chromium by the CLI's tests,
    // which need Ipopt.
    let chromium = if no_ipopt {
        None
    } else {
        system::ensure_requirements()?;
        Some(system::ensure_chromium()?)
    };
    let scope = |cmd: &mut Command| {
        cmd.arg("--workspace");
        if no_ipopt {
            for c in IPOPT_CRATES {
                cmd.args(["--exclude", c]);
            }
            cmd.arg("--no-default-features");
        }
    };
    let mut fmt = cargo();
    fmt.args(["fmt", "--all", "--", "--check"]);
    run("format check", fmt)?;
    let mut clippy = cargo();
    clippy.arg("clippy");
    scope(&mut clippy);
    clippy.args(["--all-targets", "--", "-D", "warnings"]);
    run("clippy", clippy)?;
    let runner = TestRunner::detect();
    let mut tests = runner.command();
    scope(&mut tests);
    if let Some(c) = &chromium {
        tests
            .env("RECEDE_CHROMIUM", c)
            .env("RECEDE_REQUIRE_CHROMIUM", "1");
    }
    run("tests", tests)?;
    let mut doc = cargo();
    doc.args(["test", "--doc"]);
    scope(&mut doc);
    if !no_ipopt {
        // `--doc` builds every selected library whether or not it has doc
        // tests; the bench library has none, and leaving it out does not
        // change the features the rest is built with.
        doc.args(["--exclude", "recede-benches"]);
    }
    run("doc tests", doc)?;
    if !no_ipopt {
        python::test()?;
    }
    if no_ipopt {
        let features = ["--no-default-features", "--features", "clarabel,argmin,cli"];
        let mut facade_clippy = cargo();
        facade_clippy.args(["clippy", "-p", "recede", "--all-targets"]);
        facade_clippy.args(features);
        facade_clippy.args(["--", "-D", "warnings"]);
        run("facade clippy without ipopt", facade_clippy)?;
        let mut facade = runner.command();
        facade.args(["-p", "recede"]).args(features);
        run("facade without ipopt", facade)?;
        let mut facade_doc = cargo();
        facade_doc
            .args(["test", "--doc", "-p", "recede"])
            .args(features);
        run("facade doc tests without ipopt", facade_doc)?;
    }
    Ok(())
}

/// What runs the unit and integration tests: cargo-nextest where it is
/// installed (every test its own process, scheduled across all test
/// binaries at once, so a long closed loop never leaves a core idle while
/// the other binaries wait), else `cargo test`. `--tests` selects the
/// targets that have tests (`test = true`, the default for libraries,
/// programs and integration tests): the bench programs and the Python
/// module, which have none, are not compiled for it. Examples are not
/// built here: clippy's `--all-targets` has compiled them, and the tests
/// that exercise an example include its source. Doc tests run separately
/// (nextest does not run them).
enum TestRunner {
    Nextest,
    CargoTest,
}

impl TestRunner {
    fn detect() -> Self {
        let found = cargo()
            .args(["nextest", "--version"])
            .output()
            .is_ok_and(|o| o.status.success());
        if found {
            TestRunner::Nextest
        } else {
            eprintln!("xtask: cargo-nextest not found; the tests run under cargo test");
            TestRunner::CargoTest
        }
    }

    fn command(&self) -> Command {
        let mut cmd = cargo();
        match self {
            TestRunner::Nextest => cmd.args(["nextest", "run", "--no-fail-fast"]),
            TestRunner::CargoTest => cmd.args(["test", "--no-fail-fast"]),
        };
        cmd.arg("--tests");
        cmd
    }
}

/// The main job: `recede paper` in a release build; `--full` adds the
/// open-loop sweep of every transcription and backend, `--check` renders
/// the report in headless Chromium.
fn paper(args: &[String]) -> Result<()> {
    system::ensure_requirements()?;
    let full = args.iter().any(|a| a == "--full");
    let check = args.iter().any(|a| a == "--check");
    let mut pass: Vec<String> = args
        .iter()
        .filter(|a| *a != "--full" && *a != "--check")
        .cloned()
        .collect();
    if !pass.iter().any(|a| a == "--out" || a.starts_with("--out=")) {
        pass.extend(["--out".to_string(), "target/paper".to_string()]);
    }
    let out = pass
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| pass.get(i + 1))
        .cloned()
        .or_else(|| {
            pass.iter()
                .find_map(|a| a.strip_prefix("--out=").map(String::from))
        })
        .unwrap_or_else(|| "target/paper".to_string());
    let mut job = cargo();
    job.args([
        "run",
        "--quiet",
        "--release",
        "-p",
        "recede",
        "--bin",
        "recede",
        "--",
        "paper",
    ]);
    job.args(&pass);
    run("paper", job)?;
    if check {
        docs::check_page(&std::path::Path::new(&out).join("index.html"))?;
    }
    if full {
        let mut example = cargo();
        example.args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "recede",
            "--example",
            "paper",
        ]);
        run("paper sweep", example)?;
    }
    Ok(())
}

/// The bench binary in a release build, with the arguments passed on.
fn bench(args: &[String]) -> Result<()> {
    system::ensure_requirements()?;
    let mut bench = bench_binary();
    bench.args(args);
    run("bench", bench)?;
    // Help and re-rendering run no bench: nothing to compare with.
    if args
        .iter()
        .any(|a| matches!(a.as_str(), "-h" | "--help") || a.starts_with("--render"))
    {
        return Ok(());
    }
    let quick = args.iter().any(|a| a == "--quick");
    let out = bench_out(args);
    open_comparison(quick, &out)?;
    casadi_comparison(quick, &out)
}

/// `cargo xtask hpipm-bench`: the HPIPM comparison alone.
fn hpipm_bench(args: &[String]) -> Result<()> {
    let python = casadi_venv().map_err(|why| anyhow::anyhow!("HPIPM comparison: {why}"))?;
    let quick = args.iter().any(|a| a == "--quick");
    hpipm_comparison(&python, "cargo xtask hpipm-bench", quick, &bench_out(args))
}

/// The bench's `--out` directory (`--out DIR` or `--out=DIR`), where the
/// comparison pages go beside its results.
fn bench_out(args: &[String]) -> std::path::PathBuf {
    let mut out = "docs/src/results".to_string();
    let mut args = args.iter();
    while let Some(a) = args.next() {
        if a == "--out" {
            if let Some(dir) = args.next() {
                out.clone_from(dir);
            }
        } else if let Some(dir) = a.strip_prefix("--out=") {
            out = dir.to_string();
        }
    }
    out.into()
}

/// `cargo run` of the bench binary in a release build; its arguments follow.
fn bench_binary() -> Command {
    let mut bench = cargo();
    bench.args([
        "run",
        "--quiet",
        "--release",
        "-p",
        "recede-benches",
        "--bin",
        "bench",
        "--",
    ]);
    bench
}

/// The short commit of the checkout, for the comparison pages.
fn short_commit() -> String {
    Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

/// CasADi + Ipopt in the closed loop of the like-for-like rows, the same
/// OCP written again in CasADi (`benches/casadi/closed_loop.py`), in a
/// virtual environment under `target/` with `casadi` from PyPI: its table
/// goes to `casadi-comparison.md` in the bench's output directory. Without
/// Python's `venv` or PyPI it is skipped with a note.
fn casadi_comparison(quick: bool, out: &std::path::Path) -> Result<()> {
    let python = match casadi_venv() {
        Ok(python) => python,
        Err(why) => {
            eprintln!("xtask: CasADi and HPIPM comparisons skipped: {why}");
            return Ok(());
        }
    };
    let mut cmd = Command::new(&python);
    cmd.arg("benches/casadi/closed_loop.py");
    let page = out.join("casadi-comparison.md");
    if comparison("CasADi", cmd, &page, quick)? {
        ipopt_on_casadis_build(&python, &page)?;
    }
    hpipm_comparison(&python, "cargo xtask bench", quick, out)
}

/// HPIPM on the Riccati bench's QP against our solver ([`hpipm`]), on its
/// own (`cargo xtask hpipm-bench [--quick] [--out DIR]`) or after CasADi.
fn hpipm_comparison(
    python: &std::path::Path,
    command: &str,
    quick: bool,
    out: &std::path::Path,
) -> Result<()> {
    match casadi_dir(python) {
        Some(dir) => hpipm::comparison(python, &dir, command, quick, out),
        None => {
            eprintln!("xtask: HPIPM comparison skipped: casadi's directory not found");
            Ok(())
        }
    }
}

/// The Python of `target/casadi-venv`, made when missing, with `casadi`
/// from PyPI installed; or why not.
fn casadi_venv() -> std::result::Result<std::path::PathBuf, &'static str> {
    let venv = std::path::Path::new("target/casadi-venv");
    let python = venv.join("bin/python");
    if !python.exists() {
        let made = Command::new("python3")
            .args(["-m", "venv"])
            .arg(venv)
            .status();
        if !made.is_ok_and(|s| s.success()) {
            return Err("python3 -m venv failed (apt-get install python3-venv)");
        }
    }
    let installed = Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", "casadi"])
        .status();
    if !installed.is_ok_and(|s| s.success()) {
        return Err("pip could not install casadi");
    }
    Ok(python)
}

/// The directory of the `casadi` package that `python` imports.
fn casadi_dir(python: &std::path::Path) -> Option<std::path::PathBuf> {
    let found = Command::new(python)
        .args([
            "-c",
            "import casadi, os; print(os.path.dirname(casadi.__file__))",
        ])
        .output()
        .ok()?;
    found
        .status
        .success()
        .then(|| std::path::PathBuf::from(String::from_utf8_lossy(&found.stdout).trim()))
}

/// Our Ipopt backend on the like-for-like rows again, built against the
/// Ipopt that CasADi's wheel ships (`RECEDE_IPOPT_LIB_DIR`, a target
/// directory of its own), so that the two tools are compared on one
/// library: its rows are appended to `page`. Skipped with a note when the
/// wheel has no `libipopt.so` or the build fails.
fn ipopt_on_casadis_build(python: &std::path::Path, page: &std::path::Path) -> Result<()> {
    let skip = |why: String| {
        eprintln!("xtask: our Ipopt on CasADi's build skipped: {why}");
        Ok(())
    };
    let Some(dir) = casadi_dir(python) else {
        return skip("casadi's directory not found".into());
    };
    let version = std::fs::read_dir(&dir).ok().and_then(|entries| {
        entries
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter_map(|name| name.strip_prefix("libipopt.so.").map(String::from))
            .find(|v| v.matches('.').count() == 2)
    });
    let Some(version) = version else {
        return skip(format!("no libipopt.so.X.Y.Z in {}", dir.display()));
    };
    let out = std::path::Path::new("target/ipopt-casadi");
    let mut bench = bench_binary();
    bench
        .args(["--quick", "--models", "unicycle", "--solvers", "ipopt"])
        .args(["--transcriptions", "multiple-shooting", "--out"])
        .arg(out.join("results"))
        .env("RECEDE_IPOPT_LIB_DIR", &dir)
        .env("RECEDE_IPOPT_VERSION", &version)
        .env("CARGO_TARGET_DIR", out.join("target"))
        .env("LD_LIBRARY_PATH", &dir);
    eprintln!("xtask: our Ipopt on CasADi's Ipopt {version}: {bench:?}");
    if !bench.status().is_ok_and(|s| s.success()) {
        return skip("the bench against CasADi's Ipopt failed".into());
    }
    let results = out.join("results/results.json");
    let text = std::fs::read_to_string(&results)
        .with_context(|| format!("could not read {}", results.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("could not parse {}", results.display()))?;
    let mut table = format!(
        "\nrecede's Ipopt backend on the same rows, built against the Ipopt {version} of CasADi's wheel \
         (`RECEDE_IPOPT_LIB_DIR`, `cargo xtask bench` runs it after CasADi):\n\n\
         | backend | x0 | median ms | p95 ms | failed | 0.05 ball at |\n|---|---|---:|---:|---:|---:|\n"
    );
    let records = json["records"].as_array().cloned().unwrap_or_default();
    for r in records.iter().filter(|r| {
        r["variant"] == "quadratic" && r["solver"] == "ipopt" && r["closed_loop"].is_object()
    }) {
        let c = &r["closed_loop"];
        let x0: Vec<String> = r["x0"]
            .as_array()
            .map(|v| {
                v.iter()
                    .map(|x| format!("{:.2}", x.as_f64().unwrap_or(f64::NAN)))
                    .collect()
            })
            .unwrap_or_default();
        let ball = c["time_to_ball_s"]
            .as_f64()
            .map_or_else(|| "never".to_string(), |t| format!("{t:.1} s"));
        table.push_str(&format!(
            "| ipopt (Ipopt {version}) | ({}) | {:.2} | {:.2} | {} / {} | {ball} |\n",
            x0.join(", "),
            c["step_ms_median"].as_f64().unwrap_or(f64::NAN),
            c["step_ms_p95"].as_f64().unwrap_or(f64::NAN),
            c["failed_solves"],
            c["steps"],
        ));
    }
    print!("{table}");
    let mut page_text = std::fs::read_to_string(page).unwrap_or_default();
    page_text.push_str(&table);
    std::fs::write(page, page_text).with_context(|| format!("could not write {}", page.display()))
}

/// OpEn (PANOC in its ALM and penalty forms) in the closed loop of the like-for-like rows, on our
/// single-shooting NLP (`benches/open`, a package outside the workspace):
/// its table goes to `open-comparison.md` in the bench's output directory.
/// A build that cannot fetch `optimization_engine` skips it with a note.
fn open_comparison(quick: bool, out: &std::path::Path) -> Result<()> {
    let mut cmd = cargo();
    cmd.args([
        "run",
        "--quiet",
        "--release",
        "--manifest-path",
        "benches/open/Cargo.toml",
        "--",
    ]);
    if quick {
        cmd.arg("--quick");
    }
    comparison("OpEn", cmd, &out.join("open-comparison.md"), quick).map(|_| ())
}

/// Runs another tool's comparison `cmd` and writes the table it prints to
/// `page` with the commit; a run that fails is skipped with a note (the
/// bench's own results stand without it). Whether the page was written.
fn comparison(tool: &str, mut cmd: Command, page: &std::path::Path, quick: bool) -> Result<bool> {
    eprintln!("xtask: {tool} comparison: {cmd:?}");
    let output = cmd
        .output()
        .with_context(|| format!("could not start the {tool} comparison"))?;
    if !output.status.success() {
        eprintln!(
            "xtask: {tool} comparison skipped ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
        return Ok(false);
    }
    let table = String::from_utf8_lossy(&output.stdout);
    let text = format!(
        "{tool} measured by `cargo xtask bench{}` right after the rows above, at commit `{}`:\n\n{table}",
        if quick { " --quick" } else { "" },
        short_commit()
    );
    std::fs::write(page, &text).with_context(|| format!("could not write {}", page.display()))?;
    print!("{table}");
    Ok(true)
}
