//! `motodyn optimal` as a user runs it: the limit of a short lowside (the
//! reference braking cut at 5.3 s) beside the best cap and the MPC.

use crate::cli::motodyn;
use std::path::PathBuf;

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("motodyn-optimal-{tag}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A directory for a campaign test with the reference lowside cut at `t_end`
/// as `short.toml`; `None` where IPOPT is missing (and may be).
fn short_campaign_dir(tag: &str, t_end: &str) -> Option<PathBuf> {
    if motodyn_optimal::solver_version().is_none() {
        assert!(std::env::var_os("MOTODYN_REQUIRE_IPOPT").is_none());
        return None;
    }
    let dir = tmp(tag);
    let text = std::fs::read_to_string("scenarios/lowside.toml")
        .unwrap()
        .replace("t_end = 10.0 ", &format!("t_end = {t_end} "));
    std::fs::write(dir.join("short.toml"), text).unwrap();
    Some(dir)
}

#[test]
fn optimal_writes_the_limit_beside_the_cap_and_the_mpc() {
    let dir = tmp("short");
    let text = std::fs::read_to_string("scenarios/lowside.toml")
        .unwrap()
        .replace("t_end = 10.0 ", "t_end = 5.3 ");
    assert!(text.contains("t_end = 5.3"));
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("out");
    let (s, o) = (scenario.to_str().unwrap(), out.to_str().unwrap());
    let (ok, stdout, err) = motodyn(&["optimal", "--scenario", s, "--plant", "s3", "--out", o]);
    if motodyn_optimal::solver_version().is_none() {
        assert!(std::env::var_os("MOTODYN_REQUIRE_IPOPT").is_none());
        assert!(!ok && err.contains("coinor-libipopt-dev"), "{err}");
        return;
    }
    assert!(ok, "{stdout}\n{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let l = &v["limit"];
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let drop = num(&l["speed_drop_mps"]);
    assert!(drop > 0.0, "{l}");
    assert!(num(&l["relaxed_speed_drop_mps"]) >= drop - 1e-6, "{l}");
    // Replayed in the closed loop: held, the same speed drop to 1e-3 m/s.
    assert_eq!(l["replay_held"], true, "{l}");
    assert!(
        (num(&l["replay_speed_drop_mps"]) - drop).abs() < 1e-3,
        "{l}"
    );
    assert!(
        num(&l["max_violation"]) < 1e-6 && num(&l["kkt_residual"]).is_finite(),
        "{l}"
    );
    assert!(
        num(&l["brake_ratio"]) > 0.0 && num(&l["brake_ratio"]) <= 1.0 + 1e-9,
        "{l}"
    );
    // Both starts reported; each reached at least its own run's speed drop.
    let starts = l["starts"].as_array().unwrap();
    let names: Vec<&str> = starts
        .iter()
        .map(|s| s["start"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["best_cap", "mpc"]);
    for s in starts {
        assert!(
            num(&s["speed_drop_mps"]) >= num(&s["start_speed_drop_mps"]) - 1e-3,
            "{s}"
        );
    }
    // Every controller's speed drop is at most the limit's.
    for r in v["runs"].as_array().unwrap() {
        assert!(num(&r["speed_drop_mps"]) <= drop + 1e-3, "{r}");
    }
    assert_eq!(v["runs"][0]["controller"], "limit");
    for f in [
        "report.html",
        "summary.txt",
        "s3_limit.csv",
        "s3_brake.png",
        "s3_roll.svg",
        "s3_slips.png",
        "s3_steering.png",
    ] {
        assert!(
            out.join(f).exists(),
            "{f} missing: {:?}",
            std::fs::read_dir(&out)
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .collect::<Vec<_>>()
        );
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("The limit (optimal control)"));
    // Bad requests: named.
    let (ok, _, err) = motodyn(&["optimal", "--scenario", s, "--plant", "s2", "--out", o]);
    assert!(!ok && err.contains("--plant must be s3 or s"), "{err}");
    // No steady turn: an error that says so, naming the turn.
    let steep = std::fs::read_to_string(&scenario)
        .unwrap()
        .replace("roll = -0.6981317007977318", "roll = -1.3");
    let steep_file = dir.join("steep.toml");
    std::fs::write(&steep_file, steep).unwrap();
    let out2 = dir.join("out2");
    let (ok, _, err) = motodyn(&[
        "optimal",
        "--scenario",
        steep_file.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("turn"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A campaign with the limit: every other row gets its fraction of the limit,
/// the summary its median, p10 and least, the maps a map of it; a case with no
/// turn is `no_turn` for the limit as for every controller; bad entries are
/// named.
#[test]
fn a_campaign_with_the_limit_gives_every_controller_its_fraction() {
    use motodyn::campaign::Campaign;
    use motodyn::campaign::runner::{Options, Outcome, run};
    let Some(dir) = short_campaign_dir("campaign", "5.3") else {
        return;
    };
    let file = r#"
name = "with-limit"
scenario = "short.toml"
plants = ["s3"]

[[controllers]]
kind = "fixed_cap"
caps = [70.0]

[[controllers]]
kind = "best_cap"
caps = { from = 10.0, to = 500.0, resolution = 1.0 }

[[controllers]]
kind = "limit"
starts = ["best_cap", "mpc"]

[[axes]]
path = "turn.roll"
values = [-0.6981317007977318, -1.3]

[[axes]]
path = "road.friction"
values = [0.9]

[design]
kind = "grid"

[[maps]]
x = "turn.roll"
y = "road.friction"
"#;
    let c = Campaign::from_toml_str(file, "with-limit.toml", Some(&dir)).unwrap();
    let out = dir.join("out");
    let rows = run(
        &c,
        &out,
        Options {
            threads: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(rows.len(), 6);
    for r in &rows {
        let steep = r.values["turn.roll"] < -1.0;
        if steep {
            assert_eq!(r.outcome, Outcome::NoTurn, "{r:?}");
            assert_eq!(r.fraction_of_limit, None);
            continue;
        }
        let limit = rows
            .iter()
            .find(|q| q.case == r.case && q.controller == "limit")
            .unwrap();
        assert!(limit.held(), "{limit:?}");
        let solve = limit
            .limit
            .as_ref()
            .expect("the limit's solve is in its row");
        assert!(
            solve.max_violation < 1e-6 && solve.iterations > 0,
            "{solve:?}"
        );
        // Both starts solved, each at least its own run's speed drop; the best kept.
        let starts: Vec<&str> = solve.starts.iter().map(|s| s.start.as_str()).collect();
        assert_eq!(starts, ["best_cap", "mpc"]);
        for s in &solve.starts {
            let reached = s.speed_drop_mps.unwrap();
            assert!(reached >= s.start_speed_drop_mps.unwrap() - 1e-3, "{s:?}");
            assert!(reached <= solve.speed_drop_mps + 1e-12, "{s:?}");
        }
        let l = limit.speed_drop_mps.unwrap();
        assert!((solve.speed_drop_mps - l).abs() < 1e-3, "{solve:?}");
        if r.controller == "limit" {
            assert_eq!(r.fraction_of_limit, None);
            continue;
        }
        let f = r.fraction_of_limit.unwrap();
        if r.held() {
            let d = r.speed_drop_mps.unwrap();
            assert!((f - d / l).abs() < 1e-12 && d <= l + 1e-3, "{r:?} {l}");
        } else {
            assert_eq!(f, 0.0);
        }
    }
    let s = motodyn::campaign::report::write_all(&c, &rows, &out).unwrap();
    for k in &s.controllers {
        match k.controller.as_str() {
            "limit" => {
                let l = k.limit_solves.unwrap();
                assert_eq!(l.solved, 1);
                assert!(l.median_solve_s > 0.0 && l.max_solve_s >= l.median_solve_s);
                assert_eq!(k.fraction_of_limit, None);
            }
            _ => {
                let f = k.fraction_of_limit.unwrap();
                assert!(f.min <= f.p10 && f.p10 <= f.median && f.median <= 1.0 + 1e-3);
                assert!(k.above_limit.is_empty(), "{k:?}");
            }
        }
    }
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains(",fraction_of_limit,"));
    assert!(
        out.join("maps/s3_best_cap_turn_roll_road_friction_fraction_of_limit.svg")
            .exists()
    );
    assert!(
        !out.join("maps/s3_limit_turn_roll_road_friction_fraction_of_limit.svg")
            .exists()
    );
    let jsonl = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    assert_eq!(jsonl.matches("\"limit\":{").count(), 1);
    // Another campaign on the same cases and truth, measured against this
    // limit without solving it (`--limit-from`): its fixed cap gets the very
    // fraction this campaign gave it.
    use motodyn::campaign::runner::{external_limit, join_limit};
    let others = file
        .replace("name = \"with-limit\"", "name = \"joined\"")
        .replace(
            "[[controllers]]\nkind = \"best_cap\"\ncaps = { from = 10.0, to = 500.0, resolution = 1.0 }\n\n[[controllers]]\nkind = \"limit\"\nstarts = [\"best_cap\", \"mpc\"]\n",
            "[[controllers]]\nkind = \"rider\"\n",
        );
    assert!(!others.contains("limit\""), "{others}");
    let mut c2 = Campaign::from_toml_str(&others, "joined.toml", Some(&dir)).unwrap();
    let ext = external_limit(&c2, &out).unwrap();
    let mut rows2 = run(&c2, &dir.join("out2"), Options::default()).unwrap();
    // The limit campaign has no rider: nothing to check the truth by.
    let e = join_limit(&mut c2.clone(), &mut rows2.clone(), ext.clone())
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot be checked"), "{e}");
    let with_rider = file.replace(
        "[[controllers]]\nkind = \"fixed_cap\"",
        "[[controllers]]\nkind = \"rider\"\n\n[[controllers]]\nkind = \"fixed_cap\"",
    );
    let c3 = Campaign::from_toml_str(&with_rider, "with-limit.toml", Some(&dir)).unwrap();
    let out3 = dir.join("out3");
    let rows3 = run(&c3, &out3, Options::default()).unwrap();
    let ext = external_limit(&c2, &out3).unwrap();
    join_limit(&mut c2, &mut rows2, ext).unwrap();
    let fraction = |rows: &[motodyn::campaign::runner::Row], label: &str| -> Vec<Option<f64>> {
        rows.iter()
            .filter(|r| r.controller == label)
            .map(|r| r.fraction_of_limit)
            .collect()
    };
    assert_eq!(
        fraction(&rows2, "fixed_cap_70"),
        fraction(&rows3, "fixed_cap_70")
    );
    assert!(fraction(&rows2, "fixed_cap_70").iter().any(|f| f.is_some()));
    assert_eq!(rows2.iter().filter(|r| r.controller == "limit").count(), 2);
    let s2 = motodyn::campaign::report::write_all(&c2, &rows2, &dir.join("out2")).unwrap();
    assert!(
        s2.controllers
            .iter()
            .any(|k| k.controller == "fixed_cap_70" && k.fraction_of_limit.is_some())
    );
    // What the joined limit knew is what its rows show: both starts.
    let knew = s2.knew.iter().find(|k| k.controller == "limit").unwrap();
    assert!(
        knew.information
            .contains("from the best cap's run and the MPC's run"),
        "{knew:?}"
    );
    // Not the same cases, its own limit, or another truth: each named.
    let moved = others.replace("values = [0.9]", "values = [0.95]");
    let c4 = Campaign::from_toml_str(&moved, "moved.toml", Some(&dir)).unwrap();
    let e = external_limit(&c4, &out3).unwrap_err().to_string();
    assert!(e.contains("case 0") && e.contains("axis values"), "{e}");
    let e = external_limit(&c3, &out3).unwrap_err().to_string();
    assert!(e.contains("a limit of its own"), "{e}");
    let text = std::fs::read_to_string(dir.join("short.toml"))
        .unwrap()
        .replace(
            "torques = [0.0, -500.0, 0.0]",
            "torques = [0.0, -450.0, 0.0]",
        );
    std::fs::write(dir.join("softer.toml"), text).unwrap();
    let softer = others.replace("scenario = \"short.toml\"", "scenario = \"softer.toml\"");
    let mut c5 = Campaign::from_toml_str(&softer, "softer.toml", Some(&dir)).unwrap();
    let ext = external_limit(&c5, &out3).unwrap();
    let mut rows5 = run(&c5, &dir.join("out5"), Options::default()).unwrap();
    let e = join_limit(&mut c5, &mut rows5, ext)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not the same truth"), "{e}");
    // On the command line: a directory with no run, named.
    std::fs::write(dir.join("joined.toml"), &others).unwrap();
    let nowhere = dir.join("nowhere");
    let (ok, _, err) = motodyn(&[
        "campaign",
        dir.join("joined.toml").to_str().unwrap(),
        "--out",
        dir.join("out6").to_str().unwrap(),
        "--limit-from",
        nowhere.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("nowhere/results.jsonl"), "{err}");
    assert!(!dir.join("out6").join("results.jsonl").exists());
    // Bad entries, named.
    for (bad, field) in [
        ("kind = \"limit\"", "plants = [\"s2\"]"),
        ("kind = \"limit\"\nsubsteps = 0", "substeps"),
        ("kind = \"limit\"\nmax_iter = 0", "max_iter"),
        ("kind = \"limit\"\nsubstep = 4", "substep"),
        ("kind = \"limit\"\nstarts = []", "starts"),
        ("kind = \"limit\"\nstarts = [\"mpc\", \"mpc\"]", "starts"),
        ("kind = \"limit\"\nstarts = [\"rider\"]", "rider"),
    ] {
        let text = if field.starts_with("plants") {
            file.replace("plants = [\"s3\"]", field)
        } else {
            file.replace("kind = \"limit\"\nstarts = [\"best_cap\", \"mpc\"]", bad)
        };
        let e = Campaign::from_toml_str(&text, "bad.toml", Some(&dir))
            .unwrap_err()
            .to_string();
        let want = if field.starts_with("plants") {
            "controllers[2].kind"
        } else {
            field
        };
        assert!(e.contains(want), "{bad}: {e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A case whose limit does not solve from the campaign's starts is tried once
/// more from the MPC's run; where that fails too, its row is an `error` that
/// names the campaign's case, both starts and the solver's status.
#[test]
fn a_limit_that_does_not_solve_tries_the_mpc_and_names_the_case() {
    use motodyn::campaign::Campaign;
    use motodyn::campaign::runner::{Options, Outcome, run};
    let Some(dir) = short_campaign_dir("fallback", "5.2") else {
        return;
    };
    let file = r#"
name = "unsolved"
scenario = "short.toml"
plants = ["s3"]

[[controllers]]
kind = "limit"
starts = ["best_cap"]
max_iter = 2

[[axes]]
path = "road.friction"
values = [0.9]

[design]
kind = "grid"
"#;
    let c = Campaign::from_toml_str(file, "unsolved.toml", Some(&dir)).unwrap();
    let rows = run(
        &c,
        &dir.join("out"),
        Options {
            threads: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    assert_eq!(r.outcome, Outcome::Error, "{r:?}");
    assert_eq!(
        r.cause.as_deref(),
        Some("limit_maximum_iterations_exceeded"),
        "{r:?}"
    );
    let e = r.error.as_deref().unwrap();
    for part in [
        "case 0 of `unsolved`",
        "no start solved",
        "from best_cap: ",
        "; from mpc: ",
        "after 2 iterations",
    ] {
        assert!(e.contains(part), "{part}: {e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
