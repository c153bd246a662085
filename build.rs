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
    // A new commit moves HEAD or the branch it names, a loose file or a line of
    // packed-refs. Only files that exist are named: cargo takes a missing one as
    // changed, and would rerun this script, and rebuild the package, every time
    // (a fresh clone has packed-refs and no loose branch file). The directory of
    // the loose branch file is named instead of the file: a commit in a fresh
    // clone creates it there.
    let watch = |path: std::path::PathBuf| {
        if path.exists() {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    };
    let git_dir = std::path::PathBuf::from(git_dir);
    watch(git_dir.join("HEAD"));
    watch(git_dir.join("packed-refs"));
    if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
        let branch = git_dir.join(r);
        watch(branch.parent().map(|d| d.to_path_buf()).unwrap_or(branch));
    }
    if let Some(rev) = git(&["rev-parse", "--short=12", "HEAD"]) {
        // The commit only: changes not committed are not tracked here (the
        // script reruns on a new commit, not on every edit).
        println!("cargo:rustc-env=MOTODYN_GIT_REVISION={rev}");
    }
}
