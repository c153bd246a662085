//! The headline: an active-safety MPC rides along in the reference lowside
//! (docs/SCENARIOS.md, "The controller problem"). For plant S3 and plant S: the rider
//! alone, the largest constant brake cap that does not fall, the MPC with S3
//! prediction and, for comparison, with S2 prediction. Writes `summary.json`, a
//! table, CSVs and plots into `out/mpc/` (or `--out DIR`).
//!
//! `cargo run --release --example mpc_lowside [-- --out DIR]`

use motodyn::mpc;
use motodyn_control::settings::MpcSettings;
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = match args.iter().position(|a| a == "--out") {
        Some(i) => PathBuf::from(args.get(i + 1).ok_or("--out needs a directory")?),
        None => PathBuf::from("out/mpc"),
    };
    let scenario = Scenario::reference();
    let settings = MpcSettings::default();
    let caps: Vec<f64> = (1..=20).map(|k| 10.0 * k as f64).collect();
    println!("{}: {}", scenario.name, scenario.description);
    let mut entries = Vec::new();
    for plant in [ModelKind::S3, ModelKind::S] {
        let t = std::time::Instant::now();
        let e = mpc::study(&scenario, plant, &settings, &caps)?;
        println!(
            "  plant {plant:?}: {} runs in {:.1} s",
            e.len(),
            t.elapsed().as_secs_f64()
        );
        entries.extend(e);
    }
    let files = mpc::write_outputs(&scenario, Some(&settings), &entries, &out)?;
    println!("\n{}", mpc::table(&entries));
    println!("wrote {} files into {}", files.len(), out.display());
    Ok(())
}
