//! The best cap by search against the best cap by scan, on every case of a
//! campaign: the scan runs every cap of a list and keeps the largest that holds;
//! the search bisects the campaign's range (`caps = { from, to, resolution }`). Per
//! case and plant it records which list caps hold, so that a case where "holds" is
//! not monotone in the cap is seen, and counts: the search at least the scan,
//! below it (with the cases named), non-monotone cases, and each method's runs.
//!
//! `cargo run --release --example cap_search_check -- CAMPAIGN [--scan 10,20,...] [--threads N]`
//!
//! The scan's list defaults to the one the shipped campaigns had before their
//! range (10 to 200 N m by 10, then 250, 300, 400, 500, 600, 800, 1000, 1500),
//! restricted to the range.

use anyhow::{Context, Result, bail};
use motodyn::campaign::{Campaign, CampaignController};
use motodyn::mpc::Caps;
use motodyn_control::CapRuns;
use rayon::prelude::*;

struct Check {
    case: usize,
    plant: String,
    scan: Option<f64>,
    search: Option<f64>,
    monotone: bool,
    search_runs: usize,
    /// The list caps that hold.
    holding: Vec<f64>,
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(file) = args.first() else {
        bail!("usage: cap_search_check CAMPAIGN [--scan CAPS] [--threads N]");
    };
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
    };
    let c = Campaign::load(file)?;
    let Some(range) = c.controllers.iter().find_map(|(_, k)| match k {
        CampaignController::BestCap(Caps::Range(r)) => Some(*r),
        _ => None,
    }) else {
        bail!("{file} has no best_cap controller with a range of caps");
    };
    let list: Vec<f64> = match flag("--scan") {
        Some(s) => s
            .split(',')
            .map(|x| x.trim().parse::<f64>().context("--scan"))
            .collect::<Result<_>>()?,
        None => (1..=20)
            .map(|k| 10.0 * f64::from(k))
            .chain([250.0, 300.0, 400.0, 500.0, 600.0, 800.0, 1000.0, 1500.0])
            .filter(|&x| x >= range.from && x <= range.to)
            .collect(),
    };
    if let Some(n) = flag("--threads") {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n.parse().context("--threads")?)
            .build_global()?;
    }
    let t = std::time::Instant::now();
    let units: Vec<(usize, usize)> = (0..c.cases.len())
        .flat_map(|k| (0..c.file.plants.len()).map(move |p| (k, p)))
        .collect();
    let checks: Vec<Check> = units
        .par_iter()
        .map(|&(k, p)| -> Result<Option<Check>> {
            let setup = c.case(k)?;
            let plant = c.file.plants[p];
            let (s, truth) = (&setup.scenario, &setup.plant);
            let mut held = Vec::new();
            // Each cap's run as alone (CapRuns: bit for bit), sharing their start.
            let mut runs = CapRuns::new(s, truth, plant)?;
            for &cap in &list {
                match runs.run(cap) {
                    Ok(r) => held.push(r.held()),
                    // No steady turn: no cap to search.
                    Err(motodyn_control::ControlError::Linearize(_)) => return Ok(None),
                    Err(_) => held.push(false),
                }
            }
            let scan = list
                .iter()
                .zip(&held)
                .filter(|(_, h)| **h)
                .map(|(c, _)| *c)
                .last();
            let first_fall = held.iter().position(|h| !h);
            let monotone = first_fall.is_none_or(|i| held[i..].iter().all(|h| !h));
            let found = Caps::Range(range).search(s, truth, plant);
            let (search, search_runs) = match found {
                Ok(f) => (f.best.map(|(c, _)| c), f.runs),
                Err(_) => (None, 0),
            };
            Ok(Some(Check {
                case: k,
                plant: format!("{plant:?}"),
                scan,
                search,
                monotone,
                search_runs,
                holding: list
                    .iter()
                    .zip(&held)
                    .filter(|(_, h)| **h)
                    .map(|(c, _)| *c)
                    .collect(),
            }))
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    let n = checks.len();
    let at_least = checks
        .iter()
        .filter(|c| match (c.search, c.scan) {
            (_, None) => true,
            (Some(a), Some(b)) => a >= b,
            (None, Some(_)) => false,
        })
        .count();
    let below: Vec<&Check> = checks
        .iter()
        .filter(|c| match (c.search, c.scan) {
            (_, None) => false,
            (Some(a), Some(b)) => a < b,
            (None, Some(_)) => true,
        })
        .collect();
    let non_monotone: Vec<&Check> = checks.iter().filter(|c| !c.monotone).collect();
    let mut runs: Vec<usize> = checks.iter().map(|c| c.search_runs).collect();
    runs.sort_unstable();
    let gain: Vec<f64> = checks
        .iter()
        .filter_map(|c| Some(c.search? - c.scan?))
        .collect();
    println!(
        "{file}: {n} case x plant with a turn; range {} to {} N m at {} N m against a scan of {} caps ({:.0} s)",
        range.from,
        range.to,
        range.resolution,
        list.len(),
        t.elapsed().as_secs_f64()
    );
    println!(
        "search at least the scan: {at_least} of {n}; below it: {}",
        below.len()
    );
    for c in &below {
        println!(
            "  below: case {} {}: search {:?}, scan {:?}, monotone {}",
            c.case, c.plant, c.search, c.scan, c.monotone
        );
    }
    println!(
        "not monotone in the scan's caps (a cap holds above one that falls): {}",
        non_monotone.len()
    );
    for c in non_monotone.iter().take(20) {
        println!(
            "  case {} {}: scan {:?}, search {:?}; the list's caps that hold: {:?}",
            c.case, c.plant, c.scan, c.search, c.holding
        );
    }
    if !runs.is_empty() {
        println!(
            "runs per case: search median {} max {}; scan {}",
            runs[runs.len() / 2],
            runs[runs.len() - 1],
            list.len()
        );
    }
    if !gain.is_empty() {
        let mean = gain.iter().sum::<f64>() / gain.len() as f64;
        let max = gain.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        println!("search minus scan where both hold: mean {mean:.1} N m, max {max:.1} N m");
    }
    Ok(())
}
