//! A campaign's maps: heatmaps of outcome and brake ratio for grid designs,
//! scatter plots coloured by outcome for random ones.

use super::Campaign;
use super::runner::{Outcome, Row, Status};
use super::summary::quantile;
use crate::error::Result;
use crate::record::FigureRef;
use motodyn_analysis::heatmap::{Heatmap, Scale};
use motodyn_analysis::plot::{Figure, Markers, Panel};
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

fn slug(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect()
}

/// An axis value as plotted: angles in degrees.
pub(super) fn shown(path: &str, v: f64) -> f64 {
    if path.ends_with("roll") || path.ends_with("angle") {
        v.to_degrees()
    } else {
        v
    }
}

fn axis_label(path: &str) -> String {
    match path {
        "turn.speed" => "speed [m/s]".into(),
        "turn.roll" => "roll [deg]".into(),
        "brake.peak" => "brake peak [N m]".into(),
        "brake.ramp" => "brake ramp [s]".into(),
        "road.friction" => "road friction [-]".into(),
        p if p.ends_with("angle") => format!("{p} [deg]"),
        p => p.to_string(),
    }
}

/// Write the maps into `dir/maps/`.
///
/// # Errors
/// A figure cannot be written.
pub fn write_maps(c: &Campaign, rows: &[Row], dir: &Path) -> Result<Vec<PathBuf>> {
    Ok(maps_with_refs(c, rows, dir)?.0)
}

/// The maps, and the report's figures of them: one group per plant, map and
/// kind (outcome, brake ratio, scatter), the controllers side by side.
pub(super) fn maps_with_refs(
    c: &Campaign,
    rows: &[Row],
    dir: &Path,
) -> Result<(Vec<PathBuf>, Vec<FigureRef>)> {
    let mut written = Vec::new();
    let mut refs = Vec::new();
    let mut add = |written: &mut Vec<PathBuf>, files: [PathBuf; 2], group: String, label: &str| {
        if let Some(svg) = files
            .iter()
            .find(|p| p.extension().is_some_and(|e| e == "svg"))
        {
            let rel = svg.strip_prefix(dir).unwrap_or(svg);
            refs.push(FigureRef {
                file: rel.to_string_lossy().replace('\\', "/"),
                caption: label.to_string(),
                group: Some(group),
            });
        }
        written.extend(files);
    };
    let maps = dir.join("maps");
    let grid = matches!(c.file.design, super::Design::Grid {});
    let limit = super::runner::limit_label(c);
    for m in &c.file.maps {
        for plant in c.file.plants.iter().map(|p| format!("{p:?}")) {
            for (label, _) in &c.controllers {
                let mine: Vec<&Row> = rows
                    .iter()
                    .filter(|r| r.plant == plant && &r.controller == label)
                    .collect();
                let stem = format!(
                    "{}_{}_{}_{}",
                    slug(&plant),
                    slug(label),
                    slug(&m.x),
                    slug(&m.y)
                );
                let title = |what: &str| format!("plant {plant}, {label}: {what}");
                if grid {
                    let uniq = |p: &str| {
                        let mut v: Vec<f64> = mine
                            .iter()
                            .filter_map(|r| r.values.get(p).copied())
                            .collect();
                        v.sort_by(f64::total_cmp);
                        v.dedup();
                        v
                    };
                    let (xs, ys) = (uniq(&m.x), uniq(&m.y));
                    let (xr, yr) = (&xs, &ys);
                    let cell_rows = |i: usize, j: usize| {
                        mine.iter().filter(move |r| {
                            r.values.get(&m.x) == Some(&xr[i]) && r.values.get(&m.y) == Some(&yr[j])
                        })
                    };
                    let mut falls = Vec::new();
                    let mut ratios = Vec::new();
                    let mut fractions = Vec::new();
                    for j in 0..ys.len() {
                        for i in 0..xs.len() {
                            let ok: Vec<&&Row> =
                                cell_rows(i, j).filter(|r| r.status == Status::Ok).collect();
                            falls.push((!ok.is_empty()).then(|| {
                                ok.iter().filter(|r| !r.held()).count() as f64 / ok.len() as f64
                            }));
                            let mut rs: Vec<f64> = ok
                                .iter()
                                .filter(|r| r.held())
                                .filter_map(|r| r.brake_impulse_ratio)
                                .collect();
                            rs.sort_by(f64::total_cmp);
                            ratios.push((!rs.is_empty()).then(|| quantile(&rs, 0.5)));
                            let mut fs: Vec<f64> = cell_rows(i, j)
                                .filter_map(|r| r.fraction_of_limit)
                                .collect();
                            fs.sort_by(f64::total_cmp);
                            fractions.push((!fs.is_empty()).then(|| quantile(&fs, 0.5)));
                        }
                    }
                    let show =
                        |p: &str, v: &[f64]| v.iter().map(|x| shown(p, *x)).collect::<Vec<f64>>();
                    let base = Heatmap {
                        title: title("fraction of cases that fall or nearly fall"),
                        x_label: axis_label(&m.x),
                        y_label: axis_label(&m.y),
                        x: show(&m.x, &xs),
                        y: show(&m.y, &ys),
                        cells: falls,
                        empty_label: "no turn".into(),
                        range: (0.0, 1.0),
                        scale: Scale::Risk,
                        bar_label: "falls and near falls".into(),
                    };
                    let group = |what: &str| {
                        format!(
                            "plant {plant}, {} against {}: {what}",
                            axis_label(&m.y),
                            axis_label(&m.x)
                        )
                    };
                    add(
                        &mut written,
                        base.write(&maps.join(format!("{stem}_outcome")))?,
                        group("the fraction of cases that fall or nearly fall (0 to 1)"),
                        label,
                    );
                    let ratio = Heatmap {
                        title: title("median brake ratio where it holds"),
                        cells: ratios,
                        empty_label: "-".into(),
                        scale: Scale::Viridis,
                        bar_label: "brake ratio".into(),
                        ..base
                    };
                    let base = ratio.clone();
                    add(
                        &mut written,
                        ratio.write(&maps.join(format!("{stem}_brake_ratio")))?,
                        group("the median brake ratio where it holds (0 to 1)"),
                        label,
                    );
                    if limit.is_some_and(|l| l != label) {
                        let of_limit = Heatmap {
                            title: title("median speed drop over the limit's"),
                            cells: fractions,
                            bar_label: "fraction of the limit".into(),
                            ..base
                        };
                        add(
                            &mut written,
                            of_limit.write(&maps.join(format!("{stem}_fraction_of_limit")))?,
                            group(
                                "the median speed drop as a fraction of the limit's (0 to 1; a fall counts 0)",
                            ),
                            label,
                        );
                    }
                } else {
                    let color = |r: &Row| match r.outcome {
                        Outcome::Held => RGBColor(26, 152, 80),
                        Outcome::Fall | Outcome::NearFall => RGBColor(215, 48, 39),
                        Outcome::Slide => RGBColor(253, 174, 97),
                        Outcome::NoTurn => RGBColor(170, 170, 170),
                        Outcome::Error => RGBColor(0, 0, 0),
                    };
                    let pts: Vec<&&Row> = mine
                        .iter()
                        .filter(|r| r.values.contains_key(&m.x) && r.values.contains_key(&m.y))
                        .collect();
                    let markers = Markers {
                        x: pts.iter().map(|r| shown(&m.x, r.values[&m.x])).collect(),
                        y: pts.iter().map(|r| shown(&m.y, r.values[&m.y])).collect(),
                        colors: pts.iter().map(|r| color(r)).collect(),
                        size: 5,
                    };
                    let fig = Figure::new(
                        title("green holds, red falls or nearly falls, orange slides, grey no turn, black error"),
                        axis_label(&m.x),
                    )
                    .panel(Panel::new(axis_label(&m.y)).markers(markers));
                    add(
                        &mut written,
                        fig.write(&maps.join(format!("{stem}_scatter")))?,
                        format!(
                            "plant {plant}, {} against {}: green holds, red falls or nearly falls, grey no turn, black error",
                            axis_label(&m.y),
                            axis_label(&m.x)
                        ),
                        label,
                    );
                }
            }
        }
    }
    Ok((written, refs))
}
