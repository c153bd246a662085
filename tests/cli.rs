//! End-to-end: the `motodyn` binary as a user runs it.

use std::process::Command;

/// Runs the binary: success, stdout, stderr.
pub(crate) fn motodyn(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_motodyn"))
        .args(args)
        .output()
        .expect("run motodyn");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn rhs_prints_the_models_derivative_as_json() {
    let (ok, out, err) = motodyn(&[
        "rhs",
        "--model",
        "s3",
        "--state",
        "straight:30:0.05",
        "--input",
        "[1.0, -20.0]",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["model"], "S3");
    assert_eq!(v["state_names"].as_array().unwrap().len(), 13);
    let dx = v["dxdt"].as_array().unwrap();
    assert_eq!(dx.len(), 13);
    // Leaning right at upright speed: the roll accelerates to the right.
    assert!(dx[5].as_f64().unwrap() > 0.0);
    let (ok, out, err) = motodyn(&[
        "rhs",
        "--model",
        "s1",
        "--x1",
        "20",
        "--state",
        "[0,0.01,0,0,0,0,0,0]",
        "--input",
        "[0]",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["dxdt"].as_array().unwrap().len(), 8);
}

#[test]
fn rhs_reports_bad_input_clearly() {
    let (ok, _, err) = motodyn(&["rhs", "--model", "s5", "--state", "[0]", "--input", "[0]"]);
    assert!(!ok);
    assert!(err.contains("unknown model `s5`"), "{err}");
    let (ok, _, err) = motodyn(&[
        "rhs", "--model", "s", "--state", "[0,0,20]", "--input", "[0,0]",
    ]);
    assert!(!ok);
    assert!(err.contains("expected 13"), "{err}");
    let (ok, _, err) = motodyn(&[
        "rhs",
        "--model",
        "s1",
        "--state",
        "[0,0,0,0,0,0,0,0]",
        "--input",
        "[0]",
    ]);
    assert!(!ok);
    assert!(err.contains("x1"), "{err}");
}

#[test]
fn params_show_and_check() {
    let (ok, out, _) = motodyn(&["params", "show"]);
    assert!(ok);
    assert!(out.contains("zr = -1428.53"));
    let dir = std::env::temp_dir().join(format!("motodyn-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.toml");
    std::fs::write(&good, &out).unwrap();
    let (ok, out2, err) = motodyn(&["params", "check", good.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out2.contains("ok"));
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, out.replace("eps = 0.4715", "eps = 2.0")).unwrap();
    let (ok, _, err) = motodyn(&["params", "check", bad.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        err.contains("geometry.eps") && err.contains("(0, pi/2)"),
        "{err}"
    );
}

#[test]
fn simulate_writes_a_csv_with_names_and_units() {
    let dir = std::env::temp_dir().join(format!("motodyn-sim-{}", std::process::id()));
    let csv = dir.join("run.csv");
    let (ok, out, err) = motodyn(&[
        "simulate",
        "--model",
        "s",
        "--state",
        "straight:20:0.01",
        "--trw",
        "-30",
        "--t-end",
        "1",
        "--dt",
        "0.1",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("completed"), "{out}");
    let mut r = csv::Reader::from_path(&csv).unwrap();
    let h = r.headers().unwrap().clone();
    for name in [
        "t [s]",
        "phi [rad]",
        "Yf [N]",
        "psi [rad]",
        "X [m]",
        "Trw [N m]",
        "lambda_r [-]",
        "alpha_eq_f [rad]",
    ] {
        assert!(h.iter().any(|c| c == name), "missing column {name}");
    }
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 11);
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let last = &rows[10];
    assert_eq!(last[col("t [s]")].parse::<f64>().unwrap(), 1.0);
    assert!(last[col("X [m]")].parse::<f64>().unwrap() > 15.0);
    assert!(
        last[col("lambda_r [-]")].parse::<f64>().unwrap() < 0.0,
        "braking gives negative rear slip"
    );
}

#[test]
fn lowside_writes_the_summary_csvs_and_plots() {
    let dir = std::env::temp_dir().join(format!("motodyn-cli-lowside-{}", std::process::id()));
    let (ok, out, err) = motodyn(&["lowside", "--models", "s3", "--out", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("S3") && out.contains("fell at"), "{out}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["runs"][0]["model"], "S3");
    for f in [
        "s3.csv",
        "fig12_roll_yaw.png",
        "fig12_roll_yaw.svg",
        "fig10_trajectory.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // An unknown model and a bad scenario file are clear errors, not panics.
    let (ok, _, err) = motodyn(&["lowside", "--models", "s9", "--out", dir.to_str().unwrap()]);
    assert!(!ok && err.contains("unknown model `s9`"), "{err}");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = 1\n").unwrap();
    let (ok, _, err) = motodyn(&[
        "lowside",
        "--scenario",
        bad.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("scenario file") && !err.contains("panicked"),
        "{err}"
    );
    // The paper-load file at 40 deg: no such turn, with the largest feasible roll.
    let s40 = dir.join("paper40.toml");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/lowside-paper-load.toml"
    ))
    .unwrap()
    .replace("roll = -0.6108652381980153", "roll = -0.6981317007977318");
    std::fs::write(&s40, text).unwrap();
    let (ok, _, err) = motodyn(&[
        "lowside",
        "--scenario",
        s40.to_str().unwrap(),
        "--models",
        "s",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("no steady turn") && err.contains("up to about -35.9"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn modes_writes_json_csv_report_and_plots() {
    let dir = std::env::temp_dir().join(format!("motodyn-cli-modes-{}", std::process::id()));
    let (ok, out, err) = motodyn(&[
        "modes",
        "--model",
        "benchmark",
        "--speeds",
        "0:10:0.5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("critical speeds") && out.contains("weave") && out.contains("4.2924"),
        "{out}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("modes.json")).unwrap()).unwrap();
    assert_eq!(json["model"], "benchmark");
    let pts = json["points"].as_array().unwrap();
    assert_eq!(pts.len(), 21);
    let e = &pts[10]["eigenvalues"][0];
    for key in ["re", "im", "mode", "freq_hz", "damping_ratio"] {
        assert!(!e[key].is_null(), "{key}");
    }
    let crit = json["critical_speeds"].as_array().unwrap();
    assert!(
        crit.iter().any(|c| c["mode"] == "weave"
            && (c["speed"].as_f64().unwrap() - 4.29238253634111).abs() < 1e-9)
    );
    assert!(crit.iter().any(|c| c["mode"] == "capsize"
        && (c["speed"].as_f64().unwrap() - 6.02426201538837).abs() < 1e-9));
    for f in [
        "modes.csv",
        "report.txt",
        "root_locus.png",
        "root_locus.svg",
        "modes_vs_speed.png",
        "shape_weave.svg",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // S in a 20 deg turn, and the errors.
    let (ok, out, err) = motodyn(&[
        "modes",
        "--model",
        "s",
        "--speeds",
        "20:40:10",
        "--roll",
        "-20",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok && out.contains("roll -20.0 deg"), "{out}{err}");
    let (ok, _, err) = motodyn(&[
        "modes",
        "--model",
        "s1",
        "--speeds",
        "20:40:10",
        "--roll",
        "10",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("straight running"), "{err}");
    let (ok, _, err) = motodyn(&[
        "modes",
        "--model",
        "s",
        "--speeds",
        "20:10:1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("TO must not be below FROM"), "{err}");
    let (ok, _, err) = motodyn(&[
        "modes",
        "--model",
        "x",
        "--speeds",
        "1:2:1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("unknown model"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn mpc_runs_the_study_on_one_plant() {
    let dir = std::env::temp_dir().join(format!("motodyn-cli-mpc-{}", std::process::id()));
    let ctl = dir.join("ctl.toml");
    std::fs::create_dir_all(&dir).unwrap();
    // A shorter run keeps the test quick: the scenario ends at 7 s.
    let scn = dir.join("scn.toml");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/lowside.toml"
    ))
    .unwrap()
    .replace("t_end = 10.0", "t_end = 7.0");
    std::fs::write(&scn, text).unwrap();
    let ctl_text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/mpc.toml"))
            .unwrap();
    std::fs::write(&ctl, &ctl_text).unwrap();
    let (ok, out, err) = motodyn(&[
        "mpc",
        "--scenario",
        scn.to_str().unwrap(),
        "--controller",
        ctl.to_str().unwrap(),
        "--plant",
        "s3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("MPC (S3 prediction)") && out.contains("fixed cap"),
        "{out}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    let mpc = runs
        .iter()
        .find(|r| r["controller"] == "mpc" && r["prediction_model"] == "S3")
        .unwrap();
    assert!(mpc["fall_time_s"].is_null());
    for key in ["median", "p99", "max"] {
        assert!(mpc["qp_solve_ms"][key].is_number(), "{key}");
    }
    assert!(mpc["qp_status_counts"]["Solved"].as_u64().unwrap() > 600);
    let rider = runs.iter().find(|r| r["controller"] == "rider").unwrap();
    assert!(rider["fall_time_s"].is_number() && rider["qp_solve_ms"].is_null());
    // The LQR, the fourth controller: the same fields as the MPC's entry.
    let lqr = runs.iter().find(|r| r["controller"] == "lqr").unwrap();
    let keys = |v: &serde_json::Value| {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    assert_eq!(keys(lqr), keys(mpc));
    assert!(lqr["fall_time_s"].is_null(), "{lqr}");
    assert!(lqr["brake_impulse_ratio"].is_number() && lqr["step_ms"]["p99"].is_number());
    assert!(lqr["clamps"]["brake"].as_u64().unwrap() > 0, "{lqr}");
    assert!(out.contains("LQR (S3 model)"), "{out}");
    for f in [
        "s3_roll.png",
        "s3_brake.svg",
        "s3_slips.png",
        "s3_mpc_s3.csv",
        "s3_lqr.csv",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // Errors: a typo in the controller file, a bad plant.
    std::fs::write(
        &ctl,
        ctl_text.replace("horizon = 10", "horizon = 10\nhorizont = 3"),
    )
    .unwrap();
    let (ok, _, err) = motodyn(&[
        "mpc",
        "--controller",
        ctl.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("horizont"), "{err}");
    let (ok, _, err) = motodyn(&["mpc", "--plant", "s1", "--out", dir.to_str().unwrap()]);
    assert!(!ok && err.contains("--plant must be s3 or s"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn simulate_refuses_huge_outputs_and_unwritable_paths_before_computing() {
    let (ok, _, err) = motodyn(&[
        "simulate",
        "--model",
        "s",
        "--state",
        "straight:30",
        "--t-end",
        "1e6",
        "--dt",
        "1e-3",
        "--out",
        "/tmp/never.csv",
    ]);
    assert!(!ok && err.contains("1000000001 samples"), "{err}");
    let dir = std::env::temp_dir().join(format!("motodyn-cli-unwritable-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let under = file.join("out.csv");
    let t = std::time::Instant::now();
    let (ok, _, err) = motodyn(&[
        "simulate",
        "--model",
        "s",
        "--state",
        "straight:30",
        "--t-end",
        "100",
        "--out",
        under.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("cannot write --out"), "{err}");
    assert_eq!(err.matches("cannot write").count(), 1, "said once: {err}");
    // 100 s of S would take seconds; refused at once.
    assert!(t.elapsed().as_secs_f64() < 5.0);
    let (ok, _, err) = motodyn(&["lowside", "--out", file.join("d").to_str().unwrap()]);
    assert!(!ok && err.contains("cannot write into --out"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn campaign_runs_resumes_and_refuses_bad_files() {
    let dir = std::env::temp_dir().join(format!("motodyn-cli-campaign-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("c.toml");
    let text = r#"
name = "tiny"
scenario = "lowside"
plants = ["s3"]
[[controllers]]
kind = "rider"
[[controllers]]
kind = "fixed_cap"
caps = [70.0]
[[axes]]
path = "turn.speed"
values = [35.0, 40.0]
[[axes]]
path = "brake.peak"
values = [400.0, 500.0]
[design]
kind = "grid"
[[maps]]
x = "turn.speed"
y = "brake.peak"
"#;
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let args = [
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let (ok, stdout, err) = motodyn(&args);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("4 cases x 1 plants x 2 controllers = 8 runs"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["controllers"][0]["falls"], 4, "{json}");
    // The 70 N m cap holds at 40 m/s (cases 2, 3) but not at 35 m/s.
    assert_eq!(json["controllers"][1]["falls_prevented"], 2, "{json}");
    assert_eq!(
        json["pairs"][0]["b_holds_a_not"],
        serde_json::json!([2, 3]),
        "{json}"
    );
    assert!(
        out.join("maps/s3_rider_turn_speed_brake_peak_outcome.png")
            .exists()
    );
    // Again, without --resume, into the same directory: it starts over; with
    // --resume it runs nothing again.
    let log = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    let mut resume = args.to_vec();
    resume.push("--resume");
    let (ok, _, err) = motodyn(&resume);
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("results.jsonl")).unwrap(),
        log
    );
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv"))
            .unwrap()
            .lines()
            .count(),
        9
    );
    // One case drilled down: the study's outputs, the case's numbers.
    let one = dir.join("case2");
    let (ok, stdout, err) = motodyn(&[
        "campaign",
        file.to_str().unwrap(),
        "--case",
        "2",
        "--out",
        one.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("case 2 (turn.speed = 40, brake.peak = 400)"),
        "{stdout}"
    );
    assert!(one.join("s3_rider.csv").exists() && one.join("s3_fixed_cap_70.csv").exists());
    let study: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("summary.json")).unwrap()).unwrap();
    let row = csv.lines().nth(6).unwrap().to_string();
    assert!(
        row.starts_with("2,") && row.contains("fixed_cap_70"),
        "{row}"
    );
    let ratio = study["runs"][1]["brake_impulse_ratio"].as_f64().unwrap();
    assert!(row.contains(&ratio.to_string()), "{ratio} not in {row}");
    let (ok, _, err) = motodyn(&[
        "campaign",
        file.to_str().unwrap(),
        "--case",
        "9",
        "--out",
        one.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("no case 9"), "{err}");
    // A changed campaign file is refused on resume.
    std::fs::write(&file, text.replace("400.0", "450.0")).unwrap();
    let (ok, _, err) = motodyn(&resume);
    assert!(!ok && err.contains("changed"), "{err}");
    // Bad axis: named.
    std::fs::write(
        &file,
        text.replace("turn.speed\"\nvalues", "turn.sped\"\nvalues"),
    )
    .unwrap();
    let (ok, _, err) = motodyn(&args);
    assert!(
        !ok && err.contains("axes[0].path") && err.contains("turn.sped"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fmu_writes_the_three_archives_and_refuses_bad_requests() {
    let dir = std::env::temp_dir().join(format!("motodyn-cli-fmu-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = |n: &str| dir.join(n).display().to_string();
    let (ok, so, se) = motodyn(&["fmu", "--model", "s3", "--out", &out("motodyn_s3.fmu")]);
    assert!(ok, "{se}");
    assert!(so.contains("Plant FMU `motodyn_s3`"), "{so}");
    let (ok, so, se) = motodyn(&[
        "fmu",
        "--model",
        "s",
        "--scenario",
        "scenarios/lowside.toml",
        "--out",
        &out("lowside_s.fmu"),
    ]);
    assert!(ok, "{se}");
    assert!(so.contains("Scenario FMU"), "{so}");
    let (ok, so, se) = motodyn(&[
        "fmu",
        "--controller",
        "scenarios/mpc.toml",
        "--kind",
        "lqr",
        "--out",
        &out("lqr.fmu"),
    ]);
    assert!(ok, "{se}");
    assert!(so.contains("Controller FMU"), "{so}");
    // An archive is a zip with the description, the binary under its
    // identifier and the resources.
    let bytes = std::fs::read(dir.join("lowside_s.fmu")).unwrap();
    assert_eq!(&bytes[..2], b"PK");
    let text = String::from_utf8_lossy(&bytes);
    for name in [
        "modelDescription.xml",
        "binaries/linux64/lowside_s.so",
        "resources/scenario.toml",
        "resources/motodyn-fmu.toml",
    ] {
        assert!(text.contains(name), "{name} not in the archive");
    }
    for (args, want) in [
        (vec!["fmu", "--out", &out("x.zip")], "must end in .fmu"),
        (vec!["fmu", "--out", &out("1bad.fmu")], "C identifier"),
        (
            vec!["fmu", "--model", "s1", "--out", &out("m.fmu")],
            "s or s3",
        ),
        (
            vec!["fmu", "--kind", "lqr", "--out", &out("m.fmu")],
            "--kind needs --controller",
        ),
        (
            vec![
                "fmu",
                "--controller",
                "scenarios/mpc-ekf.toml",
                "--out",
                &out("m.fmu"),
            ],
            "[estimator] is not run inside",
        ),
        (
            vec![
                "fmu",
                "--scenario",
                "scenarios/lowside-sensors.toml",
                "--out",
                &out("m.fmu"),
            ],
            "[sensors] are not simulated",
        ),
        (
            vec![
                "fmu",
                "--scenario",
                "no/such/scenario.toml",
                "--out",
                &out("m.fmu"),
            ],
            "cannot read scenario file no/such/scenario.toml",
        ),
        (
            vec![
                "fmu",
                "--lib",
                "/nonexistent/lib.so",
                "--out",
                &out("m.fmu"),
            ],
            "no such file",
        ),
    ] {
        let (ok, _, se) = motodyn(&args);
        assert!(!ok, "{args:?} succeeded");
        assert!(se.contains(want), "{args:?}: {se}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
