//! The sensors of a closed-loop run: what the controller's estimator reads
//! instead of the plant's states (`motodyn_model::sensors` defines them and the
//! noiseless IMU signal).
//!
//! A [`SensorSim`] draws, from the suite's seed alone and in a fixed order, each
//! channel's constant bias (uniform in `[-bias, bias]`) and the tone rings'
//! phases; then at each sample white noise (standard deviation `nd sqrt(rate)`)
//! and the bias random walk. Sensor `i` samples at `t0 + k / rate_i`, `k >= 1`
//! (`t0` = 0, or the warm-up's start before the run: [`SensorSim::starting_at`]). The
//! wheel speeds are the teeth counted since the previous sample times the
//! tooth angle over the sample interval, plus the channel's noise: the counting
//! is a quantization of the mean spin rate over the interval (the wheels'
//! angles are integrated with the plant).
//!
//! Latency: a reading sampled at `t` reaches the estimator at the first control
//! step at or after `t + L`, with `L` the suite's largest latency, in the order
//! of the sample times, so that readings of sensors with different latencies
//! still arrive in time order (a fast sensor waits for the slowest).

use motodyn_model::sensors::{GyroCalibration, SensorSuite, imu_reading};
use motodyn_model::state::*;
use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;

/// What one reading holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// The IMU: angular rates (rad/s) and specific force (m/s^2), rear-frame axes.
    Imu {
        /// `[p, q, r]` about the rear frame's x, y, z.
        gyro: [f64; 3],
        /// Acceleration minus gravity, rear-frame axes.
        accel: [f64; 3],
    },
    /// The wheel-speed sensors: spin rates relative to their frames (rad/s).
    Wheels {
        /// Rear (thrd).
        rear: f64,
        /// Front (thfd).
        front: f64,
    },
    /// The steering angle (rad).
    Steer {
        /// delta.
        delta: f64,
    },
}

/// One sensor reading with the inputs known at its sample time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Sample time (s).
    pub t: f64,
    /// What was read.
    pub value: Value,
    /// The applied rear torque at the sample time (N m, known exactly).
    pub trw: f64,
    /// The added steering torque applied at the sample time (N m).
    pub tau_add: f64,
}

/// A sensor of the suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensor {
    /// The IMU.
    Imu,
    /// Both wheel-speed sensors.
    Wheels,
    /// The steering-angle sensor.
    Steer,
}

/// The plant's condition at a sample: state, state rates, wheel angles (rad)
/// and the applied inputs.
#[derive(Debug, Clone, Copy)]
pub struct AtSample {
    /// State.
    pub x: SVector<f64, NX>,
    /// Its rates (the plant's right-hand side).
    pub dx: SVector<f64, NX>,
    /// Rear and front wheel angles relative to their frames (rad).
    pub wheel_angles: [f64; 2],
    /// Applied rear torque (N m).
    pub trw: f64,
    /// Applied added steering torque (N m).
    pub tau_add: f64,
}

/// The sensors of one run.
#[derive(Debug, Clone)]
pub struct SensorSim {
    suite: SensorSuite,
    g: f64,
    rng: ChaCha8Rng,
    gyro_bias: [f64; 3],
    accel_bias: [f64; 3],
    wheel_bias: [f64; 2],
    steer_bias: f64,
    /// Tone-ring phases, in teeth.
    phase: [f64; 2],
    last_count: [f64; 2],
    /// Next sample index per sensor (Imu, Wheels, Steer).
    next: [u64; 3],
    pending: VecDeque<Reading>,
    calibration: Option<GyroCalibration>,
    /// The time of sample index 0 (s): 0, or before the run for a warm-up.
    origin: f64,
}

/// Mixed into the seed for the calibration's stream.
const CALIBRATION_STREAM: u64 = 0xCA1B_0000_5EED_0001;

fn uniform(rng: &mut ChaCha8Rng, bound: f64) -> f64 {
    bound * (2.0 * rng.random::<f64>() - 1.0)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl SensorSim {
    /// The sensors of a run under gravity `g`, with everything drawn once per run
    /// from the suite's seed.
    pub fn new(suite: &SensorSuite, g: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(suite.seed);
        let (gb, ab) = (suite.imu.gyro.bias, suite.imu.accel.bias);
        let gyro_bias = [0; 3].map(|_| uniform(&mut rng, gb));
        let accel_bias = [0; 3].map(|_| uniform(&mut rng, ab));
        let wb = suite.wheel_speed.noise.bias;
        let wheel_bias = [0; 2].map(|_| uniform(&mut rng, wb));
        let steer_bias = uniform(&mut rng, suite.steer_angle.map_or(0.0, |s| s.noise.bias));
        let phase = [0; 2].map(|_| rng.random::<f64>());
        // The standstill calibration's error, from a stream of its own so that
        // the noise of runs without a calibration stays the same.
        let calibration = suite.imu.gyro_calibration_sd().map(|sd| {
            let mut cal = ChaCha8Rng::seed_from_u64(suite.seed ^ CALIBRATION_STREAM);
            GyroCalibration {
                offset: gyro_bias.map(|b| b + sd * normal(&mut cal)),
                sd,
            }
        });
        Self {
            suite: suite.clone(),
            g,
            rng,
            gyro_bias,
            accel_bias,
            wheel_bias,
            steer_bias,
            phase,
            last_count: phase.map(f64::floor),
            next: [1; 3],
            pending: VecDeque::new(),
            calibration,
            origin: 0.0,
        }
    }

    /// The same sensors started at `t0` (s, before the run for a warm-up)
    /// with the wheels at `angles` (rad, relative to their frames) then.
    pub fn starting_at(mut self, t0: f64, angles: [f64; 2]) -> Self {
        self.origin = t0;
        let tooth = std::f64::consts::TAU / f64::from(self.suite.wheel_speed.teeth);
        self.last_count = std::array::from_fn(|k| (angles[k] / tooth + self.phase[k]).floor());
        self
    }

    /// The gyros' standstill calibration before the run, if the suite has one:
    /// the run's offsets as measured, with the measurement's error.
    pub fn gyro_calibration(&self) -> Option<GyroCalibration> {
        self.calibration
    }

    /// The suite.
    pub fn suite(&self) -> &SensorSuite {
        &self.suite
    }

    fn rate(&self, s: Sensor) -> Option<f64> {
        match s {
            Sensor::Imu => Some(self.suite.imu.rate_hz),
            Sensor::Wheels => Some(self.suite.wheel_speed.rate_hz),
            Sensor::Steer => self.suite.steer_angle.map(|a| a.rate_hz),
        }
    }

    /// The earliest next sample (time, sensor); ties in the order IMU, wheels,
    /// steer.
    pub fn next_sample(&self) -> Option<(f64, Sensor)> {
        [Sensor::Imu, Sensor::Wheels, Sensor::Steer]
            .into_iter()
            .enumerate()
            .filter_map(|(i, s)| {
                self.rate(s)
                    .map(|r| (self.origin + self.next[i] as f64 / r, s))
            })
            .fold(None, |best: Option<(f64, Sensor)>, c| match best {
                Some(b) if b.0 <= c.0 => Some(b),
                _ => Some(c),
            })
    }

    /// Take sensor `s`'s sample due at `t` from the plant's condition `at`.
    pub fn sample(&mut self, s: Sensor, t: f64, at: &AtSample) {
        let i = s as usize;
        self.next[i] += 1;
        let rate = self.rate(s).unwrap_or(1.0);
        let dt = 1.0 / rate;
        let walk = |rng: &mut ChaCha8Rng, b: &mut f64, w: f64| *b += w * dt.sqrt() * normal(rng);
        let value = match s {
            Sensor::Imu => {
                let imu = self.suite.imu;
                let (w, f) = imu_reading(&at.x, &at.dx, imu.position, self.g);
                let (gs, as_) = (imu.gyro.sample_sd(rate), imu.accel.sample_sd(rate));
                let mut gyro = [0.0; 3];
                let mut accel = [0.0; 3];
                for k in 0..3 {
                    walk(&mut self.rng, &mut self.gyro_bias[k], imu.gyro.bias_walk);
                    gyro[k] = w[k] + self.gyro_bias[k] + gs * normal(&mut self.rng);
                }
                for k in 0..3 {
                    walk(&mut self.rng, &mut self.accel_bias[k], imu.accel.bias_walk);
                    accel[k] = f[k] + self.accel_bias[k] + as_ * normal(&mut self.rng);
                }
                Value::Imu { gyro, accel }
            }
            Sensor::Wheels => {
                let ws = self.suite.wheel_speed;
                let teeth = f64::from(ws.teeth);
                let tooth = std::f64::consts::TAU / teeth;
                let sd = ws.noise.sample_sd(rate);
                let speed: [f64; 2] = std::array::from_fn(|k| {
                    let count = (at.wheel_angles[k] / tooth + self.phase[k]).floor();
                    let n = count - self.last_count[k];
                    self.last_count[k] = count;
                    walk(&mut self.rng, &mut self.wheel_bias[k], ws.noise.bias_walk);
                    n * tooth / dt + self.wheel_bias[k] + sd * normal(&mut self.rng)
                });
                Value::Wheels {
                    rear: speed[0],
                    front: speed[1],
                }
            }
            Sensor::Steer => {
                // A bike without the sensor has no steer samples (`next_sample`).
                let Some(st) = self.suite.steer_angle else {
                    return;
                };
                walk(&mut self.rng, &mut self.steer_bias, st.noise.bias_walk);
                let sd = st.noise.sample_sd(rate);
                Value::Steer {
                    delta: at.x[DELTA] + self.steer_bias + sd * normal(&mut self.rng),
                }
            }
        };
        self.pending.push_back(Reading {
            t,
            value,
            trw: at.trw,
            tau_add: at.tau_add,
        });
    }

    /// Move the readings that have arrived by `t_now` into `out`, in sample-time
    /// order.
    pub fn release(&mut self, t_now: f64, out: &mut Vec<Reading>) {
        let horizon = t_now - self.suite.max_latency() + 1e-12;
        while self.pending.front().is_some_and(|r| r.t <= horizon) {
            if let Some(r) = self.pending.pop_front() {
                out.push(r);
            }
        }
    }
}
