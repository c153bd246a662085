//! Weave / wobble / capsize studies: a sweep in speed of any model's spectrum
//! ([`motodyn_linearize::sweep`]) written as `modes.json`, `modes.csv`, a text report
//! and plots (root locus, frequency / damping / real part against speed, mode shapes).

use crate::error::{Error, Result};
use motodyn_analysis::plot::{Bars, Figure, Markers, Panel, Series, colormap};
use motodyn_analysis::text::TextTable;
use motodyn_linearize::modes::Label;
use motodyn_linearize::sweep::{Subject, Sweep, sweep};
use motodyn_model::{ModelKind, Params};
use serde::Serialize;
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

/// Write `modes.json`, `modes.csv`, `report.txt` and the plots into `dir`; mode
/// shapes at `shape_speeds` (the nearest sweep points).
///
/// # Errors
/// A file cannot be written.
pub fn write_outputs(s: &Sweep, dir: &Path, shape_speeds: &[f64]) -> Result<Vec<PathBuf>> {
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
    }
    figs
}
