//! The limit of the reference lowside on S3, from the best fixed cap's run
//! (an experiment: sizes, iterations, time, the replay).
//!
//! cargo run --release -p motodyn-optimal --example limit_lowside -- [t_end] [substeps] [max_iter] [name=value ...]
//! (the trailing pairs are IPOPT options: numbers, integers with an `i` suffix, or strings;
//! MOTODYN_LIMIT_PERIOD=0.005 poses the problem on another control grid;
//! MOTODYN_LIMIT_THEN_SUBSTEPS=m solves it again with m steps per period from the solution;
//! MOTODYN_LIMIT_SCENARIO=FILE another scenario; MOTODYN_LIMIT_PLANT=s plant S instead of S3)

use motodyn_control::{FixedCap, run_with};
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use motodyn_model::{Bike, ModelKind, Params, S, S3};
use motodyn_optimal::limit::{Limit, LimitSettings};
use motodyn_optimal::{Nlp, Options};

type Failure = Box<dyn std::error::Error>;

fn main() -> Result<(), Failure> {
    let scenario = match std::env::var("MOTODYN_LIMIT_SCENARIO") {
        Ok(path) => Scenario::load(&path)?,
        Err(_) => Scenario::reference(),
    };
    match std::env::var("MOTODYN_LIMIT_PLANT").as_deref() {
        Ok("s") => study(scenario, ModelKind::S, |p| Ok(S::new(p)?)),
        Ok("s3") | Err(_) => study(scenario, ModelKind::S3, |p| Ok(S3::new(p)?)),
        Ok(other) => Err(format!("MOTODYN_LIMIT_PLANT: s or s3, not `{other}`").into()),
    }
}

fn study<B: Bike + Sync>(
    mut scenario: Scenario,
    kind: ModelKind,
    bike: impl Fn(Params) -> Result<B, Failure>,
) -> Result<(), Failure> {
    let args: Vec<String> = std::env::args().collect();
    if let Some(t) = args.get(1) {
        scenario.run.t_end = t.parse()?;
    }
    let substeps = args.get(2).map_or(Ok(10), |s| s.parse())?;
    let mut params = scenario.load_params()?;
    // MOTODYN_LIMIT_FRICTION: the road's friction scale (a campaign's `road.friction`).
    let friction = std::env::var("MOTODYN_LIMIT_FRICTION")
        .ok()
        .map(|k| k.parse::<f64>())
        .transpose()?;
    if let Some(k) = friction {
        params.scale_friction(k);
    }
    // MOTODYN_LIMIT_PERIOD: another control grid for the problem (s), for the
    // grid check; the replay is then not the loop's (its period is 0.01 s).
    let period = std::env::var("MOTODYN_LIMIT_PERIOD")
        .ok()
        .map(|p| p.parse::<f64>())
        .transpose()?
        .unwrap_or(0.01);
    // The loop's slide rule, as `motodyn optimal` and campaigns pose it.
    let settings = LimitSettings {
        substeps,
        period,
        max_sideslip: scenario.run.max_sideslip,
        ..Default::default()
    };
    let mut limit = Limit::new(&scenario, bike(params.clone())?, settings)?;
    let (t0, n) = (limit.times[0], limit.intervals());
    println!(
        "nodes from {t0} s, {n} periods, {} variables, {} constraints",
        limit.num_variables(),
        limit.num_constraints()
    );
    let phi_t = limit.turn_roll();
    // The best fixed cap, by a scan (MOTODYN_LIMIT_CAP=c: start from the cap c).
    let forced = std::env::var("MOTODYN_LIMIT_CAP")
        .ok()
        .map(|c| c.parse::<f64>())
        .transpose()?;
    let mut best = None;
    if let Some(cap) = forced {
        best = Some((
            cap,
            run_with(&scenario, &params, kind, &mut FixedCap { cap })?,
        ));
    }
    for cap in (10..=500).step_by(10).filter(|_| forced.is_none()) {
        let r = run_with(&scenario, &params, kind, &mut FixedCap { cap: cap as f64 })?;
        if r.held() {
            best = Some((cap as f64, r));
        }
    }
    let (cap, r) = best.ok_or("no cap holds")?;
    let drop_cap = r.speed_drop().ok_or("the cap's run has no braking")?;
    println!("best cap {cap} N m: speed drop {drop_cap:.4} m/s");
    // Warm start from its run.
    let w = limit.point_from_run(&r);
    limit.start_from(w);
    let max_iter = args.get(3).map_or(Ok(1000), |s| s.parse())?;
    let extra = args
        .iter()
        .skip(4)
        .filter_map(|a| a.split_once('='))
        .map(|(k, v)| {
            let value = if let Some(i) = v.strip_suffix('i').and_then(|i| i.parse().ok()) {
                motodyn_optimal::OptionValue::Int(i)
            } else if let Ok(x) = v.parse() {
                motodyn_optimal::OptionValue::Num(x)
            } else {
                motodyn_optimal::OptionValue::Str(v.into())
            };
            (k.to_string(), value)
        })
        .collect();
    let options = Options {
        print_level: 5,
        max_iter,
        tol: 1e-6,
        constr_viol_tol: 1e-6,
        extra,
    };
    let started = std::time::Instant::now();
    let result = limit.solve(&options);
    println!("solve: {:.1} s", started.elapsed().as_secs_f64());
    let l = match result {
        Ok(l) => l,
        Err(e) => return Err(e.into()),
    };
    let s = l.solution;
    println!(
        "relaxed: speed drop {:.4} m/s; restricted solve: {}; {} iterations in all; {} periods pass the demand",
        l.relaxed_speed_drop,
        l.restricted,
        l.iterations,
        limit
            .brake_sets()
            .iter()
            .filter(|b| **b == motodyn_optimal::limit::BrakeSet::Pass)
            .count()
    );
    let (xs, _) = limit.trajectory(&s.x);
    let drop = xs[0][X1] - xs[n][X1];
    println!(
        "limit: speed drop {drop:.4} m/s ({:.3} of the cap's {drop_cap:.4}); {} iterations, KKT {:.2e}, violation {:.2e}",
        drop / drop_cap,
        s.iterations,
        s.kkt_residual,
        s.max_violation
    );
    let open = run_with(&scenario, &params, kind, &mut limit.replay(&s.x))?;
    println!(
        "open-loop replay: fall {:?}, x1 end {:.5} against {:.5}",
        open.fall_time,
        open.samples.last().unwrap().x[X1],
        xs[n][X1]
    );
    let mut replay = limit.tracking_replay(&s.x);
    let rr = run_with(&scenario, &params, kind, &mut replay)?;
    let last = rr.samples.last().unwrap();
    println!(
        "replayed end: y1 {:.3} m/s, phi {:.2} deg (turn {:.2}), thrd {:.2} rad/s; OCP end: y1 {:.3}, phi {:.2}",
        last.x[Y1],
        last.x[PHI].to_degrees(),
        phi_t.to_degrees(),
        last.x[THRD],
        xs[n][Y1],
        xs[n][PHI].to_degrees()
    );
    // Where the replay leaves the solution's nodes, and what the loop clamped.
    let (_, controls) = limit.trajectory(&s.x);
    for (k, node) in xs.iter().enumerate() {
        let t = limit.times[k];
        if let Some(q) = rr.samples.iter().find(|q| (q.t - t).abs() < 1e-9) {
            let (dx1, dphi) = (q.x[X1] - node[X1], q.x[PHI] - node[PHI]);
            if k % 10 == 0 || dphi.abs() > 1e-2 {
                let c = controls.get(k).copied().unwrap_or([f64::NAN; 2]);
                let low = limit.brake_bounds(k.min(n - 1)).0;
                println!(
                    "node {k:3} t {t:.2}: dx1 {dx1:+.2e} dphi {dphi:+.2e}  c {:.2} (low {low:.2}, d(t_k) {:.2}) tau {:.2}",
                    c[0],
                    scenario.brake_profile().demand(t),
                    c[1]
                );
            }
            if dphi.abs() > 1e-2 {
                break;
            }
        }
    }
    println!("replay clamps: {:?}", rr.clamps);
    println!(
        "replayed: fall {:?}, x1 end {:.5} against {:.5} (diff {:.2e})",
        rr.fall_time,
        last.x[X1],
        xs[n][X1],
        last.x[X1] - xs[n][X1]
    );
    // MOTODYN_LIMIT_THEN_SUBSTEPS=m: the same problem with m Runge-Kutta steps per
    // period, started from this solution's controls (is its optimum a point of
    // the other, or another local optimum?).
    if let Some(m) = std::env::var("MOTODYN_LIMIT_THEN_SUBSTEPS")
        .ok()
        .map(|m| m.parse::<usize>())
        .transpose()?
    {
        let other = LimitSettings {
            substeps: m,
            period,
            ..Default::default()
        };
        let mut again = Limit::new(&scenario, bike(params.clone())?, other)?;
        again.start_from(again.point_from_controls(&controls));
        let l2 = again.solve(&options)?;
        println!(
            "with {m} steps per period from this solution: speed drop {:.4} m/s ({} iterations, {:.1} s)",
            l2.speed_drop, l2.iterations, l2.solve_s
        );
    }
    Ok(())
}
