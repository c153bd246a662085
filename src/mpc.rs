//! The controller study of docs/SCENARIOS.md ("The controller problem"): rider alone,
//! the best fixed brake cap, the MPC and the LQR, on plant S3 and plant S;
//! `summary.json`, a table, CSVs and plots. [`summarize`], [`write_outputs`] and
//! [`figures`] take the runs of any controller, built-in or a user's.

use crate::error::{Error, Result};
use crate::record::{Input, Kind, RunRecord};
use motodyn_analysis::html::Page;
use motodyn_analysis::plot::{Corner, Figure, Panel, Series};
use motodyn_analysis::table::{Table, signal_unit};
use motodyn_analysis::text::{TextTable, opt};
use motodyn_control::closed_loop::{CapRuns, Clamps, ClosedLoopRun};
use motodyn_control::lqr::Schedule;
use motodyn_control::settings::MpcSettings;
use motodyn_model::ModelKind;
use motodyn_model::models::SIGNAL_NAMES;
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use motodyn_mpc::builtin::ControllerKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The braking window of the brake impulse ratio (s).
pub const BRAKE_WINDOW: (f64, f64) = (5.0, 6.5);

/// Median, p99 and max of a list.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// Median and max of the iterations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Iterations {
    /// Median.
    pub median: f64,
    /// Largest.
    pub max: f64,
}

/// One run's entry of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Plant model.
    pub plant: String,
    /// The controller's name: "rider", "fixed_cap", "mpc", "lqr", or a user's.
    pub controller: String,
    /// The prediction model of a model-based controller (MPC, LQR; null otherwise).
    pub prediction_model: Option<String>,
    /// The brake cap (fixed_cap only), N m.
    pub cap_nm: Option<f64>,
    /// The controller's nominal parameters: `"plant"` (it knew the plant's) or
    /// the parameter set of the scenario's `[controller]` section.
    pub nominal: String,
    /// The friction scale the controller assumed on its nominal parameters.
    pub nominal_road_friction: f64,
    /// What the controller read: `"full_state"` or `"sensors"`.
    pub information: String,
    /// Its estimator (`"truth"` with the full state).
    pub estimator: String,
    /// How well the estimator knew the plant (null with the full state).
    pub estimate: Option<EstimateSummary>,
    /// Fall time (s), null if none.
    pub fall_time_s: Option<f64>,
    /// No fall, but the roll left the turn's by more than `run.max_roll_deviation`
    /// or did not come back within 5 deg of it by the end.
    pub near_fall: bool,
    /// How it slid, if it kept its roll but lost its grip: `sideslip` or
    /// `front_past_peak` (null if it did not).
    #[serde(default)]
    pub slide: Option<String>,
    /// When it first slid (s).
    #[serde(default)]
    pub slide_time_s: Option<f64>,
    /// The largest sideslip of the rear frame beyond the turn's own,
    /// `atan(|y1 - y1(0)| / x1(0))` (deg).
    #[serde(default)]
    pub peak_sideslip_deg: f64,
    /// Largest |phi - the turn's roll| (deg).
    pub max_roll_deviation_deg: f64,
    /// |phi - the turn's roll| at the end (deg).
    pub end_roll_deviation_deg: f64,
    /// Largest |phi| (deg).
    pub peak_abs_phi_deg: f64,
    /// Largest |sigma_x| of the rear tyre.
    pub peak_abs_sigma_x_rear: f64,
    /// Largest |alpha_eq| of the front tyre (deg).
    pub peak_abs_alpha_eq_front_deg: f64,
    /// Applied over demanded brake impulse, 5-6.5 s.
    pub brake_impulse_ratio: Option<f64>,
    /// Forward speed at the end (m/s).
    pub x1_end_mps: f64,
    /// The speed the braking took off (m/s): the forward speed at the start of
    /// braking minus at the end of the run (or the fall); null without braking.
    pub speed_drop_mps: Option<f64>,
    /// QP solve time (ms).
    pub qp_solve_ms: Option<Spread>,
    /// Whole controller step time (ms), measured by the loop around each step
    /// (for the MPC: linearization, discretization, QP).
    pub step_ms: Option<Spread>,
    /// The estimator's time per control step (ms), measured by the loop around
    /// its update (null with the full state).
    pub estimator_step_ms: Option<Spread>,
    /// QP iterations.
    pub qp_iterations: Option<Iterations>,
    /// QP status counts.
    pub qp_status_counts: Option<BTreeMap<String, usize>>,
    /// Fallbacks used.
    pub fallbacks: Option<usize>,
    /// Commands the loop clamped to its rules (brake, |tau_add|, its rate).
    pub clamps: Clamps,
    /// Wall time of the trim and the closed loop (s), without output writing.
    pub compute_s: f64,
}

/// How well an estimator knew the plant over a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimateSummary {
    /// RMS of the estimated minus the true roll over the control steps (deg).
    pub roll_error_rms_deg: f64,
    /// Largest |estimated - true roll| (deg).
    pub roll_error_max_deg: f64,
    /// The plant's friction as a scale on the controller's nominal model.
    pub true_friction: f64,
    /// The friction estimate when the rider starts braking (null if the
    /// estimator has none or the rider never brakes).
    pub friction_at_brake_onset: Option<f64>,
    /// Its error then (estimate - truth).
    pub friction_error_at_brake_onset: Option<f64>,
    /// The friction estimate 1 s after the brake onset.
    pub friction_1s_after_onset: Option<f64>,
    /// Its error then.
    pub friction_error_1s_after_onset: Option<f64>,
    /// When |lambda_r| first passed half the slip at which the plant's rear
    /// force peaks (s; null if it never did).
    pub half_peak_slip_time_s: Option<f64>,
    /// The friction estimate 0.5 s later (null if the run ended or fell first).
    pub friction_after_slip: Option<f64>,
    /// Its relative error then, `(estimate - truth) / truth`.
    pub friction_error_after_slip: Option<f64>,
}

/// How long after the rear slip first passes half its peak-force slip the
/// friction estimate is judged (s).
pub const FRICTION_JUDGED_AFTER: f64 = 0.5;

/// The estimate block of a run (`None` with the full state).
pub fn estimate_summary(r: &ClosedLoopRun) -> Option<EstimateSummary> {
    let errs: Vec<(f64, f64)> = r
        .samples
        .iter()
        .filter_map(|s| {
            s.estimate
                .map(|e| (s.t, (e.x[PHI] - s.x[PHI]).to_degrees()))
        })
        .collect();
    if errs.is_empty() {
        return None;
    }
    let n = errs.len() as f64;
    let rms = (errs.iter().map(|(_, e)| e * e).sum::<f64>() / n).sqrt();
    let max = errs.iter().map(|(_, e)| e.abs()).fold(0.0, f64::max);
    let onset = r.samples.iter().find(|s| s.trw_demand < 0.0).map(|s| s.t);
    let friction_at = |t: f64| {
        r.samples
            .iter()
            .find(|s| s.t >= t - 1e-9)
            .and_then(|s| s.estimate)
            .and_then(|e| e.friction)
            .map(|f| f.scale)
    };
    let at0 = onset.and_then(friction_at);
    let at1 = onset.and_then(|t| friction_at(t + 1.0));
    let mu = r.true_friction_scale;
    let lam = SIGNAL_NAMES
        .iter()
        .position(|s| *s == "lambda_r")
        .unwrap_or(0);
    let half = r.rear_peak_slip.and_then(|p| {
        r.samples
            .iter()
            .find(|s| s.signals[lam].abs() >= 0.5 * p)
            .map(|s| s.t)
    });
    let after = half.and_then(|t| friction_at(t + FRICTION_JUDGED_AFTER));
    Some(EstimateSummary {
        roll_error_rms_deg: rms,
        roll_error_max_deg: max,
        true_friction: mu,
        friction_at_brake_onset: at0,
        friction_error_at_brake_onset: at0.map(|f| f - mu),
        friction_1s_after_onset: at1,
        friction_error_1s_after_onset: at1.map(|f| f - mu),
        half_peak_slip_time_s: half,
        friction_after_slip: after,
        friction_error_after_slip: after.map(|f| (f - mu) / mu),
    })
}

fn spread(v: &[f64], scale: f64) -> Option<Spread> {
    if v.is_empty() {
        return None;
    }
    let mut s: Vec<f64> = v.iter().map(|x| x * scale).collect();
    s.sort_by(f64::total_cmp);
    let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
    Some(Spread {
        median: at(0.5),
        p99: at(0.99),
        max: s[s.len() - 1],
    })
}

/// The summary of a run.
pub fn summarize(
    r: &ClosedLoopRun,
    prediction: Option<&'static str>,
    cap: Option<f64>,
) -> RunSummary {
    let idx = |n: &str| SIGNAL_NAMES.iter().position(|s| *s == n).unwrap_or(0);
    let (sx, af) = (idx("sigma_x_r"), idx("alpha_eq_f"));
    let q = r.solver.as_ref();
    RunSummary {
        plant: r.plant.to_string(),
        controller: r.controller.clone(),
        prediction_model: prediction.map(str::to_string),
        cap_nm: cap,
        nominal: r.nominal.clone(),
        nominal_road_friction: r.nominal_road_friction,
        information: r.information.to_string(),
        estimator: r.estimator.clone(),
        estimate: estimate_summary(r),
        fall_time_s: r.fall_time,
        near_fall: r.near_fall,
        slide: r.slide.map(|s| s.kind.name().to_string()),
        slide_time_s: r.slide.map(|s| s.time),
        peak_sideslip_deg: r.peak_sideslip.to_degrees(),
        max_roll_deviation_deg: r.max_roll_deviation.to_degrees(),
        end_roll_deviation_deg: r.end_roll_deviation.to_degrees(),
        peak_abs_phi_deg: r.peak(|s| s.x[PHI]).to_degrees(),
        peak_abs_sigma_x_rear: r.peak(|s| s.signals[sx]),
        peak_abs_alpha_eq_front_deg: r.peak(|s| s.signals[af]).to_degrees(),
        brake_impulse_ratio: r.brake_impulse_ratio(BRAKE_WINDOW.0, BRAKE_WINDOW.1),
        x1_end_mps: r.samples.last().map_or(f64::NAN, |s| s.x[X1]),
        speed_drop_mps: r.speed_drop(),
        qp_solve_ms: q.and_then(|q| spread(&q.solve_times, 1e3)),
        step_ms: spread(&r.step_times, 1e3),
        estimator_step_ms: spread(&r.estimator_times, 1e3),
        qp_iterations: q.and_then(|q| {
            let it: Vec<f64> = q.iterations.iter().map(|v| f64::from(*v)).collect();
            spread(&it, 1.0).map(|s| Iterations {
                median: s.median,
                max: s.max,
            })
        }),
        qp_status_counts: q.map(|q| q.statuses.clone()),
        fallbacks: q.map(|q| q.fallbacks),
        clamps: r.clamps,
        compute_s: r.compute_s,
    }
}

/// A run with its summary.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The run.
    pub run: ClosedLoopRun,
    /// Its summary.
    pub summary: RunSummary,
}

/// The constant caps of a search, run on a plant.
#[derive(Debug, Clone, Default)]
pub struct CapSearch {
    /// The largest cap that keeps the bike up (no fall, no near fall), N m,
    /// with its run.
    pub best: Option<(f64, ClosedLoopRun)>,
    /// The smallest cap that falls or nearly falls (N m), with its run.
    pub smallest_falling: Option<(f64, ClosedLoopRun)>,
    /// The caps whose run failed (N m), with the error: none of them holds.
    pub failed: Vec<(f64, String)>,
    /// Closed-loop runs the search made.
    pub runs: usize,
}

impl CapSearch {
    /// The search's result: an error only if every run failed (the first one's).
    fn finish(
        self,
        first_error: Option<motodyn_control::ControlError>,
    ) -> motodyn_control::Result<Self> {
        match first_error {
            Some(e) if self.best.is_none() && self.smallest_falling.is_none() => Err(e),
            _ => Ok(self),
        }
    }
}

/// The caps a best-cap search tries: a list (every one run: the scan), or a range
/// searched by bisection at a resolution.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Caps {
    /// Every cap of the list (N m).
    List(Vec<f64>),
    /// The range `[from, to]` on the grid `from + k resolution` (and `to`).
    Range(CapRange),
}

impl<'de> Deserialize<'de> for Caps {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            List(Vec<f64>),
            Range(CapRange),
        }
        // serde's own message for an untagged enum names neither the field nor
        // the forms.
        Raw::deserialize(d)
            .map(|r| match r {
                Raw::List(l) => Self::List(l),
                Raw::Range(r) => Self::Range(r),
            })
            .map_err(|_| {
                serde::de::Error::custom(
                    "caps: expected a list of caps in N m, [70.0, ...], or a range \
                     { from = 10.0, to = 200.0, resolution = 1.0 }",
                )
            })
    }
}

/// A range of caps (N m) with the resolution of its search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapRange {
    /// The smallest cap (N m, positive).
    pub from: f64,
    /// The largest cap (N m, at least `from`).
    pub to: f64,
    /// The step of the grid the search ends on (N m, positive).
    pub resolution: f64,
}

impl CapRange {
    /// The grid: `from + k resolution` up to `to`, and `to` itself.
    pub fn grid(&self) -> Vec<f64> {
        let n = ((self.to - self.from) / self.resolution + 1e-9).floor() as usize;
        let mut g: Vec<f64> = (0..=n)
            .map(|k| self.from + k as f64 * self.resolution)
            .collect();
        if g.last()
            .is_some_and(|&l| l < self.to - 1e-9 * self.resolution)
        {
            g.push(self.to);
        }
        g
    }

    /// Why the range is not usable, if it is not.
    pub fn problem(&self) -> Option<&'static str> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(self.from) && ok(self.to) && ok(self.resolution)) {
            Some("from, to and resolution must be finite and positive (N m)")
        } else if self.to < self.from {
            Some("to must be at least from")
        } else if (self.to - self.from) / self.resolution > 1e6 {
            Some("more than a million caps: use a coarser resolution")
        } else {
            None
        }
    }
}

impl Caps {
    /// The search over these caps: the scan of a list ([`search_caps`]) or the
    /// bisection of a range ([`search_cap_range`]).
    ///
    /// # Errors
    /// As those.
    pub fn search(
        &self,
        scenario: &Scenario,
        params: &motodyn_model::Params,
        plant: ModelKind,
    ) -> motodyn_control::Result<CapSearch> {
        match self {
            Self::List(caps) => search_caps(scenario, params, plant, caps),
            Self::Range(r) => search_cap_range(scenario, params, plant, r),
        }
    }
}

/// One cap's run for a search: whether it holds, the run kept in `out` when it is
/// the best or the smallest falling so far; a run that fails does not hold.
/// The runs share what they have in common ([`CapRuns`]): each is the cap's own
/// run from scratch, bit for bit.
fn probe_cap(
    runs: &mut CapRuns<'_>,
    c: f64,
    out: &mut CapSearch,
    first_error: &mut Option<motodyn_control::ControlError>,
) -> motodyn_control::Result<bool> {
    out.runs += 1;
    let r = match runs.run(c) {
        Ok(r) => r,
        // No turn is the case's, not the cap's: every cap would say so.
        Err(e @ motodyn_control::ControlError::Linearize(_)) => return Err(e),
        Err(e) => {
            out.failed.push((c, e.to_string()));
            first_error.get_or_insert(e);
            return Ok(false);
        }
    };
    // "Holds" is neither a fall nor a near fall.
    let held = r.held();
    let slot = if held {
        out.best
            .as_ref()
            .is_none_or(|(b, _)| *b < c)
            .then_some(&mut out.best)
    } else {
        (out.smallest_falling.as_ref().is_none_or(|(b, _)| *b > c))
            .then_some(&mut out.smallest_falling)
    };
    if let Some(slot) = slot {
        *slot = Some((c, r));
    }
    Ok(held)
}

/// The largest holding cap of a range by bisection on its grid: the top first
/// (one run when the rider's full brake holds), then the bottom (two when none
/// holds), then halving the bracket between a holding and a falling cap until
/// they are neighbours on the grid (about `2 + log2((to - from) / resolution)`
/// runs; the caps at or above the rider's largest demand are one run, the top's).
/// "Holds" is not always monotone in the cap: near the near-fall bounds a
/// lone cap can hold above caps that fall (case 20 of the envelope holds at 10-30
/// and at 50 N m alone; case 65 of the wide envelope at 120-133 and 168-170).
/// So the bisection's answer is then tested against the [`GUARD_REACH`] caps a
/// scan at ten times the resolution would try next above it ([`GUARD`]); if one
/// holds, the search goes on above it. `examples/cap_search_check.rs`
/// counts, against the scan of a list, the cases where that is not enough.
///
/// # Errors
/// As [`search_caps`].
pub fn search_cap_range(
    scenario: &Scenario,
    params: &motodyn_model::Params,
    plant: ModelKind,
    range: &CapRange,
) -> motodyn_control::Result<CapSearch> {
    let grid = range.grid();
    let mut runs = CapRuns::new(scenario, params, plant)?;
    let mut out = CapSearch::default();
    let mut first_error = None;
    let mut known: Vec<Option<bool>> = vec![None; grid.len()];
    let top = grid.len() - 1;
    // Every cap at or above the rider's largest brake demand lets the demand
    // through at every step: their runs are one run, bit for bit, and the top's
    // (probed first) stands for them all.
    let peak = scenario
        .brake_profile()
        .torques
        .iter()
        .fold(0.0_f64, |m, t| m.max(-t));
    let as_top = |k: usize| grid[k] >= peak && grid[top] >= peak && k != top;
    // Each grid cap at most once.
    let mut probe = |k: usize,
                     known: &mut Vec<Option<bool>>,
                     out: &mut CapSearch|
     -> motodyn_control::Result<bool> {
        if let Some(h) = known[k] {
            return Ok(h);
        }
        if as_top(k)
            && let Some(h) = known[top]
        {
            known[k] = Some(h);
            return Ok(h);
        }
        let h = probe_cap(&mut runs, grid[k], out, &mut first_error)?;
        known[k] = Some(h);
        Ok(h)
    };
    if !probe(top, &mut known, &mut out)? && top > 0 && probe(0, &mut known, &mut out)? {
        let (mut lo, mut hi) = (0, top);
        loop {
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if probe(mid, &mut known, &mut out)? {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            // The guard: the next multiples of GUARD x resolution above the answer.
            let step = GUARD as f64 * range.resolution;
            let base = ((grid[lo] - range.from) / step + 1e-9).floor();
            let mut island = None;
            for k in 1..=GUARD_REACH {
                let cap = range.from + (base + f64::from(k)) * step;
                let Some(j) = grid.iter().position(|&g| (g - cap).abs() < 1e-6 * step) else {
                    break;
                };
                if j >= top {
                    break;
                }
                if probe(j, &mut known, &mut out)? {
                    island = Some(j);
                    break;
                }
            }
            let Some(j) = island else { break };
            // Bisect again between the island and the next cap known to fall.
            lo = j;
            hi = (j + 1..=top)
                .find(|&i| known[i] == Some(false))
                .unwrap_or(top);
        }
    }
    out.finish(first_error)
}

/// The guard's spacing, in resolutions: the caps a scan ten times coarser tries.
pub const GUARD: usize = 10;

/// How many of the guard's caps are tried above the bisection's answer: four
/// reach 40 resolutions up, past the wide envelope's case 65 (an island 35 N m
/// above the boundary at 1 N m).
pub const GUARD_REACH: u32 = 4;

/// Every cap of `caps` (N m) on `plant` with these parameters, as `motodyn mpc`
/// and the campaigns' `best_cap` search them. A cap whose run fails (a
/// simulation that diverges in a fall, most often) does not hold; it is listed
/// in `failed` and the search goes on.
///
/// # Errors
/// No steady turn, or every cap's run fails (the first cap's error).
pub fn search_caps(
    scenario: &Scenario,
    params: &motodyn_model::Params,
    plant: ModelKind,
    caps: &[f64],
) -> motodyn_control::Result<CapSearch> {
    let mut runs = CapRuns::new(scenario, params, plant)?;
    let mut out = CapSearch::default();
    let mut first_error = None;
    for &c in caps {
        probe_cap(&mut runs, c, &mut out, &mut first_error)?;
    }
    out.finish(first_error)
}

/// The largest constant cap (from `caps`, N m) with which `plant` neither falls
/// nor nearly falls, and
/// its run; `None` if every cap falls.
///
/// # Errors
/// A run fails.
pub fn best_cap(scenario: &Scenario, plant: ModelKind, caps: &[f64]) -> Result<Option<Entry>> {
    let found = search_caps(scenario, &scenario.load_params()?, plant, caps)?;
    Ok(found.best.map(|(c, run)| Entry {
        summary: summarize(&run, None, Some(c)),
        run,
    }))
}

/// Rider, best fixed cap, MPC (S3 prediction), MPC with S2 prediction and the LQR
/// (fixed gain, the settings' weights) on `plant`.
///
/// # Errors
/// A run fails.
pub fn study(
    scenario: &Scenario,
    plant: ModelKind,
    settings: &MpcSettings,
    caps: &[f64],
) -> Result<Vec<Entry>> {
    let mut out = Vec::new();
    let truth = scenario.load_params()?;
    let nominal = scenario.nominal_params(&truth)?;
    let go = |k: &ControllerKind| k.run(scenario, &truth, &nominal, plant);
    let rider = go(&ControllerKind::Rider)?;
    out.push(Entry {
        summary: summarize(&rider, None, None),
        run: rider,
    });
    if let Some(e) = best_cap(scenario, plant, caps)? {
        out.push(e);
    }
    for model in [settings.mpc.prediction_model, ModelKind::S2] {
        if out
            .iter()
            .any(|e| e.summary.prediction_model.as_deref() == Some(model_name(model)))
        {
            continue;
        }
        let mut s = settings.clone();
        s.mpc.prediction_model = model;
        let r = go(&ControllerKind::Mpc(s))?;
        out.push(Entry {
            summary: summarize(&r, Some(model_name(model)), None),
            run: r,
        });
    }
    let r = go(&ControllerKind::Lqr(settings.clone(), Schedule::Fixed))?;
    out.push(Entry {
        summary: summarize(&r, Some(model_name(settings.mpc.prediction_model)), None),
        run: r,
    });
    Ok(out)
}

/// The name of a model as the summaries write it ("S3").
pub fn model_name(k: ModelKind) -> &'static str {
    match k {
        ModelKind::S => "S",
        ModelKind::S3 => "S3",
        ModelKind::S2 => "S2",
        ModelKind::S1 => "S1",
        ModelKind::Benchmark => "benchmark",
        ModelKind::Sharp1971 => "sharp1971",
    }
}

/// A run's label in tables and legends.
pub fn label(s: &RunSummary) -> String {
    match (
        s.controller.as_str(),
        s.prediction_model.as_deref(),
        s.cap_nm,
    ) {
        ("fixed_cap", _, Some(c)) => format!("fixed cap {c:.0} N m"),
        ("mpc", Some(p), _) => format!("MPC ({p} prediction)"),
        ("lqr", Some(p), _) => format!("LQR ({p} model)"),
        ("limit", _, _) => "limit (optimal control, full knowledge)".into(),
        (c, _, _) => c.to_string(),
    }
}

/// The columns of the study's table (the terminal's and the report's).
const TABLE_HEADER: [&str; 13] = [
    "plant",
    "controller",
    "fall [s]",
    "peak |phi| [deg]",
    "peak |sigma_x,r|",
    "peak |alpha_eq,f| [deg]",
    "brake ratio",
    "speed drop [m/s]",
    "x1 end [m/s]",
    "step ms med/p99/max",
    "QP iters med/max",
    "fallbacks",
    "clamps",
];

/// The printed table.
pub fn table(entries: &[Entry]) -> String {
    let mut t = TextTable::new(&TABLE_HEADER);
    let runs: Vec<RunSummary> = entries.iter().map(|e| e.summary.clone()).collect();
    for row in table_rows(&runs) {
        t.row(row);
    }
    t.render()
}

/// The study's table, a row per run, formatted.
fn table_rows(runs: &[RunSummary]) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    for s in runs {
        rows.push(vec![
            s.plant.to_string(),
            label(s),
            opt(s.fall_time_s, 3),
            format!("{:.1}", s.peak_abs_phi_deg),
            format!("{:.3}", s.peak_abs_sigma_x_rear),
            format!("{:.1}", s.peak_abs_alpha_eq_front_deg),
            opt(s.brake_impulse_ratio, 3),
            opt(s.speed_drop_mps, 3),
            format!("{:.2}", s.x1_end_mps),
            s.step_ms.map_or("-".into(), |m| {
                format!("{:.2}/{:.2}/{:.2}", m.median, m.p99, m.max)
            }),
            s.qp_iterations
                .map_or("-".into(), |i| format!("{:.0}/{:.0}", i.median, i.max)),
            s.fallbacks.map_or("-".into(), |f| f.to_string()),
            s.clamps.total().to_string(),
        ]);
    }
    rows
}

/// What to look for in each of the study's figures.
fn caption(name: &str) -> &'static str {
    match name {
        "roll" => {
            "Roll angle (and yaw rate): where the controllers part from the rider, and the fall."
        }
        "slips" => {
            "Tyre slips: the rear slip ratio and the front equivalent slip angle; past about 11 deg the front tyre is at its peak force and the steering runs to the lock."
        }
        "steering" => "Steering: angle, the rider's torque and the added torque.",
        "speed" => "Forward speed: what the brake took.",
        "brake" => "Rear torque: the rider's demand and what each controller applied.",
        "estimate" => "The estimator against the truth: roll and friction.",
        "trajectory" => "The path on the ground.",
        _ => "",
    }
}

/// The study as one page, from its `summary.json` (`file`) and the figures in
/// `dir`: what was run, what each controller knew, the table, the figures, the
/// solver. Also returns the figures that were missing.
pub fn report(dir: &Path, run: &RunRecord, file: StudyFile) -> (Page, Vec<String>) {
    let runs = &file.runs;
    let mut p = Page::new(&format!("Controller study: {}", file.scenario));
    crate::record::what_was_run(
        &mut p,
        run,
        vec![vec![
            "scenario".into(),
            format!("{}: {}", file.scenario, file.description),
        ]],
    );
    p.heading("What each controller knew");
    let knew: Vec<Vec<String>> = runs
        .iter()
        .map(|s| {
            vec![
                s.plant.to_string(),
                label(s),
                s.nominal.clone(),
                format!("{}", s.nominal_road_friction),
                s.information.to_string(),
                s.estimator.clone(),
            ]
        })
        .collect();
    p.table(
        &[
            "plant",
            "controller",
            "nominal parameters",
            "friction it assumed",
            "information",
            "estimator",
        ],
        &knew,
    );
    p.heading("Results");
    p.paragraph("Brake ratio: the applied over the demanded brake impulse, 5-6.5 s. Step times are this run's own.");
    p.table(&TABLE_HEADER, &table_rows(runs));
    if let Some(l) = &file.limit {
        crate::optimal::report_section(&mut p, l);
    }
    p.heading("Figures");
    let missing = crate::record::figures(&mut p, dir, &run.figures, |_| true);
    let solver: Vec<Vec<String>> = runs
        .iter()
        .filter_map(|s| {
            let q = s.qp_solve_ms?;
            Some(vec![
                s.plant.to_string(),
                label(s),
                format!("{:.3}/{:.3}/{:.3}", q.median, q.p99, q.max),
                s.qp_iterations
                    .map_or("-".into(), |i| format!("{:.0}/{:.0}", i.median, i.max)),
                s.qp_status_counts.as_ref().map_or("-".into(), |m| {
                    m.iter()
                        .map(|(k, v)| format!("{k} {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                }),
                s.fallbacks.map_or("-".into(), |f| f.to_string()),
            ])
        })
        .collect();
    if !solver.is_empty() {
        p.heading("The QP solver");
        p.table(
            &[
                "plant",
                "controller",
                "solve ms med/p99/max",
                "iterations med/max",
                "statuses",
                "fallbacks",
            ],
            &solver,
        );
    }
    (p, missing)
}

/// A controller study's `summary.json` as the report reads it.
#[derive(Debug, Clone, Deserialize)]
pub struct StudyFile {
    /// The scenario's name.
    pub scenario: String,
    /// Its description.
    #[serde(default)]
    pub description: String,
    /// One entry per run.
    pub runs: Vec<RunSummary>,
    /// The optimal-control limit (`motodyn optimal`), if the study has one.
    #[serde(default)]
    pub limit: Option<crate::optimal::LimitSummary>,
}

/// The caption of one of the study's figures, from its file stem.
fn figure_caption(stem: &str) -> String {
    let name = stem.split_once('_').map_or(stem, |(_, n)| n);
    let name = name.strip_prefix("prediction_").unwrap_or(name);
    format!("{stem}. {}", caption(name))
}

#[derive(Serialize)]
struct SummaryFile<'a> {
    run: RunRecord,
    scenario: &'a str,
    description: &'a str,
    controller_settings: Option<&'a MpcSettings>,
    runs: Vec<&'a RunSummary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    limit: Option<&'a crate::optimal::LimitSummary>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

fn stem(s: &RunSummary) -> String {
    let c = match (s.controller.as_str(), s.prediction_model.as_deref()) {
        ("mpc", Some(p)) => format!("mpc_{}", p.to_ascii_lowercase()),
        (c, _) => c.to_string(),
    };
    format!("{}_{c}", s.plant.to_ascii_lowercase())
}

/// The run as a table: time, states, pose, brake demand and applied, steering
/// torques, plant signals.
pub fn run_table(r: &ClosedLoopRun) -> Table {
    let mut t = Table::default();
    t.push("t", "s", r.samples.iter().map(|s| s.t).collect());
    for i in 0..NX {
        t.push(
            STATE_NAMES[i],
            STATE_UNITS[i],
            r.samples.iter().map(|s| s.x[i]).collect(),
        );
    }
    for i in 0..3 {
        t.push(
            POSE_NAMES[i],
            POSE_UNITS[i],
            r.samples.iter().map(|s| s.pose[i]).collect(),
        );
    }
    t.push(
        "Trw_demand",
        "N m",
        r.samples.iter().map(|s| s.trw_demand).collect(),
    );
    t.push(
        "Trw",
        "N m",
        r.samples.iter().map(|s| s.trw_applied).collect(),
    );
    t.push(
        "tau_add",
        "N m",
        r.samples.iter().map(|s| s.tau_add).collect(),
    );
    t.push("tau", "N m", r.samples.iter().map(|s| s.tau).collect());
    for (j, n) in SIGNAL_NAMES.iter().enumerate() {
        t.push(
            *n,
            signal_unit(n),
            r.samples.iter().map(|s| s.signals[j]).collect(),
        );
    }
    t
}

/// Write `summary.json`, `summary.txt`, one CSV per run and the figures per plant.
/// `settings`: the MPC / LQR settings the runs used, if any (written into
/// `summary.json`).
///
/// # Errors
/// A file cannot be written.
pub fn write_outputs(
    scenario: &Scenario,
    settings: Option<&MpcSettings>,
    entries: &[Entry],
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    write_outputs_with_limit(scenario, settings, entries, dir, None)
}

/// [`write_outputs`] with the optimal-control limit's figures in `summary.json`
/// (`limit`) and the report (`motodyn optimal`).
///
/// # Errors
/// A file cannot be written.
pub fn write_outputs_with_limit(
    scenario: &Scenario,
    settings: Option<&MpcSettings>,
    entries: &[Entry],
    dir: &Path,
    limit: Option<&crate::optimal::LimitSummary>,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();
    let p = dir.join("summary.txt");
    std::fs::write(&p, table(entries)).map_err(io_err(&p))?;
    written.push(p);
    for e in entries {
        let p = dir.join(format!("{}.csv", stem(&e.summary)));
        run_table(&e.run).write_csv(&p)?;
        written.push(p);
    }
    let before = written.len();
    let mut plants: Vec<&str> = entries.iter().map(|e| e.summary.plant.as_str()).collect();
    plants.dedup();
    for plant in plants {
        let mine = |e: &&Entry| e.summary.plant == plant;
        // The three controllers overlaid; the S2-prediction MPC on its own figures
        // beside the S3 one (it falls early and would flatten the others' axes).
        let main: Vec<&Entry> = entries
            .iter()
            .filter(mine)
            .filter(|e| e.summary.prediction_model.as_deref() != Some("S2"))
            .collect();
        let mpcs: Vec<&Entry> = entries
            .iter()
            .filter(mine)
            .filter(|e| e.summary.controller == "mpc")
            .collect();
        let lower = plant.to_ascii_lowercase();
        for (name, fig) in figures(&main) {
            written.extend(fig.write(&dir.join(format!("{lower}_{name}")))?);
        }
        if mpcs.len() > 1 {
            for (name, fig) in figures(&mpcs) {
                if matches!(name, "roll" | "slips" | "steering") {
                    written.extend(fig.write(&dir.join(format!("{lower}_prediction_{name}")))?);
                }
            }
        }
    }
    let mut inputs = crate::record::scenario_inputs(scenario);
    if let Some(s) = settings {
        inputs.push(Input::new(
            "the controller settings",
            None,
            toml::to_string(s).unwrap_or_default(),
        ));
    }
    let mut run = RunRecord::new(Kind::ControllerStudy, inputs);
    run.add_figures(dir, &written[before..], figure_caption);
    let p = dir.join("summary.json");
    crate::record::write_json(
        &p,
        &SummaryFile {
            run,
            scenario: &scenario.name,
            description: &scenario.description,
            controller_settings: settings,
            runs: entries.iter().map(|e| &e.summary).collect(),
            limit,
        },
    )?;
    written.push(p);
    written.push(crate::record::write_report(dir, report)?.0);
    Ok(written)
}

/// The figures of one plant's runs, overlaid.
pub fn figures(entries: &[&Entry]) -> Vec<(&'static str, Figure)> {
    let plant = entries.first().map_or("", |e| e.summary.plant.as_str());
    let idx = |n: &str| SIGNAL_NAMES.iter().position(|s| *s == n).unwrap_or(0);
    let panel = |label: &str, f: &dyn Fn(&motodyn_control::closed_loop::Sample) -> f64| {
        let mut p = Panel::new(label).band(BRAKE_WINDOW.0, BRAKE_WINDOW.1);
        for (i, e) in entries.iter().enumerate() {
            let t = e.run.samples.iter().map(|s| s.t).collect();
            let y = e.run.samples.iter().map(f).collect();
            p = p.series(Series::new(self::label(&e.summary), t, y).color(i));
        }
        p
    };
    let t_label = "time [s] (shaded: rider braking)";
    let title = |what: &str| format!("plant {plant}: {what}");
    let (lr, af, sxr) = (idx("lambda_r"), idx("alpha_eq_f"), idx("sigma_x_r"));
    let mut figs = vec![
        (
            "roll",
            Figure::new(title("roll"), t_label).panel(
                panel("roll phi [deg]", &|s| s.x[PHI].to_degrees()).legend(Corner::LowerLeft),
            ),
        ),
        (
            "slips",
            Figure::new(title("tyre slips"), t_label)
                .panel(panel("rear lambda [-]", &|s| s.signals[lr]).legend(Corner::LowerLeft))
                .panel(panel("rear sigma_x [-]", &|s| s.signals[sxr]).legend(Corner::LowerLeft))
                .panel(
                    panel("front alpha_eq [deg]", &|s| s.signals[af].to_degrees())
                        .legend(Corner::LowerLeft),
                ),
        ),
        (
            "steering",
            Figure::new(title("steering"), t_label)
                .panel(panel("added steering torque [N m]", &|s| s.tau_add))
                .panel(panel("total steering torque [N m]", &|s| s.tau))
                .panel(panel("steer delta [deg]", &|s| s.x[DELTA].to_degrees())),
        ),
        (
            "speed",
            Figure::new(title("forward speed"), t_label).panel(panel("x1 [m/s]", &|s| s.x[X1])),
        ),
    ];
    // Brake: demanded (once) and applied per controller.
    let mut brake =
        panel("applied rear torque [N m]", &|s| s.trw_applied).legend(Corner::LowerRight);
    if let Some(e) = entries.first() {
        brake = brake.series(
            Series::new(
                "rider's demand",
                e.run.samples.iter().map(|s| s.t).collect(),
                e.run.samples.iter().map(|s| s.trw_demand).collect(),
            )
            .color(6)
            .dashed(),
        );
    }
    let mut fig = Figure::new(title("rear brake, demanded and applied"), t_label).panel(brake);
    fig = fig.with_x_range(4.5, 7.5);
    figs.push(("brake", fig));
    let mut traj = Panel::new("-Y [m] (to the left)");
    for (i, e) in entries.iter().enumerate() {
        traj = traj.series(
            Series::new(
                label(&e.summary),
                e.run.samples.iter().map(|s| s.pose[1]).collect(),
                e.run.samples.iter().map(|s| -s.pose[2]).collect(),
            )
            .color(i),
        );
    }
    // What the estimators believed, beside the truth.
    let estimated: Vec<(usize, &&Entry)> = entries
        .iter()
        .enumerate()
        .filter(|(_, e)| e.summary.estimate.is_some())
        .collect();
    if !estimated.is_empty() {
        let mut roll = Panel::new("roll [deg]: true (solid), estimated (dashed)")
            .band(BRAKE_WINDOW.0, BRAKE_WINDOW.1)
            .legend(Corner::LowerLeft);
        let mut mu = Panel::new("friction scale: estimated (solid), true (dashed)")
            .band(BRAKE_WINDOW.0, BRAKE_WINDOW.1)
            .legend(Corner::LowerLeft);
        for (i, e) in &estimated {
            let with: Vec<&motodyn_control::closed_loop::Sample> = e
                .run
                .samples
                .iter()
                .filter(|s| s.estimate.is_some())
                .collect();
            let t: Vec<f64> = with.iter().map(|s| s.t).collect();
            let name = label(&e.summary);
            roll = roll
                .series(
                    Series::new(
                        format!("{name}, true"),
                        t.clone(),
                        with.iter().map(|s| s.x[PHI].to_degrees()).collect(),
                    )
                    .color(*i),
                )
                .series(
                    Series::new(
                        format!("{name}, estimated"),
                        t.clone(),
                        with.iter()
                            .filter_map(|s| s.estimate.map(|x| x.x[PHI].to_degrees()))
                            .collect(),
                    )
                    .color(*i)
                    .dashed(),
                );
            let est: Vec<f64> = with
                .iter()
                .map(|s| {
                    s.estimate
                        .and_then(|x| x.friction)
                        .map_or(f64::NAN, |f| f.scale)
                })
                .collect();
            if est.iter().any(|v| v.is_finite()) {
                let truth = e.run.true_friction_scale;
                mu = mu
                    .series(Series::new(name.clone(), t.clone(), est).color(*i))
                    .series(
                        Series::new(format!("{name}, true"), t.clone(), vec![truth; t.len()])
                            .color(*i)
                            .dashed(),
                    );
            }
        }
        figs.push((
            "estimate",
            Figure::new(title("what the estimators believed"), t_label)
                .panel(roll)
                .panel(mu),
        ));
    }
    let mut fig = Figure::new(title("trajectory of A"), "X [m] (seen from above)")
        .panel(traj)
        .equal_aspect();
    fig.panel_height = 700;
    figs.push(("trajectory", fig));
    figs
}
