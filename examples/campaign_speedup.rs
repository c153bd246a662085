//! A 20-case campaign (speed x roll, plant S3, rider / 70 N m cap / LQR) run with
//! 1 and with 2 threads: the wall times, the speed-up, and a check that the rows
//! are the same. Run on an otherwise idle machine.
//!
//! `cargo run --release --example campaign_speedup`

use motodyn::campaign::Campaign;
use motodyn::campaign::runner::{Options, run};
use std::time::Instant;

const CAMPAIGN: &str = r#"
name = "speedup-20"
scenario = "lowside"
plants = ["s3"]
[[controllers]]
kind = "rider"
[[controllers]]
kind = "fixed_cap"
caps = [70.0]
[[controllers]]
kind = "lqr"
[[axes]]
path = "turn.speed"
range = [30.0, 50.0]
steps = 5
[[axes]]
path = "turn.roll"
range = [-0.7, -0.4]
steps = 4
[design]
kind = "grid"
"#;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let c = Campaign::from_toml_str(CAMPAIGN, "speedup-20", None)?;
    let base = std::env::temp_dir().join(format!("motodyn-speedup-{}", std::process::id()));
    let mut times = Vec::new();
    let mut results = Vec::new();
    for threads in [1, 2] {
        let dir = base.join(format!("t{threads}"));
        std::fs::remove_dir_all(&dir).ok();
        let t = Instant::now();
        let rows = run(
            &c,
            &dir,
            Options {
                threads: Some(threads),
                resume: false,
                progress: false,
                stop: None,
            },
        )?;
        let s = t.elapsed().as_secs_f64();
        println!(
            "{} cases, {} runs, {threads} thread(s): {s:.2} s",
            c.cases.len(),
            rows.len()
        );
        times.push(s);
        results.push(rows);
    }
    let same = results[0].iter().zip(&results[1]).all(|(a, b)| {
        (
            a.case,
            &a.controller,
            a.outcome,
            a.fall_time_s,
            a.brake_impulse_ratio,
            a.peak_abs_phi_deg,
        ) == (
            b.case,
            &b.controller,
            b.outcome,
            b.fall_time_s,
            b.brake_impulse_ratio,
            b.peak_abs_phi_deg,
        )
    });
    println!(
        "speed-up {:.2}; rows identical: {same}",
        times[0] / times[1]
    );
    std::fs::remove_dir_all(&base).ok();
    Ok(())
}
