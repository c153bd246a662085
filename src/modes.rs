//! Weave / wobble / capsize studies: a sweep in speed of any model's spectrum
//! ([`motodyn_linearize::sweep`]) written as `modes.json`, `modes.csv`, a text report
//! and plots (root locus, frequency / damping / real part against speed, mode shapes).

use crate::error::{Error, Result};
use crate::record::{Input, Kind, RunRecord};
use motodyn_analysis::html::Page;
use motodyn_analysis::plot::{Bars, Figure, Markers, Panel, Series, colormap};
use motodyn_analysis::text::TextTable;
use motodyn_linearize::modes::Label;
use motodyn_linearize::sweep::{Subject, Sweep, sweep};
use motodyn_model::{ModelKind, Params};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Parse `FROM:TO:STEP` (m/s) into the speeds, both ends included.
///
/// # Errors
/// Not three numbers; a non-positive step; TO below FROM; more than 100 000 points.
pub fn parse_speeds(text: &str) -> std::result::Result<Vec<f64>, String> {
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() != 3 {
        return Err(format!(
            "speeds `{text}`: expected FROM:TO:STEP in m/s, e.g. 5:60:0.5"
        ));
    }
    let num = |s: &str, what: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("speeds `{text}`: {what} `{s}` is not a finite number"))
    };
    let (a, b, h) = (
        num(parts[0], "FROM")?,
        num(parts[1], "TO")?,
        num(parts[2], "STEP")?,
    );
    if h <= 0.0 {
        return Err(format!("speeds `{text}`: STEP must be positive"));
    }
    if b < a {
        return Err(format!("speeds `{text}`: TO must not be below FROM"));
    }
    let n = ((b - a) / h + 1e-9).floor() as usize;
    if n > 100_000 {
        return Err(format!("speeds `{text}`: {} points is too many", n + 1));
    }
    Ok((0..=n).map(|k| a + h * k as f64).collect())
}

/// Run a sweep of `kind` over `speeds` at `roll` (rad).
///
/// # Errors
/// The parameters do not validate; a point cannot be trimmed or linearized.
pub fn run(
    kind: ModelKind,
    params: Params,
    speeds: &[f64],
    roll: f64,
    progress: impl FnMut(usize, usize),
) -> Result<Sweep> {
    let subject = Subject::new(kind, params)?;
    Ok(sweep(&subject, speeds, roll, progress)?)
}

#[derive(Serialize)]
struct EigenJson {
    re: f64,
    im: f64,
    mode: Label,
    track: usize,
    freq_hz: f64,
    damping_ratio: f64,
}

#[derive(Serialize)]
struct PointJson {
    speed: f64,
    roll: f64,
    eigenvalues: Vec<EigenJson>,
}

#[derive(Serialize)]
struct CriticalJson {
    mode: Label,
    speed: f64,
    freq_hz: f64,
    destabilizing: bool,
}

#[derive(Serialize)]
struct ModesJson<'a> {
    model: &'a str,
    state_names: &'a [&'static str],
    points: Vec<PointJson>,
    critical_speeds: Vec<CriticalJson>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Named tracks worth plotting, one per conjugate pair: (label, track, legend name).
fn named_tracks(s: &Sweep) -> Vec<(Label, usize, String)> {
    let mut out = Vec::new();
    for label in [
        Label::Weave,
        Label::Wobble,
        Label::Capsize,
        Label::Castering,
    ] {
        let ks = s.tracks_named(label);
        let many = ks.len() > 1;
        for (i, k) in ks.into_iter().enumerate() {
            let name = if many {
                format!("{label} {}", i + 1)
            } else {
                label.to_string()
            };
            out.push((label, k, name));
        }
    }
    out
}

/// The text report: critical speeds, the least-damped oscillatory mode, the named
/// modes at the ends of the sweep.
pub fn report(s: &Sweep) -> String {
    let first = &s.points[0];
    let last = s.points.last().unwrap_or(first);
    let mut out = format!(
        "{}: {} points, {:.2} to {:.2} m/s, roll {:.1} deg\n\n",
        s.model,
        s.points.len(),
        first.speed,
        last.speed,
        first.roll.to_degrees()
    );
    if s.critical.is_empty() {
        out.push_str("critical speeds: none in the range\n");
    } else {
        out.push_str("critical speeds:\n");
        for c in &s.critical {
            out.push_str(&format!(
                "  {:<10} {:>9.4} m/s  {:>6.3} Hz  {}\n",
                c.mode.as_str(),
                c.speed,
                c.im / std::f64::consts::TAU,
                if c.destabilizing {
                    "becomes unstable above"
                } else {
                    "becomes stable above"
                }
            ));
        }
    }
    // Least damped oscillatory mode over the sweep.
    let mut least: Option<(f64, Label, f64, f64)> = None;
    for p in &s.points {
        for (k, m) in p.modes.iter().enumerate() {
            if m.im > 0.0 && least.is_none_or(|l| m.damping_ratio < l.0) {
                least = Some((m.damping_ratio, s.labels[k], p.speed, m.freq_hz));
            }
        }
    }
    if let Some((z, l, v, f)) = least {
        out.push_str(&format!(
            "\nleast damped oscillatory mode: {l}, damping ratio {z:.4} at {v:.2} m/s ({f:.3} Hz)\n"
        ));
    }
    let mut t = TextTable::new(&[
        "mode",
        "speed [m/s]",
        "re [1/s]",
        "im [rad/s]",
        "freq [Hz]",
        "damping [-]",
    ]);
    for (_, k, name) in named_tracks(s) {
        for p in [first, last] {
            let m = &p.modes[k];
            t.row(vec![
                name.clone(),
                format!("{:.2}", p.speed),
                format!("{:.4}", m.re),
                format!("{:.4}", m.im.abs()),
                format!("{:.3}", m.freq_hz),
                format!("{:.4}", m.damping_ratio),
            ]);
        }
    }
    out.push('\n');
    out.push_str(&t.render());
    out
}

/// The content of `modes.json`: per point the eigenvalues with their mode,
/// track, frequency and damping ratio; the critical speeds.
pub fn modes_json(s: &Sweep) -> serde_json::Value {
    let json = ModesJson {
        model: s.model,
        state_names: &s.state_names,
        points: s
            .points
            .iter()
            .map(|p| PointJson {
                speed: p.speed,
                roll: p.roll,
                eigenvalues: p
                    .modes
                    .iter()
                    .enumerate()
                    .map(|(k, m)| EigenJson {
                        re: m.re,
                        im: m.im,
                        mode: s.labels[k],
                        track: k,
                        freq_hz: m.freq_hz,
                        damping_ratio: m.damping_ratio,
                    })
                    .collect(),
            })
            .collect(),
        critical_speeds: s
            .critical
            .iter()
            .map(|c| CriticalJson {
                mode: c.mode,
                speed: c.speed,
                freq_hz: c.im / std::f64::consts::TAU,
                destabilizing: c.destabilizing,
            })
            .collect(),
    };
    serde_json::to_value(&json).expect("modes serialize")
}

/// Write `modes.json`, `modes.csv`, `report.txt` and the plots into `dir`, then
/// `summary.json` and `report.html`; mode shapes at `shape_speeds` (the nearest
/// sweep points).
///
/// # Errors
/// A file cannot be written.
pub fn write_outputs(s: &Sweep, dir: &Path, shape_speeds: &[f64]) -> Result<Vec<PathBuf>> {
    write_study(std::slice::from_ref(s), dir, shape_speeds, Vec::new())
}

/// A stability study of one or several sweeps (models) into `dir`: one sweep's
/// files (as [`write_outputs`]) in `dir` itself; several, each in
/// `dir/<model>/` and their frequency, damping and real part on shared axes in
/// `dir/compare_modes_vs_speed.{png,svg}`; then `summary.json` (with `inputs`
/// in its record) and `report.html`.
///
/// # Errors
/// No sweep; a file cannot be written.
pub fn write_study(
    sweeps: &[Sweep],
    dir: &Path,
    shape_speeds: &[f64],
    inputs: Vec<Input>,
) -> Result<Vec<PathBuf>> {
    if sweeps.is_empty() || sweeps.iter().any(|s| s.points.is_empty()) {
        return Err(Error::Report {
            path: dir.display().to_string(),
            message: "a stability study needs at least one sweep with points".into(),
        });
    }
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();
    let mut run = RunRecord::new(Kind::Modes, inputs);
    let mut models = Vec::new();
    let several = sweeps.len() > 1;
    for s in sweeps {
        let sub = if several {
            s.model.to_ascii_lowercase()
        } else {
            String::new()
        };
        let files = write_model(s, &dir.join(&sub), shape_speeds)?;
        run.add_figures(dir, &files, |stem| {
            format!("{}: {}", s.model, caption(stem))
        });
        written.extend(files);
        models.push(model_summary(s, &sub));
    }
    if several {
        let files = compare_figure(sweeps).write(&dir.join("compare_modes_vs_speed"))?;
        run.add_figures(dir, &files, |_| {
            "The models on shared axes: weave (solid) and wobble (dashed) frequency and damping, every named mode's real part. Where the curves part, the models' assumptions stop holding.".into()
        });
        written.extend(files);
    }
    let p = dir.join("summary.json");
    crate::record::write_json(
        &p,
        &StudyFile {
            run: Some(run),
            models,
        },
    )?;
    written.push(p);
    written.push(crate::record::write_report(dir, report_page)?.0);
    Ok(written)
}

/// What to look for in a stability figure, from its file stem.
fn caption(stem: &str) -> String {
    match stem {
        "root_locus" => "Root locus of the named modes, coloured by speed: a branch crossing into the right half plane is a mode losing its stability.".into(),
        "modes_vs_speed" => "Frequency and damping ratio of weave and wobble, and every named mode's real part, against speed: the critical speeds are where a real part crosses zero.".into(),
        s if s.starts_with("phasor_") => format!(
            "{} mode shape as phasors at the chosen speeds: each state's complex amplitude over its typical size, the largest 1, turned so the reference state points right.",
            s.trim_start_matches("phasor_").replace('_', " ")
        ),
        s if s.starts_with("shape_") => format!(
            "{} mode shape: relative amplitude and phase of each state at the chosen speeds.",
            s.trim_start_matches("shape_").replace('_', " ")
        ),
        _ => String::new(),
    }
}

/// One named mode at one speed, as the report's table shows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeRow {
    /// Speed (m/s).
    pub speed: f64,
    /// The mode's name ("weave", "wobble 2", ...).
    pub mode: String,
    /// Real part (1/s).
    pub re: f64,
    /// |Imaginary part| (rad/s).
    pub im: f64,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
}

/// A critical speed as the report shows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriticalRow {
    /// The mode's name.
    pub mode: String,
    /// Speed (m/s).
    pub speed: f64,
    /// Frequency there (Hz).
    pub freq_hz: f64,
    /// True when the mode becomes unstable as the speed rises.
    pub destabilizing: bool,
}

/// One model's part of a stability study's `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSummary {
    /// Model name.
    pub model: String,
    /// Its files' directory, relative to the study's ("" for one model).
    pub dir: String,
    /// Roll of the steady turns (rad).
    pub roll_rad: f64,
    /// The parameter set it ran on: the study's, or the model's own (sharp1971,
    /// benchmark).
    #[serde(default)]
    pub params: String,
    /// Critical speeds, increasing.
    pub critical_speeds: Vec<CriticalRow>,
    /// The named modes at every speed of the sweep.
    pub modes: Vec<ModeRow>,
}

/// A stability study's `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyFile {
    /// What was run (present in every file motodyn writes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunRecord>,
    /// One per model.
    pub models: Vec<ModelSummary>,
}

/// The parameter set a model of a study runs on.
fn params_of(model: &str) -> &'static str {
    match model {
        "sharp1971" => "its own: Sharp's 1971 set (params/sharp1971.toml)",
        "benchmark" => "its own: Meijaard et al. (2007)",
        _ => "the study's (see the parameters below)",
    }
}

fn model_summary(s: &Sweep, dir: &str) -> ModelSummary {
    let named = named_tracks(s);
    let mut modes = Vec::new();
    for p in &s.points {
        for (_, k, name) in &named {
            let m = &p.modes[*k];
            modes.push(ModeRow {
                speed: p.speed,
                mode: name.clone(),
                re: m.re,
                im: m.im.abs(),
                freq_hz: m.freq_hz,
                damping_ratio: m.damping_ratio,
            });
        }
    }
    ModelSummary {
        model: s.model.to_string(),
        dir: dir.to_string(),
        roll_rad: s.points[0].roll,
        params: params_of(s.model).into(),
        critical_speeds: s
            .critical
            .iter()
            .map(|c| CriticalRow {
                mode: c.mode.to_string(),
                speed: c.speed,
                freq_hz: c.im.abs() / std::f64::consts::TAU,
                destabilizing: c.destabilizing,
            })
            .collect(),
        modes,
    }
}

/// The models' weave and wobble frequency and damping and every named mode's
/// real part, against speed, on shared axes (colour per model).
fn compare_figure(sweeps: &[Sweep]) -> Figure {
    let mut freq = Panel::new("frequency [Hz]");
    let mut damp = Panel::new("damping ratio [-]").hline(0.0);
    let mut real = Panel::new("real part [1/s]").hline(0.0);
    for (i, s) in sweeps.iter().enumerate() {
        let speeds: Vec<f64> = s.points.iter().map(|p| p.speed).collect();
        for (label, k, name) in named_tracks(s) {
            let col = |f: fn(&motodyn_linearize::eigen::Mode) -> f64| -> Vec<f64> {
                s.points.iter().map(|p| f(&p.modes[k])).collect()
            };
            let legend = format!("{} {name}", s.model);
            let styled = |series: Series| {
                let series = series.color(i);
                if label == Label::Wobble {
                    series.dashed()
                } else {
                    series
                }
            };
            if matches!(label, Label::Weave | Label::Wobble) {
                freq = freq.series(styled(Series::new(
                    legend.clone(),
                    speeds.clone(),
                    col(|m| m.freq_hz),
                )));
                damp = damp.series(styled(Series::new(
                    legend.clone(),
                    speeds.clone(),
                    col(|m| m.damping_ratio),
                )));
            }
            if label != Label::Castering {
                real = real.series(styled(Series::new(legend, speeds.clone(), col(|m| m.re))));
            }
        }
    }
    let roll = sweeps[0].points[0].roll.to_degrees();
    let names: Vec<&str> = sweeps.iter().map(|s| s.model).collect();
    let mut fig = Figure::new(
        format!(
            "{} at {roll:.0} deg roll: the modes against speed",
            names.join(", ")
        ),
        "speed [m/s]",
    );
    for p in [freq, damp, real] {
        if !p.series.is_empty() {
            fig = fig.panel(p);
        }
    }
    fig
}

/// The stability study as one page, from its `summary.json` and the figures
/// in `dir`: what was run, the critical speeds, per model its modes table per
/// speed and its figures, the models compared. Also returns the figures that
/// were missing.
pub fn report_page(dir: &Path, run: &RunRecord, file: StudyFile) -> (Page, Vec<String>) {
    let names: Vec<&str> = file.models.iter().map(|m| m.model.as_str()).collect();
    let mut p = Page::new(&format!("Stability: {}", names.join(", ")));
    let roll = file.models.first().map_or(0.0, |m| m.roll_rad.to_degrees());
    crate::record::what_was_run(
        &mut p,
        run,
        vec![
            vec!["models".into(), names.join(", ")],
            vec![
                "parameters".into(),
                file.models
                    .iter()
                    .map(|m| format!("{}: {}", m.model, m.params))
                    .collect::<Vec<_>>()
                    .join("; "),
            ],
            vec![
                "roll of the steady turns [deg]".into(),
                format!("{roll:.1}"),
            ],
        ],
    );
    p.heading("Critical speeds");
    p.paragraph("Where a mode's real part crosses zero as the speed rises.");
    let mut crit = Vec::new();
    for m in &file.models {
        for c in &m.critical_speeds {
            crit.push(vec![
                m.model.clone(),
                c.mode.clone(),
                format!("{:.3}", c.speed),
                format!("{:.3}", c.freq_hz),
                if c.destabilizing {
                    "unstable above"
                } else {
                    "stable above"
                }
                .into(),
            ]);
        }
    }
    if crit.is_empty() {
        p.paragraph("None in the range of speeds.");
    } else {
        p.table(
            &[
                "model",
                "mode",
                "speed [m/s]",
                "frequency [Hz]",
                "the mode is",
            ],
            &crit,
        );
    }
    let mut missing = Vec::new();
    for m in &file.models {
        p.heading(&format!("{}: the modes per speed", m.model));
        let (head, rows) = modes_table(m);
        let refs: Vec<&str> = head.iter().map(String::as_str).collect();
        let speeds = rows.len();
        p.details_table(&format!("{} speeds, frequency [Hz], damping ratio and real part [1/s] of each named mode (open)", speeds), &refs, &rows);
        let prefix = if m.dir.is_empty() {
            String::new()
        } else {
            format!("{}/", m.dir)
        };
        missing.extend(crate::record::figures(&mut p, dir, &run.figures, |f| {
            if m.dir.is_empty() {
                !f.file.contains('/') && !f.file.starts_with("compare_")
            } else {
                f.file.starts_with(&prefix)
            }
        }));
    }
    if file.models.len() > 1 {
        p.heading("The models compared");
        missing.extend(crate::record::figures(&mut p, dir, &run.figures, |f| {
            f.file.starts_with("compare_")
        }));
    }
    (p, missing)
}

/// A model's modes table: a row per speed, per named mode its frequency,
/// damping ratio and real part.
fn modes_table(m: &ModelSummary) -> (Vec<String>, Vec<Vec<String>>) {
    let mut names: Vec<&str> = Vec::new();
    for r in &m.modes {
        if !names.contains(&r.mode.as_str()) {
            names.push(&r.mode);
        }
    }
    let mut head = vec!["speed [m/s]".to_string()];
    for n in &names {
        head.push(format!("{n} f [Hz]"));
        head.push(format!("{n} zeta"));
        head.push(format!("{n} re [1/s]"));
    }
    let mut rows: Vec<Vec<String>> = Vec::new();
    for chunk in m.modes.chunks(names.len().max(1)) {
        let mut row = vec![format!("{:.2}", chunk[0].speed)];
        for r in chunk {
            row.push(format!("{:.3}", r.freq_hz));
            row.push(format!("{:.4}", r.damping_ratio));
            row.push(format!("{:.4}", r.re));
        }
        rows.push(row);
    }
    (head, rows)
}

/// One model's `modes.json`, `modes.csv`, `report.txt` and plots into `dir`.
fn write_model(s: &Sweep, dir: &Path, shape_speeds: &[f64]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();
    let json = modes_json(s);
    let p = dir.join("modes.json");
    let text = serde_json::to_string_pretty(&json).expect("modes serialize");
    std::fs::write(&p, text + "\n").map_err(io_err(&p))?;
    written.push(p);

    let p = dir.join("modes.csv");
    let mut csv_text = String::from(
        "speed [m/s],roll [rad],track,mode,re [1/s],im [rad/s],freq [Hz],damping ratio [-],time constant [s]\n",
    );
    for pt in &s.points {
        for (k, m) in pt.modes.iter().enumerate() {
            csv_text.push_str(&format!(
                "{},{},{},{},{},{},{},{},{}\n",
                pt.speed,
                pt.roll,
                k,
                s.labels[k],
                m.re,
                m.im,
                m.freq_hz,
                m.damping_ratio,
                m.time_constant_s
            ));
        }
    }
    std::fs::write(&p, csv_text).map_err(io_err(&p))?;
    written.push(p);

    let p = dir.join("report.txt");
    std::fs::write(&p, report(s)).map_err(io_err(&p))?;
    written.push(p);

    for (stem, fig) in figures(s, shape_speeds) {
        written.extend(fig.write(&dir.join(stem))?);
    }
    Ok(written)
}

/// The figures: root locus, frequency / damping / real part against speed, mode
/// shapes.
pub fn figures(s: &Sweep, shape_speeds: &[f64]) -> Vec<(String, Figure)> {
    let (v0, v1) = (
        s.points[0].speed,
        s.points.last().map_or(s.points[0].speed, |p| p.speed),
    );
    let span = (v1 - v0).max(1e-9);
    let named = named_tracks(s);
    let roll_deg = s.points[0].roll.to_degrees();
    let title = |what: &str| format!("{} at {roll_deg:.0} deg roll: {what}", s.model);
    let mut figs = Vec::new();

    // Root locus of the named modes (upper half plane), coloured by speed.
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let mut top: f64 = 1.0;
    let mut locus = Panel::new("imaginary part [rad/s]").hline(0.0);
    // The fast real steer mode (castering, down to -250 /s) would squeeze the rest.
    for (_, k, name) in named.iter().filter(|(l, _, _)| *l != Label::Castering) {
        let (mut x, mut y, mut c) = (Vec::new(), Vec::new(), Vec::new());
        for p in &s.points {
            let m = &p.modes[*k];
            x.push(m.re);
            y.push(m.im.abs());
            c.push(colormap((p.speed - v0) / span));
            lo = lo.min(m.re);
            hi = hi.max(m.re);
            top = top.max(m.im.abs());
        }
        locus = locus.series(Series::new("", x.clone(), y.clone()).color(6));
        if let (Some(xe), Some(ye)) = (x.last(), y.last()) {
            locus = locus.note(*xe, *ye, format!(" {name}"));
        }
        locus = locus.markers(Markers {
            x,
            y,
            colors: c,
            size: 3,
        });
    }
    let pad = 0.08 * (hi - lo).max(1.0);
    let mut fig = Figure::new(
        title(&format!(
            "root locus, colour = speed {v0:.1} (dark) to {v1:.1} m/s (yellow)"
        )),
        "real part [1/s]",
    )
    .panel(locus.y_range(-0.05 * top, 1.1 * top));
    fig = fig.with_x_range(lo - pad, hi + pad);
    fig.panel_height = 650;
    figs.push(("root_locus".to_string(), fig));

    // Frequency, damping ratio, real part against speed.
    let speeds: Vec<f64> = s.points.iter().map(|p| p.speed).collect();
    let col = |k: usize, f: fn(&motodyn_linearize::eigen::Mode) -> f64| -> Vec<f64> {
        s.points.iter().map(|p| f(&p.modes[k])).collect()
    };
    let mut freq = Panel::new("frequency [Hz]");
    let mut damp = Panel::new("damping ratio [-]").hline(0.0);
    let mut real = Panel::new("real part [1/s]").hline(0.0);
    for (i, (label, k, name)) in named.iter().enumerate() {
        let oscillatory = matches!(label, Label::Weave | Label::Wobble);
        if oscillatory {
            freq = freq
                .series(Series::new(name.clone(), speeds.clone(), col(*k, |m| m.freq_hz)).color(i));
            damp = damp.series(
                Series::new(name.clone(), speeds.clone(), col(*k, |m| m.damping_ratio)).color(i),
            );
        }
        real = real.series(Series::new(name.clone(), speeds.clone(), col(*k, |m| m.re)).color(i));
    }
    let mut fig = Figure::new(title("frequency, damping and real part"), "speed [m/s]");
    for p in [freq, damp, real] {
        if !p.series.is_empty() {
            fig = fig.panel(p);
        }
    }
    figs.push(("modes_vs_speed".to_string(), fig));

    // Mode shapes: relative scaled amplitude and phase per state at chosen speeds.
    let picks: Vec<usize> = shape_speeds
        .iter()
        .map(|v| {
            (0..s.points.len())
                .min_by(|&a, &b| {
                    (s.points[a].speed - v)
                        .abs()
                        .total_cmp(&(s.points[b].speed - v).abs())
                })
                .unwrap_or(0)
        })
        .collect();
    for (label, k, name) in &named {
        if !matches!(label, Label::Weave | Label::Wobble | Label::Capsize) {
            continue;
        }
        // Phases relative to roll (weave, capsize) or steer (wobble), the same state
        // at every speed so the charts compare.
        let reference = if *label == Label::Wobble {
            "delta"
        } else {
            "phi"
        };
        let r = s
            .state_names
            .iter()
            .position(|n| *n == reference)
            .unwrap_or(0);
        let mut mag = Vec::new();
        let mut ph = Vec::new();
        for &i in &picks {
            let m = &s.points[i].modes[*k];
            let turn = if m.shape[r].norm() > 0.0 {
                m.shape[r].conj() / m.shape[r].norm()
            } else {
                faer::c64::new(1.0, 0.0)
            };
            let scaled: Vec<f64> = m
                .shape
                .iter()
                .zip(&s.scales)
                .map(|(c, sc)| c.norm() / sc)
                .collect();
            let top = scaled
                .iter()
                .copied()
                .fold(0.0, f64::max)
                .max(f64::MIN_POSITIVE);
            let legend = format!("{:.1} m/s", s.points[i].speed);
            mag.push((legend.clone(), scaled.iter().map(|v| v / top).collect()));
            ph.push((
                legend,
                m.shape
                    .iter()
                    .map(|c| (c * turn).arg().to_degrees())
                    .collect(),
            ));
        }
        let cats: Vec<String> = s.state_names.iter().map(|n| n.to_string()).collect();
        let fig = Figure::new(
            title(&format!(
                "{name} mode shape (amplitude over the typical size of each state)"
            )),
            "state",
        )
        .panel(Panel::new("relative amplitude [-]").bars(Bars {
            categories: cats.clone(),
            groups: mag,
        }))
        .panel(
            Panel::new(format!("phase to {reference} [deg]"))
                .bars(Bars {
                    categories: cats,
                    groups: ph,
                })
                .y_range(-190.0, 190.0),
        );
        figs.push((format!("shape_{}", name.replace(' ', "_")), fig));
        if matches!(label, Label::Weave | Label::Wobble) {
            figs.push((
                format!("phasor_{}", name.replace(' ', "_")),
                phasors(s, *k, name, r, reference, &picks, &title),
            ));
        }
    }
    figs
}

/// A mode's shape as phasors, a panel per chosen speed: each state's complex
/// amplitude over its typical size (the largest 1), turned so that state `r`
/// (`reference`) points along the positive real axis; states below 5 % of the
/// largest are left out.
fn phasors(
    s: &Sweep,
    k: usize,
    name: &str,
    r: usize,
    reference: &str,
    picks: &[usize],
    title: &dyn Fn(&str) -> String,
) -> Figure {
    let circle: (Vec<f64>, Vec<f64>) = (0..=72)
        .map(|i| {
            let a = f64::from(i) * std::f64::consts::TAU / 72.0;
            (a.cos(), a.sin())
        })
        .unzip();
    let mut fig = Figure::new(
        title(&format!(
            "{name} mode shape as phasors (relative to {reference})"
        )),
        "real part (relative amplitude) [-]",
    )
    .with_x_range(-1.3, 1.3)
    .equal_aspect();
    fig.width = 760;
    fig.panel_height = 560;
    for &i in picks {
        let m = &s.points[i].modes[k];
        let turn = if m.shape[r].norm() > 0.0 {
            m.shape[r].conj() / m.shape[r].norm()
        } else {
            faer::c64::new(1.0, 0.0)
        };
        let scaled: Vec<faer::c64> = m
            .shape
            .iter()
            .zip(&s.scales)
            .map(|(c, sc)| c * turn / *sc)
            .collect();
        let top = scaled
            .iter()
            .map(|c| c.norm())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let mut panel = Panel::new(format!("{:.1} m/s: imaginary part [-]", s.points[i].speed))
            .y_range(-1.2, 1.2)
            .series(
                Series::new("", circle.0.clone(), circle.1.clone())
                    .color(6)
                    .dashed(),
            );
        for (j, c) in scaled.iter().enumerate() {
            let c = c / top;
            if c.norm() < 0.05 {
                continue;
            }
            panel = panel
                .series(Series::new(s.state_names[j], vec![0.0, c.re], vec![0.0, c.im]).color(j))
                .note(c.re, c.im, format!(" {}", s.state_names[j]));
        }
        fig = fig.panel(panel);
    }
    fig
}
