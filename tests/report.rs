//! The controller study's `report.html`: one self-contained page beside
//! `summary.json` (no resource from outside the file, every figure inline),
//! well formed, and its table's numbers those of `summary.json`.

use motodyn::mpc::{Entry, summarize, write_outputs};
use motodyn_control::closed_loop::run;
use motodyn_control::settings::MpcSettings;
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_mpc::builtin::ControllerKind;

/// Elements that have no end tag in HTML.
const VOID: [&str; 6] = ["meta", "br", "hr", "img", "input", "link"];

/// The page's elements nest: every start tag has its end tag, in order
/// (inline SVG included). Returns the number of elements.
fn well_formed(html: &str) -> Result<usize, String> {
    let mut stack: Vec<String> = Vec::new();
    let mut count = 0;
    let mut rest = html;
    while let Some(i) = rest.find('<') {
        let after = &rest[i + 1..];
        let end = after.find('>').ok_or("a tag is not closed")?;
        let tag = &after[..end];
        rest = &after[end + 1..];
        if tag.starts_with('!') || tag.starts_with('?') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            let name = name.trim();
            match stack.pop() {
                Some(open) if open == name => {}
                other => return Err(format!("</{name}> closes {other:?}")),
            }
            continue;
        }
        let name: String = tag
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == ':')
            .collect();
        if name.is_empty() {
            return Err(format!(
                "a stray '<' before {:?}",
                &tag[..tag.len().min(20)]
            ));
        }
        count += 1;
        if !(tag.ends_with('/') || VOID.contains(&name.as_str())) {
            stack.push(name);
        }
    }
    if stack.is_empty() {
        Ok(count)
    } else {
        Err(format!("not closed: {stack:?}"))
    }
}

/// The checks every report passes: a page beside its outputs, written
/// through a renamed file, well formed, fetching nothing from outside itself,
/// with every SVG written inline and captioned. Returns the page.
fn self_contained_page(dir: &std::path::Path, files: &[std::path::PathBuf]) -> String {
    let page = dir.join("report.html");
    assert!(files.contains(&page));
    assert!(
        !dir.join("report.html.tmp").exists(),
        "written through a renamed file"
    );
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    let n = well_formed(&html).unwrap();
    println!("report.html: {} bytes, {n} elements", html.len());
    // Nothing fetched from outside the file.
    for bad in ["src=", "href=", "url(", "@import", "<script", "<link"] {
        assert!(!html.contains(bad), "{bad}");
    }
    // Every figure written, inline.
    let svgs = files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .count();
    assert!(svgs >= 6, "{svgs}");
    assert_eq!(html.matches("<svg").count(), svgs);
    assert_eq!(html.matches("<figcaption>").count(), svgs);
    html
}

#[test]
fn the_well_formed_check_catches_what_it_should() {
    assert!(well_formed("<p><b>x</b></p><meta charset=\"utf-8\"><rect/>").is_ok());
    assert!(well_formed("<p><b>x</p></b>").is_err());
    assert!(well_formed("<p>x").is_err());
    assert!(well_formed("<p>a < b</p>").is_err());
}

#[test]
fn the_studys_page_is_self_contained_well_formed_and_says_what_summary_json_says() {
    let mut s = Scenario::reference();
    s.run.t_end = 7.0;
    let mut entries = Vec::new();
    for (kind, model) in [
        (ControllerKind::Rider, None),
        (ControllerKind::FixedCap(70.0), None),
        (ControllerKind::Mpc(MpcSettings::default()), Some("S3")),
    ] {
        let cap = match kind {
            ControllerKind::FixedCap(c) => Some(c),
            _ => None,
        };
        let r = run(&s, ModelKind::S3, &mut kind.build()).unwrap();
        entries.push(Entry {
            summary: summarize(&r, model, cap),
            run: r,
        });
    }
    let dir = std::env::temp_dir().join(format!("motodyn-report-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let files = write_outputs(&s, Some(&MpcSettings::default()), &entries, &dir).unwrap();
    let html = self_contained_page(&dir, &files);
    // What was run, and the inputs in full.
    assert!(html.contains("<td>command</td>") && html.contains(env!("CARGO_PKG_VERSION")));
    assert!(html.contains("the scenario as run (SHA-256 "));
    assert!(
        html.contains("the controller settings (SHA-256 ")
            && html.contains("the plant&#39;s parameters")
    );
    assert!(html.contains("lock_guard_rate"));
    // The table's numbers are summary.json's.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for r in runs {
        let cell = |v: &serde_json::Value, digits: usize| match v.as_f64() {
            Some(x) => format!("<td class=\"num\">{x:.digits$}</td>"),
            None => "<td>-</td>".to_string(),
        };
        for (field, digits) in [
            ("brake_impulse_ratio", 3),
            ("fall_time_s", 3),
            ("peak_abs_phi_deg", 1),
            ("x1_end_mps", 2),
        ] {
            let want = cell(&r[field], digits);
            assert!(html.contains(&want), "{field}: {want} not in the page");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_lowsides_page_shows_the_papers_figures_in_order_and_summary_jsons_numbers() {
    let mut s = Scenario::reference();
    s.models = vec![ModelKind::S3, ModelKind::S2];
    let r = motodyn::lowside::run(&s, |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("motodyn-report-lowside-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let files = motodyn::lowside::write_outputs(&r, &dir).unwrap();
    let html = self_contained_page(&dir, &files);
    // The paper's figures 10-16 first, in order.
    let mut at = 0;
    for k in 10..=16 {
        let i = html[at..]
            .find(&format!("The paper's Fig. {k}"))
            .or_else(|| html[at..].find(&format!("Fig. {k},")))
            .unwrap_or_else(|| panic!("Fig. {k} missing or out of order"));
        at += i + 1;
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for run in json["runs"].as_array().unwrap() {
        let fall = run["fall_time_s"].as_f64().unwrap();
        assert!(
            html.contains(&format!("<td class=\"num\">{fall:.3}</td>")),
            "{fall}"
        );
        let yr = run["peak_abs_yr_n"].as_f64().unwrap();
        assert!(
            html.contains(&format!("<td class=\"num\">{yr:.0}</td>")),
            "{yr}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn motodyn(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_motodyn"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn files_in(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files_in(&p));
        } else {
            out.push(p);
        }
    }
    out
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The benchmark's critical speeds (Meijaard et al. 2007: weave 4.2924 m/s,
/// capsize 6.0243 m/s) and S, S3 on the same axes.
#[test]
fn the_stability_page_has_the_critical_speeds_modes_per_speed_phasors_and_the_models_compared() {
    let dir = std::env::temp_dir().join(format!("motodyn-report-modes-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let d = dir.to_str().unwrap();
    let (ok, _, err) = motodyn(&[
        "modes",
        "--model",
        "benchmark,s,s3",
        "--speeds",
        "2:12:0.5",
        "--out",
        d,
    ]);
    assert!(ok, "{err}");
    let files = files_in(&dir);
    let html = self_contained_page(&dir, &files);
    let summary = json(&dir.join("summary.json"));
    let models = summary["models"].as_array().unwrap();
    assert_eq!(models.len(), 3);
    assert_eq!(summary["run"]["kind"], "modes");
    // Each model's own files in its directory, the comparison beside them.
    for m in ["benchmark", "s", "s3"] {
        for f in ["modes.json", "root_locus.svg", "phasor_weave.svg"] {
            assert!(dir.join(m).join(f).exists(), "{m}/{f}");
        }
    }
    // The benchmark (rigid, knife-edge wheels) has no wobble; S and S3 do.
    assert!(!dir.join("benchmark/phasor_wobble.svg").exists());
    assert!(dir.join("s/phasor_wobble.svg").exists() && dir.join("s3/phasor_wobble.svg").exists());
    assert!(dir.join("compare_modes_vs_speed.svg").exists());
    // The critical speeds: the table's are summary.json's, and the published ones.
    let mut weave = None;
    for m in models {
        for c in m["critical_speeds"].as_array().unwrap() {
            let v = c["speed"].as_f64().unwrap();
            let want = format!("<td class=\"num\">{v:.3}</td>");
            assert!(html.contains(&want), "{want}");
            if m["model"] == "benchmark" && c["mode"] == "weave" {
                weave = Some(v);
            }
        }
    }
    assert!((weave.unwrap() - 4.2924).abs() < 1e-3, "{weave:?}");
    // The modes per speed: every speed of the sweep, every model.
    let rows = models[0]["modes"].as_array().unwrap();
    let r = &rows[rows.len() / 2];
    for (k, d) in [("freq_hz", 3), ("damping_ratio", 4), ("re", 4)] {
        let v = r[k].as_f64().unwrap();
        let want = format!("<td class=\"num\">{v:.d$}</td>");
        assert!(html.contains(&want), "{k}: {want}");
    }
    assert_eq!(html.matches("21 speeds, frequency").count(), 3);
    for s in [
        "Critical speeds",
        "The models compared",
        "phasors",
        "The models on shared axes",
    ] {
        assert!(html.contains(s), "{s}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_stability_page_compares_the_papers_model_with_sharps() {
    let dir = std::env::temp_dir().join(format!("motodyn-report-sharp-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let d = dir.to_str().unwrap();
    let (ok, out, err) = motodyn(&[
        "modes",
        "--model",
        "s1,sharp1971",
        "--speeds",
        "5:60:1",
        "--out",
        d,
    ]);
    assert!(ok, "{err}");
    let files = files_in(&dir);
    let html = self_contained_page(&dir, &files);
    let summary = json(&dir.join("summary.json"));
    let models = summary["models"].as_array().unwrap();
    assert_eq!(models[1]["model"], "sharp1971");
    assert!(
        models[1]["params"]
            .as_str()
            .unwrap()
            .contains("params/sharp1971.toml")
    );
    // Sharp's wobble loses its damping above 58.46 m/s, the paper's above 57.30
    // (docs/MODEL.md section 8), both on the page and in the terminal.
    let wobble = |m: &serde_json::Value| {
        m["critical_speeds"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["mode"] == "wobble")
            .map(|c| c["speed"].as_f64().unwrap())
            .unwrap()
    };
    assert!((wobble(&models[0]) - 57.296).abs() < 1e-3);
    assert!((wobble(&models[1]) - 58.459).abs() < 1e-3);
    for s in [
        "The models on shared axes",
        "Sharp's parameters (model sharp1971)",
        "sharp1971: its own",
    ] {
        assert!(html.contains(&motodyn_analysis::html::escape(s)), "{s}");
    }
    assert!(out.contains("sharp1971: 56 points"), "{out}");
    assert!(dir.join("compare_modes_vs_speed.svg").exists());
    std::fs::remove_dir_all(&dir).ok();
}

const SMALL_CAMPAIGN: &str = r#"
name = "report-small"
scenario = "lowside"
plants = ["s3"]

[[controllers]]
kind = "rider"

[[controllers]]
kind = "fixed_cap"
caps = [150.0]

[[controllers]]
kind = "best_cap"
caps = [40.0, 70.0, 100.0, 150.0]

[[axes]]
path = "turn.speed"
values = [35.0, 40.0]

[[axes]]
path = "turn.roll"
values = [-0.6, -0.7]

[design]
kind = "grid"

[[maps]]
x = "turn.roll"
y = "turn.speed"
"#;

/// A small campaign's page: the per-controller table's numbers are
/// summary.json's; the maps of all controllers side by side, each row on one
/// scale; the worst cases with the command that reruns each.
#[test]
fn the_campaigns_page_has_its_table_maps_side_by_side_and_worst_cases_with_their_commands() {
    let dir = std::env::temp_dir().join(format!("motodyn-report-campaign-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("small.toml");
    std::fs::write(&file, SMALL_CAMPAIGN).unwrap();
    let out = dir.join("out");
    let (ok, stdout, err) = motodyn(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("report.html"), "{stdout}");
    let files = files_in(&out);
    let html = self_contained_page(&out, &files);
    let summary = json(&out.join("summary.json"));
    for c in summary["controllers"].as_array().unwrap() {
        let row = format!(
            "<tr><td>{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>",
            c["plant"].as_str().unwrap(),
            c["controller"].as_str().unwrap(),
            c["cases"],
            c["falls"]
        );
        assert!(html.contains(&row), "{row}");
    }
    // What each controller knew.
    assert!(
        html.contains("What each controller knew")
            && html.contains("hindsight: the largest of 4 caps")
    );
    assert_eq!(summary["knew"].as_array().unwrap().len(), 3);
    // Three controllers' maps per row, two rows (outcome, brake ratio).
    assert_eq!(html.matches("<div class=\"row\">").count(), 2);
    assert!(html.contains("the fraction of cases that fall or nearly fall (0 to 1)"));
    // The fixed 150 N m cap falls where a smaller cap holds: a worst case, with its command.
    let fixed = summary["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["controller"] != "rider" && c["controller"] != "best_cap")
        .unwrap();
    let falls = fixed["against_best_cap"]["falls_where_a_cap_holds"]
        .as_u64()
        .unwrap();
    assert!(falls > 0, "{fixed}");
    assert!(html.contains(&format!(
        "Falls, near falls and failures where a constant cap holds: {falls} "
    )));
    assert!(html.contains(&format!("motodyn campaign {} --case ", file.display())));
    std::fs::remove_dir_all(&dir).ok();
}

/// `motodyn report DIR` rebuilds the page the study wrote, byte for byte; bad
/// results directories get an error naming the file, and never a half-written
/// page; a missing figure is named on the page.
#[test]
fn motodyn_report_rebuilds_the_page_and_says_what_is_wrong_with_a_bad_directory() {
    let root = std::env::temp_dir().join(format!("motodyn-report-cli-{}", std::process::id()));
    std::fs::remove_dir_all(&root).ok();
    let dir = root.join("lowside");
    let d = dir.to_str().unwrap();
    let (ok, _, err) = motodyn(&["lowside", "--models", "s3", "--out", d]);
    assert!(ok, "{err}");
    let page = dir.join("report.html");
    let first = std::fs::read_to_string(&page).unwrap();
    std::fs::remove_file(&page).unwrap();
    let (ok, out, err) = motodyn(&["report", d]);
    assert!(ok, "{err}");
    assert!(out.contains("report.html"), "{out}");
    assert_eq!(std::fs::read_to_string(&page).unwrap(), first);

    // Not a results directory.
    let empty = root.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (ok, _, err) = motodyn(&["report", empty.to_str().unwrap()]);
    assert!(
        !ok && err.contains("summary.json") && err.contains("not the output directory"),
        "{err}"
    );
    let (ok, _, err) = motodyn(&["report", root.join("nowhere").to_str().unwrap()]);
    assert!(!ok && err.contains("not a directory"), "{err}");
    assert!(!empty.join("report.html").exists());

    // A truncated summary.json, one without its record, and not JSON.
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let cases: [(&str, String, &str); 3] = [
        (
            "truncated",
            summary[..summary.len() / 2].to_string(),
            "truncated",
        ),
        (
            "no record",
            "{\"runs\": []}".to_string(),
            "no \"run\" record",
        ),
        ("not json", "runs = 1".to_string(), "not valid JSON"),
    ];
    for (what, text, says) in cases {
        let bad = root.join(what.replace(' ', "_"));
        std::fs::create_dir_all(&bad).unwrap();
        std::fs::write(bad.join("summary.json"), text).unwrap();
        std::fs::write(bad.join("report.html"), "old").unwrap();
        let (ok, _, err) = motodyn(&["report", bad.to_str().unwrap()]);
        assert!(!ok, "{what}");
        assert!(
            err.contains("summary.json") && err.contains(says),
            "{what}: {err}"
        );
        assert_eq!(
            std::fs::read_to_string(bad.join("report.html")).unwrap(),
            "old",
            "{what}"
        );
        assert!(!bad.join("report.html.tmp").exists());
    }

    // Another version's file: read when it reads, with a note; an error naming
    // both versions when it does not.
    let other = summary.replacen(
        &format!("\"motodyn\": \"{}\"", env!("CARGO_PKG_VERSION")),
        "\"motodyn\": \"0.0.1\"",
        1,
    );
    assert_ne!(other, summary);
    std::fs::write(dir.join("summary.json"), &other).unwrap();
    let (ok, _, err) = motodyn(&["report", d]);
    assert!(ok, "{err}");
    assert!(
        std::fs::read_to_string(&page)
            .unwrap()
            .contains("written by motodyn 0.0.1")
    );
    std::fs::write(
        dir.join("summary.json"),
        other.replacen("\"runs\"", "\"models\"", 1),
    )
    .unwrap();
    let (ok, _, err) = motodyn(&["report", d]);
    assert!(
        !ok && err.contains("motodyn 0.0.1") && err.contains("rerun the study"),
        "{err}"
    );

    // A figure missing: the page says which, the command warns.
    std::fs::write(dir.join("summary.json"), &summary).unwrap();
    std::fs::remove_file(dir.join("fig12_roll_yaw.svg")).unwrap();
    let (ok, _, err) = motodyn(&["report", d]);
    assert!(ok, "{err}");
    assert!(
        err.contains("figure missing") && err.contains("fig12_roll_yaw.svg"),
        "{err}"
    );
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("Figure missing: fig12_roll_yaw.svg"));
    assert!(well_formed(&html).is_ok());
    std::fs::remove_dir_all(&root).ok();
}
