//! The limit's transcription, checked piece by piece: the shooting map's exact
//! derivatives against central differences, and a fixed cap's closed-loop run as
//! a point of the problem (the map from its controls reproduces the loop's
//! nodes, and the replay controller rides the loop's run again).

use motodyn_control::{FixedCap, run};
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use motodyn_model::{ModelKind, S3};
use motodyn_optimal::Nlp;
use motodyn_optimal::limit::{CONTROL_SCALE, Limit, LimitSettings, STATE_SCALE};
use nalgebra::SVector;

fn reference() -> (Scenario, Limit<S3>) {
    let scenario = Scenario::reference();
    let plant = S3::new(scenario.load_params().unwrap()).unwrap();
    let limit = Limit::new(&scenario, plant, LimitSettings::default()).unwrap();
    (scenario, limit)
}

/// The cap's controls at the nodes: its held command, no steering.
fn cap_controls(scenario: &Scenario, limit: &Limit<S3>, cap: f64) -> Vec<[f64; 2]> {
    let brake = scenario.brake_profile();
    (0..limit.intervals())
        .map(|k| [brake.demand(limit.times[k]).max(-cap), 0.0])
        .collect()
}

#[test]
fn the_problem_starts_at_the_first_period_of_braking_in_the_turn() {
    let (scenario, limit) = reference();
    // The demand leaves zero at 5 s: the first node is there, the last at t_end.
    assert!((limit.times[0] - 5.0).abs() < 1e-12, "{}", limit.times[0]);
    assert!((limit.times.last().unwrap() - scenario.run.t_end).abs() < 1e-9);
    assert_eq!(limit.intervals(), 500);
    // Ridden 5 s without braking, as the loop rides it (the turn's unstable
    // capsize mode moves the roll by about 1e-4 rad from the trim's residual).
    let r = run(&scenario, ModelKind::S3, &mut FixedCap { cap: 0.0 }).unwrap();
    let s = r.samples.iter().find(|s| (s.t - 5.0).abs() < 1e-9).unwrap();
    let loop_state = SVector::<f64, 14>::from_fn(|i, _| if i < NX { s.x[i] } else { s.z });
    let off = (limit.start - loop_state)
        .component_div(&SVector::from(STATE_SCALE))
        .amax();
    assert!(
        off < 1e-5,
        "{off:e}: {} against {}",
        limit.start,
        loop_state
    );
    // The brake bounds: the period's least demand (the ramp to -500 N m over 1 s
    // is 5 N m per period) and zero.
    let (lo, hi) = limit.brake_bounds(0);
    assert!((lo + 5.0).abs() < 1e-9 && hi == 0.0, "{lo} {hi}");
    // A knot inside a period: its demand is the period's least, wherever it lies.
    let mut spike = scenario.clone();
    (spike.brake.times, spike.brake.torques) = (vec![5.0, 5.0033, 5.01], vec![0.0, -100.0, 0.0]);
    let plant = S3::new(spike.load_params().unwrap()).unwrap();
    let l = Limit::new(&spike, plant, LimitSettings::default()).unwrap();
    assert_eq!(l.brake_bounds(0), (-100.0, 0.0));
    assert_eq!(l.brake_bounds(1), (0.0, 0.0));
    assert_eq!(limit.num_variables(), 500 * 16 + 14);
    // Continuity, the steering torque's rate, the front slip at the nodes, and
    // the front slip and the roll after each of the 3 inner Runge-Kutta steps.
    assert_eq!(limit.num_constraints(), 500 * 14 + 499 + 500 + 500 * 6);
}

#[test]
fn the_shooting_maps_derivatives_are_exact() {
    let (scenario, limit) = reference();
    // A state in hard braking: the cap of 200 N m ridden 0.6 s into the braking.
    let controls = cap_controls(&scenario, &limit, 200.0);
    let (states, _) = limit.trajectory(&limit.point_from_controls(&controls));
    let (x, v, t) = (states[60], [-150.0, 4.0], limit.times[60]);
    // The front tyre's slip angle (a constraint at every node) and its gradient.
    let (alpha, grad) = limit.front_slip(&x);
    // (Here, 0.6 s into braking with 200 N m and falling, it is far past the
    // tyre's peak: -0.88 rad.)
    assert!(
        alpha.abs() > limit.alpha_max && alpha.is_finite(),
        "{alpha}"
    );
    for j in 0..13 {
        let h = 1e-6 * STATE_SCALE[j];
        let (mut p, mut m) = (x, x);
        p[j] += h;
        m[j] -= h;
        let fd = (limit.front_slip(&p).0 - limit.front_slip(&m).0) / (2.0 * h);
        assert!(
            (fd - grad[j]).abs() * STATE_SCALE[j] < 1e-6,
            "d alpha / d x[{j}]: {} against {fd}",
            grad[j]
        );
    }
    let (end, a, b) = limit.map_with_jacobians(&x, &v, t);
    assert!((end - limit.map(&x, &v, t)).amax() < 1e-12);
    for j in 0..16 {
        let h = 1e-6
            * if j < 14 {
                STATE_SCALE[j]
            } else {
                CONTROL_SCALE[j - 14]
            };
        let at = |s: f64| {
            let (mut xx, mut vv) = (x, v);
            if j < 14 {
                xx[j] += s * h;
            } else {
                vv[j - 14] += s * h;
            }
            limit.map(&xx, &vv, t)
        };
        let fd = (at(1.0) - at(-1.0)) / (2.0 * h);
        for i in 0..14 {
            let exact = if j < 14 { a[(i, j)] } else { b[(i, j - 14)] };
            // Relative to the column's largest entry, scaled by the states' sizes.
            let size = (0..14)
                .map(|r| (if j < 14 { a[(r, j)] } else { b[(r, j - 14)] } / STATE_SCALE[r]).abs())
                .fold(1e-12, f64::max);
            let err = ((exact - fd[i]) / STATE_SCALE[i]).abs() / size;
            assert!(
                err < 1e-5,
                "d end[{i}] / d[{j}]: exact {exact:e}, differences {:e}",
                fd[i]
            );
        }
    }
}

#[test]
fn a_fixed_caps_run_is_a_point_of_the_problem_and_rides_again() {
    let (scenario, limit) = reference();
    // (On S3 the reference lowside holds with 50 N m; it falls with 150.)
    let cap = 50.0;
    let r = run(&scenario, ModelKind::S3, &mut FixedCap { cap }).unwrap();
    assert!(r.fall_time.is_none());
    let controls = cap_controls(&scenario, &limit, cap);
    let w = limit.point_from_controls(&controls);
    let (states, _) = limit.trajectory(&w);
    // The map's nodes are the loop's samples (DOPRI5 at 1e-9) to within the
    // Runge-Kutta steps' error.
    let mut worst = [0.0_f64; 3];
    for (k, s) in states.iter().enumerate() {
        let t = limit.times[k];
        let sample = r
            .samples
            .iter()
            .min_by(|p, q| (p.t - t).abs().total_cmp(&(q.t - t).abs()))
            .unwrap();
        assert!(
            (sample.t - t).abs() < 1e-9,
            "node {k} at {t} s: the nearest sample at {} s ({} samples)",
            sample.t,
            r.samples.len()
        );
        let xa = SVector::<f64, 14>::from_fn(|i, _| if i < NX { sample.x[i] } else { sample.z });
        worst[0] = worst[0].max((s[X1] - xa[X1]).abs());
        worst[1] = worst[1].max((s[PHI] - xa[PHI]).abs());
        worst[2] = worst[2].max(((s - xa).component_div(&SVector::from(STATE_SCALE))).amax());
    }
    assert!(
        worst[0] < 1e-4 && worst[1] < 1e-5 && worst[2] < 1e-3,
        "x1 {:e} m/s, phi {:e} rad, scaled {:e}",
        worst[0],
        worst[1],
        worst[2]
    );
    // Its controls, replayed, are the cap's run again.
    let mut replay = limit.replay(&w);
    let again = run(&scenario, ModelKind::S3, &mut replay).unwrap();
    let (a, b) = (r.samples.last().unwrap(), again.samples.last().unwrap());
    assert!((a.x - b.x).amax() < 1e-9, "{} against {}", a.x, b.x);
    assert_eq!(r.fall_time, again.fall_time);
}

/// The loop's verdict on a run as the limit poses it: no fall, the roll within
/// the band throughout and within 5 deg of the turn's at the end.
fn holds(r: &motodyn_control::ClosedLoopRun) -> bool {
    r.held()
}

/// The limit of a short lowside (the reference braking cut at 5.4 s: 40
/// periods) solved from the best cap's run: it takes off at least the cap's
/// speed (and the rider's where the rider holds), and its controls replayed in
/// the closed loop hold with the same speed drop to 1e-3 m/s.
#[cfg(motodyn_ipopt)]
#[test]
fn the_limit_of_a_short_lowside_bounds_the_caps_and_rides_in_the_loop() {
    let mut scenario = Scenario::reference();
    scenario.run.t_end = 5.4;
    let plant = S3::new(scenario.load_params().unwrap()).unwrap();
    let mut limit = Limit::new(&scenario, plant, LimitSettings::default()).unwrap();
    let mut best: Option<(f64, motodyn_control::ClosedLoopRun)> = None;
    for cap in (0..=500).step_by(25) {
        let r = run(&scenario, ModelKind::S3, &mut FixedCap { cap: cap as f64 }).unwrap();
        if holds(&r) {
            best = Some((cap as f64, r));
        }
    }
    let (cap, best) = best.expect("a cap holds");
    let cap_drop = best.speed_drop().unwrap();
    limit.start_from(limit.point_from_run(&best));
    let options = motodyn_optimal::Options {
        extra: vec![
            (
                "mu_strategy".into(),
                motodyn_optimal::OptionValue::Str("adaptive".into()),
            ),
            (
                "limited_memory_max_history".into(),
                motodyn_optimal::OptionValue::Int(30),
            ),
        ],
        ..Default::default()
    };
    let s = limit.solve(&options).unwrap();
    let mut replay = limit.tracking_replay(&s.solution.x);
    let again = run(&scenario, ModelKind::S3, &mut replay).unwrap();
    let replay_drop = again.speed_drop().unwrap();
    eprintln!(
        "cap {cap} N m: drop {cap_drop:.4}; limit {:.4} (relaxed {:.4}, restricted {}), {} it, {:.1} s, KKT {:.1e}, violation {:.1e}; replay {replay_drop:.5}, clamps {:?}",
        s.speed_drop,
        s.relaxed_speed_drop,
        s.restricted,
        s.iterations,
        s.solve_s,
        s.solution.kkt_residual,
        s.solution.max_violation,
        again.clamps
    );
    assert!(s.solution.max_violation < 1e-6 && s.solution.kkt_residual < 1e-4);
    assert!(s.relaxed_speed_drop >= s.speed_drop - 1e-6);
    assert!(
        s.speed_drop >= cap_drop - 1e-3,
        "{} < {cap_drop}",
        s.speed_drop
    );
    assert!(
        holds(&again),
        "{:?} {}",
        again.fall_time,
        again.max_roll_deviation
    );
    assert!(
        (replay_drop - s.speed_drop).abs() < 1e-3,
        "{replay_drop} against {}",
        s.speed_drop
    );
}

/// The NLP's constraint Jacobian (every row: continuity, rate, the front slip at
/// the nodes, the inner rules after each Runge-Kutta step) against central
/// differences of its constraints, at a point in hard braking.
#[test]
fn the_constraint_jacobian_is_that_of_the_constraints() {
    let mut scenario = Scenario::reference();
    scenario.run.t_end = 5.1;
    let plant = S3::new(scenario.load_params().unwrap()).unwrap();
    let settings = LimitSettings {
        substeps: 3,
        ..Default::default()
    };
    let mut limit = Limit::new(&scenario, plant, settings).unwrap();
    let n = limit.intervals();
    assert_eq!(n, 10);
    let m = limit.num_constraints();
    assert_eq!(m, 10 * 14 + 9 + 10 + 10 * 4);
    // Controls that move the state: the brake command inside the period's
    // demand (-5 k to -5 (k + 1) N m) but at none of its Runge-Kutta stages'
    // demands (where `max(c, d)` has its kink), steering torque; the nodes off
    // the trajectory a little, so that continuity rows are not zero.
    let controls: Vec<[f64; 2]> = (0..n).map(|k| [-5.0 * k as f64 - 2.3, 3.0]).collect();
    let mut w = limit.point_from_controls(&controls);
    for (i, v) in w.iter_mut().enumerate().skip(14) {
        *v += 1e-3 * ((i * 7919) % 13) as f64 / 13.0;
    }
    let pattern = limit.jacobian_structure();
    let mut values = vec![0.0; pattern.len()];
    limit.jacobian_values(&w, true, &mut values).unwrap();
    let mut dense = vec![vec![0.0; w.len()]; m];
    for (&(r, c), v) in pattern.iter().zip(&values) {
        dense[r][c] += v;
    }
    let g = |limit: &mut Limit<S3>, w: &[f64]| {
        let mut g = vec![0.0; m];
        limit.constraints(w, true, &mut g).unwrap();
        g
    };
    let h = 1e-6;
    let mut worst = (0.0_f64, 0, 0);
    for c in 0..w.len() {
        let (mut p, mut q) = (w.clone(), w.clone());
        p[c] += h;
        q[c] -= h;
        let (gp, gq) = (g(&mut limit, &p), g(&mut limit, &q));
        for r in 0..m {
            let fd = (gp[r] - gq[r]) / (2.0 * h);
            let err = (fd - dense[r][c]).abs() / (1.0 + fd.abs());
            if err > worst.0 {
                worst = (err, r, c);
            }
        }
    }
    assert!(
        worst.0 < 1e-5,
        "row {} column {}: {:e} off",
        worst.1,
        worst.2,
        worst.0
    );
    // The inner rules are live: the front slip's rows are not all zero.
    let inner = 10 * 14 + 9 + 10;
    assert!(
        (0..10).any(|k| dense[inner + 4 * k].iter().any(|v| v.abs() > 1e-3)),
        "the inner front-slip rows have no derivatives"
    );
}
