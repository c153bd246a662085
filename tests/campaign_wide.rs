//! The wide envelope (`campaigns/lowside-wide.toml`) in a reduced form: the
//! design is the 1000-case Latin hypercube it says, and the cases where the
//! shipped MPC once fell or nearly fell where a constant brake cap holds (and
//! the ones that once failed) are run in full. Every row that is not `ok` has a
//! typed cause the summary counts; the MPC holds wherever the best cap holds;
//! every QP status is counted. The full campaign is run by
//! `motodyn campaign campaigns/lowside-wide.toml --out out/wide` (13
//! minutes on 2 cores; docs/CAMPAIGNS.md, "The wide envelope").

use motodyn::campaign::runner::{Outcome, Row, Status, run_case};
use motodyn::campaign::{Campaign, summary};
use std::collections::BTreeMap;

fn wide() -> Campaign {
    Campaign::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/campaigns/lowside-wide.toml"
    ))
    .unwrap()
}

#[test]
fn the_design_is_a_latin_hypercube_over_the_ranges_it_names_and_repeats() {
    let c = wide();
    assert_eq!(c.cases.len(), 1000);
    let ranges: BTreeMap<&str, [f64; 2]> = [
        ("turn.speed", [10.0, 60.0]),
        ("turn.roll", [-50f64.to_radians(), -5f64.to_radians()]),
        ("road.friction", [0.5, 1.3]),
        ("brake.peak", [100.0, 1500.0]),
        ("brake.ramp", [0.1, 2.0]),
    ]
    .into();
    let axes = c.axis_paths();
    assert_eq!(axes.len(), ranges.len());
    for (i, a) in axes.iter().enumerate() {
        let [lo, hi] = ranges[a];
        // One sample in each of the 1000 strata of every axis.
        let mut strata = vec![0usize; 1000];
        for case in &c.cases {
            let v = case[i];
            assert!((lo..=hi).contains(&v), "{a} = {v} outside [{lo}, {hi}]");
            strata[(((v - lo) / (hi - lo)) * 1000.0).floor().min(999.0) as usize] += 1;
        }
        assert!(
            strata.iter().all(|&n| n == 1),
            "{a}: not one sample per stratum"
        );
    }
    // The fixed seed: the same cases on every load.
    assert_eq!(wide().cases, c.cases);
}

/// Cases of the design (index: what happened there before the fix).
const CASES: [(usize, &str); 10] = [
    (
        323,
        "MPC fell at 6.83 s, 46 deg turn using 96 % of its grip; best cap 10 N m holds",
    ),
    (376, "MPC fell at 6.59 s, 44 deg near the limit"),
    (541, "MPC fell at 7.38 s, 50 deg near the limit"),
    (959, "MPC fell at 6.80 s, 43 deg near the limit"),
    (
        801,
        "MPC fell at 8.53 s after the braking, 47 deg at 28 m/s",
    ),
    (
        199,
        "held before and after: 38 deg at 11 m/s, braking 0.7 of the demand",
    ),
    (870, "held before and after: 42 deg at 13 m/s"),
    (
        26,
        "the rider's simulation diverged in its fall (step size below 1e-9 s)",
    ),
    (3, "one best-cap run diverged and failed the whole search"),
    (
        2,
        "no steady turn: 48.7 deg at 30.5 m/s on a 1.13 road (it exists to 48.0 deg)",
    ),
];

#[test]
fn where_the_best_cap_holds_the_mpc_holds_and_every_failure_has_a_counted_cause() {
    let c = wide();
    // Two threads, the cases split between them; the rows in case order.
    let rows: Vec<Row> = std::thread::scope(|s| {
        let halves: Vec<_> = [0, 1]
            .map(|k| {
                let c = &c;
                s.spawn(move || {
                    CASES
                        .iter()
                        .skip(k)
                        .step_by(2)
                        .flat_map(|(i, _)| run_case(c, *i).unwrap())
                        .collect::<Vec<Row>>()
                })
            })
            .into_iter()
            .collect();
        halves.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(rows.len(), CASES.len() * 3);
    let get = |case: usize, who: &str| {
        rows.iter()
            .find(|r| r.case == case && r.controller == who)
            .unwrap()
    };
    for (case, before) in CASES {
        let (best, mpc) = (get(case, "best_cap"), get(case, "mpc"));
        if best.held() {
            assert!(
                mpc.held(),
                "case {case} ({before}): the best cap ({:?} N m) holds, the MPC {:?} (fall {:?}, near {:?})",
                best.cap_nm,
                mpc.outcome,
                mpc.fall_time_s,
                mpc.near_fall
            );
        }
        if mpc.status == Status::Ok {
            // Every control step's QP status is counted.
            let q = mpc.qp_statuses.as_ref().expect("the MPC's QP statuses");
            assert!(q.values().sum::<usize>() > 900, "case {case}: {q:?}");
            assert!(mpc.fallbacks.is_some());
        }
    }
    // The rows that are not ok: each with a typed cause.
    for r in rows.iter().filter(|r| r.status != Status::Ok) {
        let cause = r.cause.as_deref().unwrap_or("none");
        assert!(
            !matches!(cause, "none" | "unknown" | "model_error"),
            "case {} {}: {:?} without a typed cause: {:?}",
            r.case,
            r.controller,
            r.status,
            r.error
        );
        assert!(
            matches!(r.outcome, Outcome::Error | Outcome::NoTurn),
            "{r:?}"
        );
        if r.status == Status::SimError {
            assert!(
                cause.ends_with("_in_a_fall"),
                "case {} {}: {cause}",
                r.case,
                r.controller
            );
        }
    }
    // What happened in the named cases.
    assert_eq!(get(2, "mpc").outcome, Outcome::NoTurn);
    assert_eq!(get(2, "mpc").cause.as_deref(), Some("no_steady_turn"));
    let rider26 = get(26, "rider");
    assert_eq!(rider26.status, Status::SimError, "{rider26:?}");
    assert_eq!(rider26.outcome, Outcome::Error);
    assert_eq!(
        rider26.cause.as_deref(),
        Some("step_size_too_small_in_a_fall")
    );
    for case in [26, 3] {
        assert!(
            get(case, "best_cap").held(),
            "case {case}: {:?}",
            get(case, "best_cap")
        );
    }
    // The summary counts the causes and the statuses.
    let s = summary::summarize(&c, &rows);
    for k in &s.controllers {
        let not_ok: usize = k
            .statuses
            .iter()
            .filter(|(o, _)| o.as_str() != "ok")
            .map(|(_, n)| n)
            .sum();
        assert_eq!(k.causes.values().sum::<usize>(), not_ok, "{}", k.controller);
    }
    let m = s
        .controllers
        .iter()
        .find(|k| k.controller == "mpc")
        .unwrap();
    let steps: usize = rows
        .iter()
        .filter(|r| r.controller == "mpc")
        .filter_map(|r| r.qp_statuses.as_ref())
        .flat_map(|q| q.values())
        .sum();
    assert_eq!(m.qp_statuses.values().sum::<usize>(), steps);
    assert!(m.fallbacks.is_some());
    let lines = summary::causes_and_statuses(&s).join("\n");
    assert!(
        lines.contains("rider: not ok by cause:")
            && lines.contains("step_size_too_small_in_a_fall 1"),
        "{lines}"
    );
    assert!(lines.contains("mpc: QP solves"), "{lines}");
}
