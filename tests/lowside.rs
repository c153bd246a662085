//! The lowside scenario end to end: the rider holds the turn, the reference run falls,
//! the fall time is converged in the tolerance, the paper-load variant, the outputs.

use motodyn::lowside::{self, LowsideResult};
use motodyn_linearize::LinearizeError;
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use motodyn_model::{ModelKind, Params};

fn run(s: &Scenario) -> LowsideResult {
    lowside::run(s, |_| {}).unwrap()
}

#[test]
fn without_braking_the_rider_holds_the_turn_for_9_s() {
    let mut s = Scenario::reference();
    s.brake.torques = vec![0.0; s.brake.times.len()];
    s.run.t_end = 9.0;
    s.run.output_dt = 0.01;
    let r = run(&s);
    assert_eq!(r.runs.len(), 3);
    for m in &r.runs {
        assert_eq!(m.summary.fall_time_s, None, "{}", m.summary.model);
        assert!((m.traj.t.last().unwrap() - 9.0).abs() < 1e-9);
        let worst = m
            .traj
            .x
            .iter()
            .map(|x| (x[PHI] - m.trim.roll).abs())
            .fold(0.0, f64::max);
        println!(
            "{}: largest |phi - phi_t| over 9 s = {:.4} deg",
            m.summary.model,
            worst.to_degrees()
        );
        assert!(worst < 1f64.to_radians(), "{}: {worst}", m.summary.model);
        // The turn is held, not left: the yaw rate stays that of the turn.
        let psid_end = m.traj.x.last().unwrap()[PSID];
        assert!(
            (psid_end / m.trim.psid - 1.0).abs() < 0.1,
            "{}: psid {psid_end}",
            m.summary.model
        );
    }
}

#[test]
fn the_reference_run_falls_between_5_5_and_7_s_converged_to_1_ms() {
    let s = Scenario::reference();
    let coarse = run(&s);
    let mut fine = s.clone();
    fine.run.rtol /= 10.0;
    fine.run.atol /= 10.0;
    let fine = run(&fine);
    for (a, b) in coarse.runs.iter().zip(&fine.runs) {
        let ta = a.summary.fall_time_s.expect("falls");
        let tb = b.summary.fall_time_s.expect("falls");
        println!(
            "{}: fall at {ta:.6} s, tolerance / 10: {tb:.6} s, change {:.2e} s",
            a.summary.model,
            (ta - tb).abs()
        );
        assert!((5.5..=7.0).contains(&ta), "{}: {ta}", a.summary.model);
        assert!((ta - tb).abs() < 1e-3, "{}: {ta} vs {tb}", a.summary.model);
        // The passing times come in order before the fall.
        let t60 = a.summary.passing["t_phi60_s"].unwrap();
        let t80 = a.summary.passing["t_phi80_s"].unwrap();
        assert!(5.0 < t60 && t60 < t80 && t80 < ta, "{t60} {t80} {ta}");
        // Braking starts at 5 s: nothing happens before it.
        let k5 = a.traj.t.iter().position(|&t| t >= 4.99).unwrap();
        assert!((a.traj.x[k5][PHI] - a.trim.roll).abs() < 1e-3);
        // The fall is to the inside (a lowside), and the guard kept the wheel turning.
        assert!(a.traj.x.last().unwrap()[PHI] < 0.0);
        assert!(a.summary.min_thrd_radps > 0.0);
    }
}

#[test]
fn paper_load_scenario_runs_at_35_deg_and_has_no_40_deg_turn() {
    let s = Scenario::paper_load();
    assert_eq!(s.load_params().unwrap(), Params::paper_load());
    let r = run(&s);
    for m in &r.runs {
        assert!(m.trim.residual < 1e-9);
        println!("{}: fall {:?}", m.summary.model, m.summary.fall_time_s);
    }
    let mut s40 = s.clone();
    s40.turn.roll = (-40f64).to_radians();
    let p = s40.load_params().unwrap();
    for kind in [ModelKind::S, ModelKind::S3] {
        match lowside::run_model(&s40, &p, kind) {
            Err(motodyn::Error::Linearize(LinearizeError::NoSuchTurn { max_roll, .. })) => {
                assert!(max_roll.to_degrees() > -37.0);
            }
            other => panic!(
                "{kind:?}: expected no such turn, got {:?}",
                other.map(|r| r.summary)
            ),
        }
    }
    assert!(lowside::run_model(&s40, &p, ModelKind::S2).is_ok());
}

#[test]
fn outputs_are_written_and_valid() {
    let mut s = Scenario::reference();
    s.models = vec![ModelKind::S3, ModelKind::S2];
    let r = run(&s);
    let dir = std::env::temp_dir().join(format!("motodyn-lowside-{}", std::process::id()));
    let files = lowside::write_outputs(&r, &dir).unwrap();
    let mut pngs = 0;
    let mut svgs = 0;
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        match f.extension().and_then(|e| e.to_str()) {
            Some("png") => {
                assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", f.display());
                assert!(
                    bytes.len() > 20_000,
                    "{}: {} bytes",
                    f.display(),
                    bytes.len()
                );
                pngs += 1;
            }
            Some("svg") => {
                let text = String::from_utf8(bytes).unwrap();
                assert!(
                    text.contains("<svg") && text.trim_end().ends_with("</svg>"),
                    "{}",
                    f.display()
                );
                // Lines and labelled axes, not an empty frame.
                assert!(text.matches("<polyline").count() >= 2, "{}", f.display());
                assert!(
                    text.contains("[s]") || text.contains("[m]"),
                    "{}",
                    f.display()
                );
                assert!(text.len() > 20_000, "{}", f.display());
                svgs += 1;
            }
            _ => {}
        }
    }
    assert!(pngs >= 7 && pngs == svgs, "{pngs} png, {svgs} svg");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["scenario"], "lowside-40");
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for key in [
        "fall_time_s",
        "t_phi60_s",
        "t_phi80_s",
        "x1_at_fall_mps",
        "peak_abs_yr_n",
        "min_xr_n",
        "min_thrd_radps",
        "max_abs_delta_rad",
        "compute_s",
    ] {
        assert!(runs[0][key].is_number(), "{key}");
    }
    assert!(runs[0]["compute_s"].as_f64().unwrap() > 0.0);
    for key in [
        "delta_rad",
        "y1_mps",
        "psid_radps",
        "tau_nm",
        "yr_n",
        "yf_n",
    ] {
        assert!(runs[0]["trim"][key].is_number(), "trim.{key}");
    }
    let csv = std::fs::read_to_string(dir.join("s3.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "phi [rad]",
        "Yf [N]",
        "psi [rad]",
        "X [m]",
        "tau [N m]",
        "Trw [N m]",
        "sigma_x_r [-]",
        "sigma_y_f [-]",
        "alpha_r [rad]",
        "lambda_f [-]",
        "util_r [-]",
        "Trw_demand [N m]",
    ] {
        assert!(header.contains(col), "{col} not in {header}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
