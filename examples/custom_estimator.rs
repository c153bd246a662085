//! An estimator of your own in the closed loop, on the public API only: a
//! complementary filter. Roll integrates the gyro's roll rate and is pulled
//! toward the roll that the gyros' own ratio gives in a turn (the rear frame turns
//! about the vertical at `psid`, so the gyros read `psid sin(phi)` and
//! `psid cos(phi)` about their y and z axes); the yaw rate is the gyros' length
//! in the rear frame's y-z plane; the wheel spins are the counted speeds,
//! smoothed; the forward speed is the front spin times its radius; every other
//! state is the believed turn's.
//!
//! It composes like a controller: the shipped MPC reads it instead of the
//! extended Kalman filter, in the reference lowside seen through production
//! sensors (`scenarios/lowside-sensors.toml`), plant S. Prints the roll error and
//! the outcome of both.
//!
//! `cargo run --release --example custom_estimator` printed, on this machine:
//!
//! ```text
//! complementary  roll error rms 2.04 deg, max 3.23 deg; fall 6.16 s; brake ratio 0.208
//! ekf            roll error rms 0.20 deg, max 1.17 deg; fall none; brake ratio 0.033
//! ```
//!
//! Two degrees of roll error are enough for the MPC to steer the braking bike
//! down; with the filter it holds, but gives nearly all the brake away (the
//! counted wheel speeds make the rear slip it sees noisy): the next issue's work.

use motodyn::mpc::{estimate_summary, summarize};
use motodyn_control::closed_loop::run_believing;
use motodyn_control::controller::{ControllerError, LoopContext};
use motodyn_control::estimator::{Estimate, Estimator, Knowledge};
use motodyn_control::sensing::{Reading, Value};
use motodyn_control::settings::{EstimatorKind, MpcSettings};
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use motodyn_mpc::builtin::ControllerKind;

/// How fast roll is pulled toward the gyros' ratio (1/s).
const ROLL_GAIN: f64 = 2.0;
/// Smoothing of the counted wheel speeds (1/s).
const WHEEL_GAIN: f64 = 30.0;

struct Complementary {
    x: Estimate,
    radius_front: f64,
    roll_t: f64,
    t: f64,
}

impl Estimator for Complementary {
    fn name(&self) -> &str {
        "complementary"
    }
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        self.x = Estimate::exact(ctx.trim.x, 0.0);
        self.radius_front = ctx.params.geometry.rf;
        self.roll_t = ctx.trim.roll;
        self.t = 0.0;
        Ok(())
    }
    fn update(&mut self, _t: f64, readings: &[Reading]) -> Result<Estimate, ControllerError> {
        let x = &mut self.x.x;
        for r in readings {
            let dt = (r.t - self.t).max(0.0);
            self.t = r.t;
            // The rider's integrator: estimated roll about the believed turn's.
            self.x.rider_integrator += (x[PHI] - self.roll_t) * dt;
            match r.value {
                Value::Imu { gyro, .. } => {
                    x[PHID] = gyro[0];
                    x[PHI] += gyro[0] * dt;
                    let yaw = gyro[2].signum() * gyro[1].hypot(gyro[2]);
                    x[PSID] = yaw;
                    if yaw.abs() > 0.05 {
                        let phi = gyro[1].atan2(gyro[2].abs()) * yaw.signum();
                        x[PHI] += (ROLL_GAIN * dt).min(1.0) * (phi - x[PHI]);
                    }
                }
                Value::Wheels { rear, front } => {
                    let k = (WHEEL_GAIN * dt).min(1.0);
                    x[THRD] += k * (rear - x[THRD]);
                    x[THFD] += k * (front - x[THFD]);
                    x[X1] = x[THFD] * self.radius_front;
                }
                Value::Steer { delta } => x[DELTA] = delta,
            }
        }
        Ok(self.x)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario = Scenario::load("scenarios/lowside-sensors.toml")?;
    let truth = scenario.load_params()?;
    let nominal = scenario.nominal_params(&truth)?;
    println!("{}: plant S, the shipped MPC reading", scenario.name);
    // The MPC reading the user's estimator.
    let mpc = ControllerKind::Mpc(MpcSettings::default());
    let mut mine = Complementary {
        x: Estimate::exact(Default::default(), 0.0),
        radius_front: 0.0,
        roll_t: 0.0,
        t: 0.0,
    };
    let run = run_believing(
        &scenario,
        &truth,
        &nominal,
        ModelKind::S,
        &mut mpc.build(),
        Knowledge::Estimated(&mut mine),
    )?;
    // The same MPC reading the extended Kalman filter.
    let mut settings = MpcSettings::default();
    settings.estimator.kind = EstimatorKind::Ekf;
    let ekf = ControllerKind::Mpc(settings).run(&scenario, &truth, &nominal, ModelKind::S)?;
    for r in [&run, &ekf] {
        let s = summarize(r, Some("S3"), None);
        let e = estimate_summary(r).ok_or("no estimate")?;
        println!(
            "  {:14} roll error rms {:.2} deg, max {:.2} deg; fall {}; brake ratio {}",
            r.estimator,
            e.roll_error_rms_deg,
            e.roll_error_max_deg,
            s.fall_time_s.map_or("none".into(), |t| format!("{t:.2} s")),
            s.brake_impulse_ratio
                .map_or("-".into(), |b| format!("{b:.3}"))
        );
    }
    Ok(())
}
