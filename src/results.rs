//! The tables of measured results in README.md and `docs/`, written by a command
//! so that they cannot go stale.
//!
//! Each table sits in a page between the markers of a named block
//! (`<!-- NAME:begin -->` ... `<!-- NAME:end -->`); one block may appear in more
//! than one page (the headline is in README.md and docs/CONTROLLERS.md).
//! `cargo run --release --example results -- --write` recomputes the fast blocks
//! (the reference lowside's controllers, the filter's run, Sharp's 1971
//! comparison) and the front page's picture; `-- --write --campaign DIR` writes
//! the block of the campaign whose results are in DIR, stamped with the command,
//! date and git revision of that run. `tests/docs_tables.rs` checks that the fast
//! blocks equal a fresh run's, the timing columns (a header with `[ms]`) aside,
//! and that every campaign block carries its stamp.

use crate::campaign::report::CampaignFileSummary;
use crate::campaign::summary::ControllerSummary;
use crate::error::{Error, Result};
use crate::mpc::{self, BRAKE_WINDOW, Entry, RunSummary, summarize};
use crate::record::RunRecord;
use motodyn_analysis::plot::{Corner, Figure, Panel, Series};
use motodyn_control::lqr::Schedule;
use motodyn_control::settings::MpcSettings;
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_model::state::PHI;
use motodyn_mpc::builtin::ControllerKind;
use std::path::{Path, PathBuf};

/// The pages that hold blocks, relative to the repository's root.
pub const PAGES: [&str; 6] = [
    "README.md",
    "docs/CONTROLLERS.md",
    "docs/ESTIMATORS.md",
    "docs/CAMPAIGNS.md",
    "docs/MODEL.md",
    "docs/FMUS.md",
];

/// The front page's picture (without extension: a PNG and an SVG).
pub const PICTURE: &str = "docs/lowside";

/// The blocks computed from fast runs, which a test recomputes.
pub const FAST: [&str; 3] = ["headline", "ekf-lowside", "sharp1971"];

/// The marker that opens block `name`.
pub fn begin(name: &str) -> String {
    format!("<!-- {name}:begin -->")
}

/// The marker that closes block `name`.
pub fn end(name: &str) -> String {
    format!("<!-- {name}:end -->")
}

/// The text of block `name` in `page` (every occurrence, in order).
pub fn blocks_of<'a>(page: &'a str, name: &str) -> Vec<&'a str> {
    let (b, e) = (begin(name), end(name));
    let mut out = Vec::new();
    let mut rest = page;
    while let Some(i) = rest.find(&b) {
        let after = &rest[i + b.len()..];
        let Some(j) = after.find(&e) else { break };
        out.push(after[..j].trim_start_matches('\n'));
        rest = &after[j + e.len()..];
    }
    out
}

/// `page` with every occurrence of block `name` replaced by `text`, and how many
/// there were.
pub fn replace_blocks(page: &str, name: &str, text: &str) -> (String, usize) {
    let (b, e) = (begin(name), end(name));
    let mut out = String::with_capacity(page.len());
    let mut rest = page;
    let mut n = 0;
    while let Some(i) = rest.find(&b) {
        let after = &rest[i + b.len()..];
        let Some(j) = after.find(&e) else { break };
        out.push_str(&rest[..i + b.len()]);
        out.push('\n');
        out.push_str(text);
        if !text.ends_with('\n') {
            out.push('\n');
        }
        rest = &after[j..];
        n += 1;
    }
    out.push_str(rest);
    (out, n)
}

/// A Markdown table with the cells of its columns whose header names a time in
/// milliseconds (`[ms]`) replaced by `~`: what two runs on one machine share.
pub fn without_timings(block: &str) -> String {
    let mut timing: Vec<bool> = Vec::new();
    let mut out = String::new();
    for line in block.lines() {
        if !line.starts_with('|') {
            timing.clear();
            out.push_str(line);
            out.push('\n');
            continue;
        }
        let cells: Vec<&str> = line.trim().trim_matches('|').split('|').collect();
        if timing.is_empty() {
            timing = cells.iter().map(|c| c.contains("[ms]")).collect();
            out.push_str(line);
        } else {
            let kept: Vec<&str> = cells
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    if timing.get(i).copied().unwrap_or(false) && !c.contains("---") {
                        " ~ "
                    } else {
                        c
                    }
                })
                .collect();
            out.push('|');
            out.push_str(&kept.join("|"));
            out.push('|');
        }
        out.push('\n');
    }
    out
}

/// The runs behind the headline: per plant (S3, then S) the rider, the best
/// constant cap of 10, 20, ..., 200 N m, the oracle MPC (`scenarios/mpc.toml` on
/// `scenarios/lowside.toml`), the honest MPC (`scenarios/mpc-ekf.toml` on
/// `scenarios/lowside-sensors.toml`) and the LQR.
///
/// # Errors
/// A shipped file does not load, or a run fails.
pub fn headline_runs(root: &Path) -> Result<Vec<Entry>> {
    let oracle_scn = Scenario::load(root.join("scenarios/lowside.toml"))?;
    let honest_scn = Scenario::load(root.join("scenarios/lowside-sensors.toml"))?;
    let oracle = MpcSettings::load(root.join("scenarios/mpc.toml"))?;
    let honest = MpcSettings::load(root.join("scenarios/mpc-ekf.toml"))?;
    let caps: Vec<f64> = (1..=20).map(|k| 10.0 * f64::from(k)).collect();
    let prediction = mpc::model_name(oracle.mpc.prediction_model);
    let mut out = Vec::new();
    for plant in [ModelKind::S3, ModelKind::S] {
        let go = |scn: &Scenario, kind: &ControllerKind| -> Result<_> {
            let truth = scn.load_params()?;
            let nominal = scn.nominal_params(&truth)?;
            Ok(kind.run(scn, &truth, &nominal, plant)?)
        };
        let rider = go(&oracle_scn, &ControllerKind::Rider)?;
        out.push(Entry {
            summary: summarize(&rider, None, None),
            run: rider,
        });
        if let Some(e) = mpc::best_cap(&oracle_scn, plant, &caps)? {
            out.push(e);
        }
        for (scn, s) in [(&oracle_scn, &oracle), (&honest_scn, &honest)] {
            let r = go(scn, &ControllerKind::Mpc(s.clone()))?;
            out.push(Entry {
                summary: summarize(&r, Some(prediction), None),
                run: r,
            });
        }
        let r = go(
            &oracle_scn,
            &ControllerKind::Lqr(oracle.clone(), Schedule::Fixed),
        )?;
        out.push(Entry {
            summary: summarize(&r, Some(prediction), None),
            run: r,
        });
    }
    Ok(out)
}

/// What a run's controller knew, in words.
fn knew(s: &RunSummary) -> String {
    if matches!(s.controller.as_str(), "rider" | "fixed_cap") {
        return "-".into();
    }
    let read = if s.estimator == "truth" {
        "the full state".to_string()
    } else {
        format!(
            "an IMU and wheel-speed sensors through the {}",
            estimator_name(&s.estimator)
        )
    };
    if s.nominal == "plant" {
        format!("{read}, the plant's exact parameters")
    } else {
        format!(
            "{read}; the set `{}` at friction {:.2}",
            s.nominal, s.nominal_road_friction
        )
    }
}

/// A run's name in the tables: the label, and which MPC.
fn name(s: &RunSummary) -> String {
    let l = mpc::label(s);
    match s.controller.as_str() {
        "mpc" if s.estimator == "truth" && s.nominal == "plant" => {
            format!("{l}, the oracle")
        }
        "mpc" => format!("{l}, honest"),
        _ => l,
    }
}

/// A time in milliseconds, to two decimals, or to two significant digits below 0.01.
fn t_ms(v: f64) -> String {
    if v > 0.0 && v < 0.01 {
        format!("{v:.1e}")
    } else {
        format!("{v:.2}")
    }
}

fn ms(v: Option<mpc::Spread>) -> Option<String> {
    v.map(|m| format!("{} / {}", t_ms(m.median), t_ms(m.p99)))
}

/// An estimator's name as the tables write it.
fn estimator_name(e: &str) -> String {
    if e == "ekf" {
        "EKF".into()
    } else {
        e.to_string()
    }
}

/// Where the limit's studies behind the headline are kept, per plant: the
/// `summary.json` of `motodyn optimal --plant P --out DIR`, copied into the
/// repository (the limit takes minutes; the headline's other rows run in
/// seconds and are run again by the check).
pub const LIMIT_STUDIES: [(&str, &str); 2] =
    [("S3", "docs/data/limit-s3"), ("S", "docs/data/limit-s")];

/// A limit study behind the headline: its record (command, date, revision)
/// and its runs.
#[derive(Debug, Clone)]
pub struct LimitStudy {
    /// Plant ("S3", "S").
    pub plant: String,
    /// Where it is kept, relative to the root.
    pub dir: String,
    /// How it was run.
    pub run: RunRecord,
    /// The limit's run, ridden again in the closed loop.
    pub limit: RunSummary,
}

/// The limit studies of [`LIMIT_STUDIES`] under `root`.
///
/// # Errors
/// A kept study that does not read, or has no limit run.
pub fn limit_studies(root: &Path) -> Result<Vec<LimitStudy>> {
    let mut out = Vec::new();
    for (plant, dir) in LIMIT_STUDIES {
        let (path, run, value) = crate::record::read_summary(&root.join(dir))?;
        let file: mpc::StudyFile = crate::record::typed(&path, &run, value)?;
        let limit = file
            .runs
            .into_iter()
            .find(|r| r.controller == "limit" && r.plant == plant)
            .ok_or_else(|| Error::Report {
                path: path.display().to_string(),
                message: format!("has no limit run on plant {plant}"),
            })?;
        out.push(LimitStudy {
            plant: plant.to_string(),
            dir: dir.to_string(),
            run,
            limit,
        });
    }
    Ok(out)
}

/// The headline table (README.md, docs/CONTROLLERS.md): per plant the limit
/// (from its kept study) above the controllers, each controller's speed drop
/// as a fraction of the limit's.
pub fn headline_table(entries: &[Entry], limits: &[LimitStudy]) -> String {
    let mut t = String::from(
        "| plant | controller | what it knew | fall [s] | peak roll [deg] | peak front alpha_eq [deg] | brake ratio | speed at the end [m/s] | speed drop [m/s] | of the limit | step median / p99 [ms] | clamps |\n\
         | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |\n",
    );
    let mut rows: Vec<(&RunSummary, Option<&LimitStudy>)> = Vec::new();
    for e in entries {
        let plant = &e.summary.plant;
        if rows.last().is_none_or(|(s, _)| &s.plant != plant)
            && let Some(l) = limits.iter().find(|l| &l.plant == plant)
        {
            rows.push((&l.limit, Some(l)));
        }
        rows.push((&e.summary, None));
    }
    for (s, kept) in rows {
        let limit = limits
            .iter()
            .find(|l| l.plant == s.plant)
            .and_then(|l| l.limit.speed_drop_mps);
        let of_limit = match (s.speed_drop_mps, limit) {
            (_, None) | (None, _) => "-".to_string(),
            _ if s.fall_time_s.is_some() => "0 (fell)".into(),
            _ if s.near_fall => "0 (near fall)".into(),
            _ if s.slide.is_some() => "0 (slid)".into(),
            (Some(d), Some(l)) => format!("{:.3}", d / l),
        };
        let (name, knew) = match kept {
            Some(_) => (
                "the limit (optimal control)".to_string(),
                "everything, in advance: the plant's state and parameters, the rider's whole demand"
                    .to_string(),
            ),
            None => (name(s), knew(s)),
        };
        let step = match (ms(s.step_ms), ms(s.estimator_step_ms)) {
            (Some(a), Some(b)) => format!("{a}, filter {b}"),
            (Some(a), None) => a,
            _ => "-".into(),
        };
        t.push_str(&format!(
            "| {} | {name} | {knew} | {} | {:.1} | {:.1} | {} | {:.2} | {} | {of_limit} | {} | {} |\n",
            s.plant,
            s.fall_time_s.map_or("-".into(), |v| format!("{v:.3}")),
            s.peak_abs_phi_deg,
            s.peak_abs_alpha_eq_front_deg,
            s.brake_impulse_ratio
                .map_or("-".into(), |v| format!("{v:.3}")),
            s.x1_end_mps,
            s.speed_drop_mps.map_or("-".into(), |v| format!("{v:.3}")),
            if matches!(s.controller.as_str(), "fixed_cap" | "rider" | "limit") {
                "-".into()
            } else {
                step
            },
            s.clamps.total(),
        ));
    }
    t.push_str(&format!(
        "\nThe brake ratio is the brake impulse let through over the rider's over {:.1}-{:.1} s; the speed drop is the forward speed at the start of braking minus at the end (or the fall), and \"of the limit\" that over the limit's (a fall, near fall or slide counts 0); the fixed cap is the largest of 10, 20, ..., 200 N m that holds. Written by `cargo run --release --example results -- --write`",
        BRAKE_WINDOW.0, BRAKE_WINDOW.1
    ));
    for l in limits {
        t.push_str(&format!(
            "; the limit on {} from `{}`, run {} at git revision {} (kept in `{}/summary.json`)",
            l.plant,
            command_line(&l.run),
            l.run.date,
            l.run.git_revision.as_deref().unwrap_or("unknown"),
            l.dir
        ));
    }
    t.push_str(".\n");
    t
}

/// The filter's table (docs/ESTIMATORS.md): the MPCs of the headline, with the
/// full state and with the sensors through the filter.
pub fn ekf_table(entries: &[Entry]) -> String {
    let mut t = String::from(
        "| plant | MPC reads | fall [s] | brake ratio | roll error rms / max [deg] | friction at brake onset / 1 s later (truth 1) | filter step median [ms] |\n\
         | --- | --- | ---: | ---: | --- | --- | ---: |\n",
    );
    for e in entries.iter().filter(|e| e.summary.controller == "mpc") {
        let s = &e.summary;
        let f = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
        let (reads, err, fric) = match &s.estimate {
            None => ("full state".to_string(), "-".to_string(), "-".to_string()),
            Some(x) => (
                format!("production sensors + {}", estimator_name(&s.estimator)),
                format!("{:.2} / {:.2}", x.roll_error_rms_deg, x.roll_error_max_deg),
                format!(
                    "{} / {}",
                    f(x.friction_at_brake_onset),
                    f(x.friction_1s_after_onset)
                ),
            ),
        };
        t.push_str(&format!(
            "| {} | {reads} | {} | {} | {err} | {fric} | {} |\n",
            s.plant,
            s.fall_time_s.map_or("-".into(), |v| format!("{v:.3}")),
            f(s.brake_impulse_ratio),
            s.estimator_step_ms
                .map_or("-".into(), |m| format!("{:.2}", m.median)),
        ));
    }
    t.push_str("\nWritten by `cargo run --release --example results -- --write`.\n");
    t
}

/// The front page's picture: plant S in the reference lowside, the rider alone
/// beside the honest MPC: roll, and the rear torque demanded and let through.
pub fn picture(entries: &[Entry]) -> Figure {
    let chosen: Vec<&Entry> = entries
        .iter()
        .filter(|e| e.summary.plant == "S")
        .filter(|e| {
            e.summary.controller == "rider"
                || (e.summary.controller == "mpc" && e.summary.estimator != "truth")
        })
        .collect();
    let series = |f: &dyn Fn(&motodyn_control::closed_loop::Sample) -> f64, applied: bool| {
        let mut p = Vec::new();
        for (i, e) in chosen.iter().enumerate() {
            let label = if e.summary.controller == "rider" {
                "the rider alone".to_string()
            } else {
                "the MPC, with sensors and the EKF".to_string()
            };
            let label = if applied {
                format!("{label}: applied")
            } else {
                label
            };
            p.push(
                Series::new(
                    label,
                    e.run.samples.iter().map(|s| s.t).collect(),
                    e.run.samples.iter().map(f).collect(),
                )
                .color(i),
            );
        }
        p
    };
    let mut roll = Panel::new("roll [deg]")
        .band(BRAKE_WINDOW.0, BRAKE_WINDOW.1)
        .legend(Corner::LowerLeft);
    for s in series(&|s| s.x[PHI].to_degrees(), false) {
        roll = roll.series(s);
    }
    let mut brake = Panel::new("rear brake torque [N m]")
        .band(BRAKE_WINDOW.0, BRAKE_WINDOW.1)
        .legend(Corner::LowerLeft);
    for s in series(&|s| s.trw_applied, true) {
        brake = brake.series(s);
    }
    // The demand as the run that lasts shows it (the rider's stops at the fall).
    if let Some(e) = chosen.last() {
        brake = brake.series(
            Series::new(
                "the rider's demand",
                e.run.samples.iter().map(|s| s.t).collect(),
                e.run.samples.iter().map(|s| s.trw_demand).collect(),
            )
            .color(6)
            .dashed(),
        );
    }
    Figure::new(
        "The reference lowside (40 m/s, 40 deg, plant S): the rider brakes and falls; the MPC holds",
        "time [s] (shaded: the rider brakes)",
    )
    .panel(roll)
    .panel(brake)
    .with_x_range(4.0, 8.0)
}

/// The fast blocks, by name, from one set of headline runs.
///
/// # Errors
/// A run fails.
pub fn fast_blocks(root: &Path) -> Result<(Vec<(&'static str, String)>, Vec<Entry>)> {
    let entries = headline_runs(root)?;
    let limits = limit_studies(root)?;
    let blocks = vec![
        ("headline", headline_table(&entries, &limits)),
        ("ekf-lowside", ekf_table(&entries)),
        ("sharp1971", crate::sharp1971::tables()?),
    ];
    Ok((blocks, entries))
}

/// The name of a campaign's block.
pub fn campaign_block_name(campaign: &str) -> String {
    format!("campaign:{campaign}")
}

/// The command line of a study as a user types it (`motodyn ...`).
pub fn command_line(run: &RunRecord) -> String {
    let command: Vec<String> = run
        .command
        .iter()
        .enumerate()
        .map(|(i, a)| {
            if i == 0 {
                "motodyn".to_string()
            } else {
                a.clone()
            }
        })
        .collect();
    command.join(" ")
}

/// The first line of a campaign block: where its numbers came from.
pub fn stamp(run: &RunRecord) -> String {
    format!(
        "From `{}`, run {} at git revision {}:",
        command_line(run),
        run.date,
        run.git_revision.as_deref().unwrap_or("unknown")
    )
}

/// A campaign's block, from the `summary.json` in `dir`: the stamp, then a row
/// per plant and controller.
///
/// # Errors
/// `dir` holds no campaign's summary.
pub fn campaign_block(dir: &Path) -> Result<(String, String)> {
    // The reports' reader: its errors name the file and what is wrong with it.
    let (path, run, value) = crate::record::read_summary(dir)?;
    if run.kind != crate::record::Kind::Campaign {
        return Err(Error::Report {
            path: path.display().to_string(),
            message: format!("a {:?} study, not a campaign", run.kind),
        });
    }
    let file: CampaignFileSummary = crate::record::typed(&path, &run, value)?;
    let s = &file.summary;
    let knew = |c: &ControllerSummary| {
        s.knew
            .iter()
            .find(|k| k.controller == c.controller)
            .map_or("-".to_string(), |k| {
                if k.parameters == "-" {
                    k.information.clone()
                } else {
                    format!("{}; {}", k.information, k.parameters)
                }
            })
    };
    let against = |b: &Option<crate::campaign::summary::AgainstBestCap>| {
        b.as_ref().map_or("-".into(), |b| {
            format!(
                "{} / {}, {} falls ({} near, {} slides)",
                b.at_least_best_cap,
                b.feasible,
                b.falls_where_a_cap_holds,
                b.near_falls_where_a_cap_holds,
                b.slides_where_a_cap_holds
            )
        })
    };
    let mut t = format!("{}\n\n", stamp(&run));
    let reference = s.reference.is_some();
    // With a limit: each controller's speed drop over the limit's.
    let limit = s.controllers.iter().any(|c| c.limit_solves.is_some());
    t.push_str("| plant | controller | what it knew | falls (before braking) | near falls | slides | no turn | errors | brake ratio med / p10 / min | vs best cap |");
    if limit {
        t.push_str(" speed drop med / p10 / min [m/s] | of the limit med / p10 / min |");
    }
    t.push_str(if reference { " vs reference |\n" } else { "\n" });
    t.push_str("| --- | --- | --- | --- | ---: | ---: | ---: | ---: | --- | --- |");
    if limit {
        t.push_str(" --- | --- |");
    }
    t.push_str(if reference { " --- |\n" } else { "\n" });
    for c in &s.controllers {
        let o = |k: &str| c.outcomes.get(k).copied().unwrap_or(0);
        t.push_str(&format!(
            "| {} | {} | {} | {} ({}) | {} | {} | {} | {} | {} | {} |",
            c.plant,
            c.controller,
            knew(c),
            c.falls,
            c.falls_before_braking,
            c.near_falls,
            c.slides,
            o("no_turn"),
            o("error"),
            c.brake_ratio.map_or("-".into(), |r| format!(
                "{:.3} / {:.3} / {:.3}",
                r.median, r.p10, r.min
            )),
            against(&c.against_best_cap),
        ));
        if limit {
            let stats = |r: Option<crate::campaign::summary::RatioStats>| {
                r.map_or("-".into(), |r| {
                    format!("{:.3} / {:.3} / {:.3}", r.median, r.p10, r.min)
                })
            };
            t.push_str(&format!(
                " {} | {} |",
                stats(c.speed_drop_mps),
                stats(c.fraction_of_limit)
            ));
        }
        if reference {
            t.push_str(&format!(" {} |", against(&c.against_reference)));
        }
        t.push('\n');
    }
    t.push_str(&format!(
        "\n{} cases. \"vs best cap\": the cases where the controller brakes at least the best cap's ratio - 0.02, out of those where some cap holds, and its falls there{}{}. Written by `cargo run --release --example results -- --write --campaign {}`.\n",
        s.cases,
        if limit {
            "; the speed drop over the cases it holds; \"of the limit\": its speed drop over the limit's where the limit holds, a fall, near fall or slide counting 0"
        } else {
            ""
        },
        if reference {
            format!("; \"vs reference\": the same against `{}`", s.reference.as_deref().unwrap_or(""))
        } else {
            String::new()
        },
        dir.display()
    ));
    Ok((campaign_block_name(&s.campaign), t))
}

/// Write `blocks` into every page of [`PAGES`] under `root` that holds them
/// (leaving a block whose text differs only in its timings); returns the pages
/// written, and fails on a block no page holds.
///
/// # Errors
/// A page cannot be read or written, or a block has no markers anywhere.
pub fn write_blocks(root: &Path, blocks: &[(impl AsRef<str>, String)]) -> Result<Vec<PathBuf>> {
    let mut found = vec![0usize; blocks.len()];
    let mut written = Vec::new();
    for page in PAGES {
        let path = root.join(page);
        let io = |e: std::io::Error| Error::Report {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let mut text = std::fs::read_to_string(&path).map_err(io)?;
        let before = text.clone();
        for (i, (name, block)) in blocks.iter().enumerate() {
            let shipped = blocks_of(&text, name.as_ref());
            found[i] += shipped.len();
            // A block that differs only in its timings is left as it is: the
            // page changes when a result does, not with the machine's speed.
            if shipped
                .iter()
                .all(|b| without_timings(b) == without_timings(block))
            {
                continue;
            }
            text = replace_blocks(&text, name.as_ref(), block).0;
        }
        if text != before {
            std::fs::write(&path, &text).map_err(io)?;
            written.push(path);
        }
    }
    if let Some(i) = found.iter().position(|n| *n == 0) {
        return Err(Error::Report {
            path: root.display().to_string(),
            message: format!(
                "no page of {} has the block `{}` ({} ... {})",
                PAGES.join(", "),
                blocks[i].0.as_ref(),
                begin(blocks[i].0.as_ref()),
                end(blocks[i].0.as_ref())
            ),
        });
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_found_and_replaced_between_their_markers_only() {
        let page = "a\n<!-- x:begin -->\nold\n<!-- x:end -->\nb\n<!-- y:begin -->\nkeep\n<!-- y:end -->\n<!-- x:begin -->\nold2\n<!-- x:end -->\n";
        assert_eq!(blocks_of(page, "x"), vec!["old\n", "old2\n"]);
        let (new, n) = replace_blocks(page, "x", "new");
        assert_eq!(n, 2);
        assert_eq!(blocks_of(&new, "x"), vec!["new\n", "new\n"]);
        assert_eq!(blocks_of(&new, "y"), vec!["keep\n"]);
        assert!(new.starts_with("a\n") && new.contains("\nb\n"));
        assert_eq!(replace_blocks(page, "z", "new"), (page.to_string(), 0));
    }

    #[test]
    fn timing_columns_are_masked_and_nothing_else() {
        let t =
            "| a | step [ms] | b |\n| --- | --- | --- |\n| 1 | 0.26 / 0.48 | 2 |\n\ntext 0.26\n";
        let m = without_timings(t);
        assert!(m.contains("| 1 | ~ | 2 |"), "{m}");
        assert!(m.contains("text 0.26"), "{m}");
        assert_ne!(without_timings(&t.replace("| 2 |", "| 3 |")), m);
    }
}
