//! The controller study's `report.html`: one self-contained page beside
//! `summary.json` (no resource from outside the file, every figure inline),
//! well formed, and its table's numbers those of `summary.json`.

use motodyn::mpc::{Entry, summarize, write_outputs};
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_mpc::builtin::ControllerKind;
use motodyn_mpc::closed_loop::run;
use motodyn_mpc::settings::MpcSettings;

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
    assert!(html.contains("the scenario as run (TOML, SHA-256 "));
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
