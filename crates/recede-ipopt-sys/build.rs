//! Finds Ipopt and links `-lipopt` only.
//!
//! By default the system Ipopt is found with `pkg-config`: pkg-config's
//! full `Libs` line also names `-llapack -lblas`, whose `.so` links exist
//! only with extra -dev packages, and a static `libipopt.a` lies beside the
//! shared one; so only the library directory is taken from pkg-config and
//! the shared library is linked by name. `RECEDE_IPOPT_LIB_DIR` (a
//! directory holding `libipopt.so`) with `RECEDE_IPOPT_VERSION` (e.g.
//! `3.14.19`) links another build instead. Without Ipopt the build stops
//! with one line naming the package to install.
//!
//! The version sets the C interface's `Bool`: `int` up to 3.13, C `bool`
//! from 3.14 on (cfg `ipopt_c_bool`).

use std::process::Command;

const HINT: &str = "the system Ipopt was not found by `pkg-config ipopt`: install it with \
    `apt-get install coinor-libipopt-dev pkg-config` (or build without the `ipopt` feature, \
    or name another build with RECEDE_IPOPT_LIB_DIR and RECEDE_IPOPT_VERSION)";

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

/// `(major, minor)` of a version string such as `3.11.9`.
fn major_minor(version: &str) -> Option<(u32, u32)> {
    let mut parts = version.split('.').map(|p| p.trim().parse::<u32>().ok());
    Some((parts.next()??, parts.next()??))
}

fn main() {
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_LIBDIR");
    println!("cargo:rerun-if-env-changed=RECEDE_IPOPT_LIB_DIR");
    println!("cargo:rerun-if-env-changed=RECEDE_IPOPT_VERSION");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo::rustc-check-cfg=cfg(ipopt_c_bool)");
    let (version, libdir) = match std::env::var("RECEDE_IPOPT_LIB_DIR") {
        Ok(dir) => {
            let Ok(version) = std::env::var("RECEDE_IPOPT_VERSION") else {
                println!(
                    "cargo::error=RECEDE_IPOPT_LIB_DIR is set but RECEDE_IPOPT_VERSION is not: \
                     name the version of the Ipopt in {dir} (e.g. 3.14.19)"
                );
                return;
            };
            (version, dir)
        }
        Err(_) => {
            let Some(version) = pkg_config(&["--modversion"]) else {
                println!("cargo::error={HINT}");
                return;
            };
            (
                version,
                pkg_config(&["--variable=libdir"]).unwrap_or_default(),
            )
        }
    };
    let Some((major, minor)) = major_minor(&version) else {
        println!("cargo::error=cannot read the Ipopt version `{version}` (expected e.g. 3.14.19)");
        return;
    };
    if (major, minor) >= (3, 14) {
        println!("cargo:rustc-cfg=ipopt_c_bool");
    }
    if !libdir.is_empty() {
        println!("cargo:rustc-link-search=native={libdir}");
    }
    println!("cargo:rustc-link-lib=dylib=ipopt");
    println!("cargo:rustc-env=RECEDE_IPOPT_LINKED_VERSION={version}");
    println!("cargo:version={version}");
}
