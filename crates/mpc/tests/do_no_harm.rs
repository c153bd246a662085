//! Do no harm: with no brake demand, the MPC reading the filter through
//! production sensors never makes a ridden turn fall, nor leaves it more than
//! 5 deg of roll from the rider-alone run, where the rider alone holds, for
//! belief errors of friction +-20 %, total mass +-10 % and cornering stiffness
//! +-20 %, alone and combined (the eight corners), in six turns. The shipped
//! MPC adds nothing before a brake (0.00 deg from the rider's roll). Steering
//! from the first step it still holds the property in five of the turns (0.48
//! deg at most: 30 m/s, 40 deg, belief friction 1.2, mass 0.9, stiffness 1.2;
//! 2.84 deg before the gyros' standstill calibration and the filter's warm-up,
//! docs/SENSORS.md), not in the sixth, at the limit.
//!
//! Why the MPC adds no steering torque before the rider first brakes
//! (`bounds.tau_add_before_braking`, false by default): at 40 m/s and 44 deg,
//! 0.8 deg from the plant's largest steady roll, a belief of friction 1.2 (the
//! truth 1.0) makes the filter's lateral speed 1.9 m/s where it is 3.5 m/s. In a
//! steady turn no sensor here separates the friction from the sideslip (the
//! same forces come from a grippier tyre at a smaller slip angle), so the bias
//! stays; the MPC steering on that estimate leaned the bike past the limit for
//! every sensor seed tried (1-8), where the rider alone and the MPC with the full
//! state hold. With no brake to protect, steering can only add harm; from the
//! rider's first brake demand the MPC steers as before
//! ([`the_cause_an_mpc_steering_before_the_brake_on_the_filter_falls_at_the_limit`]).

//! The truth is the shipped parameter set; the belief is scaled
//! (`[controller] road_friction`, `mass_scale`, `cornering_stiffness_scale`).
//! Before the MPC estimated its model's error (`mpc.disturbance_time_constant`),
//! a belief of friction 1.2 at 30 m/s and 40 deg fell at 4.8 s, and with
//! friction 1.2, mass 1.1 and stiffness 1.2 at 40 m/s and 40 deg the roll left
//! the rider's by 46 deg.

use motodyn_control::settings::{EstimatorKind, MpcSettings};
use motodyn_model::ModelKind;
use motodyn_model::scenario::{Belief, Scenario};
use motodyn_model::sensors::{Preset, SensorsSection};
use motodyn_model::state::{PHI, Y1};
use motodyn_mpc::builtin::ControllerKind;

/// (friction, mass, cornering stiffness) scales of the belief.
fn belief_errors() -> Vec<(f64, f64, f64)> {
    let mut v = vec![
        (0.8, 1.0, 1.0),
        (1.2, 1.0, 1.0),
        (1.0, 0.9, 1.0),
        (1.0, 1.1, 1.0),
        (1.0, 1.0, 0.8),
        (1.0, 1.0, 1.2),
    ];
    for f in [0.8, 1.2] {
        for m in [0.9, 1.1] {
            for c in [0.8, 1.2] {
                v.push((f, m, c));
            }
        }
    }
    v
}

#[test]
fn without_braking_the_mpc_on_a_wrong_model_does_no_harm() {
    // The shipped MPC (no steering before the brake), in six turns up to 0.8 deg
    // from the plant's limit.
    let turns = [
        (20.0, 30.0),
        (25.0, 35.0),
        (30.0, 40.0),
        (40.0, 40.0),
        (40.0, 44.0),
        (50.0, 35.0),
    ];
    let worst = no_harm(false, &turns);
    assert!(worst < 0.05, "{worst}");
    // Steering from the first step, the model-error estimate alone keeps the
    // property away from the limit (before it, a belief of friction 1.2 at
    // 30 m/s and 40 deg fell at 4.8 s); at 44 deg it does not (see the test
    // below).
    no_harm(true, &turns[..4]);
    no_harm(true, &turns[5..]);
}

/// The largest deviation (deg) from the rider-alone roll over the belief
/// errors in these turns, asserting the property.
fn no_harm(steer_before_braking: bool, turns: &[(f64, f64)]) -> f64 {
    let mut settings = MpcSettings::default();
    settings.estimator.kind = EstimatorKind::Ekf;
    settings.bounds.tau_add_before_braking = steer_before_braking;
    let mpc = ControllerKind::Mpc(settings);
    let mut base = Scenario::reference();
    base.sensors = Some(SensorsSection {
        preset: Preset::Production,
        seed: 11,
        ..SensorsSection::default()
    });
    for t in &mut base.brake.torques {
        *t = 0.0;
    }
    base.run.t_end = 4.0;
    let truth = base.load_params().unwrap();
    let mut worst: (f64, String) = (0.0, String::new());
    for &(speed, roll_deg) in turns {
        let mut s = base.clone();
        s.turn.speed = speed;
        s.turn.roll = -f64::to_radians(roll_deg);
        s.validate().unwrap();
        let rider = ControllerKind::Rider
            .run(&s, &truth, &truth, ModelKind::S)
            .unwrap();
        assert!(
            rider.held(),
            "the rider alone holds {speed} m/s {roll_deg} deg"
        );
        for (f, m, c) in belief_errors() {
            let mut b = s.clone();
            b.controller = Some(Belief {
                params: None,
                road_friction: f,
                mass_scale: m,
                cornering_stiffness_scale: c,
            });
            b.validate().unwrap();
            let nominal = b.nominal_params(&truth).unwrap();
            let run = mpc.run(&b, &truth, &nominal, ModelKind::S).unwrap();
            let case = format!(
                "{speed} m/s {roll_deg} deg, belief friction {f} mass {m} stiffness {c}, steering before the brake {steer_before_braking}"
            );
            assert_eq!(run.information, "sensors", "{case}");
            assert_eq!(run.fall_time, None, "{case}");
            assert_eq!(run.samples.len(), rider.samples.len(), "{case}");
            let dev = run
                .samples
                .iter()
                .zip(&rider.samples)
                .map(|(a, r)| (a.x[PHI] - r.x[PHI]).abs())
                .fold(0.0, f64::max)
                .to_degrees();
            assert!(dev <= 5.0, "{case}: {dev:.2} deg from the rider-alone run");
            if dev > worst.0 {
                worst = (dev, case);
            }
        }
    }
    println!(
        "steering before the brake {steer_before_braking}: largest roll from the rider-alone run {:.2} deg ({})",
        worst.0, worst.1
    );
    worst.0
}

/// The cause behind `bounds.tau_add_before_braking = false` (see the module's
/// doc): 40 m/s at 44 deg, no brake, the road's friction 1.0 believed 1.2.
#[test]
fn the_cause_an_mpc_steering_before_the_brake_on_the_filter_falls_at_the_limit() {
    let mut s = Scenario::reference();
    s.sensors = Some(SensorsSection {
        preset: Preset::Production,
        seed: 1,
        ..SensorsSection::default()
    });
    for t in &mut s.brake.torques {
        *t = 0.0;
    }
    s.run.t_end = 4.0;
    s.turn.speed = 40.0;
    s.turn.roll = -f64::to_radians(44.0);
    let truth = s.load_params().unwrap();
    s.controller = Some(Belief {
        params: None,
        road_friction: 1.2,
        mass_scale: 1.0,
        cornering_stiffness_scale: 1.0,
    });
    s.validate().unwrap();
    let nominal = s.nominal_params(&truth).unwrap();
    // The cause, shown in the MPC as it was tuned when it was found.
    let mut steering = MpcSettings::before_training();
    steering.bounds.tau_add_before_braking = true;
    let mut on_filter = steering.clone();
    on_filter.estimator.kind = EstimatorKind::Ekf;
    let full = ControllerKind::Mpc(steering)
        .run(&s, &truth, &nominal, ModelKind::S)
        .unwrap();
    let filtered = ControllerKind::Mpc(on_filter.clone())
        .run(&s, &truth, &nominal, ModelKind::S)
        .unwrap();
    let mut shipped_settings = MpcSettings::default();
    shipped_settings.estimator.kind = EstimatorKind::Ekf;
    assert!(!shipped_settings.bounds.tau_add_before_braking);
    let shipped = ControllerKind::Mpc(shipped_settings)
        .run(&s, &truth, &nominal, ModelKind::S)
        .unwrap();
    let at = |t: f64| {
        filtered
            .samples
            .iter()
            .find(|x| x.t >= t)
            .map(|x| (x.x[Y1], x.estimate.map_or(f64::NAN, |e| e.x[Y1])))
            .unwrap()
    };
    let (y1, y1_est) = at(0.5);
    println!(
        "full state: fall {:?}; on the filter: fall {:?} (y1 {y1:.2} m/s, estimated {y1_est:.2}); \
         shipped: fall {:?}",
        full.fall_time, filtered.fall_time, shipped.fall_time
    );
    assert!(full.held(), "the MPC with the full state holds");
    assert!(
        filtered.fall_time.is_some(),
        "the MPC steering on the filter falls"
    );
    assert!(
        y1 - y1_est > 1.0,
        "the filter's sideslip is biased: {y1} vs {y1_est}"
    );
    assert!(
        shipped.held(),
        "the shipped MPC does not steer before the brake"
    );
}
