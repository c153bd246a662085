//! The test command builds every library once. `cargo test --workspace --release`
//! resolves each dependency's features over the whole workspace and its
//! dev-dependencies; `cargo build --release` (README, the tutorial), `cargo run
//! --example` and the Python wheel (maturin: `motodyn-python` with
//! `pyo3/extension-module`) resolve them over less. Where a library ends up with
//! other features, it and all that depends on it (every motodyn crate) are built a
//! second time: minutes of the test command. The root Cargo.toml turns those
//! features on for the motodyn package itself; this checks, with `cargo tree`, that
//! every library those builds need, with its features, is one the test command
//! builds. Only pyo3's own crates differ: the wheel needs `extension-module`, which
//! a test program linking Python cannot have.

use std::collections::BTreeSet;
use std::process::Command;

fn resolved(args: &[&str]) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "tree",
            "--offline",
            "--locked",
            "--prefix",
            "none",
            "-f",
            "{p}|{f}",
        ])
        .args(args)
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.trim_end_matches(" (*)").to_string())
        .filter(|l| !l.is_empty())
        .collect()
}

#[test]
fn the_other_builds_need_no_library_the_test_command_did_not_build() {
    let test_command = resolved(&["--workspace", "-e", "normal,build,dev"]);
    assert!(test_command.iter().any(|l| l.starts_with("nalgebra ")));
    let builds: [(&str, &[&str]); 3] = [
        (
            "cargo build --release",
            &["-p", "motodyn", "-e", "normal,build"],
        ),
        (
            "cargo run --release --example",
            &["-p", "motodyn", "-e", "normal,build,dev"],
        ),
        (
            "the Python wheel",
            &[
                "-p",
                "motodyn-python",
                "-e",
                "normal,build",
                "--features",
                "pyo3/extension-module",
            ],
        ),
    ];
    for (what, args) in builds {
        let other: Vec<_> = resolved(args)
            .difference(&test_command)
            .filter(|l| !l.starts_with("pyo3"))
            .cloned()
            .collect();
        assert!(
            other.is_empty(),
            "{what} builds these libraries with features the test command does not \
             (turn them on in the root Cargo.toml's [workspace.dependencies]):\n{}",
            other.join("\n")
        );
    }
}
