//! The reference lowside (docs/SCENARIOS.md, the paper's section 6) for S2, S3 and S:
//! trims, runs, `summary.json`, CSVs and the figures of Figs. 10-16 in `out/lowside/`.
//!
//! `cargo run --release --example lowside_compare [-- SCENARIO.toml [OUT_DIR]]`

use motodyn::lowside;
use motodyn_model::scenario::Scenario;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scenario = match args.next() {
        Some(f) => Scenario::load(f)?,
        None => Scenario::reference(),
    };
    let out = args
        .next()
        .map_or_else(|| PathBuf::from("out/lowside"), PathBuf::from);
    println!("{}: {}", scenario.name, scenario.description);
    let result = lowside::run(&scenario, |r| println!("{}", r.progress_line()))?;
    let files = lowside::write_outputs(&result, &out)?;
    println!("\n{}", result.table());
    println!("wrote {} files into {}", files.len(), out.display());
    Ok(())
}
