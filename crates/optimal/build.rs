//! Find the system's IPOPT and link it dynamically; the cfg `motodyn_ipopt` then
//! turns the binding on. Where it is not found the crate builds without it (a
//! solve says what to install), unless the `ipopt` feature asks for it: then the
//! build stops and says what to install. (The solver comes with the library, not
//! with a feature, so that every build on a machine resolves the same features:
//! the test command, `cargo build`, the Python wheel.)
//!
//! 1. `pkg-config ipopt` (the -dev package): its version and its `-L` paths. Only
//!    `-lipopt` is linked, dynamically: its DT_NEEDED entries bring MUMPS, BLAS and
//!    libstdc++. (A `libipopt.a` beside the shared library, as Debian ships, is not
//!    taken: `dylib=` is asked for.)
//! 2. Otherwise the runtime library by its soname in the usual directories:
//!    `libipopt.so.3` (IPOPT 3.14) or `libipopt.so.1` (3.11 to 3.13).
//!
//! IPOPT 3.14 changed the C interface's `Bool` from `int` to C99 `bool`: the cfg
//! `ipopt_c_bool` says which (a mismatch would link and be undefined behaviour).
//! `MOTODYN_IPOPT_LIB_DIR` and `MOTODYN_IPOPT_VERSION` override the search.

use std::path::Path;
use std::process::Command;

fn pkg_config(args: &[&str]) -> Option<String> {
    let out = Command::new("pkg-config").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn major_minor(version: &str) -> Option<(u32, u32)> {
    let mut it = version.split('.').map(|s| s.parse::<u32>().ok());
    Some((it.next()??, it.next()??))
}

fn main() {
    println!("cargo:rustc-check-cfg=cfg(ipopt_c_bool)");
    println!("cargo:rustc-check-cfg=cfg(motodyn_ipopt)");
    println!("cargo:rerun-if-env-changed=MOTODYN_IPOPT_LIB_DIR");
    println!("cargo:rerun-if-env-changed=MOTODYN_IPOPT_VERSION");
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    // An IPOPT installed later is found: the build script runs again when the
    // directories its files go to change.
    for dir in [
        "/usr/lib/pkgconfig",
        "/usr/lib/x86_64-linux-gnu/pkgconfig",
        "/usr/lib/aarch64-linux-gnu/pkgconfig",
        "/usr/local/lib/pkgconfig",
        "/usr/share/pkgconfig",
    ] {
        if Path::new(dir).is_dir() {
            println!("cargo:rerun-if-changed={dir}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
    let required = std::env::var_os("CARGO_FEATURE_IPOPT").is_some();
    let version;
    if let Ok(dir) = std::env::var("MOTODYN_IPOPT_LIB_DIR") {
        version = std::env::var("MOTODYN_IPOPT_VERSION").unwrap_or_else(|_| "3.14".into());
        println!("cargo:rustc-link-search=native={dir}");
        println!("cargo:rustc-link-lib=dylib=ipopt");
    } else if let Some(v) = pkg_config(&["--modversion", "ipopt"]) {
        version = v;
        for flag in pkg_config(&["--libs-only-L", "ipopt"])
            .unwrap_or_default()
            .split_whitespace()
        {
            // (An empty -L is an error for rustc.)
            if let Some(dir) = flag.strip_prefix("-L").filter(|d| !d.is_empty()) {
                println!("cargo:rustc-link-search=native={dir}");
            }
        }
        println!("cargo:rustc-link-lib=dylib=ipopt");
    } else {
        let dirs = [
            "/usr/lib",
            "/usr/local/lib",
            "/usr/lib/x86_64-linux-gnu",
            "/usr/lib/aarch64-linux-gnu",
        ];
        let found = [("libipopt.so.3", "3.14"), ("libipopt.so.1", "3.11")]
            .iter()
            .find_map(|(name, v)| {
                dirs.iter()
                    .find(|d| Path::new(d).join(name).exists())
                    .map(|d| (*d, *name, *v))
            });
        let Some((dir, name, v)) = found else {
            if !required {
                println!(
                    "cargo:warning=IPOPT not found: motodyn's optimal control (the limit) is \
                     off in this build. Install it (Debian/Ubuntu: `sudo apt-get install \
                     coinor-libipopt-dev`) and build again."
                );
                return;
            }
            eprintln!(
                "motodyn-optimal: the `ipopt` feature needs the IPOPT library, and neither \
                 `pkg-config ipopt` nor libipopt.so.3 / libipopt.so.1 in {dirs:?} finds it.\n\
                 Install it (Debian/Ubuntu: `sudo apt-get install coinor-libipopt-dev`; the \
                 runtime alone is `coinor-libipopt1v5`), or set MOTODYN_IPOPT_LIB_DIR (and \
                 MOTODYN_IPOPT_VERSION), or build without the feature `ipopt` (which \
                 requires it)."
            );
            std::process::exit(1);
        };
        version = v.to_string();
        println!("cargo:rustc-link-search=native={dir}");
        println!("cargo:rustc-link-lib=dylib:+verbatim={name}");
    }
    let Some((major, minor)) = major_minor(&version) else {
        eprintln!("motodyn-optimal: cannot read the IPOPT version {version:?}");
        std::process::exit(1);
    };
    if (major, minor) >= (3, 14) {
        println!("cargo:rustc-cfg=ipopt_c_bool");
    }
    println!("cargo:rustc-env=MOTODYN_IPOPT_VERSION={version}");
    println!("cargo:rustc-cfg=motodyn_ipopt");
}
