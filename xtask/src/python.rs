//! The Python package's tests: a virtual environment in the target
//! directory with maturin, numpy and pytest from PyPI, the extension module
//! built into it by `maturin develop` (the dev profile, whose dependency
//! builds the Rust tests share), then pytest on `python/tests`, compared
//! with the `recede` program the Rust tests built.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result};

use crate::run;

/// The workspace root (xtask's manifest is one level down).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root().join("target"), PathBuf::from)
}

/// Python 3 on the path, or None (with the reason printed).
fn python3() -> Option<String> {
    let ok = Command::new("python3")
        .args(["-c", "import sys, venv; assert sys.version_info >= (3, 9)"])
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some("python3".to_string())
    } else {
        eprintln!(
            "xtask: SKIPPED the Python package's tests: no python3 >= 3.9 with the venv module \
             on the path (Debian: apt-get install python3 python3-venv)"
        );
        None
    }
}

/// A virtual environment in the target directory with maturin, numpy,
/// pytest (and `extra` packages), the module built into it by `maturin
/// develop` (`release`: optimised, for timings); its `bin` folder.
fn environment(python: &str, name: &str, release: bool, extra: &[&str]) -> Result<PathBuf> {
    let venv = target_dir().join(name);
    let bin = venv.join("bin");
    if !bin.join("python").exists() {
        let mut c = Command::new(python);
        c.args(["-m", "venv"]).arg(&venv);
        run("python venv", c)?;
    }
    let mut pip = Command::new(bin.join("python"));
    pip.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
        "maturin>=1.5,<2",
        "numpy>=1.21",
        "pytest>=7",
    ]);
    pip.args(extra);
    run("python packages", pip)?;
    let mut develop = Command::new(bin.join("maturin"));
    develop
        .current_dir(root().join("python"))
        .args(["develop", "--quiet"])
        .env("VIRTUAL_ENV", &venv);
    if release {
        develop.arg("--release");
    }
    run("python module (maturin develop)", develop)?;
    Ok(bin)
}

/// Builds the module into a virtual environment and runs pytest. Python
/// missing is a skip with a message; anything else failing fails.
pub fn test() -> Result<()> {
    let Some(python) = python3() else {
        return Ok(());
    };
    let bin = environment(&python, "python-venv", false, &[])?;
    let program = target_dir().join("debug").join("recede");
    let mut pytest = Command::new(bin.join("python"));
    pytest
        .current_dir(root())
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "python/tests",
        ])
        .env("RECEDE_BIN", &program)
        .env("RECEDE_REQUIRE_BIN", "1");
    run("python tests (pytest)", pytest).context("the Python package's tests failed")
}

/// The binding's timings and the docs' picture, from a release build: the
/// per-step overhead of `Controller.step` called from Python
/// (`python/examples/step_overhead.py`) and the closed loop driven from
/// Python, plotted into `docs/src/images/python-closed-loop.png`.
pub fn bench(args: &[String]) -> Result<()> {
    let python = python3().context("the Python bench needs python3 >= 3.9 with venv")?;
    let bin = environment(&python, "python-venv-release", true, &["matplotlib>=3.5"])?;
    let mut overhead = Command::new(bin.join("python"));
    overhead
        .current_dir(root())
        .arg("python/examples/step_overhead.py")
        .args(args);
    run("python step overhead", overhead)?;
    let mut picture = Command::new(bin.join("python"));
    picture.current_dir(root()).args([
        "python/examples/closed_loop.py",
        "docs/src/images/python-closed-loop.png",
    ]);
    run("python closed loop", picture)
}
