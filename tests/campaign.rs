//! Envelope campaigns: the file's rules, the designs, the axes applied to the
//! scenario and the parameters, results that do not depend on the thread count,
//! resuming, a case without a turn, the reports.

use motodyn::campaign::runner::{Options, Outcome, Row, Status, run, run_case};
use motodyn::campaign::{Campaign, CampaignController, apply, report, summary};
use motodyn::error::Error;
use motodyn_control::controller::{Command, Controller, ControllerError, LoopContext, Observation};
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, Params};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const SMALL: &str = r#"
name = "small"
scenario = "lowside"
plants = ["s3"]

[[controllers]]
kind = "rider"

[[controllers]]
kind = "fixed_cap"
caps = [70.0, 200.0]

[[controllers]]
kind = "lqr"

[[axes]]
path = "turn.roll"
values = [-0.5235987755982988, -0.6981317007977318]

[[axes]]
path = "road.friction"
values = [0.8, 1.0]

[design]
kind = "grid"

[[maps]]
x = "turn.roll"
y = "road.friction"
"#;

fn small() -> Campaign {
    Campaign::from_toml_str(SMALL, "small.toml", None).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("motodyn-campaign-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

/// The fields that are physics, not timing.
fn physics(r: &Row) -> String {
    format!(
        "{} {:?} {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
        r.case,
        r.values,
        r.plant,
        r.controller,
        r.outcome,
        r.status,
        r.speed_drop_mps,
        r.cap_nm,
        r.fall_time_s,
        r.brake_impulse_ratio,
        r.peak_abs_phi_deg,
        r.peak_abs_alpha_eq_front_deg,
        r.peak_abs_sigma_x_rear,
        r.x1_end_mps,
        r.clamps
    )
}

#[test]
fn the_grid_is_full_factorial_and_the_labels_one_per_cap() {
    let c = small();
    assert_eq!(c.cases.len(), 4);
    assert_eq!(c.cases[1], vec![-0.5235987755982988, 1.0]);
    let labels: Vec<&str> = c.controllers.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(labels, ["rider", "fixed_cap_70", "fixed_cap_200", "lqr"]);
}

/// The campaign run afresh into `tmp(tag)` on `threads` threads: its rows and
/// the directory.
fn on_threads(c: &Campaign, tag: &str, threads: usize) -> (Vec<Row>, PathBuf) {
    let dir = tmp(tag);
    let opts = Options {
        threads: Some(threads),
        resume: false,
        progress: false,
        stop: None,
    };
    (run(c, &dir, opts).unwrap(), dir)
}

#[test]
fn results_do_not_depend_on_the_thread_count_and_resume_runs_nothing_twice() {
    let c = small();
    let ((r1, d1), (r2, d2)) = (on_threads(&c, "t1", 1), on_threads(&c, "t2", 2));
    let resume = Options {
        threads: Some(2),
        resume: true,
        progress: false,
        stop: None,
    };
    assert_eq!(r1.len(), 16);
    let p1: Vec<String> = r1.iter().map(physics).collect();
    let p2: Vec<String> = r2.iter().map(physics).collect();
    assert_eq!(p1, p2);
    // Case order in the results, whatever the order of completion.
    assert!(r1.windows(2).all(|w| w[0].case <= w[1].case));
    // The 40 deg turn on friction 0.8 does not exist: a row per controller, the
    // campaign goes on.
    let no_turn: Vec<&Row> = r1.iter().filter(|r| r.outcome == Outcome::NoTurn).collect();
    assert_eq!(no_turn.len(), 4);
    assert!(
        no_turn
            .iter()
            .all(|r| r.case == 2 && r.error.as_deref().unwrap().contains("turn"))
    );
    // Resume: every run is in results.jsonl, so none runs again.
    let log = std::fs::read_to_string(d1.join("results.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 16);
    let again = run(&c, &d1, resume.clone()).unwrap();
    assert_eq!(
        std::fs::read_to_string(d1.join("results.jsonl")).unwrap(),
        log
    );
    assert_eq!(again, r1);
    // An interrupted log (five rows and a cut line) is completed.
    let cut: String = log
        .lines()
        .take(5)
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        + &log[..40];
    std::fs::write(d1.join("results.jsonl"), cut).unwrap();
    let done = run(&c, &d1, resume.clone()).unwrap();
    assert_eq!(done.iter().map(physics).collect::<Vec<_>>(), p1);
    assert_eq!(
        std::fs::read_to_string(d1.join("results.jsonl"))
            .unwrap()
            .lines()
            .count(),
        16
    );
    // A changed campaign file is refused on resume.
    let changed =
        Campaign::from_toml_str(&SMALL.replace("0.8, 1.0", "0.9, 1.0"), "small.toml", None)
            .unwrap();
    match run(&changed, &d1, resume) {
        Err(Error::OutDir { message, .. }) => assert!(message.contains("changed"), "{message}"),
        other => panic!("{other:?}"),
    }
    // Reports: CSV rows, summary, maps.
    let s = report::write_all(&c, &r1, &d1).unwrap();
    let csv = std::fs::read_to_string(d1.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 17);
    assert!(csv.starts_with("case,turn.roll,road.friction,plant,controller,outcome,"));
    let rider = &s.controllers[0];
    assert_eq!(
        (
            rider.controller.as_str(),
            rider.cases,
            rider.outcomes["no_turn"]
        ),
        ("rider", 4, 1)
    );
    assert_eq!(rider.falls, 3, "the rider falls wherever a turn exists");
    // The outcome says what happened to the bike (a run that fell is a fall,
    // not "ok"); the run's status is a column of its own.
    assert_eq!((rider.outcomes["fall"], rider.statuses["ok"]), (3, 3));
    for r in &r1 {
        let expected = match (r.status, r.fall_time_s, r.near_fall) {
            (Status::NoTurn, ..) => Outcome::NoTurn,
            (Status::Ok, Some(_), _) => Outcome::Fall,
            (Status::Ok, None, Some(true)) => Outcome::NearFall,
            (Status::Ok, None, _) => Outcome::Held,
            _ => Outcome::Error,
        };
        assert_eq!(r.outcome, expected, "{r:?}");
        // The speed drop: the forward speed at the start of braking minus at
        // the end (held) or the fall, positive when the brake acted.
        if r.status == Status::Ok {
            let d = r.speed_drop_mps.unwrap();
            assert!(d > 0.0 && d < 40.0, "{d}: {r:?}");
        }
    }
    assert!(csv.lines().nth(1).unwrap().contains(",fall,ok,"), "{csv}");
    let cap70 = &s.controllers[1];
    assert_eq!(cap70.falls, 0);
    assert_eq!(cap70.falls_prevented, Some(3));
    let cap200 = &s.controllers[2];
    assert!(cap200.falls > 0, "{cap200:?}");
    let pair = s
        .pairs
        .iter()
        .find(|p| p.a == "fixed_cap_70" && p.b == "fixed_cap_200")
        .unwrap();
    assert!(
        !pair.a_holds_b_not.is_empty() && pair.b_holds_a_not.is_empty(),
        "{pair:?}"
    );
    for f in [
        "s3_lqr_turn_roll_road_friction_outcome.png",
        "s3_rider_turn_roll_road_friction_brake_ratio.svg",
    ] {
        assert!(d1.join("maps").join(f).exists(), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d1.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["controllers"][1]["falls_prevented"], 3);
    std::fs::remove_dir_all(&d1).ok();
    std::fs::remove_dir_all(&d2).ok();
}

#[test]
fn the_output_directory_is_checked_before_any_run() {
    let c = small();
    let d = tmp("foreign");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    let opts = Options::default();
    match run(&c, &d, opts.clone()) {
        Err(Error::OutDir { message, .. }) => {
            assert!(message.contains("something other"), "{message}")
        }
        other => panic!("{other:?}"),
    }
    match run(
        &c,
        &d,
        Options {
            resume: true,
            ..opts.clone()
        },
    ) {
        Err(Error::OutDir { message, .. }) => {
            assert!(message.contains("nothing to resume"), "{message}")
        }
        other => panic!("{other:?}"),
    }
    // Under a file: cannot be created.
    let under = d.join("notes.txt").join("out");
    assert!(matches!(
        run(&c, &under, opts),
        Err(Error::Io { .. } | Error::OutDir { .. })
    ));
    std::fs::remove_dir_all(&d).ok();
}

fn field_of(text: &str) -> String {
    match Campaign::from_toml_str(text, "bad.toml", None) {
        Err(Error::Campaign { field, .. }) => field,
        Err(Error::CampaignParse { message, .. }) => format!("parse: {message}"),
        Err(e) => format!("other: {e}"),
        Ok(_) => "ok".into(),
    }
}

#[test]
fn bad_campaign_files_name_the_field() {
    let r = |from: &str, to: &str| {
        assert!(SMALL.contains(from), "{from}");
        SMALL.replacen(from, to, 1)
    };
    assert_eq!(
        field_of(&r("path = \"turn.roll\"", "path = \"turn.rol\"")),
        "axes[0].path"
    );
    assert_eq!(
        field_of(&r("path = \"turn.roll\"", "path = \"params.mass.mx\"")),
        "axes[0].path"
    );
    assert_eq!(
        field_of(&r("values = [0.8, 1.0]", "range = [1.0, 0.8]\nsteps = 3")),
        "axes[1].range"
    );
    assert_eq!(
        field_of(&r("values = [0.8, 1.0]", "range = [0.8, 1.0]\nsteps = 0")),
        "axes[1].steps"
    );
    assert_eq!(
        field_of(&r("kind = \"grid\"", "kind = \"random\"\nsamples = 10")),
        "design.seed"
    );
    assert_eq!(
        field_of(&r(
            "kind = \"lqr\"",
            "kind = \"mpc\"\nsettings = \"no/such/mpc.toml\""
        )),
        "controllers[2].settings"
    );
    assert_eq!(
        field_of(&r("caps = [70.0, 200.0]", "caps = [-70.0]")),
        "controllers[1].caps"
    );
    let best = |caps: &str| {
        field_of(&r(
            "kind = \"lqr\"",
            &format!("kind = \"best_cap\"\ncaps = {caps}"),
        ))
    };
    assert_eq!(
        best("{ from = 50.0, to = 10.0, resolution = 1.0 }"),
        "controllers[2].caps"
    );
    assert_eq!(
        best("{ from = 10.0, to = 200.0, resolution = 0.0 }"),
        "controllers[2].caps"
    );
    assert_eq!(
        best("{ from = 10.0, to = 1e9, resolution = 1e-3 }"),
        "controllers[2].caps"
    );
    let e = best("{ from = 10.0, to = 200.0, step = 1.0 }");
    assert!(e.contains("parse") && e.contains("caps"), "{e}");
    assert_eq!(best("{ from = 10.0, to = 200.0, resolution = 1.0 }"), "ok");
    assert_eq!(
        field_of(&r("y = \"road.friction\"", "y = \"turn.speed\"")),
        "maps[0].y"
    );
    assert_eq!(
        field_of(&r("plants = [\"s3\"]", "plants = [\"s1\"]")),
        "plants"
    );
    // A value outside the scenario's rules names the case and the field.
    let e = field_of(&r("values = [0.8, 1.0]", "values = [0.8, -1.0]"));
    assert!(e.starts_with("case"), "{e}");
    // Unknown keys, with the line.
    let e = field_of(&r("[design]", "[design]\nshuffle = true"));
    assert!(e.contains("parse") && e.contains("shuffle"), "{e}");
    let e = field_of(&r("kind = \"rider\"", "kind = \"rider\"\ngain = 2.0"));
    assert!(e.contains("parse") && e.contains("gain"), "{e}");
    let e = field_of(&r("name = \"small\"", "name = \"small\"\nseed = 3"));
    assert!(e.contains("parse") && e.contains("seed"), "{e}");
}

#[test]
fn random_designs_repeat_with_their_seed_and_latin_fills_every_stratum() {
    let text = SMALL
        .replace(
            "values = [-0.5235987755982988, -0.6981317007977318]",
            "range = [-0.7, -0.5]",
        )
        .replace(
            "values = [0.8, 1.0]",
            "distribution = \"normal\"\nmean = 1.0\nsd = 0.05\nrange = [0.9, 1.1]",
        )
        .replace(
            "kind = \"grid\"",
            "kind = \"random\"\nsamples = 25\nseed = 11\nlatin = true",
        );
    let a = Campaign::from_toml_str(&text, "r.toml", None).unwrap();
    let b = Campaign::from_toml_str(&text, "r.toml", None).unwrap();
    assert_eq!(a.cases, b.cases);
    let c =
        Campaign::from_toml_str(&text.replace("seed = 11", "seed = 12"), "r.toml", None).unwrap();
    assert_ne!(a.cases, c.cases);
    let mut strata: Vec<usize> = a
        .cases
        .iter()
        .map(|x| ((x[0] + 0.7) / 0.2 * 25.0) as usize)
        .collect();
    strata.sort();
    assert_eq!(strata, (0..25).collect::<Vec<_>>());
    assert!(a.cases.iter().all(|x| (0.9..=1.1).contains(&x[1])));
    let mean = a.cases.iter().map(|x| x[1]).sum::<f64>() / 25.0;
    assert!((mean - 1.0).abs() < 0.03, "{mean}");
}

#[test]
fn axes_change_what_they_name() {
    let s = Scenario::reference();
    let p = Params::default();
    let setup = apply(
        &s,
        &p,
        &[
            ("brake.peak", 800.0),
            ("brake.ramp", 0.5),
            ("road.friction", 0.9),
            ("params.mass.mr", 200.0),
        ],
    )
    .unwrap();
    let (s2, p2) = (&setup.scenario, &setup.plant);
    // No [controller] section: the controller's nominal model is the plant's.
    assert_eq!(&setup.nominal, p2);
    assert_eq!(s2.brake.torques, vec![0.0, -800.0, 0.0]);
    // Start of braking 5 s, peak now at 5.5 s, the release 0.5 s later as before.
    assert_eq!(s2.brake.times, vec![5.0, 5.5, 6.0]);
    assert!((p2.magic_formula.dx - 0.9 * p.magic_formula.dx).abs() < 1e-15);
    assert!((p2.magic_formula.dy - 0.9 * p.magic_formula.dy).abs() < 1e-15);
    assert_eq!(p2.mass.mr, 200.0);
    let s3 = apply(&s, &p, &[("turn.speed", 30.0), ("rider.k_phi", 70.0)])
        .unwrap()
        .scenario;
    assert_eq!((s3.turn.speed, s3.rider.k_phi), (30.0, 70.0));
    assert!(
        apply(&s, &p, &[("params.mass.mr", -1.0)])
            .unwrap_err()
            .contains("mr")
    );
    assert!(
        apply(&s, &p, &[("name", 1.0)])
            .unwrap_err()
            .contains("not a number")
    );
}

/// A controller of this test: never more than 50 N m of brake.
struct Cap50;

impl Controller for Cap50 {
    fn name(&self) -> &str {
        "cap50"
    }
    fn reset(&mut self, _ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        Ok(())
    }
    fn step(&mut self, obs: &Observation) -> Result<Command, ControllerError> {
        Ok(Command::brake(obs.brake_demand.max(-50.0)))
    }
}

#[test]
fn any_controller_runs_in_a_campaign_case() {
    let mut c = small();
    c.controllers.push((
        "cap50".into(),
        CampaignController::Custom(Arc::new(|| Box::new(Cap50))),
    ));
    let rows = run_case(&c, 1).unwrap();
    assert_eq!(rows.len(), 5);
    let mine = rows.iter().find(|r| r.controller == "cap50").unwrap();
    assert!(
        mine.held() && mine.brake_impulse_ratio.unwrap() < 0.2,
        "{mine:?}"
    );
    assert_eq!(mine.plant, format!("{:?}", ModelKind::S3));
    assert!(run_case(&c, 9).is_err());
}

#[test]
fn a_controller_section_makes_the_plant_axes_a_mismatch_and_its_own_axes_the_belief() {
    let mut s = Scenario::reference();
    s.controller = Some(motodyn_model::scenario::Belief::default());
    let p = Params::default();
    let d = p.magic_formula.dx;
    // With the section, road.friction and params.* change the plant alone.
    let a = apply(&s, &p, &[("road.friction", 0.9), ("params.mass.mr", 200.0)]).unwrap();
    assert!((a.plant.magic_formula.dx - 0.9 * d).abs() < 1e-12);
    assert_eq!(a.plant.mass.mr, 200.0);
    assert_eq!(a.nominal, Params::default());
    // Its own axes change the belief alone.
    let b = apply(
        &s,
        &p,
        &[
            ("controller.road_friction", 0.8),
            ("controller.params.mass.mr", 210.0),
        ],
    )
    .unwrap();
    assert_eq!(b.plant, p);
    assert!((b.nominal.magic_formula.dx - 0.8 * d).abs() < 1e-12);
    assert!((b.nominal.magic_formula.dy - 0.8 * p.magic_formula.dy).abs() < 1e-12);
    assert_eq!(b.nominal.mass.mr, 210.0);
    assert_eq!(b.scenario.nominal_road_friction(), 0.8);
    // An axis under controller. adds the section to a base without one.
    let base = Scenario::reference();
    let c = apply(
        &base,
        &p,
        &[("controller.road_friction", 1.1), ("road.friction", 0.9)],
    )
    .unwrap();
    assert_eq!(c.scenario.nominal_label(), "bonci2017");
    assert!((c.nominal.magic_formula.dx - 1.1 * d).abs() < 1e-12);
    assert!((c.plant.magic_formula.dx - 0.9 * d).abs() < 1e-12);
    // Bad values name the field.
    let e = apply(&s, &p, &[("controller.road_friction", -1.0)]).unwrap_err();
    assert!(e.contains("controller.road_friction"), "{e}");
    let e = apply(&s, &p, &[("controller.params.mass.mr", -1.0)]).unwrap_err();
    assert!(e.contains("controller.params") && e.contains("mr"), "{e}");
    let e = apply(&s, &p, &[("controller.params.mass.nope", 1.0)]).unwrap_err();
    assert!(e.contains("nope"), "{e}");
}

#[test]
fn every_case_gets_its_own_sensor_seed_the_same_on_every_call() {
    use motodyn::campaign::case_seed;
    let seeds: std::collections::BTreeSet<u64> = (0..1000).map(|k| case_seed(7, k)).collect();
    assert_eq!(seeds.len(), 1000, "distinct per case");
    assert_eq!(case_seed(7, 3), case_seed(7, 3));
    assert_ne!(case_seed(7, 3), case_seed(8, 3));
}

#[test]
fn the_envelope_with_the_limit_is_the_envelope_and_its_limit() {
    // Its rows other than the limit's are the envelope campaign's rows (the
    // same cases, plants and controllers, in the same order), so that a
    // fraction of the limit belongs to the envelope's figures.
    let env = Campaign::load("campaigns/lowside-envelope.toml").unwrap();
    let lim = Campaign::load("campaigns/lowside-envelope-limit.toml").unwrap();
    assert_eq!(env.cases, lim.cases);
    assert_eq!(env.file.axes, lim.file.axes);
    assert_eq!(env.file.plants, lim.file.plants);
    assert_eq!(env.file.maps, lim.file.maps);
    let labels =
        |c: &Campaign| -> Vec<String> { c.controllers.iter().map(|(l, _)| l.clone()).collect() };
    let (a, b) = (labels(&env), labels(&lim));
    assert_eq!(b.len(), a.len() + 1);
    assert_eq!(b[..a.len()], a[..]);
    assert!(matches!(
        lim.controllers.last().unwrap().1,
        CampaignController::Limit(_)
    ));
    for k in [0, 57, 269] {
        assert_eq!(env.case(k).unwrap().plant, lim.case(k).unwrap().plant);
    }
}

#[test]
fn the_shipped_campaigns_load_and_the_mismatch_one_varies_the_plant_alone() {
    let env = Campaign::load("campaigns/lowside-envelope.toml").unwrap();
    let mm = Campaign::load("campaigns/lowside-mismatch.toml").unwrap();
    assert_eq!(env.cases, mm.cases);
    let k = env
        .axis_paths()
        .iter()
        .position(|p| *p == "road.friction")
        .unwrap();
    let case = mm.cases.iter().position(|c| c[k] < 0.9).unwrap();
    let (a, b) = (env.case(case).unwrap(), mm.case(case).unwrap());
    assert_eq!(
        a.nominal, a.plant,
        "the envelope's controllers know the road"
    );
    assert_eq!(a.plant, b.plant);
    assert_eq!(b.nominal, Params::default(), "the mismatch's believe 1.0");
    // The wide honest campaign: the wide one's cases, the friction range
    // aside; the plant's friction varies, the controllers believe 1.0.
    let wide = Campaign::load("campaigns/lowside-wide.toml").unwrap();
    let honest = Campaign::load("campaigns/lowside-wide-honest.toml").unwrap();
    assert_eq!(honest.cases.len(), 1000);
    assert_eq!(wide.axis_paths(), honest.axis_paths());
    let k = honest
        .axis_paths()
        .iter()
        .position(|p| *p == "road.friction")
        .unwrap();
    for (a, b) in wide.cases.iter().zip(&honest.cases) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if i != k {
                assert_eq!(x, y);
            } else {
                assert!((0.6..=1.2).contains(y), "{y}");
            }
        }
    }
    let low = honest.cases.iter().position(|c| c[k] < 0.7).unwrap();
    let setup = honest.case(low).unwrap();
    assert_ne!(setup.plant, setup.nominal);
    assert_eq!(setup.nominal, Params::default());
    let labels: Vec<&str> = honest.controllers.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(labels, ["rider", "best_cap", "mpc_oracle", "mpc_ekf"]);
    // The training design: the wide campaign's axes and ranges, none of its
    // cases (another seed), so that what is chosen on it is judged elsewhere.
    let train = Campaign::load("campaigns/lowside-wide-train.toml").unwrap();
    assert_eq!(train.cases.len(), 200);
    assert_eq!(train.axis_paths(), wide.axis_paths());
    assert_eq!(train.file.axes, wide.file.axes);
    for c in &train.cases {
        assert!(!wide.cases.contains(c) && !honest.cases.contains(c));
    }
    // The large one: the same axes, 1000 cases, none of the shipped ones.
    let large = Campaign::load("campaigns/lowside-wide-train-1000.toml").unwrap();
    assert_eq!(large.cases.len(), 1000);
    assert_eq!(large.file.axes, wide.file.axes);
    assert_eq!(large.file.controllers.len(), wide.file.controllers.len());
    for c in &large.cases {
        assert!(!wide.cases.contains(c) && !honest.cases.contains(c) && !train.cases.contains(c));
    }
    // And the honest one's: the wide honest campaign's axes, controllers and
    // belief on the training design's speed, roll and brake.
    let honest_train = Campaign::load("campaigns/lowside-wide-honest-train.toml").unwrap();
    assert_eq!(honest_train.cases.len(), 200);
    assert_eq!(honest_train.file.axes, honest.file.axes);
    let train_labels: Vec<&str> = honest_train
        .controllers
        .iter()
        .map(|(l, _)| l.as_str())
        .collect();
    assert_eq!(train_labels, labels);
    for c in &honest_train.cases {
        assert!(!honest.cases.contains(c));
    }
    assert_eq!(
        honest_train.case(0).unwrap().nominal,
        Params::default(),
        "the training design's honest controllers believe 1.0 too"
    );
    // And its large one: the large design's speed, roll and brake.
    let honest_large = Campaign::load("campaigns/lowside-wide-honest-train-1000.toml").unwrap();
    assert_eq!(honest_large.cases.len(), 1000);
    assert_eq!(honest_large.file.axes, honest.file.axes);
    assert_eq!(honest_large.file.controllers, honest_train.file.controllers);
    for (a, b) in large.cases.iter().zip(&honest_large.cases) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if i != k {
                assert_eq!(x, y);
            }
        }
    }
    for c in &honest_large.cases {
        assert!(!honest.cases.contains(c) && !honest_train.cases.contains(c));
    }
}

/// Six cases of the shipped envelope campaign (one without a turn, one per
/// roll angle, the rider falling in five, the LQR in two), every row as the
/// build before truth and belief were parted wrote it into `results.csv`
/// (`tests/data/envelope_before.csv`, from commit bd86a34). Without a
/// `[controller]` section, ideal sensors and the `truth` estimator, every number
/// but the timings is the same to 1e-9. (The whole campaign, 1350 rows, was
/// compared once: every field identical.) The MPC runs without its
/// model-error estimate (`mpc.disturbance_time_constant = 0`) and with the
/// front bound's margin over the trim's slip angle
/// (`bounds.alpha_eq_front_margin_tracks = false`), steering from the first
/// step (`bounds.tau_add_before_braking = true`), as it was then; a row that
/// now slides was "ok" then;
/// the columns added since (`near_fall`, `max_roll_deviation_deg`) are not in
/// the file.
#[test]
fn the_envelope_campaign_gives_the_numbers_it_gave_before_truth_and_belief_were_parted() {
    let dir = tmp("before");
    std::fs::create_dir_all(&dir).unwrap();
    let settings = dir.join("mpc-then.toml");
    // The MPC of then: the file before the training design, less what came
    // after.
    let then = motodyn_control::settings::MPC_BEFORE_TRAINING_TOML
        .replace(
            "disturbance_time_constant = 0.3",
            "disturbance_time_constant = 0.0",
        )
        .replace(
            "lambda_rear_min = -0.15",
            "alpha_eq_front_margin_tracks = false\ntau_add_before_braking = true\nlambda_rear_min = -0.15",
        )
        // Nor did the steering's authority depend on the turn's grip
        // (campaigns/lowside-wide.toml).
        .lines()
        .filter(|l| !l.starts_with("tau_add_utilization"))
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(then, motodyn_control::settings::MPC_BEFORE_TRAINING_TOML);
    std::fs::write(&settings, then).unwrap();
    let text = std::fs::read_to_string("campaigns/lowside-envelope.toml")
        .unwrap()
        .replace(
            "settings = \"mpc\"",
            &format!("settings = \"{}\"\nlabel = \"LABEL\"", settings.display()),
        );
    // The MPC, then the LQR, under their shipped labels.
    let mut text = text;
    for name in ["mpc", "lqr"] {
        let i = text.find("label = \"LABEL\"").unwrap();
        text.replace_range(
            i..i + "label = \"LABEL\"".len(),
            &format!("label = \"{name}\""),
        );
    }
    assert!(!text.contains("LABEL"));
    // The best cap as it was then: the scan of a list.
    let range = "caps = { from = 10.0, to = 200.0, resolution = 1.0 }";
    assert!(text.contains(range));
    let list: Vec<String> = (1..=20)
        .map(|k| format!("{:.1}", 10.0 * f64::from(k)))
        .collect();
    let text = text.replace(range, &format!("caps = [{}]", list.join(", ")));
    let c = Campaign::from_toml_str(&text, "lowside-envelope.toml", Some(Path::new("campaigns")))
        .unwrap();
    let mut want = csv::Reader::from_path("tests/data/envelope_before.csv").unwrap();
    let header = want.headers().unwrap().clone();
    let want: Vec<csv::StringRecord> = want.records().map(|r| r.unwrap()).collect();
    let mut cases: Vec<usize> = want.iter().map(|r| r[0].parse().unwrap()).collect();
    cases.dedup();
    let mut rows = Vec::new();
    for &k in &cases {
        rows.extend(run_case(&c, k).unwrap());
    }
    let path = dir.join("results.csv");
    report::write_csv(&c, &rows, &path).unwrap();
    let mut got = csv::Reader::from_path(&path).unwrap();
    let got_header = got.headers().unwrap().clone();
    let column = |name: &str| got_header.iter().position(|h| h == name).unwrap();
    let got: Vec<csv::StringRecord> = got.records().map(|r| r.unwrap()).collect();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        for (i, name) in header.iter().enumerate() {
            if name.ends_with("_ms") || name == "compute_s" {
                continue;
            }
            // Then `outcome` was the run's status (`ok` for a run that fell);
            // now the status has a column of its own and the outcome says what
            // happened to the bike.
            if name == "outcome" {
                assert_eq!(&g[column("status")], &w[i], "case {} status", &w[0]);
                // (That file has no near_fall column: today's says.)
                let fell = !w[header.iter().position(|h| h == "fall_time_s").unwrap()].is_empty();
                let near = &g[column("near_fall")] == "true";
                let slid = !g[column("slide")].is_empty();
                let bike = match (&w[i], fell, near) {
                    ("ok", true, _) => "fall",
                    ("ok", false, true) => "near_fall",
                    ("ok", false, false) if slid => "slide",
                    ("ok", false, false) => "held",
                    ("no_turn", ..) => "no_turn",
                    _ => "error",
                };
                assert_eq!(&g[column("outcome")], bike, "case {} outcome", &w[0]);
                continue;
            }
            let gi = &g[column(name)];
            match (gi.parse::<f64>(), w[i].parse::<f64>()) {
                (Ok(a), Ok(b)) => assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                    "case {} {} {name}: {a} vs {b}",
                    &w[0],
                    &w[6]
                ),
                _ => assert_eq!(gi, &w[i], "case {} {name}", &w[0]),
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn with_sensors_and_the_filter_rows_do_not_depend_on_the_thread_count() {
    // Three short cases of the sensed lowside, the MPC reading the filter: each
    // case draws its own sensor noise from its seed.
    let text = r#"
name = "sensed"
scenario = "scenarios/lowside-sensors.toml"
plants = ["s"]
[[controllers]]
kind = "mpc"
settings = "scenarios/mpc-ekf.toml"
[[axes]]
path = "turn.speed"
values = [38.0, 40.0, 42.0]
[[axes]]
path = "run.t_end"
values = [0.6]
[design]
kind = "grid"
"#;
    let c = Campaign::from_toml_str(text, "sensed.toml", Some(std::path::Path::new("."))).unwrap();
    let ((r1, d1), (r2, d2)) = (on_threads(&c, "s1", 1), on_threads(&c, "s2", 2));
    assert_eq!(r1.len(), 3);
    assert!(r1.iter().all(|r| r.status == Status::Ok), "{r1:?}");
    let p1: Vec<String> = r1.iter().map(physics).collect();
    let p2: Vec<String> = r2.iter().map(physics).collect();
    assert_eq!(p1, p2);
    // Each case its own seed.
    let seeds: Vec<u64> = (0..3)
        .map(|k| c.case(k).unwrap().scenario.sensors.unwrap().seed)
        .collect();
    assert!(seeds[0] != seeds[1] && seeds[1] != seeds[2], "{seeds:?}");
    for d in [d1, d2] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn the_honest_campaign_loads_with_its_oracle_and_reference() {
    let c = Campaign::load("campaigns/lowside-honest.toml").unwrap();
    assert_eq!(c.cases.len(), 270);
    let labels: Vec<&str> = c.controllers.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(
        labels,
        ["rider", "best_cap", "mpc_oracle", "mpc_ekf", "lqr_ekf"]
    );
    assert!(matches!(c.controllers[2].1, CampaignController::Oracle(_)));
    assert_eq!(c.file.reference.as_deref(), Some("mpc_oracle"));
    // Every case believes friction 1.0 on production sensors, its own seed.
    let k = c
        .axis_paths()
        .iter()
        .position(|p| *p == "road.friction")
        .unwrap();
    let case = c.cases.iter().position(|v| v[k] < 0.9).unwrap();
    let setup = c.case(case).unwrap();
    assert_eq!(setup.nominal, Params::default());
    assert_ne!(setup.plant, setup.nominal);
    assert!(setup.scenario.sensors.is_some());
    // A reference that is not a controller is named.
    let text = std::fs::read_to_string("campaigns/lowside-honest.toml")
        .unwrap()
        .replace("reference = \"mpc_oracle\"", "reference = \"mpc_orcale\"");
    let e = Campaign::from_toml_str(&text, "honest.toml", Some(Path::new("campaigns")))
        .unwrap_err()
        .to_string();
    assert!(e.contains("reference") && e.contains("mpc_orcale"), "{e}");
}

#[test]
fn an_oracle_is_told_the_truth_and_the_others_are_compared_with_it() {
    // One short case on a road of 0.9 believed 1.0: the oracle MPC's row is
    // the run of a scenario without [controller] on the true parameters; the
    // MPC believing 1.0 differs.
    let text = r#"
name = "oracle"
scenario = "scenarios/lowside-belief.toml"
plants = ["s3"]
reference = "oracle"
[[controllers]]
kind = "mpc"
oracle = true
label = "oracle"
[[controllers]]
kind = "mpc"
[[axes]]
path = "road.friction"
values = [0.9]
[[axes]]
path = "run.t_end"
values = [5.5]
[design]
kind = "grid"
"#;
    let c = Campaign::from_toml_str(text, "oracle.toml", Some(Path::new("."))).unwrap();
    let rows = run_case(&c, 0).unwrap();
    let setup = c.case(0).unwrap();
    let mut own = setup.scenario.clone();
    own.controller = None;
    let want = motodyn_mpc::builtin::ControllerKind::Mpc(Default::default())
        .run(&own, &setup.plant, &setup.plant, ModelKind::S3)
        .unwrap();
    let s = motodyn::mpc::summarize(&want, None, None);
    assert_eq!(rows[0].controller, "oracle");
    assert_eq!(rows[0].peak_abs_phi_deg, Some(s.peak_abs_phi_deg));
    assert_eq!(rows[0].fell_before_braking, Some(false));
    // (Neither steers before the brake at 5 s, so they part only after it.)
    assert_ne!(
        rows[1].peak_abs_alpha_eq_front_deg,
        rows[0].peak_abs_alpha_eq_front_deg
    );
    let summary = summary::summarize(&c, &rows);
    assert_eq!(summary.reference.as_deref(), Some("oracle"));
    assert!(summary.controllers[0].against_reference.is_none());
    let vs = summary.controllers[1].against_reference.as_ref().unwrap();
    assert_eq!(vs.feasible, usize::from(rows[0].held()));
    assert!(summary::summary_table(&summary).contains("vs reference"));
}

/// `motodyn campaign FILE --case N`: one case with every controller, as the
/// controller study writes it, with the numbers of that case's rows; a file
/// per controller label; a case out of range named.
#[test]
fn one_case_drilled_down_is_its_rows_with_the_studys_files() {
    let c = small();
    let k = 3;
    let rows = run_case(&c, k).unwrap();
    let (setup, entries) = motodyn::campaign::runner::case_entries(&c, k).unwrap();
    assert_eq!(entries.len(), rows.len());
    assert_eq!(setup.scenario.turn.roll, c.cases[k][0]);
    for (e, r) in entries.iter().zip(&rows) {
        assert_eq!(e.summary.controller, r.controller);
        assert_eq!(e.summary.fall_time_s, r.fall_time_s, "{}", r.controller);
        match (e.summary.brake_impulse_ratio, r.brake_impulse_ratio) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-12, "{}: {a} vs {b}", r.controller),
            (a, b) => assert_eq!(a, b, "{}", r.controller),
        }
        assert_eq!(e.summary.cap_nm, r.cap_nm, "{}", r.controller);
    }
    let dir = tmp("drill");
    let written = motodyn::mpc::write_outputs(&setup.scenario, None, &entries, &dir).unwrap();
    for r in &rows {
        let csv = dir.join(format!("s3_{}.csv", r.controller));
        assert!(written.contains(&csv), "{} not written", csv.display());
    }
    assert!(dir.join("summary.json").exists() && dir.join("s3_roll.svg").exists());
    let err = motodyn::campaign::runner::case_entries(&c, 99)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no case 99") && err.contains("small.toml"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A controller that fails in turns steeper than 35 deg (from its first
/// step): its error, not the campaign's.
struct FailsPast35Deg;

impl Controller for FailsPast35Deg {
    fn name(&self) -> &str {
        "fails"
    }
    fn reset(&mut self, _ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        Ok(())
    }
    fn step(&mut self, obs: &Observation) -> Result<Command, ControllerError> {
        if obs.t < 0.05 && obs.estimate.x[motodyn_model::state::PHI].abs() > 35f64.to_radians() {
            return Err("no solution past 35 deg of roll".into());
        }
        Ok(Command::brake(obs.brake_demand))
    }
}

#[test]
fn a_controller_that_fails_on_some_cases_gives_their_rows_its_error_and_the_campaign_goes_on() {
    let mut c = small();
    c.controllers.push((
        "fails".into(),
        CampaignController::Custom(Arc::new(|| Box::new(FailsPast35Deg))),
    ));
    let dir = tmp("fails");
    let rows = run(&c, &dir, Options::default()).unwrap();
    assert_eq!(rows.len(), 4 * 5);
    for r in rows.iter().filter(|r| r.controller == "fails") {
        let steep = r.values["turn.roll"] < -35f64.to_radians();
        match r.status {
            Status::ControllerError => {
                assert_eq!(r.outcome, Outcome::Error);
                assert!(steep, "{r:?}");
                let e = r.error.as_deref().unwrap();
                assert!(
                    e.contains("no solution past 35 deg") && e.contains("fails"),
                    "{e}"
                );
            }
            Status::Ok => assert!(!steep, "{r:?}"),
            Status::NoTurn => assert_eq!(r.outcome, Outcome::NoTurn),
            other => panic!("{other:?}: {r:?}"),
        }
    }
    let errors = rows
        .iter()
        .filter(|r| r.status == Status::ControllerError)
        .count();
    assert!(errors >= 1, "{errors}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_cap_range_is_searched_by_bisection_to_its_resolution() {
    use motodyn::mpc::{CapRange, Caps};
    let r = CapRange {
        from: 10.0,
        to: 25.5,
        resolution: 5.0,
    };
    assert_eq!(r.grid(), vec![10.0, 15.0, 20.0, 25.0, 25.5]);
    // The reference lowside: the scan of the old list against the search of its range.
    let scenario = Scenario::reference();
    let p = scenario.load_params().unwrap();
    let list: Vec<f64> = (1..=20).map(|k| 10.0 * f64::from(k)).collect();
    let scan = Caps::List(list.clone())
        .search(&scenario, &p, ModelKind::S3)
        .unwrap();
    let range = CapRange {
        from: 10.0,
        to: 200.0,
        resolution: 1.0,
    };
    let found = Caps::Range(range)
        .search(&scenario, &p, ModelKind::S3)
        .unwrap();
    let (scan_best, best) = (scan.best.unwrap().0, found.best.unwrap().0);
    assert_eq!(scan.runs, 20);
    // At least the scan's, within its first falling step, ending on a holding cap
    // whose neighbour one resolution up falls; in about log2 of the grid's size.
    assert!(
        best >= scan_best && best < scan_best + 10.0,
        "{best} vs {scan_best}"
    );
    assert_eq!(found.smallest_falling.as_ref().unwrap().0, best + 1.0);
    // Top, bottom, log2(190) bisections, the guard's probes.
    assert!(
        found.runs <= 2 + 8 + motodyn::mpc::GUARD_REACH as usize,
        "{} runs",
        found.runs
    );
    let above = Caps::List(vec![best + 1.0])
        .search(&scenario, &p, ModelKind::S3)
        .unwrap();
    assert!(above.best.is_none(), "{} N m holds too", best + 1.0);
    // A range whose top holds takes one run; one whose bottom falls, two.
    let low = CapRange {
        from: 10.0,
        to: scan_best,
        resolution: 1.0,
    };
    let f = Caps::Range(low)
        .search(&scenario, &p, ModelKind::S3)
        .unwrap();
    assert_eq!((f.runs, f.best.unwrap().0), (1, scan_best));
    let high = CapRange {
        from: best + 1.0,
        to: 400.0,
        resolution: 1.0,
    };
    let f = Caps::Range(high)
        .search(&scenario, &p, ModelKind::S3)
        .unwrap();
    assert_eq!(f.runs, 2);
    assert!(f.best.is_none() && f.smallest_falling.unwrap().0 == best + 1.0);
}

#[test]
fn caps_at_or_above_the_largest_demand_are_one_run() {
    use motodyn::mpc::{CapRange, CapSearch, Caps};
    // A lighter brake (peak 300 N m) than the reference's: every cap from 300 N m
    // up lets the demand through at every step, so those caps are one run, the
    // top's, and the search spends no run on them.
    let mut scenario = Scenario::reference();
    scenario.brake.torques = vec![0.0, -300.0, 0.0];
    scenario.validate().unwrap();
    let p = scenario.load_params().unwrap();
    let search = |to: f64| {
        Caps::Range(CapRange {
            from: 10.0,
            to,
            resolution: 1.0,
        })
        .search(&scenario, &p, ModelKind::S3)
        .unwrap()
    };
    let (wide, narrow) = (search(1500.0), search(300.0));
    let cap = |f: &CapSearch| f.best.as_ref().map(|b| b.0);
    let ratio = |f: &CapSearch| {
        f.best
            .as_ref()
            .and_then(|b| b.1.brake_impulse_ratio(5.0, 6.5))
    };
    // The full demand falls here; the same answer either way, and the grid from
    // 300 to 1500 N m costs at most the one run of its top.
    assert!(
        cap(&narrow).is_some_and(|c| c < 300.0),
        "{:?}",
        cap(&narrow)
    );
    assert_eq!(cap(&wide), cap(&narrow));
    assert_eq!(ratio(&wide), ratio(&narrow));
    assert!(
        wide.runs <= narrow.runs + 1,
        "{} against {}",
        wide.runs,
        narrow.runs
    );
    // Without the shortcut the wide grid's bisection would spend about
    // log2(1500 / 300) ~ 2 more runs above the peak: the top, the bottom, the
    // bisection of 290 N m and the guard's caps above the answer.
    assert!(
        wide.runs <= 2 + 9 + motodyn::mpc::GUARD_REACH as usize,
        "{} runs",
        wide.runs
    );
}

#[test]
fn a_controller_is_held_to_the_riders_speed_drop_where_the_rider_holds() {
    // A gentle turn the rider holds with the full brake: a cap at the brake's
    // peak lets the demand through (the same speed drop, to the command held
    // over each period); a cap of 70 N m takes some of it away.
    let text = r#"
name = "gentle"
scenario = "lowside"
plants = ["s"]
[[controllers]]
kind = "rider"
[[controllers]]
kind = "fixed_cap"
caps = [70.0, 300.0]
[[axes]]
path = "turn.speed"
values = [20.0]
[[axes]]
path = "turn.roll"
values = [-0.2617993877991494]
[[axes]]
path = "brake.peak"
values = [300.0]
[[axes]]
path = "run.t_end"
values = [7.0]
[design]
kind = "grid"
"#;
    let c = Campaign::from_toml_str(text, "gentle.toml", Some(Path::new("."))).unwrap();
    let rows = run_case(&c, 0).unwrap();
    assert!(rows.iter().all(|r| r.held()), "{rows:?}");
    let s = summary::summarize(&c, &rows);
    let by = |l: &str| s.controllers.iter().find(|c| c.controller == l).unwrap();
    assert!(by("rider").against_rider.is_none());
    let (low, full) = (
        by("fixed_cap_70").against_rider.unwrap(),
        by("fixed_cap_300").against_rider.unwrap(),
    );
    assert_eq!((low.rider_holds, low.not_held, low.at_least_098), (1, 0, 0));
    assert!(low.median_ratio.unwrap() < 0.9, "{low:?}");
    assert_eq!((full.rider_holds, full.at_least_098), (1, 1));
    assert!((full.median_ratio.unwrap() - 1.0).abs() < 0.02, "{full:?}");
    assert!(summary::summary_table(&s).contains("where the rider alone holds (1 cases)"));
}

#[test]
fn a_run_that_keeps_its_roll_but_slides_is_a_slide_and_no_cap_that_slides_is_best() {
    // Two cases of the training design (campaigns/lowside-wide-train.toml) where
    // the rider alone keeps the roll within its band, so that a verdict on the
    // roll alone says "held": in case 25 the rear slides out (a lateral speed
    // of 10 m/s at 35 m/s), in case 21 the front tyre passes its peak slip
    // angle. The best cap is the largest that neither falls nor slides.
    let case = |speed: f64, roll: f64, mu: f64, peak: f64, ramp: f64| {
        format!(
            r#"
name = "slides"
scenario = "lowside"
plants = ["s"]
[[controllers]]
kind = "rider"
[[controllers]]
kind = "best_cap"
caps = {{ from = 10.0, to = 1500.0, resolution = 1.0 }}
[[axes]]
path = "turn.speed"
values = [{speed}]
[[axes]]
path = "turn.roll"
values = [{roll}]
[[axes]]
path = "road.friction"
values = [{mu}]
[[axes]]
path = "brake.peak"
values = [{peak}]
[[axes]]
path = "brake.ramp"
values = [{ramp}]
[design]
kind = "grid"
"#
        )
    };
    for (text, kind) in [
        (case(34.77, -0.15964, 0.988, 697.93, 0.97), "sideslip"),
        (
            case(45.79, -0.45383, 0.644, 194.77, 1.24),
            "front_past_peak",
        ),
    ] {
        let c = Campaign::from_toml_str(&text, "slides.toml", Some(Path::new("."))).unwrap();
        let rows = run_case(&c, 0).unwrap();
        let (rider, best) = (&rows[0], &rows[1]);
        assert_eq!(rider.outcome, Outcome::Slide, "{rider:?}");
        assert_eq!(rider.slide.as_deref(), Some(kind));
        assert!(rider.slide_time_s.unwrap() > 5.0, "{rider:?}");
        assert!(rider.max_roll_deviation_deg.unwrap() < 20.0);
        assert!(!rider.held() && rider.slid());
        assert_eq!(best.outcome, Outcome::Held, "{best:?}");
        assert!(best.peak_sideslip_deg.unwrap() <= 5.0, "{best:?}");
        assert!(best.peak_abs_alpha_eq_front_deg.unwrap() < 17.7, "{best:?}");
        assert!(best.cap_nm.unwrap() < 1500.0);
        let s = summary::summarize(&c, &rows);
        let r = s
            .controllers
            .iter()
            .find(|c| c.controller == "rider")
            .unwrap();
        assert_eq!((r.slides, r.outcomes.get("slide").copied()), (1, Some(1)));
    }
}
