//! The tables of measured results in README.md and docs/ must equal a fresh run
//! of the command that writes them (`examples/results.rs`), timings aside; the
//! campaign tables must say where they came from.

use motodyn::results::{self, FAST, PAGES, blocks_of, without_timings};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn pages() -> Vec<(&'static str, String)> {
    PAGES
        .iter()
        .map(|p| {
            let text =
                std::fs::read_to_string(root().join(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
            (*p, text)
        })
        .collect()
}

#[test]
fn the_fast_tables_equal_a_fresh_run() {
    let (fresh, entries) = results::fast_blocks(root()).expect("the runs");
    // The kept limit studies bound every controller of the headline that holds:
    // its speed drop is at most the limit's on its plant (+1e-3 m/s).
    let limits = results::limit_studies(root()).expect("the kept limit studies");
    assert_eq!(limits.len(), 2);
    for e in entries.iter().filter(|e| e.run.held()) {
        let l = limits
            .iter()
            .find(|l| l.plant == e.summary.plant)
            .expect("a limit per plant");
        let (d, lim) = (
            e.summary.speed_drop_mps.unwrap(),
            l.limit.speed_drop_mps.unwrap(),
        );
        assert!(
            d <= lim + 1e-3,
            "{} on {}: {d} m/s above the limit's {lim}",
            e.summary.controller,
            l.plant
        );
    }
    let pages = pages();
    let mut stale = Vec::new();
    for (name, block) in &fresh {
        let mut seen = 0;
        for (page, text) in &pages {
            for shipped in blocks_of(text, name) {
                seen += 1;
                if without_timings(shipped) != without_timings(block) {
                    stale.push(format!(
                        "{page}, block {name}:\n--- shipped\n{shipped}\n--- fresh\n{block}"
                    ));
                }
            }
        }
        assert!(seen > 0, "no page has the block {name}");
    }
    assert!(
        stale.is_empty(),
        "stale tables: run `cargo run --release --example results -- --write`\n{}",
        stale.join("\n")
    );
    assert!(FAST.iter().all(|n| fresh.iter().any(|(f, _)| f == n)));
}

#[test]
fn every_campaign_table_names_its_command_date_and_revision() {
    let mut n = 0;
    for (page, text) in pages() {
        for line in text
            .lines()
            .filter(|l| l.starts_with("<!-- campaign:") && l.ends_with(":begin -->"))
        {
            let name = &line["<!-- ".len()..line.len() - ":begin -->".len()];
            let blocks = blocks_of(&text, name);
            assert!(!blocks.is_empty(), "{page}: {name} is not closed");
            for b in blocks {
                let first = b.lines().next().unwrap_or("");
                assert!(
                    first.starts_with("From `motodyn campaign campaigns/")
                        && first.contains(" at git revision ")
                        && !first.contains("revision unknown"),
                    "{page}: {name} does not open with its command, date and revision: {first}"
                );
                assert!(b.contains("| --- "), "{page}: {name} has no table");
                n += 1;
            }
        }
    }
    assert!(
        n >= 3,
        "the envelope, wide and honest campaigns' tables: found {n}"
    );
}

#[test]
fn the_front_page_shows_the_picture() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    for ext in ["png", "svg"] {
        let p = format!("{}.{ext}", results::PICTURE);
        assert!(
            root().join(&p).is_file(),
            "{p} is missing: run the results example with --write"
        );
    }
    assert!(
        readme.contains(&format!("]({}.png)", results::PICTURE)),
        "README.md shows no picture"
    );
}
