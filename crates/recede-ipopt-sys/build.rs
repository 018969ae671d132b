//! Finds the system Ipopt with `pkg-config` and links `-lipopt` only.
//!
//! pkg-config's full `Libs` line also names `-llapack -lblas`, whose `.so`
//! links exist only with extra -dev packages, and a static `libipopt.a`
//! lies beside the shared one; so only the library directory is taken from
//! pkg-config and the shared library is linked by name. Without Ipopt the
//! build stops with one line naming the package to install.

use std::process::Command;

const HINT: &str = "the system Ipopt was not found by `pkg-config ipopt`: install it with \
    `apt-get install coinor-libipopt-dev pkg-config` (or build without the `ipopt` feature)";

fn pkg_config(args: &[&str]) -> Option<String> {
    let out = Command::new("pkg-config")
        .args(args)
        .arg("ipopt")
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_LIBDIR");
    println!("cargo:rerun-if-changed=build.rs");
    let Some(version) = pkg_config(&["--modversion"]) else {
        println!("cargo::error={HINT}");
        return;
    };
    let libdir = pkg_config(&["--variable=libdir"]).unwrap_or_default();
    if !libdir.is_empty() {
        println!("cargo:rustc-link-search=native={libdir}");
    }
    println!("cargo:rustc-link-lib=dylib=ipopt");
    println!("cargo:version={version}");
}
