//! The repository documents itself: every file path that the code, the help
//! text, the shipped scenario, parameter and campaign files, the Python package
//! and the documents name (`docs/...`, `scenarios/...`, `crates/...` and the
//! like) exists in this repository, and nothing points outside it (a clone has
//! nothing beside it: no shared folder of specifications or data).

use std::fs;
use std::path::{Path, PathBuf};

/// Where repository paths start.
const ROOTS: [&str; 10] = [
    "docs/",
    "scenarios/",
    "params/",
    "campaigns/",
    "examples/",
    "crates/",
    "python/",
    "tests/",
    "src/",
    "benches/",
];

/// Files whose references are checked.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().to_string();
        if p.is_dir() {
            if !(name.starts_with('.') || name == "target" || name == "out" || name == "venv") {
                sources(&p, out);
            }
        } else if ["rs", "toml", "md", "py"]
            .iter()
            .any(|x| p.extension().is_some_and(|e| e == *x))
        {
            out.push(p);
        }
    }
}

/// The repository paths named in `text`: a root above, then path characters,
/// ending in a file extension.
fn named_paths(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    let bytes = text.as_bytes();
    for root in ROOTS {
        let mut from = 0;
        while let Some(i) = text[from..].find(root) {
            let start = from + i;
            from = start + root.len();
            // Only at the start of a path, not inside one (`motodyn/src/...`,
            // `out/docs/...`, a URL).
            if start > 0 {
                let c = bytes[start - 1] as char;
                if c.is_ascii_alphanumeric() || "/._-".contains(c) {
                    continue;
                }
            }
            let end = text[start..]
                .find(|c: char| !(c.is_ascii_alphanumeric() || "/._-".contains(c)))
                .map_or(text.len(), |k| start + k);
            let path = text[start..end].trim_end_matches(['.', '/']);
            let file = path.rsplit('/').next().unwrap_or("");
            let ext = file.rsplit_once('.').map(|(_, e)| e);
            if matches!(
                ext,
                Some("md" | "toml" | "rs" | "py" | "json" | "csv" | "png" | "svg")
            ) && !path.contains('*')
                && !path.contains("/my-")
            {
                found.push(path.to_string());
            }
        }
    }
    found
}

#[test]
fn every_path_the_repository_names_is_in_it_and_none_points_outside() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    sources(root, &mut files);
    assert!(files.len() > 50, "{} files", files.len());
    let mut missing = Vec::new();
    let mut outside = Vec::new();
    let mut checked = 0;
    for f in &files {
        let rel = f.strip_prefix(root).unwrap_or(f).display().to_string();
        let text = fs::read_to_string(f).unwrap_or_default();
        // Built here so that this file does not name them itself.
        let shared = ["..", "/shared"].concat();
        let outside_paths = [
            shared.clone(),
            format!("{}/spec", &shared[3..]),
            format!("{}/data", &shared[3..]),
            format!("{}/paper", &shared[3..]),
        ];
        for bad in &outside_paths {
            if text.contains(bad.as_str()) {
                outside.push(format!("{rel}: {bad}"));
            }
        }
        for p in named_paths(&text) {
            checked += 1;
            // A path is relative to the repository, or (in a crate) to the crate.
            let here = f.parent().unwrap_or(root);
            let exists = root.join(&p).exists()
                || here.join(&p).exists()
                || crate_dir(root, f).is_some_and(|c| c.join(&p).exists());
            if !exists && !is_output(&p) {
                missing.push(format!("{rel}: {p}"));
            }
        }
    }
    println!("{} files, {checked} paths named", files.len());
    assert!(checked > 100, "{checked} paths named");
    assert!(
        outside.is_empty(),
        "pointing outside the repository:\n{}",
        outside.join("\n")
    );
    assert!(
        missing.is_empty(),
        "named but not in the repository:\n{}",
        missing.join("\n")
    );
}

/// The crate directory a file is in (`crates/NAME`), if any.
fn crate_dir(root: &Path, f: &Path) -> Option<PathBuf> {
    let rel = f.strip_prefix(root).ok()?;
    let mut parts = rel.components();
    let first = parts.next()?.as_os_str().to_str()?;
    if first == "crates" || first == "python" {
        let name = if first == "crates" {
            parts.next()?.as_os_str().to_str()?.to_string()
        } else {
            String::new()
        };
        return Some(if first == "crates" {
            root.join("crates").join(name)
        } else {
            root.join("python")
        });
    }
    None
}

/// Files a run writes (named in docs as what comes out, not shipped).
fn is_output(p: &str) -> bool {
    let file = p.rsplit('/').next().unwrap_or(p);
    p.contains("/out/")
        || [
            "summary.json",
            "summary.txt",
            "results.csv",
            "results.jsonl",
            "campaign.json",
            "report.html",
        ]
        .contains(&file)
}

#[test]
fn the_path_finder_finds_paths_and_only_paths() {
    let text = "see docs/MODEL.md, `scenarios/lowside.toml` and (crates/model/src/tyre.rs). \
                Not out/docs/x.md nor https://a.b/docs/y.md nor docs/ alone.";
    assert_eq!(
        named_paths(text),
        [
            "docs/MODEL.md",
            "scenarios/lowside.toml",
            "crates/model/src/tyre.rs"
        ]
    );
}
