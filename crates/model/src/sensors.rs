//! What a controller's sensors would read: the scenario's optional `[sensors]`
//! section, its presets, and the physics of the readings (an IMU on the rear
//! frame, wheel-speed sensors, a steering-angle sensor). The noise, biases,
//! latency and tooth counting of a run are drawn by the closed loop
//! (`motodyn_control::sensing`); here are the definitions and the noiseless signals.
//!
//! ```toml
//! [sensors]
//! preset = "production"     # or "ideal": the controller reads the true states
//! seed = 7                  # the run's noise and biases (an integer)
//! warm_up = 2.0              # s the estimator ran in the turn before the run
//! [sensors.imu]             # any field overrides the preset's
//! position = [0.0, 0.0, -0.5]   # m, in the rear frame from A (x forward, z down)
//! rate_hz = 200.0
//! gyro_noise_density = 2.44e-4  # rad/s/sqrt(Hz)
//! [sensors.wheel_speed]
//! teeth = 42
//! [sensors.steer_angle]
//! enabled = true
//! ```
//!
//! Each channel has a sample rate, a white-noise density `nd` (the sampled
//! noise has the standard deviation `nd sqrt(rate)`), a constant bias drawn per
//! run uniformly in `[-bias, bias]` on each axis, a bias random walk (standard
//! deviation `bias_walk sqrt(dt)` per sample) and a latency (s).
//!
//! The production values (docs/SENSORS.md, with sources):
//! - IMU: Bosch automotive MEMS parts (SMI130 datasheet; the BMG160 / BMA280
//!   figures of Bosch's CISS manual, section 4.11): gyro 0.014 deg/s/sqrt(Hz),
//!   offset 1 deg/s; accelerometer 120 ug/sqrt(Hz), offset 50 mg; 200 Hz, 2 ms
//!   latency. The bias random walks (gyro 0.001 deg/s/sqrt(s), accelerometer
//!   0.1 mg/sqrt(s)) are our estimates: datasheets give the offset over
//!   temperature, not its drift within seconds. The gyros' zero-rate offsets
//!   are calibrated over 1 s of standstill 60 s before the run
//!   ([`GyroCalibration`]: 0.016 deg/s of error left); the accelerometers'
//!   are not. The sensors and the estimator run 2 s in the steady turn before
//!   the run (`warm_up`).
//! - Wheel speed: an ABS tone ring of 42 teeth (Yamaha FJR1300A service manual,
//!   "ABS component functions"), teeth counted per 100 Hz sample, 5 ms latency.
//! - No steering-angle sensor (most production motorcycles have none); when
//!   enabled, 0.1 deg of noise per 100 Hz sample and 0.5 deg of offset.
//! - The applied rear torque and the added steering torque are known exactly.

use crate::error::{ModelError, Result};
use crate::params::Params;
use crate::state::*;
use nalgebra::{Matrix3, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Which sensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The controller reads the true states (today's behaviour).
    #[default]
    Ideal,
    /// Production IMU and ABS wheel-speed sensors.
    Production,
}

/// The `[sensors]` section as written: a preset, a seed, overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SensorsSection {
    /// `"ideal"` or `"production"`.
    pub preset: Preset,
    /// Seed of the run's noise and biases.
    #[serde(default)]
    pub seed: u64,
    /// IMU overrides.
    #[serde(default)]
    pub imu: ImuOverrides,
    /// Wheel-speed sensor overrides.
    #[serde(default)]
    pub wheel_speed: WheelOverrides,
    /// Steering-angle sensor overrides.
    #[serde(default)]
    pub steer_angle: SteerOverrides,
    /// Seconds the sensors (and a controller's estimator) ran in the steady
    /// turn before the run starts (production: 2; 0: the estimator starts cold
    /// at the start).
    #[serde(default)]
    pub warm_up: Option<f64>,
}

/// `[sensors.imu]`: every field optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ImuOverrides {
    /// Position in the rear frame from A (m): x forward, y right, z down.
    pub position: Option<[f64; 3]>,
    /// Sample rate (Hz).
    pub rate_hz: Option<f64>,
    /// Latency (s).
    pub latency: Option<f64>,
    /// Gyro white-noise density (rad/s/sqrt(Hz)).
    pub gyro_noise_density: Option<f64>,
    /// Gyro constant bias bound (rad/s).
    pub gyro_bias: Option<f64>,
    /// Gyro bias random walk (rad/s/sqrt(s)).
    pub gyro_bias_walk: Option<f64>,
    /// Accelerometer white-noise density (m/s^2/sqrt(Hz)).
    pub accel_noise_density: Option<f64>,
    /// Accelerometer constant bias bound (m/s^2).
    pub accel_bias: Option<f64>,
    /// Accelerometer bias random walk (m/s^2/sqrt(s)).
    pub accel_bias_walk: Option<f64>,
    /// Seconds of standstill of the gyros' zero-rate calibration (0: none).
    pub gyro_standstill: Option<f64>,
    /// Seconds from that calibration to the run's start.
    pub calibration_age: Option<f64>,
}

/// `[sensors.wheel_speed]` (both wheels): every field optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct WheelOverrides {
    /// Sample rate (Hz).
    pub rate_hz: Option<f64>,
    /// Latency (s).
    pub latency: Option<f64>,
    /// Teeth of the tone ring.
    pub teeth: Option<u32>,
    /// White-noise density on the speed (rad/s/sqrt(Hz)), beside the counting.
    pub noise_density: Option<f64>,
    /// Constant bias bound (rad/s).
    pub bias: Option<f64>,
    /// Bias random walk (rad/s/sqrt(s)).
    pub bias_walk: Option<f64>,
}

/// `[sensors.steer_angle]`: every field optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SteerOverrides {
    /// Whether the bike has one.
    pub enabled: Option<bool>,
    /// Sample rate (Hz).
    pub rate_hz: Option<f64>,
    /// Latency (s).
    pub latency: Option<f64>,
    /// White-noise density (rad/sqrt(Hz)).
    pub noise_density: Option<f64>,
    /// Constant bias bound (rad).
    pub bias: Option<f64>,
    /// Bias random walk (rad/sqrt(s)).
    pub bias_walk: Option<f64>,
}

/// The errors of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Noise {
    /// White-noise density (unit/sqrt(Hz)).
    pub density: f64,
    /// Constant bias bound (unit): drawn uniformly in `[-bias, bias]` per run.
    pub bias: f64,
    /// Bias random walk (unit/sqrt(s)).
    pub bias_walk: f64,
}

impl Noise {
    /// Standard deviation of one sample's white noise at `rate_hz`.
    pub fn sample_sd(&self, rate_hz: f64) -> f64 {
        self.density * rate_hz.sqrt()
    }
}

/// The IMU, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Imu {
    /// Position in the rear frame from A (m).
    pub position: [f64; 3],
    /// Sample rate (Hz).
    pub rate_hz: f64,
    /// Latency (s).
    pub latency: f64,
    /// Gyros (rad/s).
    pub gyro: Noise,
    /// Accelerometers (m/s^2).
    pub accel: Noise,
    /// Seconds of standstill over which the gyros' zero-rate offsets were
    /// averaged before the ride (0: not calibrated; see [`GyroCalibration`]).
    pub gyro_standstill: f64,
    /// Seconds from that calibration to the start of the run: the offsets'
    /// random walk over it is not in the calibration.
    pub calibration_age: f64,
}

impl Imu {
    /// The standard deviation of a standstill calibration's error on each gyro
    /// axis (rad/s), `None` without one: the white noise averaged over the
    /// standstill, `density / sqrt(T)`, and the offset's random walk since,
    /// `bias_walk sqrt(age)`, independent.
    pub fn gyro_calibration_sd(&self) -> Option<f64> {
        (self.gyro_standstill > 0.0).then(|| {
            (self.gyro.density.powi(2) / self.gyro_standstill
                + self.gyro.bias_walk.powi(2) * self.calibration_age)
                .sqrt()
        })
    }
}

/// The gyros' zero-rate offsets as a standstill calibration measured them
/// before the ride: what the bike's electronics know of the offsets when the
/// run starts (the offsets themselves, drawn per run, stay inside the sensors).
/// Motorcycle and car IMUs recalibrate their zero-rate offsets whenever the
/// vehicle stands still (for example US patent 12,072,190 B2, "calibrating
/// zero rate offset" while the device is stable); the accelerometers' offsets
/// cannot be measured so without knowing the bike's attitude on its stand, and
/// are not calibrated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GyroCalibration {
    /// The measured offsets (rad/s), rear-frame axes.
    pub offset: [f64; 3],
    /// The standard deviation of their error (rad/s): [`Imu::gyro_calibration_sd`].
    pub sd: f64,
}

/// The wheel-speed sensors, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WheelSpeed {
    /// Sample rate (Hz).
    pub rate_hz: f64,
    /// Latency (s).
    pub latency: f64,
    /// Teeth of the tone ring.
    pub teeth: u32,
    /// Errors beside the counting (rad/s).
    pub noise: Noise,
}

/// The steering-angle sensor, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteerAngle {
    /// Sample rate (Hz).
    pub rate_hz: f64,
    /// Latency (s).
    pub latency: f64,
    /// Errors (rad).
    pub noise: Noise,
}

/// The sensors of a run, every value resolved and checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorSuite {
    /// Seed of the run's noise and biases.
    pub seed: u64,
    /// The IMU.
    pub imu: Imu,
    /// The wheel-speed sensors.
    pub wheel_speed: WheelSpeed,
    /// The steering-angle sensor, if the bike has one.
    pub steer_angle: Option<SteerAngle>,
    /// Seconds the sensors and an estimator ran in the steady turn before the
    /// run (s).
    pub warm_up: f64,
}

impl SensorSuite {
    /// The production suite (the module's doc gives the sources).
    pub fn production(seed: u64) -> Self {
        let deg = 1f64.to_radians();
        let g = 9.81;
        Self {
            seed,
            imu: Imu {
                position: [0.0, 0.0, -0.5],
                rate_hz: 200.0,
                latency: 0.002,
                gyro: Noise {
                    density: 0.014 * deg,
                    bias: deg,
                    bias_walk: 0.001 * deg,
                },
                accel: Noise {
                    density: 120e-6 * g,
                    bias: 0.05 * g,
                    bias_walk: 1e-4 * g,
                },
                gyro_standstill: 1.0,
                calibration_age: 60.0,
            },
            wheel_speed: WheelSpeed {
                rate_hz: 100.0,
                latency: 0.005,
                teeth: 42,
                noise: Noise {
                    density: 0.0,
                    bias: 0.0,
                    bias_walk: 0.0,
                },
            },
            steer_angle: None,
            warm_up: 2.0,
        }
    }

    /// The largest latency of the suite (s).
    pub fn max_latency(&self) -> f64 {
        let steer = self.steer_angle.map_or(0.0, |s| s.latency);
        self.imu.latency.max(self.wheel_speed.latency).max(steer)
    }
}

fn bad(field: &'static str, value: f64, rule: &'static str) -> ModelError {
    ModelError::InvalidScenario { field, value, rule }
}

fn rate(field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= 1e5 {
        Ok(())
    } else {
        Err(bad(field, v, "must be positive and at most 1e5 (Hz)"))
    }
}

fn non_negative(field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "must be finite and not negative"))
    }
}

fn latency(field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(bad(field, v, "must be within [0, 1] s"))
    }
}

impl SensorsSection {
    /// Whether the controller reads the true states.
    pub fn is_ideal(&self) -> bool {
        self.preset == Preset::Ideal
    }

    /// Check what can be checked without the bike: the rules of every field.
    ///
    /// # Errors
    /// [`ModelError::InvalidScenario`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if self.is_ideal() {
            let none = self.imu == ImuOverrides::default()
                && self.wheel_speed == WheelOverrides::default()
                && self.steer_angle == SteerOverrides::default()
                && self.warm_up.is_none();
            if !none {
                return Err(bad(
                    "sensors.preset",
                    f64::NAN,
                    "sensor overrides need preset = \"production\" (\"ideal\" reads the true states)",
                ));
            }
            return Ok(());
        }
        let s = self.production_suite();
        if !(s.warm_up.is_finite() && (0.0..=60.0).contains(&s.warm_up)) {
            return Err(bad(
                "sensors.warm_up",
                s.warm_up,
                "must be within [0, 60] (s)",
            ));
        }
        rate("sensors.imu.rate_hz", s.imu.rate_hz)?;
        latency("sensors.imu.latency", s.imu.latency)?;
        for (f, v) in [
            ("sensors.imu.gyro_noise_density", s.imu.gyro.density),
            ("sensors.imu.gyro_bias", s.imu.gyro.bias),
            ("sensors.imu.gyro_bias_walk", s.imu.gyro.bias_walk),
            ("sensors.imu.accel_noise_density", s.imu.accel.density),
            ("sensors.imu.accel_bias", s.imu.accel.bias),
            ("sensors.imu.accel_bias_walk", s.imu.accel.bias_walk),
            ("sensors.imu.gyro_standstill", s.imu.gyro_standstill),
            ("sensors.imu.calibration_age", s.imu.calibration_age),
            (
                "sensors.wheel_speed.noise_density",
                s.wheel_speed.noise.density,
            ),
            ("sensors.wheel_speed.bias", s.wheel_speed.noise.bias),
            (
                "sensors.wheel_speed.bias_walk",
                s.wheel_speed.noise.bias_walk,
            ),
        ] {
            non_negative(f, v)?;
        }
        for v in s.imu.position {
            if !v.is_finite() {
                return Err(bad("sensors.imu.position", v, "must be finite (m)"));
            }
        }
        rate("sensors.wheel_speed.rate_hz", s.wheel_speed.rate_hz)?;
        latency("sensors.wheel_speed.latency", s.wheel_speed.latency)?;
        if s.wheel_speed.teeth == 0 {
            return Err(bad("sensors.wheel_speed.teeth", 0.0, "must be at least 1"));
        }
        if let Some(st) = s.steer_angle {
            rate("sensors.steer_angle.rate_hz", st.rate_hz)?;
            latency("sensors.steer_angle.latency", st.latency)?;
            for (f, v) in [
                ("sensors.steer_angle.noise_density", st.noise.density),
                ("sensors.steer_angle.bias", st.noise.bias),
                ("sensors.steer_angle.bias_walk", st.noise.bias_walk),
            ] {
                non_negative(f, v)?;
            }
        }
        Ok(())
    }

    /// The sensors of a run on a bike with parameters `p`: `None` for the ideal
    /// preset (the true states), else the production suite with the overrides.
    ///
    /// # Errors
    /// A field breaks its rule; the IMU is not on the bike (its position
    /// outside the box from the rear tyre's back to the front tyre's front,
    /// 0.5 m either side, from the ground to 2 m up).
    pub fn resolve(&self, p: &Params) -> Result<Option<SensorSuite>> {
        self.validate()?;
        if self.is_ideal() {
            return Ok(None);
        }
        let s = self.production_suite();
        let g = &p.geometry;
        let [x, y, z] = s.imu.position;
        let (x_lo, x_hi) = (-g.b - g.rr, g.l + g.rf);
        if !(x_lo..=x_hi).contains(&x) {
            return Err(bad(
                "sensors.imu.position",
                x,
                "x is off the bike (from the rear tyre's back to the front tyre's front, m from A)",
            ));
        }
        if y.abs() > 0.5 {
            return Err(bad(
                "sensors.imu.position",
                y,
                "y is off the bike (within 0.5 m of its plane)",
            ));
        }
        if !(-2.0..=0.0).contains(&z) {
            return Err(bad(
                "sensors.imu.position",
                z,
                "z is off the bike (from the ground, 0, to 2 m up, -2: z points down)",
            ));
        }
        Ok(Some(s))
    }

    /// The production suite with this section's overrides (unchecked).
    fn production_suite(&self) -> SensorSuite {
        let mut s = SensorSuite::production(self.seed);
        let o = &self.imu;
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        if let Some(p) = o.position {
            s.imu.position = p;
        }
        set(&mut s.imu.rate_hz, o.rate_hz);
        set(&mut s.imu.latency, o.latency);
        set(&mut s.imu.gyro.density, o.gyro_noise_density);
        set(&mut s.imu.gyro.bias, o.gyro_bias);
        set(&mut s.imu.gyro.bias_walk, o.gyro_bias_walk);
        set(&mut s.imu.accel.density, o.accel_noise_density);
        set(&mut s.imu.accel.bias, o.accel_bias);
        set(&mut s.imu.accel.bias_walk, o.accel_bias_walk);
        set(&mut s.imu.gyro_standstill, o.gyro_standstill);
        set(&mut s.imu.calibration_age, o.calibration_age);
        set(&mut s.warm_up, self.warm_up);
        let w = &self.wheel_speed;
        set(&mut s.wheel_speed.rate_hz, w.rate_hz);
        set(&mut s.wheel_speed.latency, w.latency);
        if let Some(t) = w.teeth {
            s.wheel_speed.teeth = t;
        }
        set(&mut s.wheel_speed.noise.density, w.noise_density);
        set(&mut s.wheel_speed.noise.bias, w.bias);
        set(&mut s.wheel_speed.noise.bias_walk, w.bias_walk);
        let st = &self.steer_angle;
        if st.enabled == Some(true) {
            let deg = 1f64.to_radians();
            let mut a = SteerAngle {
                rate_hz: 100.0,
                latency: 0.005,
                noise: Noise {
                    density: 0.1 * deg / 10.0,
                    bias: 0.5 * deg,
                    bias_walk: 0.0,
                },
            };
            set(&mut a.rate_hz, st.rate_hz);
            set(&mut a.latency, st.latency);
            set(&mut a.noise.density, st.noise_density);
            set(&mut a.noise.bias, st.bias);
            set(&mut a.noise.bias_walk, st.bias_walk);
            s.steer_angle = Some(a);
        }
        s
    }
}

/// What a noiseless IMU fixed to the rear frame at `position` (m, in the rear
/// frame from A) reads at state `x` with state rates `dx` (the model's
/// right-hand side) under gravity `g`: the angular rates and the specific force
/// (acceleration minus gravity), both in the rear frame's axes.
///
/// The point moves with `v = v_A + omega x r1` in the yaw frame (`omega =
/// [phid, 0, psid]`, `r1 = R_phi r`, as the kinematics' partial velocities). Its
/// acceleration is the yaw-frame derivative `[x1', y1', 0] + omega' x r1 +
/// omega x (phid e_x x r1)` plus the yaw frame's `psid e_z x v`, the rates from
/// `dx`. Generic over the scalar, so that filters differentiate it exactly.
pub fn imu_signal<T: crate::Scalar>(
    x: &SVector<T, NX>,
    dx: &SVector<T, NX>,
    position: [f64; 3],
    g: f64,
) -> ([T; 3], [T; 3]) {
    let (zero, one) = (T::zero(), T::one());
    let r = Vector3::new(position[0], position[1], position[2]).map(T::from);
    let (s, c) = x[PHI].sin_cos();
    let r_phi = Matrix3::new(one, zero, zero, zero, c, -s, zero, s, c);
    let r1 = r_phi * r;
    let (phid, psid) = (x[PHID], x[PSID]);
    let omega = Vector3::new(phid, zero, psid);
    let omega_dot = Vector3::new(dx[PHID], zero, dx[PSID]);
    let v = Vector3::new(x[X1], x[Y1], zero) + omega.cross(&r1);
    let r1_dot = Vector3::new(one, zero, zero).cross(&r1) * phid;
    let a = Vector3::new(dx[X1], dx[Y1], zero)
        + omega_dot.cross(&r1)
        + omega.cross(&r1_dot)
        + Vector3::new(zero, zero, psid).cross(&v);
    let f = a - Vector3::new(zero, zero, T::from(g));
    let rt = r_phi.transpose();
    let w = rt * omega;
    let fb = rt * f;
    ([w.x, w.y, w.z], [fb.x, fb.y, fb.z])
}

/// [`imu_signal`] on numbers.
pub fn imu_reading(
    x: &SVector<f64, NX>,
    dx: &SVector<f64, NX>,
    position: [f64; 3],
    g: f64,
) -> ([f64; 3], [f64; 3]) {
    imu_signal(x, dx, position, g)
}
