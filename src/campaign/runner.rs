//! Running a campaign: every case x plant x controller on a rayon pool, each
//! finished row appended to `results.jsonl` at once (flushed), `--resume`
//! skipping the rows already there, results ordered by case whatever the thread
//! count.

use super::{Campaign, CampaignController, Setup};
use crate::error::{Error, Result};
use crate::mpc::summarize;
use indicatif::{ProgressBar, ProgressStyle};
use motodyn_control::ControlError;
use motodyn_control::closed_loop::{ClosedLoopRun, run_believing};
use motodyn_control::estimator::Knowledge;
use motodyn_linearize::LinearizeError;
use motodyn_model::ModelKind;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// What happened to the bike in a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// It stayed up: no fall, the roll within the scenario's band of the turn's
    /// throughout and back within 5 deg of it at the end.
    Held,
    /// It fell (`fall_time_s` says when).
    Fall,
    /// No fall, but the roll left the band or did not come back.
    NearFall,
    /// No fall and no near fall, but it lost its grip: slid sideways past
    /// `run.max_sideslip`, or the front tyre passed its peak slip angle
    /// (`slide` says which, `slide_time_s` when).
    Slide,
    /// The plant has no steady turn at the case's speed and roll.
    NoTurn,
    /// The simulation or the controller failed (`status`, `cause` and `error`
    /// say which and why).
    Error,
}

impl Outcome {
    /// The name in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Held => "held",
            Self::Fall => "fall",
            Self::NearFall => "near_fall",
            Self::Slide => "slide",
            Self::NoTurn => "no_turn",
            Self::Error => "error",
        }
    }
}

/// How a row's run ended, as a program sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The run went to its end or to a fall.
    Ok,
    /// The plant has no steady turn at the case's speed and roll.
    NoTurn,
    /// The simulation failed.
    SimError,
    /// The controller failed.
    ControllerError,
}

impl Status {
    /// The name in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::NoTurn => "no_turn",
            Self::SimError => "sim_error",
            Self::ControllerError => "controller_error",
        }
    }
}

/// Where a closed-loop run's time went (s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ComputeParts {
    /// The controller's steps (linearization, QP data and solve, for the MPC).
    pub controller_s: f64,
    /// Of which the QP solves.
    pub qp_s: f64,
    /// The estimator's updates.
    pub filter_s: f64,
    /// The whole run: trim, plant integration, sensors, loop, controller, filter.
    pub run_s: f64,
}

impl ComputeParts {
    /// From a run's own timings.
    pub fn of(run: &ClosedLoopRun) -> Self {
        Self {
            // (+ 0.0: an empty f64 sum is -0.0.)
            controller_s: run.step_times.iter().sum::<f64>() + 0.0,
            qp_s: run
                .solver
                .as_ref()
                .map_or(0.0, |s| s.solve_times.iter().sum::<f64>() + 0.0),
            filter_s: run.estimator_times.iter().sum::<f64>() + 0.0,
            run_s: run.compute_s,
        }
    }

    /// The trim, the plant's integration, the sensors and the loop: what is not
    /// the controller or the filter.
    pub fn plant_s(&self) -> f64 {
        (self.run_s - self.controller_s - self.filter_s).max(0.0)
    }
}

/// One case x plant x controller: a line of `results.jsonl` and a row of
/// `results.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Case index.
    pub case: usize,
    /// The axis values, by path.
    pub values: BTreeMap<String, f64>,
    /// Plant ("S", "S3").
    pub plant: String,
    /// Controller label.
    pub controller: String,
    /// What happened to the bike: held, fall, near_fall, slide, no_turn or
    /// error.
    pub outcome: Outcome,
    /// How the run ended: ok (to its end or a fall), no_turn, sim_error or
    /// controller_error.
    pub status: Status,
    /// The error, if it failed.
    pub error: Option<String>,
    /// The failure's typed cause, as the summary counts it ([`cause`]): null
    /// for an `ok` row.
    #[serde(default)]
    pub cause: Option<String>,
    /// The cap (N m): a fixed cap's, or the best cap found.
    pub cap_nm: Option<f64>,
    /// Fall time (s), null if none.
    pub fall_time_s: Option<f64>,
    /// No fall, but the roll left the turn's by more than `run.max_roll_deviation`
    /// or did not come back within 5 deg of it (null if the run failed).
    #[serde(default)]
    pub near_fall: Option<bool>,
    /// Largest |phi - the turn's roll| (deg).
    #[serde(default)]
    pub max_roll_deviation_deg: Option<f64>,
    /// How a run that kept its roll slid: `sideslip` or `front_past_peak`
    /// (null if it did not, or fell or nearly fell first).
    #[serde(default)]
    pub slide: Option<String>,
    /// When it first slid (s).
    #[serde(default)]
    pub slide_time_s: Option<f64>,
    /// The largest sideslip of the rear frame beyond the turn's own,
    /// `atan(|y1 - y1(0)| / x1(0))` (deg), what
    /// `run.max_sideslip` bounds.
    #[serde(default)]
    pub peak_sideslip_deg: Option<f64>,
    /// It fell before the rider started braking.
    #[serde(default)]
    pub fell_before_braking: Option<bool>,
    /// RMS of the estimated minus the true roll (deg; null with the full state).
    #[serde(default)]
    pub roll_error_rms_deg: Option<f64>,
    /// Largest |estimated - true roll| (deg).
    #[serde(default)]
    pub roll_error_max_deg: Option<f64>,
    /// Relative error of the friction estimate 0.5 s after |lambda_r| first
    /// passed half its peak-force slip (null if it never did, or no estimate).
    #[serde(default)]
    pub friction_error_after_slip: Option<f64>,
    /// Applied over demanded brake impulse in the braking window.
    pub brake_impulse_ratio: Option<f64>,
    /// Largest |phi| (deg).
    pub peak_abs_phi_deg: Option<f64>,
    /// Largest |alpha_eq| of the front tyre (deg).
    pub peak_abs_alpha_eq_front_deg: Option<f64>,
    /// Largest |sigma_x| of the rear tyre.
    pub peak_abs_sigma_x_rear: Option<f64>,
    /// Forward speed at the end (m/s).
    pub x1_end_mps: Option<f64>,
    /// The speed the braking took off (m/s): the forward speed at the start of
    /// braking minus at the end of the run (or the fall).
    #[serde(default)]
    pub speed_drop_mps: Option<f64>,
    /// Its speed drop over the limit's in the same case and plant, for every
    /// controller but the limit in a campaign with one: 0 where it fell,
    /// nearly fell or slid (its braking came with a crash), null where the limit has
    /// no held run or this row none (no turn, an error). Derived from the rows
    /// ([`fill_fractions`]), not logged in `results.jsonl`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fraction_of_limit: Option<f64>,
    /// Controller step time, median (ms).
    pub step_median_ms: Option<f64>,
    /// Controller step time, 99th percentile (ms).
    pub step_p99_ms: Option<f64>,
    /// Controller step time, largest (ms).
    pub step_max_ms: Option<f64>,
    /// Commands the loop clamped.
    pub clamps: Option<usize>,
    /// The QP solver's statuses over the run's steps, by name (null for a
    /// controller without a QP).
    #[serde(default)]
    pub qp_statuses: Option<BTreeMap<String, usize>>,
    /// Steps where the controller applied its fallback (the previous plan
    /// shifted, or the rider's demand) instead of the QP's solution.
    #[serde(default)]
    pub fallbacks: Option<usize>,
    /// Closed-loop runs the best cap's search made (null for the other
    /// controllers); in `results.jsonl`, not in `results.csv`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cap_runs: Option<usize>,
    /// Where the run's time went (s; in `results.jsonl`, not in `results.csv`):
    /// the controller's steps, of which its QP solves, and the estimator's
    /// updates; the rest of `compute_s` is the trim, the plant's integration, the
    /// sensors and the loop. For the best cap, its chosen run's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<ComputeParts>,
    /// The limit's solve (the `limit` controller only; in `results.jsonl`):
    /// the optimal control problem's speed drop, its bound, the solver's
    /// status, iterations, KKT residual, largest violation and time. The row's
    /// own figures are those of its controls ridden again in the closed loop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<Box<crate::optimal::LimitSummary>>,
    /// Wall time of the trim and simulation (s), no output writing.
    pub compute_s: f64,
}

impl Row {
    /// Whether the bike stayed up.
    pub fn held(&self) -> bool {
        self.outcome == Outcome::Held
    }
    /// Whether the bike nearly fell.
    pub fn nearly_fell(&self) -> bool {
        self.outcome == Outcome::NearFall
    }
    /// Whether the bike fell.
    pub fn fell(&self) -> bool {
        self.outcome == Outcome::Fall
    }
    /// Whether it slid (kept its roll, lost its grip).
    pub fn slid(&self) -> bool {
        self.outcome == Outcome::Slide
    }
}

/// Past this many degrees off the turn's roll at the last control step a
/// failed simulation is one in a fall under way (the scenario's near-fall
/// band, `run.max_roll_deviation`, is the campaign's measure of a ride gone).
fn in_a_fall(off_turn_deg: f64, max_roll_deviation: f64) -> bool {
    off_turn_deg > max_roll_deviation.to_degrees()
}

/// A failure's typed cause: a short name the summary counts, from the error's
/// variant. A simulation that failed in a fall under way (the roll beyond the
/// scenario's near-fall band off the turn's at the last control step) gets
/// `_in_a_fall` after its cause.
pub fn cause(e: &ControlError, max_roll_deviation: f64) -> String {
    use motodyn_model::ModelError as M;
    fn model(e: &M) -> &'static str {
        match e {
            M::StepSizeTooSmall { .. } => "step_size_too_small",
            M::StepBudget { .. } => "step_budget",
            M::NonFiniteState { .. } | M::NonFiniteInput { .. } => "non_finite_state",
            M::NonFiniteJacobian { .. } => "non_finite_jacobian",
            M::Singular { .. } => "singular_mass_matrix",
            M::InFile { source, .. } => model(source),
            _ => "model_error",
        }
    }
    match e {
        ControlError::Plant {
            off_turn_deg,
            source,
            ..
        } => {
            let m = model(source);
            if in_a_fall(*off_turn_deg, max_roll_deviation) {
                format!("{m}_in_a_fall")
            } else {
                m.to_string()
            }
        }
        ControlError::Model(m) | ControlError::Linearize(LinearizeError::Model(m)) => {
            model(m).into()
        }
        ControlError::Linearize(LinearizeError::NoSuchTurn { .. }) => "no_steady_turn".into(),
        ControlError::Linearize(LinearizeError::NotConverged { .. }) => "trim_not_converged".into(),
        ControlError::Linearize(LinearizeError::InvalidInput { .. }) => "invalid_trim_input".into(),
        ControlError::Solver(_) => "qp_solver".into(),
        ControlError::Riccati { .. } => "riccati".into(),
        ControlError::ControllerReset { .. } => "controller_reset".into(),
        ControlError::ControllerStep { .. } => "controller_step".into(),
        ControlError::Estimator { .. } => "estimator".into(),
        ControlError::BadCommand { .. } => "bad_command".into(),
        ControlError::InvalidSetting { .. } => "invalid_setting".into(),
        ControlError::InFile { source, .. } => cause(source, max_roll_deviation),
        ControlError::Dimension { .. } | ControlError::Io { .. } | ControlError::Parse { .. } => {
            "input".into()
        }
    }
}

/// A failed row's status and typed cause: a controller's as [`cause`] names it;
/// the limit's no turn as `no_steady_turn`, its unsolved problem as
/// `limit_<IPOPT status>` (`limit` where the solver gave none).
fn failure(e: &Error, max_roll_deviation: f64) -> (Status, String) {
    use motodyn_linearize::LinearizeError as L;
    match e {
        Error::Mpc(c) => (classify(c), cause(c, max_roll_deviation)),
        Error::Linearize(L::NoSuchTurn { .. } | L::NotConverged { .. }) => {
            (Status::NoTurn, "no_steady_turn".into())
        }
        Error::Limit { status, .. } => (
            Status::ControllerError,
            status
                .as_ref()
                .map_or_else(|| "limit".into(), |s| format!("limit_{s}")),
        ),
        _ => (Status::SimError, "model_error".into()),
    }
}

fn classify(e: &ControlError) -> Status {
    match e {
        ControlError::Linearize(
            LinearizeError::NoSuchTurn { .. } | LinearizeError::NotConverged { .. },
        ) => Status::NoTurn,
        ControlError::ControllerReset { .. }
        | ControlError::ControllerStep { .. }
        | ControlError::BadCommand { .. }
        | ControlError::Estimator { .. }
        | ControlError::Riccati { .. }
        | ControlError::Solver(_) => Status::ControllerError,
        _ => Status::SimError,
    }
}

fn row_of(
    base: (usize, &BTreeMap<String, f64>, ModelKind, &str, f64),
    result: Result<Ran>,
    compute_s: f64,
) -> Row {
    let (case, values, plant, label, max_roll_deviation) = base;
    let mut row = Row {
        case,
        values: values.clone(),
        plant: format!("{plant:?}"),
        controller: label.to_string(),
        outcome: Outcome::Held,
        status: Status::Ok,
        error: None,
        cause: None,
        cap_nm: None,
        fall_time_s: None,
        near_fall: None,
        slide: None,
        slide_time_s: None,
        peak_sideslip_deg: None,
        max_roll_deviation_deg: None,
        fell_before_braking: None,
        roll_error_rms_deg: None,
        roll_error_max_deg: None,
        friction_error_after_slip: None,
        brake_impulse_ratio: None,
        peak_abs_phi_deg: None,
        peak_abs_alpha_eq_front_deg: None,
        peak_abs_sigma_x_rear: None,
        x1_end_mps: None,
        speed_drop_mps: None,
        fraction_of_limit: None,
        step_median_ms: None,
        step_p99_ms: None,
        step_max_ms: None,
        clamps: None,
        qp_statuses: None,
        fallbacks: None,
        cap_runs: None,
        parts: None,
        limit: None,
        compute_s,
    };
    match result {
        Err(e) => {
            let (status, why) = failure(&e, max_roll_deviation);
            row.status = status;
            row.outcome = if row.status == Status::NoTurn {
                Outcome::NoTurn
            } else {
                Outcome::Error
            };
            row.cause = Some(why);
            row.error = Some(e.to_string());
        }
        Ok(Ran {
            run,
            cap,
            cap_runs,
            limit,
        }) => {
            row.limit = limit;
            let s = summarize(&run, None, cap);
            row.cap_nm = cap;
            row.cap_runs = cap_runs;
            row.fall_time_s = s.fall_time_s;
            row.near_fall = Some(s.near_fall);
            row.slide = run.slide.map(|s| s.kind.name().to_string());
            row.slide_time_s = run.slide.map(|s| s.time);
            row.peak_sideslip_deg = Some(run.peak_sideslip.to_degrees());
            row.max_roll_deviation_deg = Some(s.max_roll_deviation_deg);
            row.fell_before_braking = Some(run.fell_before_braking());
            row.roll_error_rms_deg = s.estimate.map(|e| e.roll_error_rms_deg);
            row.roll_error_max_deg = s.estimate.map(|e| e.roll_error_max_deg);
            row.friction_error_after_slip = s.estimate.and_then(|e| e.friction_error_after_slip);
            row.brake_impulse_ratio = s.brake_impulse_ratio;
            row.peak_abs_phi_deg = Some(s.peak_abs_phi_deg);
            row.peak_abs_alpha_eq_front_deg = Some(s.peak_abs_alpha_eq_front_deg);
            row.peak_abs_sigma_x_rear = Some(s.peak_abs_sigma_x_rear);
            row.x1_end_mps = Some(s.x1_end_mps);
            row.speed_drop_mps = s.speed_drop_mps;
            row.outcome = if s.fall_time_s.is_some() {
                Outcome::Fall
            } else if s.near_fall {
                Outcome::NearFall
            } else if run.slide.is_some() {
                Outcome::Slide
            } else {
                Outcome::Held
            };
            row.step_median_ms = s.step_ms.map(|m| m.median);
            row.step_p99_ms = s.step_ms.map(|m| m.p99);
            row.step_max_ms = s.step_ms.map(|m| m.max);
            row.clamps = Some(s.clamps.total());
            row.qp_statuses = s.qp_status_counts;
            row.fallbacks = s.fallbacks;
            row.parts = Some(ComputeParts::of(&run));
        }
    }
    row
}

/// Run one controller of the campaign on one plant in one case's scenario.
/// A controller's run in a case: the run, the cap (a fixed cap's, or the best
/// cap found), the best cap's search runs, the limit's solve.
struct Ran {
    run: ClosedLoopRun,
    cap: Option<f64>,
    cap_runs: Option<usize>,
    limit: Option<Box<crate::optimal::LimitSummary>>,
}

impl Ran {
    fn of(run: ClosedLoopRun, cap: Option<f64>) -> Self {
        Self {
            run,
            cap,
            cap_runs: None,
            limit: None,
        }
    }
}

fn run_controller(setup: &Setup, plant: ModelKind, controller: &CampaignController) -> Result<Ran> {
    let (scenario, truth, nominal) = (&setup.scenario, &setup.plant, &setup.nominal);
    match controller {
        CampaignController::Builtin(kind) => {
            let cap = match kind.as_ref() {
                motodyn_mpc::builtin::ControllerKind::FixedCap(c) => Some(*c),
                _ => None,
            };
            // With the estimator its settings name (the full state without one).
            Ok(Ran::of(kind.run(scenario, truth, nominal, plant)?, cap))
        }
        CampaignController::Oracle(kind) => {
            // The plant's own parameters, no [controller] section: it is told
            // the truth.
            let mut omniscient = scenario.clone();
            omniscient.controller = None;
            Ok(Ran::of(kind.run(&omniscient, truth, truth, plant)?, None))
        }
        CampaignController::Custom(make) => Ok(Ran::of(
            run_believing(
                scenario,
                truth,
                nominal,
                plant,
                &mut make(),
                Knowledge::FullState,
            )?,
            None,
        )),
        CampaignController::Limit(opts) => {
            // Full knowledge in advance: the plant's true parameters.
            let (summary, run) = crate::optimal::case_limit(scenario, truth, plant, opts)?;
            Ok(Ran {
                limit: Some(Box::new(summary)),
                ..Ran::of(run, None)
            })
        }
        CampaignController::BestCap(caps) => {
            // The largest cap that does not fall; if every cap falls, the
            // smallest cap's run. It knows the truth: it is chosen in hindsight.
            let found = caps.search(scenario, truth, plant)?;
            let runs = Some(found.runs);
            let (run, cap) = match (found.best, found.smallest_falling) {
                (Some((c, r)), _) => (r, Some(c)),
                (None, Some((_, r))) => (r, None),
                (None, None) => {
                    return Err(ControlError::InvalidSetting {
                        field: "best_cap.caps",
                        value: f64::NAN,
                        rule: "list at least one cap",
                    }
                    .into());
                }
            };
            Ok(Ran {
                cap_runs: runs,
                ..Ran::of(run, cap)
            })
        }
    }
}

/// The rows of one case: every plant x controller, in order. Runs in this thread.
///
/// # Errors
/// `case` out of range.
pub fn run_case(c: &Campaign, case: usize) -> Result<Vec<Row>> {
    let units: Vec<(usize, usize)> = (0..c.file.plants.len())
        .flat_map(|p| (0..c.controllers.len()).map(move |k| (p, k)))
        .collect();
    let mut rows = units
        .into_iter()
        .map(|(p, k)| run_unit(c, case, p, k))
        .collect::<Result<Vec<Row>>>()?;
    fill_fractions(c, &mut rows);
    Ok(rows)
}

fn run_unit(c: &Campaign, case: usize, p: usize, k: usize) -> Result<Row> {
    let setup = c.case(case)?;
    let plant = c.file.plants[p];
    let (label, ctrl) = &c.controllers[k];
    let values: BTreeMap<String, f64> = c
        .axis_paths()
        .into_iter()
        .map(String::from)
        .zip(c.cases[case].iter().copied())
        .collect();
    let start = Instant::now();
    // A limit's error names the campaign's case, not only the base scenario.
    let result = run_controller(&setup, plant, ctrl).map_err(|e| match e {
        Error::Limit {
            case: posed,
            status,
            message,
        } => Error::Limit {
            case: format!("case {case} of `{}` ({posed})", c.file.name),
            status,
            message,
        },
        e => e,
    });
    Ok(row_of(
        (
            case,
            &values,
            plant,
            label,
            setup.scenario.run.max_roll_deviation,
        ),
        result,
        start.elapsed().as_secs_f64(),
    ))
}

/// Options of [`run`].
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Threads (default: all cores).
    pub threads: Option<usize>,
    /// Skip the rows already in `results.jsonl`.
    pub resume: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Set to stop: no run starts after it is set; the runs under way finish
    /// and are logged, then [`run`] returns [`Error::Interrupted`] (the
    /// command line sets it on Ctrl-C).
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What is recorded of a campaign in its output directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Marker {
    name: String,
    origin: String,
    hash: String,
    cases: usize,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Check the output directory before any run: create it, and refuse one that
/// holds something else than this campaign (or, with `resume`, anything but this
/// campaign unchanged). Returns the rows already done (with `resume`).
///
/// # Errors
/// [`Error::OutDir`] saying what is wrong, [`Error::Io`].
pub fn prepare_out(c: &Campaign, out: &Path, resume: bool) -> Result<Vec<Row>> {
    let marker_path = out.join("campaign.json");
    let bad = |message: String| Error::OutDir {
        path: out.display().to_string(),
        message,
    };
    let existing: Option<Marker> = std::fs::read_to_string(&marker_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    if out.exists() && !out.is_dir() {
        return Err(bad("exists and is not a directory".into()));
    }
    let empty = !out.exists() || std::fs::read_dir(out).map_err(io(out))?.next().is_none();
    match (&existing, resume) {
        (Some(m), true) if m.hash != c.hash => {
            return Err(bad(format!(
                "holds campaign `{}` from {} with another file hash: the campaign file changed since; \
                 run without --resume into a new directory",
                m.name, m.origin
            )));
        }
        (None, true) if !empty => {
            return Err(bad(
                "holds something other than a campaign: nothing to resume".into(),
            ));
        }
        (Some(m), false) if m.hash != c.hash => {
            return Err(bad(format!(
                "holds another campaign (`{}` from {}); use a new directory",
                m.name, m.origin
            )));
        }
        (None, false) if !empty => {
            return Err(bad(
                "holds something other than this campaign; use a new or empty directory".into(),
            ));
        }
        _ => {}
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let marker = Marker {
        name: c.file.name.clone(),
        origin: c.origin.clone(),
        hash: c.hash.clone(),
        cases: c.cases.len(),
    };
    let text = serde_json::to_string_pretty(&marker).map_err(|e| bad(e.to_string()))?;
    std::fs::write(&marker_path, text + "\n").map_err(io(&marker_path))?;
    let jsonl = out.join("results.jsonl");
    if !resume {
        std::fs::write(&jsonl, "").map_err(io(&jsonl))?;
        return Ok(Vec::new());
    }
    // A line cut short by an interruption does not parse and is run again.
    let text = std::fs::read_to_string(&jsonl).unwrap_or_default();
    let mut seen = HashSet::new();
    let mut rows = Vec::new();
    for line in text.lines() {
        if let Ok(r) = serde_json::from_str::<Row>(line)
            && r.case < c.cases.len()
            && seen.insert((r.case, r.plant.clone(), r.controller.clone()))
        {
            rows.push(r);
        }
    }
    // Rewrite the log without the cut line, so that appends start on a new line.
    let mut clean = String::new();
    for r in &rows {
        clean.push_str(&serde_json::to_string(r).map_err(|e| bad(e.to_string()))?);
        clean.push('\n');
    }
    std::fs::write(&jsonl, clean).map_err(io(&jsonl))?;
    Ok(rows)
}

/// Run the campaign into `out`: rows appended to `results.jsonl` as they finish;
/// returns all rows ordered by case, plant and controller.
///
/// # Errors
/// The output directory cannot be used or written; a thread pool cannot start.
pub fn run(c: &Campaign, out: &Path, opts: Options) -> Result<Vec<Row>> {
    let done = prepare_out(c, out, opts.resume)?;
    let key = |r: &Row| (r.case, r.plant.clone(), r.controller.clone());
    let have: HashSet<_> = done.iter().map(key).collect();
    let mut units = Vec::new();
    for case in 0..c.cases.len() {
        for (p, plant) in c.file.plants.iter().enumerate() {
            for (k, (label, _)) in c.controllers.iter().enumerate() {
                if !have.contains(&(case, format!("{plant:?}"), label.clone())) {
                    units.push((case, p, k));
                }
            }
        }
    }
    let jsonl = out.join("results.jsonl");
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(&jsonl)
        .map_err(io(&jsonl))?;
    let log = Mutex::new(file);
    let bar = if opts.progress {
        let b = ProgressBar::new(units.len() as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs, {per_sec}, {elapsed} elapsed, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let falls = AtomicUsize::new(0);
    let failures = AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::OutDir {
            path: out.display().to_string(),
            message: format!("cannot start the thread pool: {e}"),
        })?;
    let stopped = || opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst));
    let finish = |row: Option<Result<Row>>| -> Option<Result<Row>> {
        let row = match row? {
            Ok(r) => log_row(&log, &jsonl, r),
            Err(e) => return Some(Err(e)),
        };
        let row = match row {
            Ok(r) => r,
            Err(e) => return Some(Err(e)),
        };
        if row.fell() {
            falls.fetch_add(1, Ordering::Relaxed);
        }
        if row.status != super::runner::Status::Ok {
            failures.fetch_add(1, Ordering::Relaxed);
        }
        bar.set_message(format!(
            "falls {}, not ok {}",
            falls.load(Ordering::Relaxed),
            failures.load(Ordering::Relaxed)
        ));
        bar.inc(1);
        Some(Ok(row))
    };
    // The limit's units go one at a time from this thread, each solve's
    // shooting maps spread over the pool: IPOPT solves one problem at a time
    // in a process (its linear solver keeps global state), and a pool worker
    // waiting for the solver would neither help the solve under way nor be
    // safe (a worker that holds it may pick up, while it waits for its own
    // maps, a queued unit that asks for it again).
    let is_limit = |k: usize| matches!(c.controllers[k].1, CampaignController::Limit(_));
    let (limits, others): (Vec<_>, Vec<_>) = units.iter().partition(|u| is_limit(u.2));
    let mut fresh: Vec<Option<Result<Row>>> = pool.install(|| {
        others
            .par_iter()
            .map(|&&(case, p, k)| {
                if stopped() {
                    return None;
                }
                finish(Some(run_unit(c, case, p, k)))
            })
            .collect()
    });
    for &(case, p, k) in limits {
        if stopped() {
            fresh.push(None);
            continue;
        }
        fresh.push(finish(Some(pool.install(|| run_unit(c, case, p, k)))));
    }
    bar.finish_and_clear();
    let total = done.len() + units.len();
    let mut rows = done;
    let mut skipped = 0;
    for r in fresh {
        match r {
            Some(r) => rows.push(r?),
            None => skipped += 1,
        }
    }
    if skipped > 0 {
        return Err(Error::Interrupted {
            done: rows.len(),
            total,
            path: jsonl.display().to_string(),
        });
    }
    sort_rows(c, &mut rows);
    Ok(rows)
}

/// Append a row to the log, as one line, flushed.
fn log_row(log: &Mutex<std::fs::File>, jsonl: &Path, row: Row) -> Result<Row> {
    let line = serde_json::to_string(&row).map_err(|e| Error::OutDir {
        path: jsonl.display().to_string(),
        message: e.to_string(),
    })? + "\n";
    let mut f = log.lock().unwrap_or_else(|e| e.into_inner());
    f.write_all(line.as_bytes())
        .and_then(|()| f.flush())
        .map_err(|source| Error::Io {
            path: format!(
                "{} (the rows before this one are kept; --resume runs the rest)",
                jsonl.display()
            ),
            source,
        })?;
    Ok(row)
}

/// Put rows in the campaign's order: by case, then plant, then controller as the
/// file lists them (the order of `results.csv`), and derive their
/// `fraction_of_limit` ([`fill_fractions`]).
pub fn sort_rows(c: &Campaign, rows: &mut [Row]) {
    fill_fractions(c, rows);
    rows.sort_by_key(|r| {
        let p = c
            .file
            .plants
            .iter()
            .position(|k| format!("{k:?}") == r.plant);
        let k = c.controllers.iter().position(|(l, _)| *l == r.controller);
        (r.case, p.unwrap_or(usize::MAX), k.unwrap_or(usize::MAX))
    });
}

/// The campaign's limit controller's label, if it has one.
pub fn limit_label(c: &Campaign) -> Option<&str> {
    c.controllers
        .iter()
        .find(|(_, k)| matches!(k, CampaignController::Limit(_)))
        .map(|(l, _)| l.as_str())
}

/// Set every row's `fraction_of_limit`: its speed drop over the limit's row's
/// in the same case and plant where the limit's run held with a positive speed
/// drop; 0 for a row that fell or nearly fell there; null otherwise (no
/// limit, the limit's row failed, this row has no run).
pub fn fill_fractions(c: &Campaign, rows: &mut [Row]) {
    let Some(label) = limit_label(c) else {
        return;
    };
    let limits: BTreeMap<(usize, String), f64> = rows
        .iter()
        .filter(|r| r.controller == label && r.held())
        .filter_map(|r| {
            r.speed_drop_mps
                .filter(|d| *d > 0.0)
                .map(|d| ((r.case, r.plant.clone()), d))
        })
        .collect();
    for r in rows.iter_mut() {
        r.fraction_of_limit = if r.controller == label {
            None
        } else {
            limits
                .get(&(r.case, r.plant.clone()))
                .and_then(|l| match r.outcome {
                    Outcome::Held => r.speed_drop_mps.map(|d| d / l),
                    Outcome::Fall | Outcome::NearFall | Outcome::Slide => Some(0.0),
                    Outcome::NoTurn | Outcome::Error => None,
                })
        };
    }
}

/// One case of a campaign run with every plant and controller, as the
/// controller study (`motodyn mpc`) writes its runs: the drill-down from a map
/// cell or a row to what happened. Each entry's summary is named by the
/// controller's campaign label (so `mpc_oracle` and `mpc_ekf` get files of
/// their own); the best cap's entry is its best cap's run (or, if every cap
/// falls, the smallest cap's).
///
/// # Errors
/// `case` out of range; a controller's run fails (the error names it).
pub fn case_entries(c: &Campaign, case: usize) -> Result<(Setup, Vec<crate::mpc::Entry>)> {
    let setup = c.case(case)?;
    let mut entries = Vec::new();
    for &plant in &c.file.plants {
        for (label, ctrl) in &c.controllers {
            let Ran { run, cap, .. } =
                run_controller(&setup, plant, ctrl).map_err(|e| Error::Campaign {
                    path: c.origin.clone(),
                    field: format!("case {case}, {label} on {plant:?}"),
                    message: e.to_string(),
                })?;
            let model = match ctrl {
                CampaignController::Builtin(k) | CampaignController::Oracle(k) => {
                    match k.as_ref() {
                        motodyn_mpc::builtin::ControllerKind::Mpc(s)
                        | motodyn_mpc::builtin::ControllerKind::Lqr(s, _) => {
                            Some(crate::mpc::model_name(s.mpc.prediction_model))
                        }
                        _ => None,
                    }
                }
                _ => None,
            };
            let mut summary = summarize(&run, model, cap);
            summary.controller = label.clone();
            entries.push(crate::mpc::Entry { run, summary });
        }
    }
    Ok((setup, entries))
}

/// The limit rows of another campaign's run (`motodyn campaign FILE --limit-from
/// DIR`): the same cases on the same truth, so this campaign's controllers are
/// measured against that limit without solving it again.
#[derive(Debug, Clone)]
pub struct ExternalLimit {
    /// The directory they were read from.
    pub dir: PathBuf,
    /// The rows, one per case and plant of this campaign.
    pub rows: Vec<Row>,
    /// The limit's settings as its rows show them (what the summary says it
    /// knew): the Runge-Kutta steps per period, and the starts every solve
    /// was tried from (a start in only some, the fallback, is not one).
    pub options: crate::optimal::OptimalOptions,
    /// That run's riders (outcome and speed drop by case and plant), to check
    /// the truth against.
    riders: RiderRuns,
}

/// The `rider` rows' outcome and speed drop, by case and plant.
type RiderRuns = BTreeMap<(usize, String), (Outcome, Option<f64>)>;

fn rider_runs<'a>(rows: impl IntoIterator<Item = &'a Row>) -> RiderRuns {
    rows.into_iter()
        .filter(|r| r.controller == "rider")
        .map(|r| ((r.case, r.plant.clone()), (r.outcome, r.speed_drop_mps)))
        .collect()
}

/// The label a joined limit's rows get, as a campaign's own limit has by default.
const JOINED_LIMIT: &str = "limit";

/// Read the limit of the campaign run in `dir` for the cases of `c`. The limit
/// controller's rows are those of the label whose rows carry a solve. Checked
/// before anything runs: `c` has no limit and no `limit` label of its own, and
/// `dir` has a limit row for every case and plant of `c`, with the same axis
/// values (by path).
///
/// # Errors
/// [`Error::Report`] naming the file and what does not match.
pub fn external_limit(c: &Campaign, dir: &Path) -> Result<ExternalLimit> {
    let jsonl = dir.join("results.jsonl");
    let bad = |message: String| Error::Report {
        path: jsonl.display().to_string(),
        message,
    };
    if let Some(own) = limit_label(c) {
        return Err(bad(format!(
            "campaign `{}` has a limit of its own (`{own}`); --limit-from is for one without",
            c.file.name
        )));
    }
    if c.controllers.iter().any(|(l, _)| l == JOINED_LIMIT) {
        return Err(bad(format!(
            "campaign `{}` has a controller labelled `{JOINED_LIMIT}` already",
            c.file.name
        )));
    }
    let text = std::fs::read_to_string(&jsonl).map_err(|e| bad(e.to_string()))?;
    let mut all = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let row: Row = serde_json::from_str(line)
            .map_err(|e| bad(format!("line {}: not a campaign row: {e}", i + 1)))?;
        all.push(row);
    }
    let Some(label) = all
        .iter()
        .find(|r| r.limit.is_some())
        .map(|r| r.controller.clone())
    else {
        return Err(bad(
            "no row of a limit controller (none carries a solve)".into()
        ));
    };
    let riders = rider_runs(&all);
    let mut by_key: BTreeMap<(usize, String), Row> = BTreeMap::new();
    for r in all.into_iter().filter(|r| r.controller == label) {
        by_key.entry((r.case, r.plant.clone())).or_insert(r);
    }
    let paths = c.axis_paths();
    let mut rows = Vec::new();
    for (case, values) in c.cases.iter().enumerate() {
        let mine: BTreeMap<String, f64> = paths
            .iter()
            .map(|p| p.to_string())
            .zip(values.iter().copied())
            .collect();
        for plant in &c.file.plants {
            let plant = format!("{plant:?}");
            let Some(mut r) = by_key.remove(&(case, plant.clone())) else {
                return Err(bad(format!(
                    "no `{label}` row for case {case} on plant {plant} (campaign `{}` has {} cases)",
                    c.file.name,
                    c.cases.len()
                )));
            };
            if mine != r.values {
                return Err(bad(format!(
                    "case {case}: its axis values {:?} are not this campaign's {mine:?}",
                    r.values
                )));
            }
            r.controller = JOINED_LIMIT.to_string();
            rows.push(r);
        }
    }
    let options = options_shown(&rows).map_err(bad)?;
    Ok(ExternalLimit {
        dir: dir.to_path_buf(),
        rows,
        options,
        riders,
    })
}

/// A limit's settings from its rows' solves: their substeps (one for all), and
/// the starts found in every solve's reports, in the order they were tried.
fn options_shown(rows: &[Row]) -> std::result::Result<crate::optimal::OptimalOptions, String> {
    use crate::optimal::LimitStart;
    let solves: Vec<&crate::optimal::LimitSummary> =
        rows.iter().filter_map(|r| r.limit.as_deref()).collect();
    let Some(first) = solves.first() else {
        return Err("no limit row of these cases carries a solve".into());
    };
    if let Some(other) = solves.iter().find(|s| s.substeps != first.substeps) {
        return Err(format!(
            "the limit's rows were solved with {} and {} Runge-Kutta steps per period",
            first.substeps, other.substeps
        ));
    }
    let kind = |name: &str| match name {
        "best_cap" | "smallest_falling_cap" => Some(LimitStart::BestCap),
        "mpc" => Some(LimitStart::Mpc),
        _ => None,
    };
    let starts: Vec<LimitStart> = first
        .starts
        .iter()
        .filter_map(|r| kind(&r.start))
        .filter(|k| {
            solves
                .iter()
                .all(|s| s.starts.iter().any(|r| kind(&r.start) == Some(*k)))
        })
        .collect();
    if starts.is_empty() {
        return Err("no start is common to every solve of the limit's rows".into());
    }
    Ok(crate::optimal::OptimalOptions {
        substeps: first.substeps,
        starts,
        ..Default::default()
    })
}

/// Join an [`ExternalLimit`] to this campaign's `rows` once they have run:
/// checks that both ran the same truth (where both have a `rider`, its outcome
/// the same and its speed drop equal to 1e-9 m/s in every case), then adds
/// the limit as a controller of `c` (labelled `limit`, as a campaign's own)
/// and gives every row its fraction of it ([`sort_rows`]).
///
/// # Errors
/// [`Error::Report`] naming the first case where the riders differ, or where
/// no case has a rider in both.
pub fn join_limit(c: &mut Campaign, rows: &mut Vec<Row>, limit: ExternalLimit) -> Result<()> {
    let path = limit.dir.join("results.jsonl").display().to_string();
    let mine = rider_runs(rows.iter());
    if !mine.keys().any(|k| limit.riders.contains_key(k)) {
        return Err(Error::Report {
            path,
            message: format!(
                "no case has a `rider` row in both campaign `{}` and this one: the truth cannot be checked",
                c.file.name
            ),
        });
    }
    for (key, (outcome, drop)) in &mine {
        let Some((o, d)) = limit.riders.get(key) else {
            continue;
        };
        let same_drop = match (drop, d) {
            (Some(a), Some(b)) => (a - b).abs() <= 1e-9,
            (None, None) => true,
            _ => false,
        };
        if o != outcome || !same_drop {
            return Err(Error::Report {
                path,
                message: format!(
                    "case {} on plant {}: the rider's run differs ({outcome:?}, speed drop {drop:?} m/s \
                     here; {o:?}, {d:?} there): not the same truth",
                    key.0, key.1
                ),
            });
        }
    }
    rows.extend(limit.rows);
    c.controllers.push((
        JOINED_LIMIT.to_string(),
        CampaignController::Limit(limit.options),
    ));
    sort_rows(c, rows);
    Ok(())
}
