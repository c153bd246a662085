//! The controllers in the reference lowside, plant S3: the rider alone falls; the
//! MPC keeps the bike up through 10 s, below 45 deg of roll, and brakes more than
//! the best constant cap; every QP solved or handled by the fallback. The
//! controller trait from outside the crate: a test controller, the loop's rules
//! and their clamps, errors. The numbers of the built-in controllers as they were
//! before the loop became generic over the trait.

use motodyn_control::ControlError;
use motodyn_control::closed_loop::{ClosedLoopRun, run};
use motodyn_control::controller::{Command, Controller, ControllerError, LoopContext, Observation};
use motodyn_control::lqr::Schedule;
use motodyn_control::settings::MpcSettings;
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_mpc::builtin::ControllerKind;
use motodyn_mpc::qp::QpForm;

fn run_kind(s: &Scenario, plant: ModelKind, k: ControllerKind) -> ClosedLoopRun {
    run(s, plant, &mut k.build()).unwrap()
}

#[test]
fn mpc_keeps_plant_s3_up_and_brakes_harder_than_a_fixed_cap() {
    let s = Scenario::reference();
    let rider = run_kind(&s, ModelKind::S3, ControllerKind::Rider);
    let fall = rider.fall_time.expect("the rider alone falls");
    assert!((5.5..7.0).contains(&fall), "{fall}");

    // The best constant cap over 10 N m steps (it falls at some cap above).
    let mut best: Option<(f64, f64)> = None;
    let mut fell_above = false;
    for k in 1..=15 {
        let cap = 10.0 * k as f64;
        let r = run_kind(&s, ModelKind::S3, ControllerKind::FixedCap(cap));
        match r.fall_time {
            None => best = Some((cap, r.brake_impulse_ratio(5.0, 6.5).unwrap())),
            Some(_) => fell_above = true,
        }
    }
    let (cap, cap_ratio) = best.expect("a small cap keeps the bike up");
    assert!(fell_above, "some cap up to 150 N m falls");
    println!("best fixed cap {cap} N m, ratio {cap_ratio:.3}");

    let m = run_kind(
        &s,
        ModelKind::S3,
        ControllerKind::Mpc(MpcSettings::default()),
    );
    assert_eq!(m.fall_time, None);
    assert!((m.samples.last().unwrap().t - 10.0).abs() < 1e-6);
    let peak_phi = m.peak(|x| x.x[0]).to_degrees();
    let ratio = m.brake_impulse_ratio(5.0, 6.5).unwrap();
    let q = m.solver.as_ref().unwrap();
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
    // its steering torque within its bound.
    for x in &m.samples {
        assert!(
            x.trw_applied <= 1e-9 && x.trw_applied >= x.trw_demand - 1e-9,
            "{x:?}"
        );
        assert!(x.tau_add.abs() <= 30.0 + 1e-9);
    }
    assert_eq!(
        m.clamps.total(),
        0,
        "the MPC keeps to the loop's rules itself"
    );
    assert_eq!(m.step_times.len(), 1000);
}

/// The MPC settings shipped before the envelope campaign retuned them (rear slip
/// target -0.03, bound -0.05, |tau_add| <= 30 N m, no front-bound margin) and
/// before the QP tolerance went from 1e-6 with iterative refinement to 1e-4
/// without, the QP from the sparse form to the condensed one, and the MPC
/// estimated its model's error.
fn settings_before_the_campaign() -> MpcSettings {
    let mut m = MpcSettings::before_training();
    m.bounds.lambda_rear_target = -0.03;
    m.bounds.lambda_rear_min = -0.05;
    m.bounds.tau_add_max = 30.0;
    m.bounds.alpha_eq_front_margin = None;
    m.solver.tol = 1e-6;
    m.solver.iterative_refinement = true;
    m.solver.form = motodyn_mpc::qp::QpForm::Sparse;
    // Nor did it estimate its model's error then, and it steered from the
    // first step.
    m.mpc.disturbance_time_constant = 0.0;
    m.bounds.tau_add_before_braking = true;
    // Nor did its steering's authority depend on the turn's grip
    // (campaigns/lowside-wide.toml).
    m.bounds.tau_add_utilization = None;
    m
}

/// Figures of the built-in controllers measured before the closed loop became
/// generic over `Controller` (commit a1fe35f, `cargo run --release --example
/// mpc_lowside`): (fall time, brake ratio 5-6.5 s, peak |phi| in deg). The
/// refactor must not change them (the MPC with the settings of then).
#[test]
fn the_built_in_controllers_give_the_numbers_they_gave_before_the_trait() {
    let s = Scenario::reference();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    type Case = (ModelKind, ControllerKind, Option<f64>, Option<f64>, f64);
    let cases: [Case; 6] = [
        (
            ModelKind::S3,
            ControllerKind::Rider,
            Some(6.054708738224115),
            Some(1.0),
            89.00000000070315,
        ),
        (
            ModelKind::S,
            ControllerKind::Rider,
            Some(6.009789275757776),
            Some(1.0),
            89.00000000016801,
        ),
        (
            ModelKind::S3,
            ControllerKind::FixedCap(70.0),
            None,
            Some(0.26040000000000085),
            41.97576709202093,
        ),
        (
            ModelKind::S,
            ControllerKind::FixedCap(70.0),
            None,
            Some(0.26040000000000085),
            42.223392417212,
        ),
        (
            ModelKind::S3,
            ControllerKind::Mpc(settings_before_the_campaign()),
            None,
            Some(0.33647302956160396),
            40.461392847701426,
        ),
        (
            ModelKind::S,
            ControllerKind::Mpc(settings_before_the_campaign()),
            None,
            Some(0.32860651465309454),
            40.52762530069431,
        ),
    ];
    for (plant, kind, fall, ratio, peak) in cases {
        let r = run_kind(&s, plant, kind.clone());
        let what = format!("{plant:?} {}", r.controller);
        match (r.fall_time, fall) {
            (None, None) => {}
            (Some(a), Some(b)) => assert!(close(a, b), "{what}: fall {a} vs {b}"),
            (a, b) => panic!("{what}: fall {a:?} vs {b:?}"),
        }
        let got = r.brake_impulse_ratio(5.0, 6.5);
        assert!(
            close(got.unwrap(), ratio.unwrap()),
            "{what}: ratio {got:?} vs {ratio:?}"
        );
        let p = r.peak(|x| x.x[0]).to_degrees();
        assert!(close(p, peak), "{what}: peak {p} vs {peak}");
        assert_eq!(r.clamps.total(), 0, "{what}");
    }
}

/// A controller of this test file, on the public API only: it asks for twice the
/// rider's brake and 100 N m of steering torque.
struct Greedy {
    resets: usize,
    period: f64,
}

impl Controller for Greedy {
    fn name(&self) -> &str {
        "greedy"
    }
    fn period(&self) -> Option<f64> {
        Some(0.02)
    }
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        self.resets += 1;
        self.period = ctx.period;
        assert_eq!(ctx.plant, ModelKind::S3);
        assert!((ctx.trim.speed - 40.0).abs() < 1e-12);
        Ok(())
    }
    fn step(&mut self, obs: &Observation) -> Result<Command, ControllerError> {
        Ok(Command {
            trw: Some(2.0 * obs.brake_demand - 10.0),
            tau_add: 100.0,
            solver: None,
        })
    }
}

#[test]
fn a_controller_from_outside_runs_and_the_loop_clamps_what_breaks_the_rules() {
    let mut s = Scenario::reference();
    s.brake.times = vec![0.0, 0.3];
    s.brake.torques = vec![0.0, -200.0];
    s.run.t_end = 0.4;
    let mut c = Greedy {
        resets: 0,
        period: 0.0,
    };
    let r = run(&s, ModelKind::S3, &mut c).unwrap();
    assert_eq!((c.resets, c.period, r.period), (1, 0.02, 0.02));
    assert_eq!(r.controller, "greedy");
    let steps = r.step_times.len();
    assert_eq!(steps, 20);
    assert!(r.solver.is_none());
    // Every brake command asked for more than the rider: each one clamped and counted.
    assert_eq!(r.clamps.brake, steps);
    assert_eq!(r.clamps.tau_add, steps);
    // 500 N m/s over 0.02 s is 10 N m a step: 0 -> 30 N m takes three steps, the
    // first two clamped by the rate.
    assert_eq!(r.clamps.tau_add_rate, 2);
    for w in r.samples.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        assert!(b.tau_add.abs() <= 30.0 + 1e-12, "{b:?}");
        assert!((b.tau_add - a.tau_add).abs() <= 10.0 + 1e-9, "{a:?} {b:?}");
    }
    for x in &r.samples {
        assert!(x.trw_applied <= 1e-12, "{x:?}");
        assert!(x.trw_applied >= x.trw_demand - 1e-9, "{x:?}");
    }
    assert_eq!(r.samples.last().unwrap().tau_add, 30.0);
}

struct Broken(&'static str);

impl Controller for Broken {
    fn name(&self) -> &str {
        self.0
    }
    fn reset(&mut self, _ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        if self.0 == "no_reset" {
            Err("cannot design for this plant".into())
        } else {
            Ok(())
        }
    }
    fn step(&mut self, obs: &Observation) -> Result<Command, ControllerError> {
        match self.0 {
            "nan" if obs.t > 0.05 => Ok(Command {
                tau_add: f64::NAN,
                ..Command::PASS
            }),
            "fails" if obs.t > 0.05 => Err("solver gave up".into()),
            _ => Ok(Command::PASS),
        }
    }
}

#[test]
fn a_failing_controller_is_an_error_naming_it_and_the_time() {
    let mut s = Scenario::reference();
    s.run.t_end = 0.2;
    let e = run(&s, ModelKind::S3, &mut Broken("no_reset")).unwrap_err();
    assert!(matches!(e, ControlError::ControllerReset { .. }), "{e}");
    assert!(e.to_string().contains("no_reset") && e.to_string().contains("cannot design"));
    let e = run(&s, ModelKind::S3, &mut Broken("nan")).unwrap_err();
    match &e {
        ControlError::BadCommand {
            controller,
            t,
            what,
            ..
        } => {
            assert_eq!((controller.as_str(), *what), ("nan", "tau_add"));
            assert!((t - 0.06).abs() < 1e-9, "{t}");
        }
        other => panic!("{other}"),
    }
    let e = run(&s, ModelKind::S3, &mut Broken("fails")).unwrap_err();
    assert!(matches!(e, ControlError::ControllerStep { .. }), "{e}");
    assert!(
        e.to_string().contains("fails") && e.to_string().contains("solver gave up"),
        "{e}"
    );
    let e = run(&s, ModelKind::S1, &mut Broken("ok")).unwrap_err();
    assert!(e.to_string().contains("plant"), "{e}");
}

#[test]
fn lqr_runs_ten_seconds_on_s3_and_s() {
    let s = Scenario::reference();
    let summary = |r: &ClosedLoopRun| {
        println!(
            "{:?} {}: fall {:?}, ratio {:?}, peak phi {:.2} deg, clamps {:?}",
            r.plant,
            r.controller,
            r.fall_time,
            r.brake_impulse_ratio(5.0, 6.5),
            r.peak(|x| x.x[0]).to_degrees(),
            r.clamps
        );
        for x in &r.samples {
            assert!(x.trw_applied <= 1e-12 && x.trw_applied >= x.trw_demand - 1e-9);
            assert!(x.tau_add.abs() <= 30.0 + 1e-12);
        }
        r.brake_impulse_ratio(5.0, 6.5).unwrap()
    };
    let mut fixed = 0.0;
    for plant in [ModelKind::S3, ModelKind::S] {
        let r = run_kind(
            &s,
            plant,
            ControllerKind::Lqr(MpcSettings::default(), Schedule::Fixed),
        );
        let ratio = summary(&r);
        assert_eq!(r.fall_time, None, "{plant:?}");
        assert!((r.samples.last().unwrap().t - 10.0).abs() < 1e-6);
        assert_eq!(r.step_times.len(), 1000);
        // It keeps the bike up but brakes less than the best constant cap (0.26).
        assert!(ratio > 0.15 && ratio < 0.26, "{plant:?}: {ratio}");
        // It regulates the speed back toward the trim's: it asks for drive torque,
        // which the loop forbids.
        assert!(r.clamps.brake > 100, "{:?}", r.clamps);
        if plant == ModelKind::S3 {
            fixed = ratio;
        }
    }
    // Re-designed every step at the current state, it brakes nearly as much as the
    // MPC on plant S3 (on plant S it falls after the braking; see lqr.rs).
    let r = run_kind(
        &s,
        ModelKind::S3,
        ControllerKind::Lqr(MpcSettings::default(), Schedule::EveryStep),
    );
    let ratio = summary(&r);
    assert_eq!(r.fall_time, None);
    assert!(ratio > fixed + 0.05, "{ratio} vs fixed {fixed}");
}

#[test]
fn bad_controller_files_name_the_field() {
    // The file before the training design: the same keys, and no
    // [lqr_tolerances] section of its own to collide with the ones added here.
    let text = motodyn_control::settings::MPC_BEFORE_TRAINING_TOML;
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
            "tau_add_max = 10.0",
            "tau_add_max = -3.0",
            "bounds.tau_add_max",
        ),
        (
            "lambda_rear_min = -0.15",
            "lambda_rear_min = 0.05",
            "bounds.lambda_rear_min",
        ),
        (
            "alpha_eq_front_margin = 0.05235987755982988",
            "alpha_eq_front_margin = -0.01",
            "bounds.alpha_eq_front_margin",
        ),
        ("tol = 1e-4", "tol = 0.5", "solver.tol"),
        (
            r#"prediction_model = "s3""#,
            r#"prediction_model = "s1""#,
            "mpc.prediction_model",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        match MpcSettings::from_toml_str(&text.replacen(from, to, 1), "c.toml").map_err(root) {
            Err(ControlError::InvalidSetting { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{to}: {other:?}"),
        }
    }
    // The optional sideslip row and the LQR's own weights.
    let with = |extra: &str, after: &str| text.replacen(after, &format!("{after}\n{extra}"), 1);
    for (extra, after, field) in [
        ("sideslip_max = 0.0", "[bounds]", "bounds.sideslip_max"),
        ("sideslip_max = 2.0", "[bounds]", "bounds.sideslip_max"),
        (
            "speed_floor = { growth_rate = 0.0, margin = 1.0 }",
            "\n[bounds]",
            "bounds.speed_floor.growth_rate",
        ),
        (
            "speed_floor = { growth_rate = 0.05, margin = -1.0 }",
            "\n[bounds]",
            "bounds.speed_floor.margin",
        ),
        (
            "[lqr_tolerances]\nroll = 0.01\nyaw_rate = 0.05\nrear_slip = 0.02\nbrake = -1.0\ntau_add = 10.0\nbrake_rate = 100.0\ntau_add_rate = 10.0\n",
            "form = \"condensed\"",
            "lqr_tolerances.brake",
        ),
        (
            "near_limit = { utilization = [0.9, 0.8], roll = 0.0175, yaw_rate = 0.05, brake = 100.0 }",
            "\n[tolerances]",
            "tolerances.near_limit.utilization",
        ),
        (
            "near_limit = { utilization = [0.8, 0.95], roll = 0.0175, yaw_rate = 0.05, brake = 0.0 }",
            "\n[tolerances]",
            "tolerances.near_limit.brake",
        ),
        (
            "[lqr_tolerances]\nroll = 0.01\nyaw_rate = 0.05\nrear_slip = 0.02\nbrake = 1.0\ntau_add = 10.0\nbrake_rate = 100.0\ntau_add_rate = 10.0\nnear_limit = { utilization = [0.8, 0.95], roll = 0.0175, yaw_rate = 0.05, brake = 100.0 }\n",
            "form = \"condensed\"",
            "lqr_tolerances.near_limit",
        ),
    ] {
        match MpcSettings::from_toml_str(&with(extra, after), "c.toml").map_err(root) {
            Err(ControlError::InvalidSetting { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{extra}: {other:?}"),
        }
    }
    let ok = MpcSettings::from_toml_str(
        &with("sideslip_max = 0.07", "[bounds]").replace(
            "disturbance_time_constant = 0.3",
            "disturbance_time_constant = 0.3\nyaw_rate_follows_speed = true",
        ),
        "c.toml",
    )
    .unwrap();
    assert_eq!(ok.bounds.sideslip_max, Some(0.07));
    assert!(ok.mpc.yaw_rate_follows_speed);
    // The shipped file gives the LQR the weights it had before the MPC's were
    // retuned: the LQR is the same controller.
    assert!(MpcSettings::before_training().lqr_tolerances.is_none());
    assert_eq!(
        MpcSettings::default().lqr_tolerances.as_ref(),
        Some(&MpcSettings::before_training().tolerances)
    );
    // The tolerances near the limit: `[tolerances]` up to the first
    // utilization, `near_limit`'s from the second, geometric between.
    let near = MpcSettings::from_toml_str(
        &with(
            "near_limit = { utilization = [0.8, 0.95], roll = 0.02, yaw_rate = 0.08, brake = 80.0 }",
            "\n[tolerances]",
        )
        .replacen("\nbrake = 100.0", "\nbrake = 5.0", 1),
        "c.toml",
    )
    .unwrap();
    let t = &near.tolerances;
    assert_eq!(t.brake, 5.0, "the first `brake` is the tolerance's own");
    let (roll, yaw) = (t.roll, t.yaw_rate);
    assert_eq!(t.at_utilization(0.5), [roll, yaw, 5.0]);
    assert_eq!(t.at_utilization(0.8), [roll, yaw, 5.0]);
    let mid = t.at_utilization(0.875);
    for (got, want) in mid.iter().zip([
        (roll * 0.02).sqrt(),
        (yaw * 0.08).sqrt(),
        (5.0f64 * 80.0).sqrt(),
    ]) {
        assert!((got - want).abs() < 1e-9 * want, "{mid:?}");
    }
    for u in [0.95, 1.2] {
        let at = t.at_utilization(u);
        for (got, want) in at.iter().zip([0.02, 0.08, 80.0]) {
            assert!((got - want).abs() < 1e-9 * want, "{u}: {at:?}");
        }
    }
    assert_eq!(t.at_utilization(f64::NAN), [roll, yaw, 5.0]);
    let before = MpcSettings::before_training().tolerances;
    assert_eq!(
        before.at_utilization(0.99),
        [before.roll, before.yaw_rate, 100.0]
    );
    // The [estimator] section: an unknown kind, a bad tuning value.
    let ekf = format!("{text}\n[estimator]\nkind = \"ekf\"\n");
    assert!(MpcSettings::from_toml_str(&ekf, "c.toml").is_ok());
    let e = MpcSettings::from_toml_str(&ekf.replace("\"ekf\"", "\"kalman\""), "c.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("kalman") && e.contains("c.toml"), "{e}");
    match MpcSettings::from_toml_str(&format!("{ekf}friction_walk = -0.1\n"), "c.toml")
        .map_err(root)
    {
        Err(ControlError::InvalidSetting { field, .. }) => {
            assert_eq!(field, "estimator.friction_walk")
        }
        other => panic!("{other:?}"),
    }
    let e = MpcSettings::from_toml_str(&format!("{ekf}frction_walk = 0.1\n"), "c.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("frction_walk"), "{e}");
    let d = MpcSettings::default();
    assert_eq!(
        MpcSettings::from_toml_str(&d.to_toml_string(), "x").unwrap(),
        d
    );
}

/// The condensed QP (the default) and the sparse one steer the same closed loop
/// in the reference lowside: within 0.005 of brake ratio and 0.2 deg of peak roll
/// on plants S3 and S (the aims of the faster control step), every QP solved, no
/// fallback, and about as many interior-point iterations.
#[test]
fn the_condensed_and_the_sparse_qp_steer_the_same_closed_loop() {
    let s = Scenario::reference();
    for plant in [ModelKind::S3, ModelKind::S] {
        let mut figures = Vec::new();
        for form in [QpForm::Sparse, QpForm::Condensed] {
            // The settings the condensed form was measured with. (With the
            // retuned ones the two still steer alike, but the condensed form
            // takes a median of 8 interior-point iterations where the sparse
            // one takes 4 on S3: the brake's tolerance of 5 N m makes the
            // objective's constant large next to the gap tolerance.)
            let mut m = MpcSettings::before_training();
            m.solver.form = form;
            let r = run_kind(&s, plant, ControllerKind::Mpc(m));
            assert!(r.fall_time.is_none(), "{plant:?} {form:?} falls");
            let sv = r.solver.as_ref().unwrap();
            assert_eq!(sv.statuses.get("Solved"), Some(&1000), "{plant:?} {form:?}");
            assert_eq!(sv.fallbacks, 0);
            let ratio = r.brake_impulse_ratio(5.0, 6.5).unwrap();
            let roll = r.peak(|x| x.x[motodyn_model::state::PHI]).to_degrees();
            let mut it = sv.iterations.clone();
            it.sort_unstable();
            let iterations = it[it.len() / 2];
            println!(
                "{plant:?} {form:?}: ratio {ratio:.6}, peak roll {roll:.4} deg, \
                 {iterations} iterations (median)"
            );
            figures.push((ratio, roll, iterations));
        }
        let ((ra, pa, ia), (rb, pb, ib)) = (figures[0], figures[1]);
        assert!((ra - rb).abs() < 0.005, "{plant:?}: ratio {ra} vs {rb}");
        assert!((pa - pb).abs() < 0.2, "{plant:?}: peak roll {pa} vs {pb}");
        // The same stopping rule: the condensed form's gap tolerance carries the
        // constant its objective leaves out (without it, 8 iterations against 6).
        assert!(ib <= ia + 1, "{plant:?}: {ib} iterations against {ia}");
    }
}

/// The error out of the file it was met in (and the message names the file).
fn root(e: ControlError) -> ControlError {
    assert!(e.to_string().starts_with("controller file c.toml: "), "{e}");
    match e {
        ControlError::InFile { source, .. } => *source,
        other => other,
    }
}

/// The optional rows and references (the training design's candidate, docs/CAMPAIGNS.md):
/// a sideslip row at 4 deg and the yaw-rate reference that follows the speed
/// pose a QP that solves at every step, and the reference lowside holds within
/// the loop's slide rules.
#[test]
fn the_sideslip_row_and_the_speed_following_yaw_rate_solve_and_hold() {
    let s = Scenario::reference();
    let mut m = MpcSettings::default();
    m.bounds.sideslip_max = Some(4f64.to_radians());
    m.mpc.yaw_rate_follows_speed = true;
    for plant in [ModelKind::S3, ModelKind::S] {
        let r = run_kind(&s, plant, ControllerKind::Mpc(m.clone()));
        assert!(r.held(), "{plant:?}: {:?} {:?}", r.fall_time, r.slide);
        assert!(r.peak_sideslip < 5f64.to_radians(), "{plant:?}");
        let sv = r.solver.as_ref().unwrap();
        assert_eq!(sv.statuses.get("Solved"), Some(&1000), "{plant:?}");
        assert!(r.brake_impulse_ratio(5.0, 6.5).unwrap() > 0.3, "{plant:?}");
    }
}

/// The speed floor (`bounds.speed_floor`) is where the rider's loop loses the
/// turn: swept on the prediction model (S3 with the rider's law), a 31 deg turn
/// on the nominal road has its floor between 6 and 8 m/s, and on plant S3 the
/// rider alone with no brake holds that turn from 1 m/s above the floor through
/// the run and falls from 1.5 m/s below it. A hard brake at 11.3 m/s and 38.7
/// deg (training case 33 of the 1000-case seed-7 design, on the nominal road)
/// takes the bike below its floor: on plant S the MPC that follows the demand
/// falls after the braking, the same MPC with the floor lets less brake through
/// and holds. (On plant S3 both hold that case.)
#[test]
fn the_speed_floor_is_where_the_riders_loop_loses_the_turn_and_the_mpc_stops_braking_above_it() {
    use motodyn_control::prediction::Prediction;
    use motodyn_linearize::trim::{TrimOptions, steady_turn};
    use motodyn_model::{Params, S3};
    let base = Scenario::reference();
    let roll = -31f64.to_radians();
    let bike = S3::new(Params::default()).unwrap();
    let turn = steady_turn(&bike, 20.0, roll, &TrimOptions::default())
        .unwrap()
        .reference();
    let floor =
        motodyn_mpc::mpc::speed_floor(&Prediction::new(bike, &base, turn), 20.0, roll, 0.05);
    assert!((6.0..8.0).contains(&floor), "{floor}");
    let mut coasting = base.clone();
    coasting.turn.roll = roll;
    coasting.brake.torques = vec![0.0; coasting.brake.torques.len()];
    for (speed, holds) in [(floor + 1.0, true), (floor - 1.5, false)] {
        coasting.turn.speed = speed;
        let r = run_kind(&coasting, ModelKind::S3, ControllerKind::Rider);
        assert_eq!(
            r.held(),
            holds,
            "from {speed} m/s: {:?} {:?}",
            r.fall_time,
            r.near_fall
        );
    }
    // Training case 33: a hard, quick brake in a slow, deep turn.
    let mut slow = base.clone();
    slow.turn.speed = 11.3;
    slow.turn.roll = -38.7f64.to_radians();
    slow.brake.times = vec![5.0, 5.79, 6.29];
    slow.brake.torques = vec![0.0, -877.0, 0.0];
    let follows = MpcSettings::from_toml_str(
        &motodyn_control::settings::MPC_BEFORE_TRAINING_TOML
            .replacen("\nbrake = 100.0", "\nbrake = 5.0", 1)
            .replacen(
                "\nroll = 0.017453292519943295",
                "\nroll = 0.03490658503988659",
                1,
            )
            .replacen("\nyaw_rate = 0.05", "\nyaw_rate = 0.5", 1)
            .replacen("\nrear_slip = 0.02", "\nrear_slip = 1.0", 1)
            .replacen("\nlambda_rear_min = -0.15", "\nlambda_rear_min = -0.4", 1),
        "follows.toml",
    )
    .unwrap();
    let mut floored = follows.clone();
    floored.bounds.speed_floor = Some(motodyn_control::settings::SpeedFloor {
        growth_rate: 0.05,
        margin: 1.0,
        unstable_turn_brakes: false,
    });
    let a = run_kind(&slow, ModelKind::S, ControllerKind::Mpc(follows));
    let b = run_kind(&slow, ModelKind::S, ControllerKind::Mpc(floored));
    let (ra, rb) = (
        a.brake_impulse_ratio(5.0, 6.29).unwrap(),
        b.brake_impulse_ratio(5.0, 6.29).unwrap(),
    );
    assert!(!a.held(), "following the demand holds: ratio {ra}");
    assert!(b.held(), "the floor falls: ratio {rb} {:?}", b.fall_time);
    assert!(rb < ra - 0.05 && rb > 0.0, "{rb} against {ra}");
}

/// The speed floor follows the friction the MPC is told: a 34.8 deg turn at
/// 28 m/s holds on the nominal road down to well below that speed, and on a
/// road of 0.73 (training case 50 of the 1000-case seed-7 design) is already
/// unstable at its own speed, so the floor is the turn's speed and no brake is
/// let through. An estimate of 0.73 (sd 0.01) moves the floor there.
#[test]
fn the_speed_floor_follows_the_friction_the_mpc_learns() {
    use motodyn_control::estimator::Friction;
    use motodyn_control::prediction::Prediction;
    use motodyn_linearize::trim::{TrimOptions, steady_turn};
    use motodyn_model::{Params, S3};
    let s = Scenario::reference();
    let (speed, roll) = (28.1, -34.8f64.to_radians());
    let bike = S3::new(Params::default()).unwrap();
    let turn = steady_turn(&bike, speed, roll, &TrimOptions::default())
        .unwrap()
        .reference();
    let mut settings = MpcSettings::default();
    settings.bounds.speed_floor = Some(motodyn_control::settings::SpeedFloor {
        growth_rate: 0.05,
        margin: 1.0,
        unstable_turn_brakes: false,
    });
    let mut m = motodyn_mpc::mpc::Mpc::new(settings, Prediction::new(bike, &s, turn))
        .with_speed_floor(speed, roll);
    let nominal = m.speed_floor().unwrap();
    assert!(nominal < 12.0, "{nominal}");
    m.set_friction(Some(Friction {
        scale: 0.73,
        sd: 0.01,
    }))
    .unwrap();
    assert!((m.friction().0 - 0.73).abs() < 0.01, "{:?}", m.friction());
    let learned = m.speed_floor().unwrap();
    assert_eq!(learned, speed, "the turn is unstable at 0.73: {learned}");
    // With `unstable_turn_brakes`, such a turn gets no floor at all.
    let mut brakes = m.settings.clone();
    if let Some(f) = brakes.bounds.speed_floor.as_mut() {
        f.unstable_turn_brakes = true;
    }
    let mut p = Params::default();
    p.scale_friction(0.73);
    let bike = S3::new(p).unwrap();
    let turn = steady_turn(&bike, speed, roll, &TrimOptions::default())
        .unwrap()
        .reference();
    let u = motodyn_mpc::mpc::Mpc::new(brakes, Prediction::new(bike, &s, turn))
        .with_speed_floor(speed, roll);
    assert_eq!(u.speed_floor(), None);
}

/// The floor re-found from a floor found before (as the friction estimate
/// moves, inside a control step) is the full sweep's: for a 31 deg turn from
/// 20 m/s on roads of 1.0 down to 0.7, searched from each other road's floor
/// and from the grid's ends, [`FloorSearch::near`] and [`speed_floor`] agree
/// exactly. And a turn unstable at its own speed is found so from any start.
///
/// [`FloorSearch::near`]: motodyn_mpc::mpc::FloorSearch::near
/// [`speed_floor`]: motodyn_mpc::mpc::speed_floor
#[test]
fn the_speed_floor_searched_from_the_last_one_is_the_sweeps() {
    use motodyn_control::prediction::Prediction;
    use motodyn_linearize::trim::{TrimOptions, steady_turn};
    use motodyn_model::{Params, S3};
    use motodyn_mpc::mpc::{FloorSearch, speed_floor};
    let s = Scenario::reference();
    let prediction = |speed: f64, roll: f64, mu: f64| {
        let mut p = Params::default();
        p.scale_friction(mu);
        let bike = S3::new(p).unwrap();
        let turn = steady_turn(&bike, speed, roll, &TrimOptions::default())
            .unwrap()
            .reference();
        Prediction::new(bike, &s, turn)
    };
    let (speed, roll, growth) = (20.0, -31f64.to_radians(), 0.05);
    let roads = [1.0, 0.9, 0.8, 0.75, 0.7];
    let floors: Vec<f64> = roads
        .iter()
        .map(|&mu| speed_floor(&prediction(speed, roll, mu), speed, roll, growth))
        .collect();
    // The floor moves with the road (else the search is not tried).
    assert!(floors[4] > floors[0] + 0.5, "{floors:?}");
    for (&mu, &full) in roads.iter().zip(&floors) {
        let p = prediction(speed, roll, mu);
        // As in the MPC: the trims of the designed road's sweep as the starts.
        let mut warm = FloorSearch::default();
        warm.sweep(&prediction(speed, roll, 1.0), speed, roll, growth);
        assert_eq!(
            warm.near(&p, speed, roll, growth, Some(floors[0])),
            full,
            "road {mu}, warm"
        );
        for near in floors
            .iter()
            .chain(&[speed - 0.25, 1.0])
            .map(|&v| Some(v))
            .chain([None])
        {
            assert_eq!(
                FloorSearch::default().near(&p, speed, roll, growth, near),
                full,
                "road {mu}, from {near:?}"
            );
        }
    }
    // Case 50 of the 1000-case seed-7 design: unstable at its own speed on 0.73.
    let (speed, roll) = (28.1, -34.8f64.to_radians());
    let p = prediction(speed, roll, 0.73);
    assert_eq!(speed_floor(&p, speed, roll, growth), speed);
    for near in [Some(10.0), Some(20.1), Some(speed - 0.25), None] {
        assert_eq!(
            FloorSearch::default().near(&p, speed, roll, growth, near),
            speed
        );
    }
}

/// With a friction estimate the turn's utilization in use is the designed
/// road's over the prediction model's friction scale, and the near-limit tolerances follow
/// it: the turn's forces are what the turn needs, and the tyres' peaks scale
/// with the friction (checked on model S: the utilization at a state scales as
/// 1 / friction). A road learned at 0.65 puts a turn that uses 57 % of the
/// designed road's grip at the limit (training case 22 of the 200-case honest
/// design: the MPC that kept the designed road's tolerances steered it down).
#[test]
fn the_turns_utilization_follows_the_friction_the_mpc_learns() {
    use motodyn_control::estimator::Friction;
    use motodyn_control::prediction::Prediction;
    use motodyn_linearize::trim::{TrimOptions, steady_turn};
    use motodyn_model::{Params, S, S3};
    let s = Scenario::reference();
    let (speed, roll) = (55.3, -30.1f64.to_radians());
    let trim = steady_turn(
        &S::new(Params::default()).unwrap(),
        speed,
        roll,
        &TrimOptions::default(),
    )
    .unwrap();
    let at = |mu: f64| {
        let mut p = Params::default();
        p.scale_friction(mu);
        let [r, f] = S::new(p).unwrap().utilization(&trim.x);
        r.max(f)
    };
    let u = at(1.0);
    assert!((0.5..0.65).contains(&u), "{u}");
    assert!(
        (at(0.65) - u / 0.65).abs() < 1e-12,
        "{} {}",
        at(0.65),
        u / 0.65
    );
    let bike = S3::new(Params::default()).unwrap();
    let turn = steady_turn(&bike, speed, roll, &TrimOptions::default())
        .unwrap()
        .reference();
    let settings = MpcSettings::default();
    let mut m = motodyn_mpc::mpc::Mpc::new(settings.clone(), Prediction::new(bike, &s, turn))
        .with_turn_utilization(u);
    assert_eq!(m.turn_utilization(), u);
    m.set_friction(Some(Friction {
        scale: 0.65,
        sd: 0.01,
    }))
    .unwrap();
    // The estimate weighed by its sd (0.99 of it): 0.6535.
    let mu = m.friction().0;
    assert!((mu - 0.6535).abs() < 1e-9, "{:?}", m.friction());
    assert!((m.turn_utilization() - u / mu).abs() < 1e-12);
    let n = settings
        .tolerances
        .near_limit
        .expect("shipped with near_limit");
    let used = m.turn_utilization();
    assert!(
        u < n.utilization[0] && used > n.utilization[0],
        "{u} {used}"
    );
    assert_eq!(
        m.turn_tolerances(),
        settings.tolerances.at_utilization(used)
    );
    let designed = settings.tolerances.at_utilization(u);
    assert_eq!(
        designed,
        [
            settings.tolerances.roll,
            settings.tolerances.yaw_rate,
            settings.tolerances.brake
        ]
    );
    // Tighter on the roll and yaw rate, looser on the brake.
    let [roll, yaw, brake] = m.turn_tolerances();
    assert!(
        roll < designed[0] && yaw < designed[1] && brake > 2.0 * designed[2],
        "{:?}",
        m.turn_tolerances()
    );
}
