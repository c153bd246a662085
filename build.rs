//! The git revision motodyn is built from, when it is built in a git checkout:
//! `MOTODYN_GIT_REVISION` for the reports' "What was run".

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (out.status.success() && !s.is_empty()).then_some(s)
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let Some(git_dir) = git(&["rev-parse", "--absolute-git-dir"]) else {
        return;
    };
    // A new commit moves HEAD or the branch it names (loose or packed).
    println!("cargo:rerun-if-changed={git_dir}/HEAD");
    println!("cargo:rerun-if-changed={git_dir}/packed-refs");
    if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
        println!("cargo:rerun-if-changed={git_dir}/{r}");
    }
    if let Some(rev) = git(&["rev-parse", "--short=12", "HEAD"]) {
        // The commit only: changes not committed are not tracked here (the
        // script reruns on a new commit, not on every edit).
        println!("cargo:rustc-env=MOTODYN_GIT_REVISION={rev}");
    }
}
