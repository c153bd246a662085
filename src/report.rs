//! What every `report.html` starts with: what was run (the command line,
//! motodyn's version, the date) and the inputs as run, in full, with their
//! SHA-256.

use motodyn_analysis::html::{Page, utc};
use sha2::{Digest, Sha256};

/// Write the "What was run" section: `rows` beside the command, version and
/// date; each input `(what, text)` collapsed, with its SHA-256.
pub fn what_was_run(p: &mut Page, rows: Vec<Vec<String>>, inputs: &[(&str, String)]) {
    p.heading("What was run");
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let command: Vec<String> = std::env::args().collect();
    let mut table = vec![
        vec!["command".into(), command.join(" ")],
        vec!["motodyn".into(), env!("CARGO_PKG_VERSION").into()],
        vec!["date".into(), utc(secs)],
    ];
    table.extend(rows);
    p.table(&["what", "value"], &table);
    for (what, text) in inputs {
        let sha = Sha256::digest(text.as_bytes());
        let hex: String = sha.iter().map(|b| format!("{b:02x}")).collect();
        p.details(&format!("{what} (TOML, SHA-256 {hex})"), text);
    }
}
