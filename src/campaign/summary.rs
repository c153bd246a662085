//! A campaign's figures: per controller, pairs of controllers, against the
//! best cap in hindsight ([`summarize`] -> [`Summary`], `summary.json`), and
//! their text (`summary.txt`).

use super::Campaign;
use super::runner::{Outcome, Row, Status};
use motodyn_analysis::text::TextTable;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Median, 10th percentile and least of a list.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RatioStats {
    /// Median.
    pub median: f64,
    /// 10th percentile.
    pub p10: f64,
    /// Least.
    pub min: f64,
}

/// One controller on one plant over the campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSummary {
    /// Plant.
    pub plant: String,
    /// Controller label.
    pub controller: String,
    /// Cases run.
    pub cases: usize,
    /// What happened to the bike, counted: held, fall, near_fall, slide,
    /// no_turn, error.
    pub outcomes: BTreeMap<String, usize>,
    /// How the runs ended, counted: ok, no_turn, sim_error, controller_error.
    #[serde(default)]
    pub statuses: BTreeMap<String, usize>,
    /// Cases where it fell.
    pub falls: usize,
    /// Cases where it nearly fell (no fall, but the roll left the turn's by more
    /// than `run.max_roll_deviation` or did not come back within 5 deg).
    pub near_falls: usize,
    /// Cases where it slid (no fall, no near fall, but the sideslip passed
    /// `run.max_sideslip` or the front tyre its peak slip angle).
    #[serde(default)]
    pub slides: usize,
    /// Cases where it fell before the rider started braking.
    pub falls_before_braking: usize,
    /// How well its estimator knew the plant (null with the full state).
    pub estimate: Option<EstimateStats>,
    /// Falls in cases where the rider alone falls too (null without a rider).
    pub falls_where_rider_falls: Option<usize>,
    /// Cases where the rider alone falls and this controller keeps the bike up.
    pub falls_prevented: Option<usize>,
    /// Brake ratio over the cases it kept the bike up.
    pub brake_ratio: Option<RatioStats>,
    /// Speed drop over the cases it kept the bike up (m/s): what its braking
    /// took off.
    #[serde(default)]
    pub speed_drop_mps: Option<RatioStats>,
    /// Its speed drop as a fraction of the limit's, over the cases where the
    /// limit's run held (a fall, near fall or slide counting 0): null without a
    /// `limit` controller, and for the limit itself.
    #[serde(default)]
    pub fraction_of_limit: Option<RatioStats>,
    /// Cases where it kept the bike up with a speed drop above the limit's
    /// by more than 1e-3 m/s (the limit's solve stopped at a local optimum
    /// there, or the limit's rules are stricter than the loop's).
    #[serde(default)]
    pub above_limit: Vec<usize>,
    /// The limit's solves (the limit only).
    #[serde(default)]
    pub limit_solves: Option<LimitSolves>,
    /// Largest peak |phi| over the cases it kept the bike up (deg).
    pub worst_peak_roll_deg: Option<f64>,
    /// Largest per-run step p99 (ms).
    pub worst_step_p99_ms: Option<f64>,
    /// Largest step (ms).
    pub worst_step_max_ms: Option<f64>,
    /// Compute time of its runs (s): total and per case.
    pub compute_s_total: f64,
    /// Mean compute time per case (s).
    pub compute_s_per_case: f64,
    /// Where the time of its runs went (s, summed over the cases; for the best
    /// cap its chosen runs', the rest of `compute_s_total` being the search's
    /// other runs). Absent for rows logged before the parts were recorded.
    #[serde(default)]
    pub compute_parts: Option<crate::campaign::runner::ComputeParts>,
    /// Against the best cap in hindsight (null without a best_cap controller).
    pub against_best_cap: Option<AgainstBestCap>,
    /// The rows that did not end `ok`, by typed cause (`runner::cause`:
    /// `no_steady_turn`, `step_size_too_small_in_a_fall`, `controller_step`,
    /// ...).
    #[serde(default)]
    pub causes: BTreeMap<String, usize>,
    /// The QP solver's statuses over every step of its runs (empty for a
    /// controller without a QP).
    #[serde(default)]
    pub qp_statuses: BTreeMap<String, usize>,
    /// Steps where it applied its fallback instead of the QP's solution (null
    /// for a controller without a QP), and in how many runs.
    #[serde(default)]
    pub fallbacks: Option<Fallbacks>,
    /// Against the campaign's `reference` controller, in the same terms (where
    /// the reference holds; "cap" there means the reference): null without a
    /// reference, and for the reference itself.
    pub against_reference: Option<AgainstBestCap>,
    /// Against the rider alone where the rider holds: the speed its braking
    /// took off against the rider's (null without a rider, and for the rider).
    #[serde(default)]
    pub against_rider: Option<AgainstRider>,
}

/// A controller's speed drop against the rider's, where the rider alone holds:
/// an active-safety system that brakes less than the rider where the rider
/// needs no help lengthens the stop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgainstRider {
    /// Cases where the rider alone holds (with a speed drop).
    pub rider_holds: usize,
    /// Of those, cases where this controller falls, nearly falls or fails.
    pub not_held: usize,
    /// Of those, cases where its speed drop is at least 0.98 of the rider's.
    pub at_least_098: usize,
    /// Its speed drop over the rider's, median over the cases both hold.
    pub median_ratio: Option<f64>,
}

/// `mine` against the rider's rows: [`AgainstRider`].
fn against_rider(mine: &BTreeMap<usize, &Row>, rider: &BTreeMap<usize, &Row>) -> AgainstRider {
    let holds: Vec<(&Row, f64)> = rider
        .values()
        .filter(|r| r.held())
        .filter_map(|r| r.speed_drop_mps.filter(|d| *d > 0.0).map(|d| (*r, d)))
        .collect();
    let mut ratios = Vec::new();
    let mut not_held = 0;
    for (r, d) in &holds {
        match mine.get(&r.case) {
            Some(m) if m.held() => {
                if let Some(x) = m.speed_drop_mps {
                    ratios.push(x / d);
                }
            }
            _ => not_held += 1,
        }
    }
    let at_least_098 = ratios.iter().filter(|q| **q >= 0.98).count();
    ratios.sort_by(f64::total_cmp);
    AgainstRider {
        rider_holds: holds.len(),
        not_held,
        at_least_098,
        median_ratio: (!ratios.is_empty()).then(|| quantile(&ratios, 0.5)),
    }
}

/// The limit's solves over the campaign.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LimitSolves {
    /// Cases solved.
    pub solved: usize,
    /// Median solve time per case (s): IPOPT's solves, without the start's cap
    /// search and the replay.
    pub median_solve_s: f64,
    /// The longest solve (s).
    pub max_solve_s: f64,
    /// Median iterations.
    pub median_iterations: f64,
}

/// A QP controller's fallbacks over the campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fallbacks {
    /// Control steps with the fallback applied.
    pub steps: usize,
    /// Runs with at least one.
    pub runs: usize,
}

/// An estimator over the campaign's runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateStats {
    /// Runs with an estimate.
    pub runs: usize,
    /// The largest per-run RMS roll error (deg).
    pub worst_roll_error_rms_deg: f64,
    /// The largest roll error of any run (deg).
    pub worst_roll_error_max_deg: f64,
    /// Runs where |lambda_r| passed half its peak-force slip (and the run went
    /// on 0.5 s).
    pub slip_runs: usize,
    /// Of those, runs with the friction estimate within 10 % of the truth 0.5 s
    /// later.
    pub friction_within_10_percent: usize,
}

/// A controller against the best constant cap of each case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgainstBestCap {
    /// Cases where some cap keeps the bike up.
    pub feasible: usize,
    /// Of those, cases where this controller falls, nearly falls or fails.
    pub falls_where_a_cap_holds: usize,
    /// Of those, cases where it nearly falls.
    pub near_falls_where_a_cap_holds: usize,
    /// Of those, cases where it slides.
    #[serde(default)]
    pub slides_where_a_cap_holds: usize,
    /// Of those, cases where it brakes at least as much as the best cap, to
    /// within 0.02 of brake ratio.
    pub at_least_best_cap: usize,
    /// `at_least_best_cap / feasible`.
    pub fraction: Option<f64>,
}

/// Two controllers on one plant: where one holds and the other does not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairSummary {
    /// Plant.
    pub plant: String,
    /// First controller.
    pub a: String,
    /// Second controller.
    pub b: String,
    /// Cases where `a` keeps the bike up and `b` falls or fails.
    pub a_holds_b_not: Vec<usize>,
    /// Cases where `b` keeps the bike up and `a` falls or fails.
    pub b_holds_a_not: Vec<usize>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Campaign name.
    pub campaign: String,
    /// The campaign file's hash.
    pub hash: String,
    /// Cases.
    pub cases: usize,
    /// Axes.
    pub axes: Vec<String>,
    /// Per plant and controller.
    pub controllers: Vec<ControllerSummary>,
    /// Per pair of controllers.
    pub pairs: Vec<PairSummary>,
    /// The reference controller every other is compared with (null without).
    pub reference: Option<String>,
    /// What each controller knew.
    #[serde(default)]
    pub knew: Vec<Knew>,
}

/// What a campaign's controller knew of the plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Knew {
    /// Its label.
    pub controller: String,
    /// The parameters it was designed on.
    pub parameters: String,
    /// What it read.
    pub information: String,
}

/// What each of the campaign's controllers knew: its parameters (the plant's,
/// or the belief of the base scenario's `[controller]` section, which the axes
/// do not reach) and what it read.
fn knew(c: &Campaign) -> Vec<Knew> {
    use super::CampaignController as C;
    use motodyn_control::settings::EstimatorKind;
    use motodyn_mpc::builtin::ControllerKind as K;
    let belief = match &c.scenario.controller {
        None => "the plant's own (no [controller] section)".to_string(),
        Some(b) => format!(
            "`{}` at road friction {}",
            c.scenario.nominal_label(),
            b.road_friction
        ),
    };
    let reads = |s: &motodyn_control::settings::MpcSettings| match s.estimator.kind {
        EstimatorKind::Truth => "the full state".to_string(),
        EstimatorKind::Ekf => "the scenario's sensors, through the EKF".to_string(),
    };
    c.controllers
        .iter()
        .map(|(label, ctl)| {
            let (parameters, information) = match ctl {
                C::Builtin(k) | C::Oracle(k) => {
                    let params = if matches!(ctl, C::Oracle(_)) {
                        "the plant's true parameters (an oracle)".to_string()
                    } else {
                        belief.clone()
                    };
                    match k.as_ref() {
                        K::Rider => ("-".into(), "nothing: the rider alone".into()),
                        K::FixedCap(cap) => {
                            ("-".into(), format!("nothing: a constant {cap} N m cap"))
                        }
                        K::Mpc(s) | K::Lqr(s, _) => (params, reads(s)),
                    }
                }
                C::BestCap(caps) => (
                    "-".into(),
                    match caps {
                        crate::mpc::Caps::List(c) => format!(
                            "hindsight: the largest of {} caps that holds, per case",
                            c.len()
                        ),
                        crate::mpc::Caps::Range(r) => format!(
                            "hindsight: the largest cap from {} to {} N m that holds, to {} N m, per case",
                            r.from, r.to, r.resolution
                        ),
                    },
                ),
                C::Custom(_) => ("a user's controller".into(), "as it was written".into()),
                C::Limit(o) => (
                    "the plant's true parameters".into(),
                    format!(
                        "everything, in advance: optimal control over the run \
                         (multiple shooting, {} Runge-Kutta steps per period), from {}{}",
                        o.substeps,
                        o.starts
                            .iter()
                            .map(|s| match s {
                                crate::optimal::LimitStart::BestCap => "the best cap's run",
                                crate::optimal::LimitStart::Mpc => "the MPC's run",
                            })
                            .collect::<Vec<_>>()
                            .join(" and "),
                        if o.starts.contains(&crate::optimal::LimitStart::Mpc) {
                            ""
                        } else {
                            " (the MPC's where it does not solve)"
                        }
                    ),
                ),
            };
            Knew {
                controller: label.clone(),
                parameters,
                information,
            }
        })
        .collect()
}

impl RatioStats {
    /// The median, 10th percentile and least of `values` (null if empty).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.into_iter().collect();
        v.sort_by(f64::total_cmp);
        (!v.is_empty()).then(|| Self {
            median: quantile(&v, 0.5),
            p10: quantile(&v, 0.1),
            min: v[0],
        })
    }
}

pub(super) fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// `mine` against a reference controller's rows: the cases where the reference
/// holds (with a cap found, for the best cap), and of those where `mine` falls,
/// nearly falls, slides or fails, and where it brakes at least the reference's ratio
/// less 0.02.
fn against(
    mine: &BTreeMap<usize, &Row>,
    reference: &BTreeMap<usize, &Row>,
    need_cap: bool,
) -> AgainstBestCap {
    let feasible: Vec<&&Row> = reference
        .values()
        .filter(|r| r.held() && (!need_cap || r.cap_nm.is_some()))
        .collect();
    let mut fails = 0;
    let (mut near, mut slides) = (0, 0);
    let mut at_least = 0;
    for f in &feasible {
        if mine.get(&f.case).is_some_and(|r| r.nearly_fell()) {
            near += 1;
        }
        if mine.get(&f.case).is_some_and(|r| r.slid()) {
            slides += 1;
        }
        match mine.get(&f.case) {
            Some(r) if r.held() => {
                let (a, b) = (r.brake_impulse_ratio, f.brake_impulse_ratio);
                if let (Some(a), Some(b)) = (a, b)
                    && a >= b - 0.02
                {
                    at_least += 1;
                }
            }
            _ => fails += 1,
        }
    }
    AgainstBestCap {
        feasible: feasible.len(),
        falls_where_a_cap_holds: fails,
        near_falls_where_a_cap_holds: near,
        slides_where_a_cap_holds: slides,
        at_least_best_cap: at_least,
        fraction: (!feasible.is_empty()).then(|| at_least as f64 / feasible.len() as f64),
    }
}

/// The summary of the rows.
pub fn summarize(c: &Campaign, rows: &[Row]) -> Summary {
    let mut by: BTreeMap<(String, String), BTreeMap<usize, &Row>> = BTreeMap::new();
    for r in rows {
        by.entry((r.plant.clone(), r.controller.clone()))
            .or_default()
            .insert(r.case, r);
    }
    let plants: Vec<String> = c.file.plants.iter().map(|p| format!("{p:?}")).collect();
    let labels: Vec<&String> = c.controllers.iter().map(|(l, _)| l).collect();
    let empty = BTreeMap::new();
    let mut controllers = Vec::new();
    let mut pairs = Vec::new();
    for plant in &plants {
        let get = |l: &str| by.get(&(plant.clone(), l.to_string())).unwrap_or(&empty);
        let rider = labels.iter().any(|l| *l == "rider").then(|| get("rider"));
        let best = labels
            .iter()
            .any(|l| *l == "best_cap")
            .then(|| get("best_cap"));
        let reference = c.file.reference.as_ref().map(|r| (r.clone(), get(r)));
        let limit_label = super::runner::limit_label(c);
        let limit = limit_label.map(get);
        for label in &labels {
            let mine = get(label);
            let (mut outcomes, mut statuses) = (BTreeMap::new(), BTreeMap::new());
            for r in mine.values() {
                *outcomes.entry(r.outcome.name().to_string()).or_insert(0) += 1;
                *statuses.entry(r.status.name().to_string()).or_insert(0) += 1;
            }
            let held: Vec<&&Row> = mine.values().filter(|r| r.held()).collect();
            let max = |f: &dyn Fn(&Row) -> Option<f64>, rs: &mut dyn Iterator<Item = &Row>| {
                rs.filter_map(f)
                    .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))))
            };
            let rider_fell =
                |case: usize| rider.and_then(|m| m.get(&case)).is_some_and(|r| r.fell());
            let compute: f64 = mine.values().map(|r| r.compute_s).sum();
            controllers.push(ControllerSummary {
                plant: plant.clone(),
                controller: label.to_string(),
                cases: mine.len(),
                outcomes,
                statuses,
                falls: mine.values().filter(|r| r.fell()).count(),
                near_falls: mine.values().filter(|r| r.nearly_fell()).count(),
                slides: mine.values().filter(|r| r.slid()).count(),
                falls_before_braking: mine
                    .values()
                    .filter(|r| r.fell() && r.fell_before_braking == Some(true))
                    .count(),
                estimate: {
                    let est: Vec<&&Row> = mine
                        .values()
                        .filter(|r| r.roll_error_rms_deg.is_some())
                        .collect();
                    (!est.is_empty()).then(|| {
                        let worst = |f: &dyn Fn(&Row) -> Option<f64>| {
                            est.iter().filter_map(|r| f(r)).fold(0.0, f64::max)
                        };
                        let slip: Vec<f64> = est
                            .iter()
                            .filter_map(|r| r.friction_error_after_slip)
                            .collect();
                        EstimateStats {
                            runs: est.len(),
                            worst_roll_error_rms_deg: worst(&|r| r.roll_error_rms_deg),
                            worst_roll_error_max_deg: worst(&|r| r.roll_error_max_deg),
                            slip_runs: slip.len(),
                            friction_within_10_percent: slip
                                .iter()
                                .filter(|e| e.abs() <= 0.1)
                                .count(),
                        }
                    })
                },
                falls_where_rider_falls: rider.map(|_| {
                    mine.values()
                        .filter(|r| r.fell() && rider_fell(r.case))
                        .count()
                }),
                falls_prevented: rider.map(|_| {
                    mine.values()
                        .filter(|r| r.held() && rider_fell(r.case))
                        .count()
                }),
                brake_ratio: RatioStats::of(held.iter().filter_map(|r| r.brake_impulse_ratio)),
                speed_drop_mps: RatioStats::of(held.iter().filter_map(|r| r.speed_drop_mps)),
                fraction_of_limit: RatioStats::of(
                    mine.values().filter_map(|r| r.fraction_of_limit),
                )
                .filter(|_| limit.is_some() && Some(label.as_str()) != limit_label),
                above_limit: match limit {
                    Some(l) if Some(label.as_str()) != limit_label => held
                        .iter()
                        .filter(|r| {
                            let lim = l
                                .get(&r.case)
                                .filter(|q| q.held())
                                .and_then(|q| q.speed_drop_mps);
                            matches!((r.speed_drop_mps, lim), (Some(d), Some(m)) if d > m + 1e-3)
                        })
                        .map(|r| r.case)
                        .collect(),
                    _ => Vec::new(),
                },
                limit_solves: (Some(label.as_str()) == limit_label)
                    .then(|| {
                        let solves: Vec<&crate::optimal::LimitSummary> =
                            mine.values().filter_map(|r| r.limit.as_deref()).collect();
                        let sorted = |f: &dyn Fn(&crate::optimal::LimitSummary) -> f64| {
                            let mut v: Vec<f64> = solves.iter().map(|s| f(s)).collect();
                            v.sort_by(f64::total_cmp);
                            v
                        };
                        let (t, it) = (sorted(&|s| s.solve_s), sorted(&|s| s.iterations as f64));
                        (!solves.is_empty()).then(|| LimitSolves {
                            solved: solves.len(),
                            median_solve_s: quantile(&t, 0.5),
                            max_solve_s: t[t.len() - 1],
                            median_iterations: quantile(&it, 0.5),
                        })
                    })
                    .flatten(),
                worst_peak_roll_deg: max(&|r| r.peak_abs_phi_deg, &mut held.iter().map(|r| **r)),
                worst_step_p99_ms: max(&|r| r.step_p99_ms, &mut mine.values().copied()),
                worst_step_max_ms: max(&|r| r.step_max_ms, &mut mine.values().copied()),
                compute_s_total: compute,
                compute_s_per_case: compute / mine.len().max(1) as f64,
                compute_parts: {
                    let parts: Vec<_> = mine.values().filter_map(|r| r.parts).collect();
                    (!parts.is_empty()).then(|| crate::campaign::runner::ComputeParts {
                        controller_s: parts.iter().map(|p| p.controller_s).sum(),
                        qp_s: parts.iter().map(|p| p.qp_s).sum(),
                        filter_s: parts.iter().map(|p| p.filter_s).sum(),
                        run_s: parts.iter().map(|p| p.run_s).sum(),
                    })
                },
                causes: {
                    let mut m = BTreeMap::new();
                    for r in mine.values().filter(|r| r.status != Status::Ok) {
                        let k = r.cause.clone().unwrap_or_else(|| "unknown".into());
                        *m.entry(k).or_insert(0) += 1;
                    }
                    m
                },
                qp_statuses: {
                    let mut m = BTreeMap::new();
                    for q in mine.values().filter_map(|r| r.qp_statuses.as_ref()) {
                        for (k, n) in q {
                            *m.entry(k.clone()).or_insert(0) += n;
                        }
                    }
                    m
                },
                fallbacks: {
                    let f: Vec<usize> = mine.values().filter_map(|r| r.fallbacks).collect();
                    (!f.is_empty()).then(|| Fallbacks {
                        steps: f.iter().sum(),
                        runs: f.iter().filter(|&&n| n > 0).count(),
                    })
                },
                against_best_cap: best
                    .filter(|_| label.as_str() != "best_cap")
                    .map(|b| against(mine, b, true)),
                against_reference: reference
                    .as_ref()
                    .filter(|(r, _)| r != *label)
                    .map(|(_, m)| against(mine, m, false)),
                against_rider: rider
                    .filter(|_| label.as_str() != "rider")
                    .map(|r| against_rider(mine, r)),
            });
        }
        for (i, a) in labels.iter().enumerate() {
            for b in &labels[i + 1..] {
                let (ma, mb) = (get(a), get(b));
                let cases: Vec<usize> = ma.keys().filter(|k| mb.contains_key(k)).copied().collect();
                let holds =
                    |m: &BTreeMap<usize, &Row>, k: usize| m.get(&k).is_some_and(|r| r.held());
                let no_turn = |m: &BTreeMap<usize, &Row>, k: usize| {
                    m.get(&k).is_some_and(|r| r.outcome == Outcome::NoTurn)
                };
                pairs.push(PairSummary {
                    plant: plant.clone(),
                    a: a.to_string(),
                    b: b.to_string(),
                    a_holds_b_not: cases
                        .iter()
                        .copied()
                        .filter(|&k| holds(ma, k) && !holds(mb, k) && !no_turn(mb, k))
                        .collect(),
                    b_holds_a_not: cases
                        .iter()
                        .copied()
                        .filter(|&k| holds(mb, k) && !holds(ma, k) && !no_turn(ma, k))
                        .collect(),
                });
            }
        }
    }
    Summary {
        campaign: c.file.name.clone(),
        hash: c.hash.clone(),
        cases: c.cases.len(),
        axes: c.axis_paths().iter().map(|s| s.to_string()).collect(),
        controllers,
        pairs,
        reference: c.file.reference.clone(),
        knew: knew(c),
    }
}

/// The per-controller table's columns (the terminal's and the report's).
pub(super) const CONTROLLER_HEADER: [&str; 17] = [
    "plant",
    "controller",
    "cases",
    "falls",
    "before braking",
    "near falls",
    "slides",
    "prevented",
    "no turn",
    "errors",
    "ratio med/p10/min",
    "of limit med/p10/min",
    "vs best cap",
    "vs reference",
    "worst roll [deg]",
    "step p99/max [ms]",
    "compute [s/case]",
];

/// The per-controller table, a row per plant and controller, formatted.
pub(super) fn controller_rows(s: &Summary) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let o = |c: &ControllerSummary, k: &str| c.outcomes.get(k).copied().unwrap_or(0);
    for c in &s.controllers {
        rows.push(vec![
            c.plant.clone(),
            c.controller.clone(),
            c.cases.to_string(),
            c.falls.to_string(),
            c.falls_before_braking.to_string(),
            c.near_falls.to_string(),
            c.slides.to_string(),
            c.falls_prevented.map_or("-".into(), |v| v.to_string()),
            o(c, "no_turn").to_string(),
            o(c, "error").to_string(),
            c.brake_ratio.map_or("-".into(), |r| {
                format!("{:.3}/{:.3}/{:.3}", r.median, r.p10, r.min)
            }),
            c.fraction_of_limit.map_or("-".into(), |r| {
                format!("{:.3}/{:.3}/{:.3}", r.median, r.p10, r.min)
            }),
            c.against_best_cap.as_ref().map_or("-".into(), |b| {
                format!(
                    "{}/{} >= cap-0.02, {} falls ({} near, {} slides)",
                    b.at_least_best_cap,
                    b.feasible,
                    b.falls_where_a_cap_holds,
                    b.near_falls_where_a_cap_holds,
                    b.slides_where_a_cap_holds
                )
            }),
            c.against_reference.as_ref().map_or("-".into(), |b| {
                format!(
                    "{}/{} >= ref-0.02, {} falls ({} near, {} slides)",
                    b.at_least_best_cap,
                    b.feasible,
                    b.falls_where_a_cap_holds,
                    b.near_falls_where_a_cap_holds,
                    b.slides_where_a_cap_holds
                )
            }),
            c.worst_peak_roll_deg
                .map_or("-".into(), |v| format!("{v:.1}")),
            match (c.worst_step_p99_ms, c.worst_step_max_ms) {
                (Some(a), Some(b)) => format!("{a:.3}/{b:.3}"),
                _ => "-".into(),
            },
            format!("{:.2}", c.compute_s_per_case),
        ]);
    }
    rows
}

/// The summary as a table.
pub fn summary_table(s: &Summary) -> String {
    let mut t = TextTable::new(&CONTROLLER_HEADER);
    for row in controller_rows(s) {
        t.row(row);
    }
    let mut out = t.render();
    out.push('\n');
    if let Some(r) = &s.reference {
        out.push_str(&format!(
            "vs reference: against `{r}` where it holds (as vs best cap, where a cap holds)\n"
        ));
    }
    for c in &s.controllers {
        if let Some(e) = &c.estimate {
            out.push_str(&format!(
                "{} {}: estimator over {} runs: roll error RMS <= {:.2} deg, max {:.2} deg; \
                 friction within 10 % 0.5 s after the rear slip passed half its peak-force slip in {}/{}\n",
                c.plant,
                c.controller,
                e.runs,
                e.worst_roll_error_rms_deg,
                e.worst_roll_error_max_deg,
                e.friction_within_10_percent,
                e.slip_runs
            ));
        }
    }
    for c in &s.controllers {
        if let Some(a) = c.against_rider.filter(|a| a.rider_holds > 0) {
            out.push_str(&format!(
                "{} {}: where the rider alone holds ({} cases): speed drop >= 0.98 of the rider's in {}, \
                 median {} of it; falls, near falls or errors in {}\n",
                c.plant,
                c.controller,
                a.rider_holds,
                a.at_least_098,
                a.median_ratio.map_or("-".into(), |m| format!("{m:.3}")),
                a.not_held
            ));
        }
    }
    for line in causes_and_statuses(s) {
        out.push_str(&line);
        out.push('\n');
    }
    for p in &s.pairs {
        if p.a_holds_b_not.is_empty() && p.b_holds_a_not.is_empty() {
            continue;
        }
        out.push_str(&format!(
            "{}: {} holds where {} does not in {} cases; the reverse in {}\n",
            p.plant,
            p.a,
            p.b,
            p.a_holds_b_not.len(),
            p.b_holds_a_not.len()
        ));
    }
    out
}

/// Per controller: the rows not `ok` by cause, and the QP's statuses other
/// than `Solved` with the fallbacks (the terminal's and the report's lines).
pub fn causes_and_statuses(s: &Summary) -> Vec<String> {
    let mut out = Vec::new();
    let list = |m: &BTreeMap<String, usize>| {
        m.iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for c in &s.controllers {
        if let Some(l) = c.limit_solves {
            out.push(format!(
                "{} {}: {} solves, median {:.1} s (longest {:.1} s), median {} iterations",
                c.plant,
                c.controller,
                l.solved,
                l.median_solve_s,
                l.max_solve_s,
                l.median_iterations
            ));
        }
        if !c.above_limit.is_empty() {
            out.push(format!(
                "{} {}: a speed drop above the limit's (+1e-3 m/s) in cases {:?}",
                c.plant, c.controller, c.above_limit
            ));
        }
        if let Some(p) = c.compute_parts {
            out.push(format!(
                "{} {}: compute {:.1} s: plant, trim and loop {:.1} s, controller {:.1} s (QP {:.1} s), filter {:.1} s{}",
                c.plant,
                c.controller,
                c.compute_s_total,
                p.plant_s(),
                p.controller_s,
                p.qp_s,
                p.filter_s,
                if c.controller == "best_cap" {
                    format!(", the search's other runs {:.1} s", c.compute_s_total - p.run_s)
                } else {
                    String::new()
                }
            ));
        }
        if !c.causes.is_empty() {
            out.push(format!(
                "{} {}: not ok by cause: {}",
                c.plant,
                c.controller,
                list(&c.causes)
            ));
        }
        if let Some(f) = c.fallbacks {
            let total: usize = c.qp_statuses.values().sum();
            let mut other = c.qp_statuses.clone();
            other.remove("Solved");
            out.push(format!(
                "{} {}: QP solves {total}, not Solved: {}; fallbacks {} steps in {} runs",
                c.plant,
                c.controller,
                if other.is_empty() {
                    "none".to_string()
                } else {
                    list(&other)
                },
                f.steps,
                f.runs
            ));
        }
    }
    out
}
