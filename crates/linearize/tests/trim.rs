//! Steady-turn trims of S, S3, S2.

use motodyn_linearize::LinearizeError;
use motodyn_linearize::trim::{TrimOptions, TurnTrim, residual, steady_turn};
use motodyn_model::state::*;
use motodyn_model::{Bike, Params, S, S2, S3};

fn turn<B: Bike>(b: &B, v: f64, deg: f64) -> Result<TurnTrim, LinearizeError> {
    steady_turn(b, v, deg.to_radians(), &TrimOptions::default())
}

fn models(p: &Params) -> (S, S3, S2) {
    (
        S::new(p.clone()).unwrap(),
        S3::new(p.clone()).unwrap(),
        S2::new(p.clone()).unwrap(),
    )
}

/// The full right-hand side at the trim: every trimmed rate at its rounding floor,
/// the kinematic rates and the fixed entries as the definition says.
fn check_trim<B: Bike>(b: &B, t: &TurnTrim) {
    assert!(t.residual < 1e-9, "{}: residual {:e}", t.model, t.residual);
    let r = residual(
        b,
        t.speed,
        t.roll,
        &[t.delta, t.y1, t.psid, t.tau, t.yr, t.yf],
    );
    assert!(r.iter().all(|v| v.abs() < 1e-9), "{}: {r:?}", t.model);
    let dx = b.rhs(&t.x, &t.u);
    for i in [PHI, DELTA, Y1, PSID, PHID, DELTAD, YR, YF] {
        // phid = deltad = 0 makes d(phi)/dt = d(delta)/dt = 0 exactly; the tyre rates
        // are the relaxed-force residuals times x1 / relax_y (about 160 /s).
        assert!(
            dx[i].abs() < 1e-6,
            "{}: d({})/dt = {:e}",
            t.model,
            STATE_NAMES[i],
            dx[i]
        );
    }
    // Rolling without slip, so Xr, Xf stay at zero.
    assert!(dx[XR].abs() < 1e-6 && dx[XF].abs() < 1e-6);
    // The quasi-steady turn loses speed slowly (Yf sin gamma along x1), it does not gain.
    assert!(
        dx[X1] < 0.0 && dx[X1] > -0.5,
        "{}: dx1 = {}",
        t.model,
        dx[X1]
    );
}

#[test]
fn reference_turn_residuals_are_below_1e_9() {
    let (s, s3, s2) = models(&Params::default());
    let ts = turn(&s, 40.0, -40.0).unwrap();
    let t3 = turn(&s3, 40.0, -40.0).unwrap();
    let t2 = turn(&s2, 40.0, -40.0).unwrap();
    check_trim(&s, &ts);
    check_trim(&s3, &t3);
    check_trim(&s2, &t2);
    // A left turn: leaning left, yawing left, forces to the left.
    for t in [&ts, &t3, &t2] {
        assert!(t.psid < 0.0 && t.yr < 0.0 && t.yf < 0.0, "{t:?}");
        // Lateral force balance of the whole bike, to first order: Yr + Yf = m x1 psid
        // (the small d(y1)/dt-free terms of the front frame's yaw make up the rest).
        let p = Params::default();
        let m = p.mass.mr + p.mass.mf;
        let bal = (t.yr + t.yf) / (m * t.speed * t.psid);
        assert!((bal - 1.0).abs() < 0.02, "{}: force balance {bal}", t.model);
    }
    // S's turn is close to the point-mass estimate psid = g tan(phi) / x1.
    let est = 9.81 * (-40f64).to_radians().tan() / 40.0;
    assert!((ts.psid / est - 1.0).abs() < 0.05, "{} vs {est}", ts.psid);
}

/// S3 is S with the mechanical right-hand side expanded to first order in delta:
/// the two differ by O(delta^2) in every equation, roll exact in both. The trims
/// therefore differ by O(delta^2) too, and coincide as the trim's steering angle
/// goes to zero. At fixed roll delta ~ wheelbase g tan(phi) / x1^2 falls with the
/// square of the speed: from 20 to 40 m/s delta falls about 4 times, and the S - S3
/// differences about 16 times (8 to 33 measured: the O(delta^2) coefficients depend
/// on the speed too). A first-order error in S3 would shrink them only 4 times.
#[test]
fn s_and_s3_trims_coincide_at_small_delta() {
    let (s, s3, _) = models(&Params::default());
    let mut runs = Vec::new();
    for v in [20.0, 40.0] {
        let a = turn(&s, v, -40.0).unwrap();
        let b = turn(&s3, v, -40.0).unwrap();
        let za = [a.delta, a.y1, a.psid, a.tau, a.yr, a.yf];
        let zb = [b.delta, b.y1, b.psid, b.tau, b.yr, b.yf];
        let diff: [f64; 6] = std::array::from_fn(|k| (za[k] - zb[k]).abs());
        println!("v = {v}: delta_S = {:.5} rad, |S - S3| = {diff:?}", a.delta);
        runs.push((a.delta, za, diff));
    }
    let (d20, _, a20) = runs[0];
    let (d40, z40, a40) = runs[1];
    let lin = d20 / d40;
    for k in 0..6 {
        // At 40 m/s (delta = 0.4 deg) the trims agree to better than 0.5 %.
        assert!(
            a40[k] < 5e-3 * z40[k].abs(),
            "unknown {k}: {} of {}",
            a40[k],
            z40[k]
        );
        // ... and the difference shrinks like delta^2, not like delta.
        let shrink = a20[k] / a40[k];
        assert!(
            shrink > 1.5 * lin && shrink > lin * lin / 2.5 && shrink < 2.5 * lin * lin,
            "unknown {k}: shrank {shrink}, delta ratio {lin}"
        );
    }
}

#[test]
fn paper_load_has_no_40_deg_turn_for_s_and_s3() {
    let (s, s3, s2) = models(&Params::paper_load());
    for e in [turn(&s, 40.0, -40.0), turn(&s3, 40.0, -40.0)] {
        match e {
            Err(LinearizeError::NoSuchTurn { max_roll, roll, .. }) => {
                assert_eq!(roll, (-40f64).to_radians());
                // The rear tyre saturates near 36 deg (its peak 1005 N against about
                // 59 % of m g tan(phi)).
                let m = max_roll.to_degrees();
                assert!(m < -35.0 && m > -37.0, "largest roll {m}");
                let msg = e.unwrap_err().to_string();
                assert!(
                    msg.contains("no steady turn") && msg.contains("up to about"),
                    "{msg}"
                );
            }
            other => panic!("expected NoSuchTurn, got {other:?}"),
        }
    }
    // S2's small-roll forces leave a turn at 40 deg, up to about 42 deg.
    check_trim(&s2, &turn(&s2, 40.0, -40.0).unwrap());
    match turn(&s2, 40.0, -43.0) {
        Err(LinearizeError::NoSuchTurn { max_roll, .. }) => {
            assert!(
                (max_roll.to_degrees() + 42.0).abs() < 1.0,
                "{}",
                max_roll.to_degrees()
            );
        }
        other => panic!("expected NoSuchTurn, got {other:?}"),
    }
    // At 35 deg all three have a turn.
    check_trim(&s, &turn(&s, 40.0, -35.0).unwrap());
    check_trim(&s3, &turn(&s3, 40.0, -35.0).unwrap());
    check_trim(&s2, &turn(&s2, 40.0, -35.0).unwrap());
}

#[test]
fn mirror_turns_are_mirrored() {
    let (s, _, _) = models(&Params::default());
    let l = turn(&s, 30.0, -25.0).unwrap();
    let r = turn(&s, 30.0, 25.0).unwrap();
    for (a, b) in [
        (l.delta, r.delta),
        (l.y1, r.y1),
        (l.psid, r.psid),
        (l.tau, r.tau),
        (l.yr, r.yr),
        (l.yf, r.yf),
    ] {
        assert!((a + b).abs() < 1e-9 * a.abs().max(1.0), "{a} vs {b}");
    }
}

#[test]
fn straight_running_is_the_zero_trim() {
    let (s, _, _) = models(&Params::default());
    let t = turn(&s, 30.0, 0.0).unwrap();
    for v in [t.delta, t.y1, t.psid, t.tau, t.yr, t.yf] {
        assert!(v.abs() < 1e-12, "{t:?}");
    }
}

#[test]
fn bad_arguments_are_typed_errors() {
    let (s, _, _) = models(&Params::default());
    for (v, r) in [
        (f64::NAN, 0.1),
        (-3.0, 0.1),
        (30.0, 1.6),
        (30.0, f64::INFINITY),
    ] {
        match steady_turn(&s, v, r, &TrimOptions::default()) {
            Err(LinearizeError::InvalidInput { .. }) => {}
            other => panic!("({v}, {r}): expected InvalidInput, got {other:?}"),
        }
    }
}

/// At 5 m/s and 30 deg (a 4.4 m turn) the equations have a second solution with 44
/// deg of steer and 46 N m of torque, which Newton from the kinematic guess alone
/// found. Continuation in roll keeps the trim on the branch from straight running:
/// the steer is near the kinematic wheelbase / radius.
#[test]
fn tight_turns_stay_on_the_branch_from_straight_running() {
    let (s, _, _) = models(&Params::default());
    let t = turn(&s, 5.0, -30.0).unwrap();
    check_trim(&s, &t);
    let kinematic = -1.4 * t.psid.abs() / 5.0 / 0.4715f64.cos();
    assert!(
        t.delta.abs() < 0.4 && (t.delta / kinematic - 1.0).abs() < 0.25,
        "{t:?} vs {kinematic}"
    );
    assert!(t.tau.abs() < 5.0, "{}", t.tau);
}

/// The turn of a given radius: the same turn as the one at its roll.
#[test]
fn turn_of_a_given_radius_is_the_turn_at_its_roll() {
    use motodyn_linearize::trim::steady_turn_radius;
    let (s, _, _) = models(&Params::default());
    let at_roll = turn(&s, 30.0, -30.0).unwrap();
    let radius = at_roll.speed / at_roll.psid;
    let r = steady_turn_radius(&s, 30.0, radius, &TrimOptions::default()).unwrap();
    check_trim(&s, &r);
    assert!((r.psid - at_roll.psid).abs() < 1e-12);
    assert!(
        (r.roll - at_roll.roll).abs() < 1e-9,
        "{} vs {}",
        r.roll,
        at_roll.roll
    );
    assert!((r.delta - at_roll.delta).abs() < 1e-9 && (r.tau - at_roll.tau).abs() < 1e-6);
    assert!((r.radius() - radius).abs() < 1e-9);
    // A 50 m turn at 30 m/s needs 61.5 deg by the point-mass estimate: too steep
    // for the tyres (peak 1 g), no such turn.
    assert!(matches!(
        steady_turn_radius(&s, 30.0, -50.0, &TrimOptions::default()),
        Err(LinearizeError::NoSuchTurn { .. })
    ));
    assert!(matches!(
        steady_turn_radius(&s, 30.0, 0.5, &TrimOptions::default()),
        Err(LinearizeError::InvalidInput { .. })
    ));
}
