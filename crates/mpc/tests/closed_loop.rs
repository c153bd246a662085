//! The controller in the reference lowside, plant S3: the rider alone falls; the
//! MPC keeps the bike up through 10 s, below 45 deg of roll, and brakes more than
//! the best constant cap; every QP solved or handled by the fallback.

use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_mpc::MpcError;
use motodyn_mpc::closed_loop::{ControllerKind, run};
use motodyn_mpc::settings::MpcSettings;

#[test]
fn mpc_keeps_plant_s3_up_and_brakes_harder_than_a_fixed_cap() {
    let s = Scenario::reference();
    let rider = run(&s, ModelKind::S3, &ControllerKind::Rider).unwrap();
    let fall = rider.fall_time.expect("the rider alone falls");
    assert!((5.5..7.0).contains(&fall), "{fall}");

    // The best constant cap over 10 N m steps (it falls at some cap above).
    let mut best: Option<(f64, f64)> = None;
    let mut fell_above = false;
    for k in 1..=15 {
        let cap = 10.0 * k as f64;
        let r = run(&s, ModelKind::S3, &ControllerKind::FixedCap(cap)).unwrap();
        match r.fall_time {
            None => best = Some((cap, r.brake_impulse_ratio(5.0, 6.5).unwrap())),
            Some(_) => fell_above = true,
        }
    }
    let (cap, cap_ratio) = best.expect("a small cap keeps the bike up");
    assert!(fell_above, "some cap up to 150 N m falls");
    println!("best fixed cap {cap} N m, ratio {cap_ratio:.3}");

    let m = run(
        &s,
        ModelKind::S3,
        &ControllerKind::Mpc(MpcSettings::default()),
    )
    .unwrap();
    assert_eq!(m.fall_time, None);
    assert!((m.samples.last().unwrap().t - 10.0).abs() < 1e-6);
    let peak_phi = m.peak(|x| x.x[0]).to_degrees();
    let ratio = m.brake_impulse_ratio(5.0, 6.5).unwrap();
    let q = m.qp.as_ref().unwrap();
    println!(
        "MPC: peak |phi| {peak_phi:.2} deg, brake ratio {ratio:.3}, statuses {:?}, fallbacks {}",
        q.statuses, q.fallbacks
    );
    assert!(peak_phi < 45.0, "{peak_phi}");
    assert!(
        ratio >= 0.28 && ratio > cap_ratio,
        "ratio {ratio} vs cap {cap_ratio}"
    );
    // Every step was solved, or handled by the fallback and counted.
    let solved = q.statuses.get("Solved").copied().unwrap_or(0)
        + q.statuses.get("AlmostSolved").copied().unwrap_or(0);
    assert_eq!(solved + q.fallbacks, q.statuses.values().sum::<usize>());
    assert_eq!(q.statuses.values().sum::<usize>(), 1000);
    // The controller never brakes harder than the rider, never drives, and keeps
    // its steering torque within 30 N m.
    for x in &m.samples {
        assert!(
            x.trw_applied <= 1e-9 && x.trw_applied >= x.trw_demand - 1e-9,
            "{x:?}"
        );
        assert!(x.tau_add.abs() <= 30.0 + 1e-9);
    }
}

#[test]
fn bad_controller_files_name_the_field() {
    let text = motodyn_mpc::settings::MPC_TOML;
    let e = MpcSettings::from_toml_str(&text.replace("horizon = 10", "horizn = 10"), "c.toml")
        .unwrap_err();
    assert!(
        e.to_string().contains("horizn") && e.to_string().contains("c.toml"),
        "{e}"
    );
    for (from, to, field) in [
        ("rate_hz = 100.0", "rate_hz = -1.0", "mpc.rate_hz"),
        ("horizon = 10", "horizon = 0", "mpc.horizon"),
        (
            "roll = 0.017453292519943295",
            "roll = 0.0",
            "tolerances.roll",
        ),
        (
            "tau_add_max = 30.0",
            "tau_add_max = -3.0",
            "bounds.tau_add_max",
        ),
        (
            "lambda_rear_min = -0.05",
            "lambda_rear_min = 0.05",
            "bounds.lambda_rear_min",
        ),
        (
            r#"prediction_model = "s3""#,
            r#"prediction_model = "s1""#,
            "mpc.prediction_model",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        match MpcSettings::from_toml_str(&text.replacen(from, to, 1), "c.toml") {
            Err(MpcError::InvalidSetting { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{to}: {other:?}"),
        }
    }
    let d = MpcSettings::default();
    assert_eq!(
        MpcSettings::from_toml_str(&d.to_toml_string(), "x").unwrap(),
        d
    );
}
