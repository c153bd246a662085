//! Weave, wobble and capsize of the default motorcycle: S1 (straight running) and S
//! at 0 and 30 deg of roll (steady turns trimmed at each speed), 5-60 m/s, into
//! `out/modes/{s1,s_roll0,s_roll30}/` (modes.json, modes.csv, report.txt, plots).
//!
//! `cargo run --release --example weave_report [-- OUT_DIR]`

use motodyn::modes;
use motodyn_model::{ModelKind, Params};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/modes"), PathBuf::from);
    let speeds = modes::parse_speeds("5:60:0.25")?;
    for (kind, roll_deg, dir) in [
        (ModelKind::S1, 0.0, "s1"),
        (ModelKind::S, 0.0, "s_roll0"),
        (ModelKind::S, -30.0, "s_roll30"),
    ] {
        let t = std::time::Instant::now();
        let sweep = modes::run(
            kind,
            Params::default(),
            &speeds,
            f64::to_radians(roll_deg),
            |_, _| {},
        )?;
        let files = modes::write_outputs(&sweep, &out.join(dir), &[10.0, 30.0, 55.0])?;
        println!("{}", modes::report(&sweep));
        println!(
            "({} points in {:.2} s; {} files in {})\n",
            speeds.len(),
            t.elapsed().as_secs_f64(),
            files.len(),
            out.join(dir).display()
        );
    }
    Ok(())
}
