//! The extended Kalman filter: its Kalman steps on a linear system converge to
//! the steady-state covariance of the filter's Riccati equation; on the bike,
//! with production sensors, its estimate follows the truth.

use motodyn_control::baselines::Rider;
use motodyn_control::closed_loop::{ClosedLoopRun, run_believing};
use motodyn_control::ekf::{Ekf, kalman_correct, kalman_predict};
use motodyn_control::estimator::Knowledge;
use motodyn_control::riccati::solve_dare;
use motodyn_control::settings::{EstimatorKind, EstimatorSettings};
use motodyn_model::ModelKind;
use motodyn_model::scenario::{Belief, Scenario};
use motodyn_model::sensors::{Preset, SensorsSection};
use motodyn_model::state::*;
use nalgebra::{DMatrix, SMatrix, SVector};

#[test]
fn kalman_steps_converge_to_the_riccati_steady_state_covariance() {
    // A lightly damped oscillator and a drifting bias, position measured.
    let phi = SMatrix::<f64, 3, 3>::new(0.99, 0.1, 0.0, -0.2, 0.97, 0.05, 0.0, 0.0, 1.0);
    let q = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1e-4, 4e-4, 1e-6));
    let hm = SMatrix::<f64, 1, 3>::new(1.0, 0.0, 1.0);
    let r = SMatrix::<f64, 1, 1>::new(0.01);
    // The a-priori steady covariance solves the dual DARE (A = Phi', B = H').
    let dare = solve_dare(
        &DMatrix::from_fn(3, 3, |i, j| phi[(j, i)]),
        &DMatrix::from_fn(3, 1, |i, _| hm[(0, i)]),
        &DMatrix::from_fn(3, 3, |i, j| q[(i, j)]),
        &DMatrix::from_fn(1, 1, |_, _| r[(0, 0)]),
    )
    .unwrap();
    let mut x = SVector::<f64, 3>::zeros();
    let mut p = SMatrix::<f64, 3, 3>::identity();
    let mut prior = p;
    for _ in 0..3000 {
        kalman_predict(&mut p, &phi, &q);
        prior = p;
        let h = hm * x;
        kalman_correct(&mut x, &mut p, &(h * 0.0), &h, &hm, &r).unwrap();
    }
    let want = SMatrix::<f64, 3, 3>::from_fn(|i, j| dare.p[(i, j)]);
    let err = (prior - want).norm() / want.norm();
    println!("|P - P_dare| / |P_dare| = {err:.2e}");
    assert!(err < 1e-9, "{err}\n{prior}\n{want}");
}

fn sensing(plant_friction: f64, t_end: f64) -> (ClosedLoopRun, f64) {
    let mut s = Scenario::reference();
    s.sensors = Some(SensorsSection {
        preset: Preset::Production,
        seed: 3,
        ..SensorsSection::default()
    });
    s.controller = Some(Belief::default());
    s.run.t_end = t_end;
    s.validate().unwrap();
    let nominal = s.load_params().unwrap();
    let mut truth = nominal.clone();
    truth.scale_friction(plant_friction);
    let mut ekf = Ekf::new(EstimatorSettings {
        kind: EstimatorKind::Ekf,
        ..EstimatorSettings::default()
    });
    let run = run_believing(
        &s,
        &truth,
        &nominal,
        ModelKind::S,
        &mut Rider,
        Knowledge::Estimated(&mut ekf),
    )
    .unwrap();
    (run, plant_friction)
}

fn report(run: &ClosedLoopRun, truth_mu: f64) -> (f64, f64, f64) {
    let mut sq = 0.0;
    let mut max: f64 = 0.0;
    let mut n = 0.0;
    let mut mu_end = f64::NAN;
    for s in &run.samples {
        if let Some(e) = s.estimate {
            let d = (e.x[PHI] - s.x[PHI]).to_degrees();
            sq += d * d;
            max = max.max(d.abs());
            n += 1.0;
            mu_end = e.friction.map_or(f64::NAN, |f| f.scale);
            if (s.t * 100.0).round() as i64 % 50 == 0 {
                println!(
                    "t {:.2} roll {:.2} est {:.2} sd {:.2} | x1 {:.2} est {:.2} | Yr {:.0} est {:.0} | mu {:.3} +- {:.3} (truth {truth_mu})",
                    s.t,
                    s.x[PHI].to_degrees(),
                    e.x[PHI].to_degrees(),
                    e.sd[PHI].to_degrees(),
                    s.x[X1],
                    e.x[X1],
                    s.x[YR],
                    e.x[YR],
                    e.friction.unwrap().scale,
                    e.friction.unwrap().sd
                );
            }
        }
    }
    ((sq / n).sqrt(), max, mu_end)
}

/// The friction estimate at time `t` of the run.
fn friction_at(run: &ClosedLoopRun, t: f64) -> f64 {
    run.samples
        .iter()
        .find(|s| s.t >= t - 1e-9)
        .and_then(|s| s.estimate)
        .and_then(|e| e.friction)
        .map_or(f64::NAN, |f| f.scale)
}

#[test]
fn on_the_bike_the_filter_follows_the_truth() {
    // The reference lowside with the rider alone (it falls near 6 s), production
    // sensors, the filter on the nominal model (friction 1) while the road's is
    // 1.0 or 0.9. Before the braking the tyres work in their linear range and
    // the friction is not observable; braking from 5 s drives the rear tyre
    // toward its peak, and the estimate finds the road's.
    for mu in [1.0, 0.9] {
        let (run, _) = sensing(mu, 10.0);
        assert!(run.fall_time.is_some(), "the rider alone falls");
        assert_eq!(run.information, "sensors");
        assert_eq!(run.estimator, "ekf");
        let (rms, max, _) = report(&run, mu);
        let late = friction_at(&run, 5.75);
        println!(
            "plant friction {mu}: roll error rms {rms:.3} deg, max {max:.3} deg; friction at 5 s {:.3}, at 5.75 s {late:.3}",
            friction_at(&run, 5.0)
        );
        // (0.74 deg RMS before the gyros' standstill calibration; the largest
        // error comes in the fall.)
        assert!(rms < 0.4 && max < 3.0, "{rms} {max}");
        assert!((late - mu).abs() < 0.03, "{late} vs {mu}");
        // Consistency while the bike is up (|phi| < 60 deg): the roll errors sit
        // within a few of the filter's own standard deviations.
        let (worst, at) = run
            .samples
            .iter()
            .filter(|s| s.x[PHI].abs() < 60f64.to_radians())
            .filter_map(|s| {
                s.estimate
                    .map(|e| (((e.x[PHI] - s.x[PHI]) / e.sd[PHI]).abs(), s.t))
            })
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        println!("largest normalized roll error {worst:.2} at {at:.2} s");
        assert!(worst < 4.0, "normalized roll error {worst} at {at}");
    }
}

#[test]
fn a_correction_that_would_lose_positive_definiteness_is_an_error() {
    let hm = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
    // A measurement variance below -P: the innovation covariance is negative.
    // One of -0.9 keeps it positive (0.1) but makes the Joseph form indefinite.
    for (r, says) in [(-2.0, "positive definite"), (-0.9, "positive definiteness")] {
        let mut x = SVector::<f64, 2>::zeros();
        let mut p = SMatrix::<f64, 2, 2>::identity();
        let e = kalman_correct(
            &mut x,
            &mut p,
            &SVector::<f64, 1>::new(1.0),
            &SVector::<f64, 1>::new(0.0),
            &hm,
            &SMatrix::<f64, 1, 1>::new(r),
        )
        .unwrap_err();
        assert!(e.contains(says), "{r}: {e}");
    }
}

/// Roll error (RMS, max; deg) of the filter with the rider alone in a steady
/// turn, production sensors with the calibration given (or none).
fn steady_roll_error(seed: u64, speed: f64, roll_deg: f64, standstill: f64) -> (f64, f64) {
    let mut s = Scenario::reference();
    let mut sensors = SensorsSection {
        preset: Preset::Production,
        seed,
        ..SensorsSection::default()
    };
    sensors.imu.gyro_standstill = Some(standstill);
    s.sensors = Some(sensors);
    s.controller = Some(Belief::default());
    s.turn.speed = speed;
    s.turn.roll = -roll_deg.to_radians();
    s.run.t_end = 4.0;
    s.validate().unwrap();
    let nominal = s.load_params().unwrap();
    let mut ekf = Ekf::new(EstimatorSettings {
        kind: EstimatorKind::Ekf,
        ..EstimatorSettings::default()
    });
    let run = run_believing(
        &s,
        &nominal,
        &nominal,
        ModelKind::S,
        &mut Rider,
        Knowledge::Estimated(&mut ekf),
    )
    .unwrap();
    assert!(run.fall_time.is_none());
    let errs: Vec<f64> = run
        .samples
        .iter()
        .filter_map(|s| s.estimate.map(|e| (e.x[PHI] - s.x[PHI]).to_degrees()))
        .collect();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    (rms, errs.iter().fold(0.0, |m: f64, e| m.max(e.abs())))
}

#[test]
fn the_gyros_standstill_calibration_makes_a_steady_turns_roll_observable() {
    // In a steady turn the roll shows in the ratio of the yaw rate's body-axis
    // components and in the specific force's size; the gyros' 1 deg/s and the
    // accelerometers' 50 mg offsets each move those as much as 2-3 deg of roll,
    // and with both unknown the filter cannot tell them from the roll. With the
    // gyros' offsets measured at a standstill (production: 1 s, 60 s before),
    // it can. Turns (40 m/s, 40 deg), (25, 35), (50, 30); seeds 1-4.
    let mut with = (0.0, 0.0f64, 0.0f64);
    let mut without = (0.0, 0.0f64, 0.0f64);
    let mut n = 0.0;
    for (speed, roll) in [(40.0, 40.0), (25.0, 35.0), (50.0, 30.0)] {
        for seed in 1..=4 {
            let a = steady_roll_error(seed, speed, roll, 1.0);
            let b = steady_roll_error(seed, speed, roll, 0.0);
            with = (with.0 + a.0, with.1.max(a.0), with.2.max(a.1));
            without = (without.0 + b.0, without.1.max(b.0), without.2.max(b.1));
            n += 1.0;
        }
    }
    println!(
        "roll error, calibrated: mean RMS {:.3}, worst RMS {:.3}, max {:.3} deg; \
         not calibrated: {:.3}, {:.3}, {:.3} deg",
        with.0 / n,
        with.1,
        with.2,
        without.0 / n,
        without.1,
        without.2
    );
    assert!(with.1 < 0.3 && with.2 < 1.5, "{with:?}");
    assert!(without.0 > 3.0 * with.0, "{without:?} vs {with:?}");
}
