//! A campaign's outputs: `results.csv` (one row per case x plant x controller),
//! `summary.json` and `summary.txt` (the figures of [`super::summary`]), the
//! maps ([`super::maps`]) and the page of `report.html`.

use super::Campaign;
use super::maps::{maps_with_refs, shown};
use super::runner::Row;
use super::summary::{
    CONTROLLER_HEADER, Summary, causes_and_statuses, controller_rows, summarize, summary_table,
};
use crate::error::{Error, Result};
use crate::record::{Input, Kind, RunRecord};
use motodyn_analysis::html::Page;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

fn num(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x}"))
}

/// Write `results.csv`.
///
/// # Errors
/// The file cannot be written.
pub fn write_csv(c: &Campaign, rows: &[Row], path: &Path) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(|e| Error::OutDir {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let axes = c.axis_paths();
    let mut header: Vec<String> = vec!["case".into()];
    header.extend(axes.iter().map(|a| a.to_string()));
    header.extend(
        [
            "plant",
            "controller",
            "outcome",
            "status",
            "cap_nm",
            "fall_time_s",
            "near_fall",
            "max_roll_deviation_deg",
            "slide",
            "slide_time_s",
            "peak_sideslip_deg",
            "fell_before_braking",
            "brake_impulse_ratio",
            "peak_abs_phi_deg",
            "peak_abs_alpha_eq_front_deg",
            "peak_abs_sigma_x_rear",
            "x1_end_mps",
            "speed_drop_mps",
            "fraction_of_limit",
            "step_median_ms",
            "step_p99_ms",
            "step_max_ms",
            "clamps",
            "qp_not_solved",
            "fallbacks",
            "roll_error_rms_deg",
            "roll_error_max_deg",
            "friction_error_after_slip",
            "compute_s",
            "cause",
            "error",
        ]
        .map(String::from),
    );
    let err = |e: csv::Error| Error::OutDir {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    w.write_record(&header).map_err(err)?;
    for r in rows {
        let mut rec = vec![r.case.to_string()];
        rec.extend(axes.iter().map(|a| num(r.values.get(*a).copied())));
        rec.extend([
            r.plant.clone(),
            r.controller.clone(),
            r.outcome.name().to_string(),
            r.status.name().to_string(),
            num(r.cap_nm),
            num(r.fall_time_s),
            r.near_fall.map_or(String::new(), |b| b.to_string()),
            num(r.max_roll_deviation_deg),
            r.slide.clone().unwrap_or_default(),
            num(r.slide_time_s),
            num(r.peak_sideslip_deg),
            r.fell_before_braking
                .map_or(String::new(), |b| b.to_string()),
            num(r.brake_impulse_ratio),
            num(r.peak_abs_phi_deg),
            num(r.peak_abs_alpha_eq_front_deg),
            num(r.peak_abs_sigma_x_rear),
            num(r.x1_end_mps),
            num(r.speed_drop_mps),
            num(r.fraction_of_limit),
            num(r.step_median_ms),
            num(r.step_p99_ms),
            num(r.step_max_ms),
            r.clamps.map_or(String::new(), |c| c.to_string()),
            r.qp_statuses.as_ref().map_or(String::new(), |q| {
                q.iter()
                    .filter(|(k, _)| k.as_str() != "Solved")
                    .map(|(_, n)| n)
                    .sum::<usize>()
                    .to_string()
            }),
            r.fallbacks.map_or(String::new(), |c| c.to_string()),
            num(r.roll_error_rms_deg),
            num(r.roll_error_max_deg),
            num(r.friction_error_after_slip),
            format!("{}", r.compute_s),
            r.cause.clone().unwrap_or_default(),
            r.error.clone().unwrap_or_default(),
        ]);
        w.write_record(&rec).map_err(err)?;
    }
    w.flush().map_err(io(path))?;
    Ok(())
}

/// Write `results.csv`, `summary.json`, `summary.txt` and the maps; returns the
/// summary.
///
/// # Errors
/// A file cannot be written.
pub fn write_all(c: &Campaign, rows: &[Row], dir: &Path) -> Result<Summary> {
    write_csv(c, rows, &dir.join("results.csv"))?;
    let s = summarize(c, rows);
    let p = dir.join("summary.txt");
    std::fs::write(&p, summary_table(&s)).map_err(io(&p))?;
    let (_, figures) = maps_with_refs(c, rows, dir)?;
    let mut inputs = vec![Input::new(
        "the campaign file",
        Some(Path::new(&c.origin)),
        c.text.clone(),
    )];
    inputs.push(Input::new(
        "its base scenario as run",
        None,
        toml::to_string(&c.scenario).unwrap_or_default(),
    ));
    inputs.push(Input::new(
        "its base parameters",
        None,
        c.params.to_toml_string(),
    ));
    let mut run = RunRecord::new(Kind::Campaign, inputs);
    run.figures = figures;
    crate::record::write_json(
        &dir.join("summary.json"),
        &SummaryFile {
            run,
            origin: &c.origin,
            summary: &s,
        },
    )?;
    crate::record::write_report(dir, report)?;
    Ok(s)
}

#[derive(Serialize)]
struct SummaryFile<'a> {
    run: RunRecord,
    origin: &'a str,
    #[serde(flatten)]
    summary: &'a Summary,
}

/// A campaign's `summary.json` as the report reads it.
#[derive(Debug, Clone, Deserialize)]
pub struct CampaignFileSummary {
    /// Where the campaign file was read from.
    pub origin: String,
    /// The summary.
    #[serde(flatten)]
    pub summary: Summary,
}

/// How many worst cases the report lists per kind.
const WORST: usize = 10;

/// The campaign as one page, from its `summary.json` (`file`), the rows of
/// `results.jsonl` and the maps in `dir`: what was run, the per-controller
/// table, the maps side by side, the pair table, the worst cases with the
/// command that reruns each. Also returns the figures that were missing.
pub fn report(dir: &Path, run: &RunRecord, file: CampaignFileSummary) -> (Page, Vec<String>) {
    let s = &file.summary;
    let mut p = Page::new(&format!("Campaign: {}", s.campaign));
    crate::record::what_was_run(
        &mut p,
        run,
        vec![
            vec![
                "campaign".into(),
                format!("{} ({})", s.campaign, file.origin),
            ],
            vec!["cases".into(), s.cases.to_string()],
            vec!["axes".into(), s.axes.join(", ")],
            vec![
                "reference".into(),
                s.reference.clone().unwrap_or_else(|| "-".into()),
            ],
        ],
    );
    if !s.knew.is_empty() {
        p.heading("What each controller knew");
        let rows: Vec<Vec<String>> = s
            .knew
            .iter()
            .map(|k| {
                vec![
                    k.controller.clone(),
                    k.parameters.clone(),
                    k.information.clone(),
                ]
            })
            .collect();
        p.table(&["controller", "parameters", "what it read"], &rows);
    }
    p.heading("Per controller");
    p.paragraph("\"vs best cap\": of the cases where some constant cap holds, those where the controller brakes at least the best cap's ratio less 0.02, and its falls there. Brake ratio: applied over demanded brake impulse, 5-6.5 s, over the cases it holds.");
    p.table(&CONTROLLER_HEADER, &controller_rows(s));
    for line in causes_and_statuses(s) {
        p.paragraph(&line);
    }
    let estimators: Vec<Vec<String>> = s
        .controllers
        .iter()
        .filter_map(|c| {
            let e = c.estimate.as_ref()?;
            Some(vec![
                c.plant.clone(),
                c.controller.clone(),
                e.runs.to_string(),
                format!("{:.2}", e.worst_roll_error_rms_deg),
                format!("{:.2}", e.worst_roll_error_max_deg),
                format!("{}/{}", e.friction_within_10_percent, e.slip_runs),
            ])
        })
        .collect();
    if !estimators.is_empty() {
        p.heading("The estimators");
        p.table(
            &[
                "plant",
                "controller",
                "runs",
                "worst roll error RMS [deg]",
                "worst roll error [deg]",
                "friction within 10 % after slip",
            ],
            &estimators,
        );
    }
    p.heading("Maps");
    p.paragraph("Every controller's map side by side, on one colour scale per row.");
    let mut missing = Vec::new();
    let mut groups: Vec<&str> = Vec::new();
    for f in &run.figures {
        if let Some(g) = f.group.as_deref()
            && !groups.contains(&g)
        {
            groups.push(g);
        }
    }
    for g in groups {
        p.paragraph(g);
        p.begin_row();
        missing.extend(crate::record::figures(&mut p, dir, &run.figures, |f| {
            f.group.as_deref() == Some(g)
        }));
        p.end_row();
    }
    p.heading("Pairs");
    p.paragraph("Cases where one controller holds and the other falls or fails.");
    let pairs: Vec<Vec<String>> = s
        .pairs
        .iter()
        .map(|q| {
            vec![
                q.plant.clone(),
                q.a.clone(),
                q.b.clone(),
                q.a_holds_b_not.len().to_string(),
                q.b_holds_a_not.len().to_string(),
                cases_list(&q.a_holds_b_not),
                cases_list(&q.b_holds_a_not),
            ]
        })
        .collect();
    p.table(
        &[
            "plant",
            "a",
            "b",
            "a holds, b not",
            "b holds, a not",
            "cases (a holds)",
            "cases (b holds)",
        ],
        &pairs,
    );
    p.heading("Worst cases");
    let jsonl = dir.join("results.jsonl");
    match std::fs::read_to_string(&jsonl) {
        Err(e) => p.paragraph(&format!(
            "The worst cases need {}, which could not be read ({e}).",
            jsonl.display()
        )),
        Ok(text) => {
            let rows: Vec<Row> = text
                .lines()
                .filter_map(|l| serde_json::from_str(l).ok())
                .collect();
            worst_cases(&mut p, &file, &rows);
        }
    }
    (p, missing)
}

fn cases_list(v: &[usize]) -> String {
    let shown: Vec<String> = v.iter().take(20).map(usize::to_string).collect();
    let more = if v.len() > 20 {
        format!(" and {} more", v.len() - 20)
    } else {
        String::new()
    };
    format!("{}{more}", shown.join(", "))
}

/// The falls where a cap holds and the largest brake given away against the
/// best cap, each with the command that reruns the case.
fn worst_cases(p: &mut Page, file: &CampaignFileSummary, rows: &[Row]) {
    let best: BTreeMap<(&str, usize), &Row> = rows
        .iter()
        .filter(|r| r.controller == "best_cap")
        .map(|r| ((r.plant.as_str(), r.case), r))
        .collect();
    if best.is_empty() {
        p.paragraph("The campaign has no best_cap controller: no case to compare with.");
        return;
    }
    let holds = |r: &Row| {
        best.get(&(r.plant.as_str(), r.case))
            .filter(|b| b.held() && b.cap_nm.is_some())
            .copied()
    };
    let values = |r: &Row| {
        r.values
            .iter()
            .map(|(k, v)| format!("{k} = {:.4}", shown(k, *v)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let command = |case: usize| {
        format!(
            "motodyn campaign {} --case {case} --out case{case}",
            file.origin
        )
    };
    let mut falls: Vec<&Row> = rows
        .iter()
        .filter(|r| r.controller != "best_cap" && r.controller != "rider")
        .filter(|r| !r.held() && holds(r).is_some())
        .collect();
    falls.sort_by_key(|r| (r.case, r.plant.clone(), r.controller.clone()));
    p.paragraph(&format!(
        "Falls, near falls and failures where a constant cap holds: {} (the first {WORST} listed; angles in deg).",
        falls.len()
    ));
    if !falls.is_empty() {
        let t: Vec<Vec<String>> = falls
            .iter()
            .take(WORST)
            .map(|r| {
                vec![
                    r.case.to_string(),
                    r.plant.clone(),
                    r.controller.clone(),
                    values(r),
                    if r.fell() {
                        "fall"
                    } else if r.nearly_fell() {
                        "near fall"
                    } else {
                        r.outcome.name()
                    }
                    .into(),
                    command(r.case),
                ]
            })
            .collect();
        p.table(
            &[
                "case",
                "plant",
                "controller",
                "case values",
                "what happened",
                "rerun",
            ],
            &t,
        );
    }
    let mut given: Vec<(f64, &Row, &Row)> = rows
        .iter()
        .filter(|r| r.controller != "best_cap" && r.controller != "rider" && r.held())
        .filter_map(|r| {
            let b = holds(r)?;
            Some((b.brake_impulse_ratio? - r.brake_impulse_ratio?, r, b))
        })
        .filter(|(d, _, _)| *d > 0.0)
        .collect();
    given.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.case.cmp(&b.1.case)));
    p.paragraph(&format!(
        "The largest brake given away: the best cap's brake ratio less the controller's, where both hold ({} cases give some away; the {WORST} largest).",
        given.len()
    ));
    if !given.is_empty() {
        let t: Vec<Vec<String>> = given
            .iter()
            .take(WORST)
            .map(|(d, r, b)| {
                vec![
                    r.case.to_string(),
                    r.plant.clone(),
                    r.controller.clone(),
                    values(r),
                    format!("{:.3}", r.brake_impulse_ratio.unwrap_or(f64::NAN)),
                    format!("{:.3}", b.brake_impulse_ratio.unwrap_or(f64::NAN)),
                    format!("{d:.3}"),
                    command(r.case),
                ]
            })
            .collect();
        p.table(
            &[
                "case",
                "plant",
                "controller",
                "case values",
                "its ratio",
                "best cap's",
                "given away",
                "rerun",
            ],
            &t,
        );
    }
}
