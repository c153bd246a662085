//! `motodyn optimal`: the physical limit of a scenario on one plant, by optimal
//! control (`motodyn_optimal::limit`, docs/OPTIMAL.md), beside the best constant
//! cap in hindsight and the MPC. The limit is solved from each of their runs; the
//! best solved start wins, and its controls are ridden again in the closed loop
//! (`Limit::replay`), so that its figures, CSV and table are those of a run like
//! every controller's.

use crate::error::{Error, Result};
use crate::mpc::{CapRange, Entry, search_cap_range, summarize};
use motodyn_control::ClosedLoopRun;
use motodyn_control::settings::MpcSettings;
use motodyn_model::scenario::Scenario;
use motodyn_model::{Bike, ModelKind, Params, S, S3};
use motodyn_mpc::builtin::ControllerKind;
use motodyn_optimal::limit::{Limit, LimitSettings, Replay};
use motodyn_optimal::{OptimalError, Options};
use serde::{Deserialize, Serialize};

/// One start of the limit's solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartReport {
    /// Whose run it started from: `best_cap` or `mpc`.
    pub start: String,
    /// That run's own speed drop (m/s).
    pub start_speed_drop_mps: Option<f64>,
    /// IPOPT's status at the end (`SolveSucceeded`, `MaximumIterationsExceeded`, ...).
    pub status: String,
    /// The speed drop the solve reached (m/s; null if it failed).
    pub speed_drop_mps: Option<f64>,
    /// The relaxed problem's speed drop (m/s): the bound.
    pub relaxed_speed_drop_mps: Option<f64>,
    /// Whether the restricted problem was solved too.
    pub restricted: Option<bool>,
    /// Iterations of its solves.
    pub iterations: usize,
    /// The KKT residual at its end (unscaled).
    #[serde(deserialize_with = "nan_if_null")]
    pub kkt_residual: f64,
    /// The largest constraint violation at its end.
    #[serde(deserialize_with = "nan_if_null")]
    pub max_violation: f64,
    /// Wall time of its solves (s).
    pub solve_s: f64,
    /// Why it failed, if it did.
    pub error: Option<String>,
}

/// A number written by serde_json, which writes NaN (a start that failed
/// before the solver measured it) as `null`: `null` reads back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The limit as `summary.json` gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimitSummary {
    /// Plant ("S3", "S").
    pub plant: String,
    /// The limit's speed drop (m/s): the forward speed at the first node (the
    /// start of braking) minus at the end, as the transcription has it.
    pub speed_drop_mps: f64,
    /// The relaxed problem's speed drop (m/s): an upper bound for every
    /// controller with the loop's authority.
    pub relaxed_speed_drop_mps: f64,
    /// The optimal controls ridden in the closed loop: its speed drop (m/s).
    pub replay_speed_drop_mps: Option<f64>,
    /// The replay's brake ratio (applied over demanded impulse, 5-6.5 s).
    pub brake_ratio: Option<f64>,
    /// The replay held the bike up (no fall, no near fall).
    pub replay_held: bool,
    /// The winning start's status.
    pub status: String,
    /// Its iterations.
    pub iterations: usize,
    /// Its KKT residual (unscaled).
    pub kkt_residual: f64,
    /// Its largest constraint violation.
    pub max_violation: f64,
    /// Its solve time (s).
    pub solve_s: f64,
    /// Which start won (`best_cap` or `mpc`; in a campaign `best_cap`, or
    /// `smallest_falling_cap` where no cap holds, or `mpc` where the campaign's
    /// starts did not solve and the MPC's run did).
    pub start: String,
    /// Every start, reported.
    pub starts: Vec<StartReport>,
    /// The transcription: periods, Runge-Kutta steps per period, the control
    /// period (s).
    pub periods: usize,
    /// Runge-Kutta steps per period.
    pub substeps: usize,
    /// The control period (s).
    pub period: f64,
    /// The NLP solver and its version.
    pub solver: String,
}

/// A run the limit's solve starts from, in a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitStart {
    /// The best cap's run (of `OptimalOptions::caps`; where every cap falls,
    /// the smallest cap's).
    BestCap,
    /// The shipped MPC's run (`scenarios/mpc.toml`), told the truth.
    Mpc,
}

/// The limit's settings on the command line.
#[derive(Debug, Clone)]
pub struct OptimalOptions {
    /// Runge-Kutta steps per control period.
    pub substeps: usize,
    /// IPOPT's iteration limit per solve.
    pub max_iter: usize,
    /// The best cap's search range (N m).
    pub caps: CapRange,
    /// The starts of a campaign case's solve, each solved and the best kept
    /// (`motodyn optimal` starts from the best cap's and the MPC's runs).
    pub starts: Vec<LimitStart>,
}

impl Default for OptimalOptions {
    fn default() -> Self {
        Self {
            substeps: LimitSettings::default().substeps,
            max_iter: 3000,
            caps: CapRange {
                from: 10.0,
                to: 500.0,
                resolution: 1.0,
            },
            starts: vec![LimitStart::BestCap],
        }
    }
}

/// The study: the best cap, the MPC and the limit on `plant`, the limit's
/// replay first among the entries.
///
/// # Errors
/// A plant other than S or S3; no steady turn; a run that fails; every start of
/// the limit's solve failing (the error names each start and its status).
pub fn study(
    scenario: &Scenario,
    plant: ModelKind,
    settings: &MpcSettings,
    opts: &OptimalOptions,
) -> Result<(LimitSummary, Vec<Entry>)> {
    let truth = scenario.load_params()?;
    let nominal = scenario.nominal_params(&truth)?;
    let search = search_cap_range(scenario, &truth, plant, &opts.caps)?;
    let mut entries = Vec::new();
    if let Some((cap, run)) = search.best {
        entries.push(Entry {
            summary: summarize(&run, None, Some(cap)),
            run,
        });
    }
    let mpc = ControllerKind::Mpc(settings.clone()).run(scenario, &truth, &nominal, plant)?;
    entries.push(Entry {
        summary: summarize(
            &mpc,
            Some(crate::mpc::model_name(settings.mpc.prediction_model)),
            None,
        ),
        run: mpc,
    });
    let starts: Vec<(String, &ClosedLoopRun)> = entries
        .iter()
        .map(|e| {
            let name = if e.summary.cap_nm.is_some() {
                "best_cap".to_string()
            } else {
                e.summary.controller.clone()
            };
            (name, &e.run)
        })
        .collect();
    let (summary, run) = limit_on(scenario, &truth, plant, &starts, None, opts)?;
    entries.insert(
        0,
        Entry {
            summary: summarize(&run, None, None),
            run,
        },
    );
    Ok((summary, entries))
}

/// The limit of one campaign case on `plant` with parameters `truth`, solved
/// from each of `opts.starts`: the best cap's run (of `opts.caps`, searched
/// here; where every cap falls, the smallest cap's run) and the shipped MPC's
/// run told the truth. Where no start of `opts.starts` solves and the MPC's run
/// is not among them, the solve is tried once more from the MPC's run (its
/// report joins the others). The best solved start's summary, and its controls
/// ridden again in the closed loop.
///
/// # Errors
/// As [`study`]: a plant other than S or S3, no steady turn, a failed run or
/// solve.
pub fn case_limit(
    scenario: &Scenario,
    truth: &Params,
    plant: ModelKind,
    opts: &OptimalOptions,
) -> Result<(LimitSummary, ClosedLoopRun)> {
    let mpc_run = || {
        let mut omniscient = scenario.clone();
        omniscient.controller = None;
        ControllerKind::Mpc(MpcSettings::default()).run(&omniscient, truth, truth, plant)
    };
    let mut runs: Vec<(String, ClosedLoopRun)> = Vec::new();
    for start in &opts.starts {
        match start {
            LimitStart::BestCap => {
                let search = search_cap_range(scenario, truth, plant, &opts.caps)?;
                runs.push(match (search.best, search.smallest_falling) {
                    (Some((_, r)), _) => ("best_cap".to_string(), r),
                    (None, Some((_, r))) => ("smallest_falling_cap".to_string(), r),
                    (None, None) => {
                        return Err(Error::Limit {
                            case: scenario.name.clone(),
                            status: None,
                            message: "no cap of the start's search ran".into(),
                        });
                    }
                });
            }
            LimitStart::Mpc => runs.push(("mpc".to_string(), mpc_run()?)),
        }
    }
    let starts: Vec<(String, &ClosedLoopRun)> = runs.iter().map(|(n, r)| (n.clone(), r)).collect();
    let fallback = || Ok(("mpc".to_string(), mpc_run()?));
    let fallback: Fallback = if opts.starts.contains(&LimitStart::Mpc) {
        None
    } else {
        Some(&fallback)
    };
    limit_on(scenario, truth, plant, &starts, fallback, opts)
}

/// A start tried only when no other start solved: its name and run.
type Fallback<'a> = Option<&'a dyn Fn() -> Result<(String, ClosedLoopRun)>>;

/// The limit on `plant` from each start's run; the best solved start's
/// controls ridden again in the closed loop (the plant `truth`, told the truth).
fn limit_on(
    scenario: &Scenario,
    truth: &Params,
    plant: ModelKind,
    starts: &[(String, &ClosedLoopRun)],
    fallback: Fallback,
    opts: &OptimalOptions,
) -> Result<(LimitSummary, ClosedLoopRun)> {
    // The loop's verdict and the limit share the slide rule.
    let limit_settings = LimitSettings {
        substeps: opts.substeps,
        max_sideslip: scenario.run.max_sideslip,
        ..Default::default()
    };
    let truth = truth.clone();
    let (mut summary, mut replay) = match plant {
        ModelKind::S3 => solve(
            scenario,
            S3::new(truth.clone())?,
            limit_settings,
            starts,
            fallback,
            opts,
        )?,
        ModelKind::S => solve(
            scenario,
            S::new(truth.clone())?,
            limit_settings,
            starts,
            fallback,
            opts,
        )?,
        other => {
            return Err(Error::Limit {
                case: scenario.name.clone(),
                status: None,
                message: format!(
                    "the limit is posed on plant s or s3, not {}",
                    crate::mpc::model_name(other)
                ),
            });
        }
    };
    let run = motodyn_control::closed_loop::run_believing(
        scenario,
        &truth,
        &truth,
        plant,
        &mut replay,
        motodyn_control::estimator::Knowledge::FullState,
    )?;
    summary.replay_speed_drop_mps = run.speed_drop();
    summary.replay_held = run.held();
    summary.brake_ratio =
        run.brake_impulse_ratio(crate::mpc::BRAKE_WINDOW.0, crate::mpc::BRAKE_WINDOW.1);
    Ok((summary, run))
}

fn solve<B: Bike + Sync>(
    scenario: &Scenario,
    bike: B,
    settings: LimitSettings,
    starts: &[(String, &ClosedLoopRun)],
    fallback: Fallback,
    opts: &OptimalOptions,
) -> Result<(LimitSummary, Replay)> {
    let plant = bike.name().to_string();
    let case = format!("`{}` on {plant}", scenario.name);
    let failed = |status: Option<String>, message: String| Error::Limit {
        case: case.clone(),
        status,
        message,
    };
    let mut limit = Limit::new(scenario, bike, settings.clone()).map_err(|e| match e {
        // No steady turn is the case's, as every controller meets it.
        motodyn_optimal::limit::LimitError::NoTurn(l) => Error::Linearize(l),
        e => failed(None, e.to_string()),
    })?;
    let options = Options {
        tol: 1e-6,
        constr_viol_tol: 1e-6,
        max_iter: opts.max_iter,
        ..Default::default()
    };
    // One start's solve: its report, and its solution if it solved.
    type Attempt = (StartReport, Option<motodyn_optimal::limit::LimitSolution>);
    let mut attempt = |name: &String, start_run: &ClosedLoopRun| -> Result<Attempt> {
        limit.start_from(limit.point_from_run(start_run));
        let report =
            |status: String, s: Option<&motodyn_optimal::limit::LimitSolution>| StartReport {
                start: name.clone(),
                start_speed_drop_mps: start_run.speed_drop(),
                status,
                speed_drop_mps: s.map(|s| s.speed_drop),
                relaxed_speed_drop_mps: s.map(|s| s.relaxed_speed_drop),
                restricted: s.map(|s| s.restricted),
                iterations: s.map_or(0, |s| s.iterations),
                kkt_residual: s.map_or(f64::NAN, |s| s.solution.kkt_residual),
                max_violation: s.map_or(f64::NAN, |s| s.solution.max_violation),
                solve_s: s.map_or(0.0, |s| s.solve_s),
                error: None,
            };
        match limit.solve(&options) {
            Ok(s) => Ok((
                report(s.solution.status.name().to_string(), Some(&s)),
                Some(s),
            )),
            Err(OptimalError::NotSolved(s)) => {
                let mut r = report(s.status.name().to_string(), None);
                r.iterations = s.iterations;
                r.kkt_residual = s.kkt_residual;
                r.max_violation = s.max_violation;
                r.solve_s = s.solve_s;
                r.error = Some(OptimalError::NotSolved(s).to_string());
                Ok((r, None))
            }
            Err(e) => Err(failed(None, e.to_string())),
        }
    };
    let mut attempts = Vec::new();
    for (name, start_run) in starts {
        attempts.push(attempt(name, start_run)?);
    }
    if attempts.iter().all(|(_, s)| s.is_none())
        && let Some(fallback) = fallback
    {
        let (name, run) = fallback()?;
        attempts.push(attempt(&name, &run)?);
    }
    let mut reports = Vec::new();
    let mut best: Option<(usize, motodyn_optimal::limit::LimitSolution)> = None;
    for (r, s) in attempts {
        reports.push(r);
        if let Some(s) = s
            && best
                .as_ref()
                .is_none_or(|(_, b)| s.speed_drop > b.speed_drop)
        {
            best = Some((reports.len() - 1, s));
        }
    }
    let Some((won, s)) = best else {
        let why: Vec<String> = reports
            .iter()
            .map(|r| {
                format!(
                    "from {}: {}",
                    r.start,
                    r.error.as_deref().unwrap_or(&r.status)
                )
            })
            .collect();
        return Err(failed(
            reports.last().map(|r| r.status.clone()),
            format!("no start solved ({})", why.join("; ")),
        ));
    };
    let summary = LimitSummary {
        plant,
        speed_drop_mps: s.speed_drop,
        relaxed_speed_drop_mps: s.relaxed_speed_drop,
        replay_speed_drop_mps: None,
        brake_ratio: None,
        replay_held: false,
        status: s.solution.status.name().to_string(),
        iterations: s.iterations,
        kkt_residual: s.solution.kkt_residual,
        max_violation: s.solution.max_violation,
        solve_s: s.solve_s,
        start: reports[won].start.clone(),
        starts: reports,
        periods: limit.intervals(),
        substeps: settings.substeps,
        period: settings.period,
        solver: format!(
            "IPOPT {}",
            motodyn_optimal::solver_version().unwrap_or("(none)")
        ),
    };
    Ok((summary, limit.tracking_replay(&s.solution.x)))
}

/// The limit's section of the study's report: what it is, what it reached, and
/// every start.
pub fn report_section(p: &mut motodyn_analysis::html::Page, l: &LimitSummary) {
    p.heading("The limit (optimal control)");
    p.paragraph(&format!(
        "The most speed any controller with the loop's authority could take off \
         without a fall or a near fall: an optimal control problem on the closed \
         loop's plant ({}; the rider, the steering lock and the wheel-lock guard \
         inside), the brake command between the rider's demand and zero and the \
         added steering torque within the actuators' bounds and rate, held over each \
         {} s period, with full knowledge in advance. Direct multiple shooting \
         ({} periods, {} Runge-Kutta steps each), solved by {}; its controls ridden \
         again in the closed loop are the run `limit` of the table and figures. \
         Speed drop: the forward speed at the start of braking minus at the end.",
        l.plant, l.period, l.periods, l.substeps, l.solver
    ));
    let f = |v: Option<f64>, d: usize| v.map_or("-".into(), |v| format!("{v:.d$}"));
    p.table(
        &[
            "plant",
            "speed drop [m/s]",
            "bound (relaxed) [m/s]",
            "replayed [m/s]",
            "replay held",
            "brake ratio",
            "status",
            "iterations",
            "KKT residual",
            "largest violation",
            "solve [s]",
            "start",
        ],
        &[vec![
            l.plant.clone(),
            format!("{:.4}", l.speed_drop_mps),
            format!("{:.4}", l.relaxed_speed_drop_mps),
            f(l.replay_speed_drop_mps, 4),
            l.replay_held.to_string(),
            f(l.brake_ratio, 3),
            l.status.clone(),
            l.iterations.to_string(),
            format!("{:.1e}", l.kkt_residual),
            format!("{:.1e}", l.max_violation),
            format!("{:.1}", l.solve_s),
            l.start.clone(),
        ]],
    );
    let rows: Vec<Vec<String>> = l
        .starts
        .iter()
        .map(|s| {
            vec![
                s.start.clone(),
                f(s.start_speed_drop_mps, 4),
                s.status.clone(),
                f(s.speed_drop_mps, 4),
                s.iterations.to_string(),
                format!("{:.1e}", s.kkt_residual),
                format!("{:.1e}", s.max_violation),
                format!("{:.1}", s.solve_s),
            ]
        })
        .collect();
    p.paragraph("Each start: the run it started from, and where its solve ended.");
    p.table(
        &[
            "start",
            "its speed drop [m/s]",
            "status",
            "speed drop reached [m/s]",
            "iterations",
            "KKT residual",
            "largest violation",
            "solve [s]",
        ],
        &rows,
    );
}

#[cfg(test)]
mod tests {
    use super::StartReport;

    /// A failed start's NaN figures go into `results.jsonl` as `null` and read
    /// back as NaN (so that the row parses on `--resume` and in Python).
    #[test]
    fn a_failed_starts_nan_figures_read_back() {
        let r = StartReport {
            start: "mpc".into(),
            start_speed_drop_mps: Some(1.0),
            status: "invalid_number_detected".into(),
            speed_drop_mps: None,
            relaxed_speed_drop_mps: None,
            restricted: None,
            iterations: 0,
            kkt_residual: f64::NAN,
            max_violation: f64::NAN,
            solve_s: 0.0,
            error: Some("failed".into()),
        };
        let text = serde_json::to_string(&r).unwrap();
        assert!(text.contains("\"kkt_residual\":null"), "{text}");
        let back: StartReport = serde_json::from_str(&text).unwrap();
        assert!(back.kkt_residual.is_nan() && back.max_violation.is_nan());
        assert_eq!(back.status, r.status);
    }
}
