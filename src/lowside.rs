//! The lowside (docs/SCENARIOS.md, the paper's section 6) for S, S3 and S2.
//!
//! For each model of the scenario: its own steady turn ([`motodyn_linearize::trim`]),
//! the rider about that turn with the brake profile and the steering lock
//! ([`motodyn_model::laws::LowsideLaw`]), one adaptive run to the fall or the end
//! time, and the figures of the summary. [`write_outputs`] writes one CSV per model,
//! `summary.json` and the plots of the paper's Figs. 10-16.

use crate::error::{Error, Result};
use crate::record::{Kind, RunRecord};
use motodyn_analysis::html::Page;
use motodyn_analysis::plot::{Figure, Panel, Series};
use motodyn_analysis::table::Table;
use motodyn_analysis::text::{TextTable, opt};
use motodyn_linearize::trim::{TrimOptions, TurnTrim, steady_turn};
use motodyn_model::laws::{InputParts, LowsideLaw};
use motodyn_model::scenario::Scenario;
use motodyn_model::simulate::{EventSignal, Outcome, Threshold, Trajectory, simulate};
use motodyn_model::state::*;
use motodyn_model::{Bike, ModelKind, Params, S, S2, S3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The trim as reported in `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrimSummary {
    /// Steering angle (rad).
    pub delta_rad: f64,
    /// Lateral speed (m/s).
    pub y1_mps: f64,
    /// Yaw rate (rad/s).
    pub psid_radps: f64,
    /// Steering torque (N m).
    pub tau_nm: f64,
    /// Rear lateral force (N).
    pub yr_n: f64,
    /// Front lateral force (N).
    pub yf_n: f64,
}

/// One model's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Model name.
    pub model: String,
    /// Its initial turn.
    pub trim: TrimSummary,
    /// Time |phi| reached the fall angle (s), null if it did not.
    pub fall_time_s: Option<f64>,
    /// Times |phi| first passed the report angles (s): `t_phi60_s`, `t_phi80_s`, ...
    #[serde(flatten)]
    pub passing: BTreeMap<String, Option<f64>>,
    /// Forward speed at the fall (m/s), null without a fall.
    pub x1_at_fall_mps: Option<f64>,
    /// Largest |Yr| over the run (N).
    pub peak_abs_yr_n: f64,
    /// Smallest Xr over the run (N).
    pub min_xr_n: f64,
    /// Smallest rear wheel spin rate (rad/s).
    pub min_thrd_radps: f64,
    /// Largest |delta| (rad).
    pub max_abs_delta_rad: f64,
    /// Wall time of the trim and the simulation (s), without output writing.
    pub compute_s: f64,
}

/// One model's run.
#[derive(Debug, Clone)]
pub struct ModelRun {
    /// Which model.
    pub kind: ModelKind,
    /// Its turn.
    pub trim: TurnTrim,
    /// The trajectory.
    pub traj: Trajectory<NX, NU>,
    /// The inputs split into rider, lock and brake demand, per sample.
    pub parts: Vec<InputParts>,
    /// Table of the trajectory: states, pose, inputs, slips, utilization, input parts.
    pub table: Table,
    /// The summary.
    pub summary: RunSummary,
}

impl ModelRun {
    /// A one-line account of the run for progress output.
    pub fn progress_line(&self) -> String {
        format!(
            "  {:<2} trim residual {:.1e}, {} steps: {}",
            self.summary.model,
            self.trim.residual,
            self.traj.stats.accepted,
            self.summary
                .fall_time_s
                .map_or_else(|| "no fall".to_string(), |t| format!("fell at {t:.4} s"))
        )
    }
}

/// The whole scenario.
#[derive(Debug, Clone)]
pub struct LowsideResult {
    /// The scenario run.
    pub scenario: Scenario,
    /// One per model, in the scenario's order.
    pub runs: Vec<ModelRun>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryFile {
    /// What was run (absent from the summary handed to Python).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<crate::record::RunRecord>,
    /// Scenario name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// The angles whose first passing times each run reports (rad).
    pub report_angles_rad: Vec<f64>,
    /// One entry per model.
    pub runs: Vec<RunSummary>,
}

/// Name of a passing-time key: `t_phi60_s` for 60 deg.
pub fn passing_key(angle: f64) -> String {
    format!("t_phi{}_s", angle.to_degrees().round() as i64)
}

/// The steady turn of a model at the scenario's speed and roll.
///
/// # Errors
/// The parameters do not validate; the turn does not exist ([`motodyn_linearize::LinearizeError::NoSuchTurn`]).
pub fn trim(kind: ModelKind, params: &Params, speed: f64, roll: f64) -> Result<TurnTrim> {
    let o = TrimOptions::default();
    Ok(match kind {
        ModelKind::S => steady_turn(&S::new(params.clone())?, speed, roll, &o)?,
        ModelKind::S3 => steady_turn(&S3::new(params.clone())?, speed, roll, &o)?,
        ModelKind::S2 => steady_turn(&S2::new(params.clone())?, speed, roll, &o)?,
        ModelKind::S1 | ModelKind::Sharp1971 | ModelKind::Benchmark => return Err(no_s1()),
    })
}

/// Run one model of the scenario.
///
/// # Errors
/// As [`trim`], and a simulation that fails (non-finite state, step size collapse).
pub fn run_model(scenario: &Scenario, params: &Params, kind: ModelKind) -> Result<ModelRun> {
    match kind {
        ModelKind::S => run_bike(scenario, kind, &S::new(params.clone())?),
        ModelKind::S3 => run_bike(scenario, kind, &S3::new(params.clone())?),
        ModelKind::S2 => run_bike(scenario, kind, &S2::new(params.clone())?),
        ModelKind::S1 | ModelKind::Sharp1971 | ModelKind::Benchmark => Err(no_s1()),
    }
}

fn no_s1() -> Error {
    motodyn_model::ModelError::InvalidScenario {
        field: "models",
        value: f64::NAN,
        rule: "S1, sharp1971 and the benchmark have no wheels or brake: use s, s3 or s2",
    }
    .into()
}

fn run_bike<B: Bike>(scenario: &Scenario, kind: ModelKind, bike: &B) -> Result<ModelRun> {
    let start = std::time::Instant::now();
    let o = TrimOptions::default();
    let trim = steady_turn(bike, scenario.turn.speed, scenario.turn.roll, &o)?;
    let law = scenario.law(trim.reference());
    let mut settings = scenario.settings();
    for &a in &scenario.run.report_angles {
        settings.thresholds.push(Threshold {
            name: passing_key(a),
            signal: EventSignal::AbsState(PHI),
            level: a,
            terminal: false,
        });
    }
    let traj = simulate(bike, &trim.x, [0.0; 3], &law, &settings)?;
    let compute_s = start.elapsed().as_secs_f64();
    let mut run = finish(scenario, kind, bike, trim, &law, traj);
    run.summary.compute_s = compute_s;
    Ok(run)
}

fn finish<B: Bike>(
    scenario: &Scenario,
    kind: ModelKind,
    bike: &B,
    trim: TurnTrim,
    law: &LowsideLaw,
    traj: Trajectory<NX, NU>,
) -> ModelRun {
    let parts: Vec<InputParts> = (0..traj.t.len())
        .map(|k| law.parts(traj.t[k], &traj.x[k], traj.internal[k][0]))
        .collect();
    let mut table = Table::from_trajectory(bike, &traj);
    table.push(
        "tau_rider",
        "N m",
        parts.iter().map(|p| p.tau_rider).collect(),
    );
    table.push(
        "tau_lock",
        "N m",
        parts.iter().map(|p| p.tau_lock).collect(),
    );
    table.push(
        "Trw_demand",
        "N m",
        parts.iter().map(|p| p.trw_demand).collect(),
    );
    let fall = match traj.outcome {
        Outcome::Fell { t } => Some(t),
        _ => None,
    };
    let passing = scenario
        .run
        .report_angles
        .iter()
        .map(|&a| {
            let k = passing_key(a);
            let t = traj.event_time(&k);
            (k, t)
        })
        .collect();
    let fold = |f: fn(f64, f64) -> f64, init: f64, g: &dyn Fn(&SVector13) -> f64| {
        traj.x.iter().map(g).fold(init, f)
    };
    let summary = RunSummary {
        model: bike.name().to_string(),
        trim: TrimSummary {
            delta_rad: trim.delta,
            y1_mps: trim.y1,
            psid_radps: trim.psid,
            tau_nm: trim.tau,
            yr_n: trim.yr,
            yf_n: trim.yf,
        },
        fall_time_s: fall,
        passing,
        x1_at_fall_mps: fall.and_then(|_| traj.x.last().map(|x| x[X1])),
        peak_abs_yr_n: fold(f64::max, 0.0, &|x| x[YR].abs()),
        min_xr_n: fold(f64::min, f64::INFINITY, &|x| x[XR]),
        min_thrd_radps: fold(f64::min, f64::INFINITY, &|x| x[THRD]),
        max_abs_delta_rad: fold(f64::max, 0.0, &|x| x[DELTA].abs()),
        compute_s: 0.0,
    };
    ModelRun {
        kind,
        trim,
        traj,
        parts,
        table,
        summary,
    }
}

type SVector13 = nalgebra::SVector<f64, NX>;

/// Run every model of the scenario, calling `progress` after each run.
///
/// # Errors
/// The first model that cannot be trimmed or simulated.
pub fn run(scenario: &Scenario, mut progress: impl FnMut(&ModelRun)) -> Result<LowsideResult> {
    let params = scenario.load_params()?;
    let mut runs = Vec::new();
    for &kind in &scenario.models {
        let r = run_model(scenario, &params, kind)?;
        progress(&r);
        runs.push(r);
    }
    Ok(LowsideResult {
        scenario: scenario.clone(),
        runs,
    })
}

impl LowsideResult {
    /// The summary file's content.
    pub fn summary(&self) -> SummaryFile {
        SummaryFile {
            run: None,
            scenario: self.scenario.name.clone(),
            description: self.scenario.description.clone(),
            report_angles_rad: self.scenario.run.report_angles.clone(),
            runs: self.runs.iter().map(|r| r.summary.clone()).collect(),
        }
    }

    /// The summary as a text table.
    pub fn table(&self) -> String {
        let (head, rows) = table_parts(&self.summary().runs, &self.scenario.run.report_angles);
        let refs: Vec<&str> = head.iter().map(String::as_str).collect();
        let mut t = TextTable::new(&refs);
        for row in rows {
            t.row(row);
        }
        t.render()
    }
}

/// The summary table's header and rows, formatted (the terminal's and the
/// report's).
fn table_parts(runs: &[RunSummary], angles: &[f64]) -> (Vec<String>, Vec<Vec<String>>) {
    let mut head: Vec<String> = vec![
        "model".into(),
        "trim delta [deg]".into(),
        "trim tau [N m]".into(),
        "fall [s]".into(),
    ];
    for &a in angles {
        head.push(format!("|phi|={:.0} deg [s]", a.to_degrees()));
    }
    head.extend(
        [
            "x1 at fall [m/s]",
            "peak |Yr| [N]",
            "min Xr [N]",
            "min thrd [rad/s]",
            "max |delta| [deg]",
        ]
        .map(String::from),
    );
    let mut rows = Vec::new();
    for s in runs {
        let mut row = vec![
            s.model.to_string(),
            format!("{:.3}", s.trim.delta_rad.to_degrees()),
            format!("{:.3}", s.trim.tau_nm),
            opt(s.fall_time_s, 3),
        ];
        for &a in angles {
            row.push(opt(s.passing.get(&passing_key(a)).copied().flatten(), 3));
        }
        row.push(opt(s.x1_at_fall_mps, 2));
        row.push(format!("{:.0}", s.peak_abs_yr_n));
        row.push(format!("{:.0}", s.min_xr_n));
        row.push(format!("{:.2}", s.min_thrd_radps));
        row.push(format!("{:.1}", s.max_abs_delta_rad.to_degrees()));
        rows.push(row);
    }
    (head, rows)
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write the CSVs, `summary.json`, `summary.txt` and the figures into `dir`; returns
/// the paths written.
///
/// # Errors
/// A file cannot be written.
pub fn write_outputs(result: &LowsideResult, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();
    for r in &result.runs {
        let p = dir.join(format!("{}.csv", r.summary.model.to_ascii_lowercase()));
        r.table.write_csv(&p)?;
        written.push(p);
    }
    let p = dir.join("summary.txt");
    std::fs::write(&p, result.table()).map_err(io_err(&p))?;
    written.push(p);
    let before = written.len();
    for (stem, fig) in figures(result) {
        written.extend(fig.write(&dir.join(stem))?);
    }
    let inputs = crate::record::scenario_inputs(&result.scenario);
    let mut run = RunRecord::new(Kind::Lowside, inputs);
    run.add_figures(dir, &written[before..], |stem| caption(stem).to_string());
    let mut summary = result.summary();
    summary.run = Some(run);
    let p = dir.join("summary.json");
    crate::record::write_json(&p, &summary)?;
    written.push(p);
    written.push(crate::record::write_report(dir, report)?.0);
    Ok(written)
}

/// What to look for in each figure (the paper's Figs. 10-16 first).
fn caption(stem: &str) -> &'static str {
    match stem {
        "fig10_trajectory" => {
            "The paper's Fig. 10, the path: where the models part, and where each falls."
        }
        "fig11_rear_torque" => {
            "Fig. 11, the rear torque: the rider's brake (shaded), the wheel-lock guard."
        }
        "fig12_roll_yaw" => {
            "Fig. 12, roll and yaw rate: the fall, 89 deg of roll, and how S2 leaves S3 and S."
        }
        "fig13_rear_forces" => {
            "Fig. 13, the rear tyre's lateral and longitudinal forces: the lateral force lost to the brake."
        }
        "fig14_rear_slips" => "Fig. 14, the rear theoretical slips sigma_x and sigma_y.",
        "fig15_wheel_speeds" => {
            "Fig. 15, the wheel speeds: the rear wheel slowing under the brake."
        }
        "fig16_speed" => "Fig. 16, the forward speed.",
        "steer" => {
            "Steering angle and torque: the front runs to the lock before the roll diverges."
        }
        "front_slip" => {
            "The front tyre's equivalent slip angle: past about 11 deg it is at its peak force."
        }
        _ => "",
    }
}

/// The lowside as one page, from its `summary.json` (`file`) and the figures
/// in `dir`: what was run, the summary table, the figures. Also returns the
/// figures that were missing.
pub fn report(dir: &Path, run: &RunRecord, file: SummaryFile) -> (Page, Vec<String>) {
    let mut p = Page::new(&format!("Lowside: {}", file.scenario));
    crate::record::what_was_run(
        &mut p,
        run,
        vec![vec![
            "scenario".into(),
            format!("{}: {}", file.scenario, file.description),
        ]],
    );
    p.heading("Summary");
    p.paragraph("Each model from its own steady turn; the fall is |phi| reaching the scenario's fall angle.");
    let (head, rows) = table_parts(&file.runs, &file.report_angles_rad);
    let refs: Vec<&str> = head.iter().map(String::as_str).collect();
    p.table(&refs, &rows);
    p.heading("Figures");
    let missing = crate::record::figures(&mut p, dir, &run.figures, |_| true);
    (p, missing)
}

/// Palette index per model, the same in every figure.
fn color(kind: ModelKind) -> usize {
    match kind {
        ModelKind::S2 => 0,
        ModelKind::S3 => 1,
        ModelKind::S => 2,
        ModelKind::S1 => 3,
        ModelKind::Benchmark => 4,
        ModelKind::Sharp1971 => 5,
    }
}

/// The figures of the paper's Figs. 10-16, all models overlaid.
pub fn figures(result: &LowsideResult) -> Vec<(&'static str, Figure)> {
    let runs = &result.runs;
    let brake = {
        let b = &result.scenario.brake;
        let active: Vec<f64> = b
            .times
            .iter()
            .zip(b.times.iter().skip(1))
            .zip(b.torques.iter().zip(b.torques.iter().skip(1)))
            .filter(|(_, (a, c))| **a != 0.0 || **c != 0.0)
            .flat_map(|((t0, t1), _)| [*t0, *t1])
            .collect();
        match (active.first(), active.last()) {
            (Some(a), Some(b)) => Some((*a, *b)),
            _ => None,
        }
    };
    let time_panel = |label: &str, f: &dyn Fn(&ModelRun) -> Vec<f64>| {
        let mut p = Panel::new(label);
        if let Some((a, b)) = brake {
            p = p.band(a, b);
        }
        for r in runs {
            p = p.series(
                Series::new(r.summary.model.as_str(), r.traj.t.clone(), f(r)).color(color(r.kind)),
            );
        }
        p
    };
    let col = |name: &'static str| {
        move |r: &ModelRun| r.table.get(name).map(<[f64]>::to_vec).unwrap_or_default()
    };
    let deg = |name: &'static str| {
        move |r: &ModelRun| {
            r.table
                .get(name)
                .map(|v| v.iter().map(|x| x.to_degrees()).collect())
                .unwrap_or_default()
        }
    };
    let name = &result.scenario.name;
    let t_label = "time [s] (shaded: braking)";
    let mut figs = Vec::new();

    // Seen from above: SAE's Y points right, so -Y is up and a left turn turns left.
    let mut traj = Panel::new("-Y [m] (to the left)");
    for r in runs {
        let left: Vec<f64> = col("Y")(r).iter().map(|y| -y).collect();
        traj = traj
            .series(Series::new(r.summary.model.as_str(), col("X")(r), left).color(color(r.kind)));
    }
    let mut fig = Figure::new(
        format!("{name}: trajectory of A (Fig. 10)"),
        "X [m] (seen from above)",
    )
    .panel(traj)
    .equal_aspect();
    fig.panel_height = 700;
    figs.push(("fig10_trajectory", fig));

    let torque = time_panel("rear torque Trw [N m]", &col("Trw")).series(
        Series::new(
            "demand",
            runs.first().map(|r| r.traj.t.clone()).unwrap_or_default(),
            runs.first()
                .map(|r| col("Trw_demand")(r))
                .unwrap_or_default(),
        )
        .color(6)
        .dashed(),
    );
    figs.push((
        "fig11_rear_torque",
        Figure::new(format!("{name}: rear wheel torque (Fig. 11)"), t_label).panel(torque),
    ));
    figs.push((
        "fig12_roll_yaw",
        Figure::new(format!("{name}: roll and yaw (Fig. 12)"), t_label)
            .panel(time_panel("roll phi [deg]", &deg("phi")))
            .panel(time_panel("yaw psi [deg]", &deg("psi"))),
    ));
    figs.push((
        "fig13_rear_forces",
        Figure::new(format!("{name}: rear tyre forces (Fig. 13)"), t_label)
            .panel(time_panel("lateral Yr [N]", &col("Yr")))
            .panel(time_panel("longitudinal Xr [N]", &col("Xr"))),
    ));
    figs.push((
        "fig14_rear_slips",
        Figure::new(format!("{name}: rear theoretical slips (Fig. 14)"), t_label)
            .panel(time_panel("sigma_x rear [-]", &col("sigma_x_r")))
            .panel(time_panel("sigma_y rear [-]", &col("sigma_y_r"))),
    ));
    figs.push((
        "fig15_wheel_speeds",
        Figure::new(format!("{name}: wheel spin rates (Fig. 15)"), t_label)
            .panel(time_panel("rear thrd [rad/s]", &col("thrd")))
            .panel(time_panel("front thfd [rad/s]", &col("thfd"))),
    ));
    figs.push((
        "fig16_speed",
        Figure::new(format!("{name}: forward speed (Fig. 16)"), t_label)
            .panel(time_panel("x1 [m/s]", &col("x1"))),
    ));
    figs.push((
        "steer",
        Figure::new(format!("{name}: steering"), t_label)
            .panel(time_panel("steer delta [deg]", &deg("delta")))
            .panel(time_panel("steering torque tau [N m]", &col("tau"))),
    ));
    figs.push((
        "front_slip",
        Figure::new(format!("{name}: front tyre"), t_label)
            .panel(time_panel("front alpha_eq [deg]", &deg("alpha_eq_f")))
            .panel(time_panel("front utilization [-]", &col("util_f"))),
    ));
    figs
}
