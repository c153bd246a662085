//! Do no harm: with no brake demand, the MPC reading the filter through
//! production sensors never makes a ridden turn fall, nor leaves it more than
//! 5 deg of roll from the rider-alone run, where the rider alone holds, for
//! belief errors of friction +-20 %, total mass +-10 % and cornering stiffness
//! +-20 %, alone and combined (the eight corners), in five turns. The largest
//! deviation: 0.48 deg (30 m/s, 40 deg, belief friction 1.2, mass 0.9,
//! stiffness 1.2); 2.84 deg before the gyros' standstill calibration and the
//! filter's warm-up (docs/SENSORS.md).
//!
//! Not yet held, so not in the grid: 40 m/s at 44 deg, 0.8 deg from the
//! plant's largest steady roll. With the full state the MPC holds there for all
//! fourteen belief errors (0.64 deg at most from the rider's roll). With the
//! filter, one falls: friction 1.2, mass 0.9, stiffness 1.2, at 2.82 s (seed
//! 11): the estimate's noise excites a slow roll oscillation that the
//! over-gripped belief lets pass the plant's limit. Before the gyros'
//! standstill calibration and the filter's warm-up (docs/SENSORS.md) the
//! filter's roll was up to 1 deg off in the first 0.1 s and friction 1.2 alone
//! fell too; without the filter's friction in the prediction it still does.

//! The truth is the shipped parameter set; the belief is scaled
//! (`[controller] road_friction`, `mass_scale`, `cornering_stiffness_scale`).
//! Before the MPC estimated its model's error (`mpc.disturbance_time_constant`),
//! a belief of friction 1.2 at 30 m/s and 40 deg fell at 4.8 s, and with
//! friction 1.2, mass 1.1 and stiffness 1.2 at 40 m/s and 40 deg the roll left
//! the rider's by 46 deg.

use motodyn_model::ModelKind;
use motodyn_model::scenario::{Belief, Scenario};
use motodyn_model::sensors::{Preset, SensorsSection};
use motodyn_model::state::PHI;
use motodyn_mpc::builtin::ControllerKind;
use motodyn_mpc::settings::{EstimatorKind, MpcSettings};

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
    let mut settings = MpcSettings::default();
    settings.estimator.kind = EstimatorKind::Ekf;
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
    for (speed, roll_deg) in [
        (20.0, 30.0),
        (25.0, 35.0),
        (30.0, 40.0),
        (40.0, 40.0),
        (50.0, 35.0),
    ] {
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
            let case =
                format!("{speed} m/s {roll_deg} deg, belief friction {f} mass {m} stiffness {c}");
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
        "largest roll from the rider-alone run: {:.2} deg ({})",
        worst.0, worst.1
    );
}
