//! Project automation. `cargo xtask test` runs exactly what CI runs;
//! `cargo xtask paper` prints the Theorem 1 checks of the paper's designs;
//! `cargo xtask bench` runs the bench matrix into `docs/src/results`;
//! `cargo xtask docs` builds the docs site with the API reference;
//! `cargo xtask fuzz` and `cargo xtask reliability` run issue #8's checks.

use std::process::{Command, ExitCode};

use anyhow::{Context, Result, bail};

mod docs;
mod reliability;
mod system;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("test") => test(args.iter().any(|a| a == "--no-ipopt")),
        Some("paper") => paper(),
        Some("bench") => bench(&args[1..]),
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
         test    what CI runs: system packages, cargo fmt --check, clippy -D warnings, all tests\n          \
         --no-ipopt: everything but the crates that link the system Ipopt\n  \
         paper   check Theorem 1's conditions (SC1, SC2, SC3, SC5a, SC5b) for the paper's designs\n  \
         bench   the bench matrix (models x transcriptions x backends x N x starts, open and\n          \
         closed loop) into docs/src/results: results.json, results.md, SVG plots\n          \
         --quick: the representative subset (well under a minute)\n          \
         --models, --solvers, --transcriptions: comma-separated filters; --out DIR; --repeat K\n  \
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
    let status = cmd
        .status()
        .with_context(|| format!("could not start {step}"))?;
    if !status.success() {
        bail!("{step} failed ({status})");
    }
    Ok(())
}

/// Crates that link the system Ipopt (left out by `--no-ipopt`);
/// `recede-clarabel` and `recede-argmin` do only in their tests, which
/// compare with Ipopt.
const IPOPT_CRATES: [&str; 6] = [
    "recede-ipopt-sys",
    "recede-ipopt",
    "recede-clarabel",
    "recede-argmin",
    "recede-benches",
    "recede-fuzz",
];

fn test(no_ipopt: bool) -> Result<()> {
    if !no_ipopt {
        system::ensure_requirements()?;
    }
    let scope = |cmd: &mut Command| {
        cmd.arg("--workspace");
        if no_ipopt {
            for c in IPOPT_CRATES.iter().chain(&["recede"]) {
                cmd.args(["--exclude", c]);
            }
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
    let mut tests = cargo();
    tests.arg("test");
    scope(&mut tests);
    run("tests", tests)?;
    if no_ipopt {
        let mut facade = cargo();
        facade.args([
            "test",
            "-p",
            "recede",
            "--no-default-features",
            "--features",
            "clarabel,argmin",
        ]);
        run("facade without ipopt", facade)?;
    }
    Ok(())
}

fn paper() -> Result<()> {
    system::ensure_requirements()?;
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
    run("paper", example)
}

/// The bench binary in a release build, with the arguments passed on.
fn bench(args: &[String]) -> Result<()> {
    system::ensure_requirements()?;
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
    bench.args(args);
    run("bench", bench)
}
