//! System packages the tests need, installed when missing and possible.
//!
//! Each requirement names the crate that needs it; it is skipped while that
//! crate is not in the workspace. When a package is missing and we are not
//! root with apt, the exact command to run is printed instead.

use std::path::Path;
use std::process::Command;

use anyhow::{Result, bail};

struct Requirement {
    /// A workspace path whose presence makes the requirement apply.
    needed_by: &'static str,
    /// How to tell it is installed.
    probe: &'static [&'static str],
    /// The Debian packages that provide it.
    packages: &'static [&'static str],
}

const REQUIREMENTS: &[Requirement] = &[Requirement {
    needed_by: "crates/recede-ipopt-sys",
    probe: &["pkg-config", "--exists", "ipopt"],
    packages: &["pkg-config", "coinor-libipopt-dev"],
}];

fn probe_ok(probe: &[&str]) -> bool {
    Command::new(probe[0])
        .args(&probe[1..])
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

/// Installs what the present crates need, or says what to run.
pub fn ensure_requirements() -> Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut missing: Vec<&str> = Vec::new();
    for req in REQUIREMENTS {
        if root.join(req.needed_by).exists() && !probe_ok(req.probe) {
            missing.extend(req.packages);
        }
    }
    if missing.is_empty() {
        return Ok(());
    }
    install(
        &missing,
        "or `cargo xtask test --no-ipopt` to test everything that does not link Ipopt",
    )
}

/// Installs Debian `packages` when we are root with apt, else fails with
/// the command to run (and `alternative`).
fn install(packages: &[&str], alternative: &str) -> Result<()> {
    let command = format!("apt-get install -y {}", packages.join(" "));
    if !(is_root() && probe_ok(&["apt-get", "--version"])) {
        bail!(
            "missing system packages; run: sudo apt-get update && sudo {command} ({alternative})"
        );
    }
    eprintln!("xtask: installing {}", packages.join(" "));
    let update = Command::new("apt-get").args(["update", "-q"]).status()?;
    if !update.success() {
        bail!("apt-get update failed; run: apt-get update && {command}");
    }
    let status = Command::new("apt-get")
        .args(["install", "-y", "-q"])
        .args(packages)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .status()?;
    if !status.success() {
        bail!("installing failed; run: {command}");
    }
    Ok(())
}

/// Debian's Chromium, installed when missing and possible.
pub fn ensure_chromium() -> Result<std::path::PathBuf> {
    let path = Path::new("/usr/bin/chromium");
    if !path.exists() {
        install(&["chromium"], "the render check needs a headless browser")?;
    }
    Ok(path.to_path_buf())
}
