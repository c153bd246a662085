//! Scenarios: the lowside of docs/SCENARIOS.md as a file, and its parts as input laws.
//!
//! A [`Scenario`] (TOML, unknown keys rejected) holds every number of a run: the
//! turn (speed, roll), the rider's gains, the brake profile with its wheel-lock
//! guard, the steering lock, the limits of an active-safety system's actuators, and
//! the run settings. The laws built from it live in [`crate::laws`]:
//!
//! - [`RiderLaw`]: the linear regulator about a turn, with its roll integrator;
//! - [`BrakeProfile`]: piecewise-linear rear torque demand times
//!   `tanh(thrd / lock_guard_rate)`;
//! - [`SteeringLock`]: spring and damper on delta beyond the lock angle;
//! - [`LowsideLaw`]: the three together as an `InputLaw` of the 13-state models
//!   (`tau = rider + lock`, `Trw = applied brake`), the rider's integral of
//!   `phi - phi_t` its one internal state.

use crate::error::{ModelError, Result};
use crate::laws::{BrakeProfile, LowsideLaw, RiderLaw, SteeringLock, TurnReference};
use crate::models::ModelKind;
use crate::params::Params;
use crate::sensors::SensorsSection;
use crate::simulate::{Integrator, Settings};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The reference lowside, shipped as `scenarios/lowside.toml`.
pub const LOWSIDE_TOML: &str = include_str!("../../../scenarios/lowside.toml");
/// The paper-load lowside at 35 deg, shipped as `scenarios/lowside-paper-load.toml`.
pub const LOWSIDE_PAPER_LOAD_TOML: &str =
    include_str!("../../../scenarios/lowside-paper-load.toml");

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// One line on what it is.
    pub description: String,
    /// A shipped parameter set (`bonci2017`, `bonci2017-paper-load`) or a TOML file
    /// relative to the scenario file.
    pub params: String,
    /// Models to run.
    pub models: Vec<ModelKind>,
    /// The turn the run starts from.
    pub turn: Turn,
    /// The rider's gains.
    pub rider: RiderGains,
    /// The rear brake.
    pub brake: Brake,
    /// The steering lock.
    pub steering_lock: SteeringLockParams,
    /// Limits of an active-safety system's actuators, enforced by the closed loop
    /// for every controller. The one optional section: docs/SCENARIOS.md's values if
    /// absent.
    #[serde(default)]
    pub actuators: Actuators,
    /// What a controller believes (optional): the nominal parameters it is
    /// designed from. Absent: the plant's own parameters (an omniscient
    /// controller, the summaries' `nominal = "plant"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<Belief>,
    /// What the controller's sensors are (optional): absent or `preset =
    /// "ideal"`, it reads the true states (today's behaviour); `"production"`:
    /// an IMU and wheel-speed sensors ([`crate::sensors`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<SensorsSection>,
    /// Run settings.
    pub run: Run,
    /// Directory the scenario was read from (for a relative `params` path).
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
}

/// The initial turn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Turn {
    /// Forward speed x1 (m/s).
    pub speed: f64,
    /// Roll (rad), < 0 for a left turn.
    pub roll: f64,
}

/// Gains of the rider's steering law (docs/SCENARIOS.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RiderGains {
    /// On phi - phi_t (N m/rad).
    pub k_phi: f64,
    /// On delta - delta_t (N m/rad).
    pub k_delta: f64,
    /// On psid - psid_t (N m s/rad).
    pub k_psid: f64,
    /// On phid (N m s/rad).
    pub k_phid: f64,
    /// On deltad (N m s/rad).
    pub k_deltad: f64,
    /// On the integral of phi - phi_t (N m/(rad s)).
    pub k_int: f64,
}

/// The brake profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Brake {
    /// Knot times (s), strictly increasing.
    pub times: Vec<f64>,
    /// Rear torque demand at the knots (N m).
    pub torques: Vec<f64>,
    /// Wheel-lock guard rate (rad/s): applied = demand tanh(thrd / rate).
    pub lock_guard_rate: f64,
}

/// The steering lock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringLockParams {
    /// Lock angle (rad).
    pub angle: f64,
    /// Spring beyond the lock (N m/rad).
    pub stiffness: f64,
    /// Damper beyond the lock (N m s/rad).
    pub damping: f64,
}

/// What an active-safety system may do (docs/SCENARIOS.md, "The controller problem"):
/// the brake only ever reduced from the rider's demand, and an added steering
/// torque within these bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuators {
    /// |tau_add| limit (N m).
    pub tau_add_max: f64,
    /// |d tau_add / dt| limit (N m/s), between control steps.
    pub tau_add_rate_max: f64,
}

impl Default for Actuators {
    fn default() -> Self {
        Self {
            tau_add_max: 30.0,
            tau_add_rate_max: 500.0,
        }
    }
}

/// The optional `[controller]` section: what the controller is designed from,
/// apart from the truth the plant runs on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Belief {
    /// The nominal parameter set: shipped (`bonci2017`, `bonci2017-paper-load`)
    /// or a TOML file relative to the scenario file; the scenario's own `params`
    /// if absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params: Option<String>,
    /// The road's friction as the controller assumes it: a scale on its nominal
    /// magic-formula peaks `dx` and `dy` (both tyres), as the campaigns'
    /// `road.friction` scales the plant's. Default 1.0.
    #[serde(default = "unit_friction")]
    pub road_friction: f64,
    /// A scale on the nominal set's total mass ([`Params::scale_mass`]: both
    /// frames' masses, inertias and static loads). Default 1.0.
    #[serde(default = "unit_friction")]
    pub mass_scale: f64,
    /// A scale on the nominal set's cornering stiffnesses
    /// ([`Params::scale_cornering_stiffness`]). Default 1.0.
    #[serde(default = "unit_friction")]
    pub cornering_stiffness_scale: f64,
}

fn unit_friction() -> f64 {
    1.0
}

impl Belief {
    /// Apply the section's scales to a nominal set: friction, total mass,
    /// cornering stiffness.
    pub fn scale(&self, p: &mut Params) {
        p.scale_friction(self.road_friction);
        p.scale_mass(self.mass_scale);
        p.scale_cornering_stiffness(self.cornering_stiffness_scale);
    }
}

impl Default for Belief {
    fn default() -> Self {
        Self {
            params: None,
            road_friction: 1.0,
            mass_scale: 1.0,
            cornering_stiffness_scale: 1.0,
        }
    }
}

/// Run settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// End time (s).
    pub t_end: f64,
    /// Output sample interval (s).
    pub output_dt: f64,
    /// Fall when |phi| reaches this (rad).
    pub fall_angle: f64,
    /// Report when |phi| passes these (rad).
    pub report_angles: Vec<f64>,
    /// DOPRI5 relative tolerance.
    pub rtol: f64,
    /// DOPRI5 absolute tolerance.
    pub atol: f64,
    /// Largest step (s).
    pub h_max: f64,
    /// A run that does not fall is a near fall when its roll leaves the turn's
    /// roll by more than this (rad), or is not back within
    /// [`NEAR_FALL_END_BAND`] of it at the end. Optional, default 20 deg.
    #[serde(default = "d_max_roll_deviation")]
    pub max_roll_deviation: f64,
    /// A run that neither falls nor nearly falls slides when the rear frame's
    /// lateral speed `y1` leaves the turn's by more than `tan(max_sideslip)`
    /// times its forward speed at the start (rad), or the front tyre passes
    /// the slip angle of its peak lateral force. Optional, default 5 deg: the optimal-control limit's
    /// rule (`docs/OPTIMAL.md`).
    #[serde(default = "d_max_sideslip")]
    pub max_sideslip: f64,
    /// The run's step budget (accepted and rejected steps), optional, default
    /// 500 000: past it the run stops with an error naming the time and state.
    #[serde(default = "d_max_steps")]
    pub max_steps: usize,
    /// The smallest adaptive step (s), optional, default 1e-9.
    #[serde(default = "d_min_step")]
    pub min_step: f64,
}

fn d_max_steps() -> usize {
    Settings::default().max_steps
}

fn d_min_step() -> f64 {
    Settings::default().min_step
}

/// A run that does not fall must end within this of the turn's roll (rad, 5
/// deg), or it is a near fall.
pub const NEAR_FALL_END_BAND: f64 = 5.0 * std::f64::consts::PI / 180.0;

fn d_max_sideslip() -> f64 {
    5f64.to_radians()
}

fn d_max_roll_deviation() -> f64 {
    20f64.to_radians()
}

fn bad(field: &'static str, value: f64, rule: &'static str) -> ModelError {
    ModelError::InvalidScenario { field, value, rule }
}

fn positive(field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "must be finite and positive"))
    }
}

impl Scenario {
    /// The reference lowside (`scenarios/lowside.toml`).
    pub fn reference() -> Self {
        Self::from_toml_str(LOWSIDE_TOML, "scenarios/lowside.toml", None)
            .expect("the shipped scenario is valid (tested)")
    }

    /// The paper-load lowside at 35 deg (`scenarios/lowside-paper-load.toml`).
    pub fn paper_load() -> Self {
        Self::from_toml_str(
            LOWSIDE_PAPER_LOAD_TOML,
            "scenarios/lowside-paper-load.toml",
            None,
        )
        .expect("the shipped scenario is valid (tested)")
    }

    /// Parse and validate scenario text; `base_dir` resolves a relative `params` path.
    ///
    /// # Errors
    /// [`ModelError::ScenarioParse`] (bad TOML, unknown or missing key, with the line),
    /// [`ModelError::InvalidScenario`] (a value that breaks a rule).
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self> {
        let mut s: Scenario = toml::from_str(text).map_err(|e| ModelError::ScenarioParse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        s.base_dir = base_dir.map(Path::to_path_buf);
        s.validate().map_err(|e| e.in_file(origin))?;
        Ok(s)
    }

    /// Read, parse and validate a scenario file.
    ///
    /// # Errors
    /// As [`Scenario::from_toml_str`], plus [`ModelError::ScenarioIo`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::ScenarioIo {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string(), path.parent())
    }

    /// The scenario as TOML text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("Scenario serializes to TOML")
    }

    /// Check every rule.
    ///
    /// # Errors
    /// [`ModelError::InvalidScenario`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if self.models.is_empty() {
            return Err(bad("models", 0.0, "list at least one model"));
        }
        if self.models.iter().any(|m| {
            matches!(
                m,
                ModelKind::S1 | ModelKind::Sharp1971 | ModelKind::Benchmark
            )
        }) {
            return Err(bad(
                "models",
                f64::NAN,
                "S1, sharp1971 and the benchmark have no wheels or brake: use s, s3 or s2",
            ));
        }
        positive("turn.speed", self.turn.speed)?;
        if !(self.turn.roll.is_finite() && self.turn.roll.abs() < 85f64.to_radians()) {
            return Err(bad(
                "turn.roll",
                self.turn.roll,
                "must be finite and within (-85, 85) deg (in rad)",
            ));
        }
        let g = &self.rider;
        for (f, v) in [
            ("rider.k_phi", g.k_phi),
            ("rider.k_delta", g.k_delta),
            ("rider.k_psid", g.k_psid),
            ("rider.k_phid", g.k_phid),
            ("rider.k_deltad", g.k_deltad),
            ("rider.k_int", g.k_int),
        ] {
            // A rider's gain: 1000 N m per rad (or rad/s) is 13 times the
            // largest shipped one and past what a rider's arms give; larger
            // ones only make the run stiff (k_deltad = -1e5 took 333 000 steps
            // per model, 34 s).
            if !(v.is_finite() && v.abs() <= 1e3) {
                return Err(bad(
                    f,
                    v,
                    "must be finite and within +-1000 (a rider's gain, in N m per rad, rad/s or rad s)",
                ));
            }
        }
        let b = &self.brake;
        if b.times.is_empty() || b.times.len() != b.torques.len() {
            return Err(bad(
                "brake.times",
                b.times.len() as f64,
                "brake.times and brake.torques must be non-empty and of the same length",
            ));
        }
        for w in b.times.windows(2) {
            if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
                return Err(bad("brake.times", w[1], "must be strictly increasing"));
            }
        }
        for &t in &b.times {
            if !t.is_finite() {
                return Err(bad("brake.times", t, "must be finite"));
            }
        }
        for &v in &b.torques {
            if !v.is_finite() {
                return Err(bad("brake.torques", v, "must be finite"));
            }
        }
        positive("brake.lock_guard_rate", b.lock_guard_rate)?;
        let l = &self.steering_lock;
        if !(l.angle.is_finite() && l.angle > 0.0 && l.angle < std::f64::consts::FRAC_PI_2) {
            return Err(bad(
                "steering_lock.angle",
                l.angle,
                "must be within (0, 90) deg (in rad)",
            ));
        }
        for (f, v) in [
            ("steering_lock.stiffness", l.stiffness),
            ("steering_lock.damping", l.damping),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(f, v, "must be finite and not negative"));
            }
        }
        let a = &self.actuators;
        if !(a.tau_add_max.is_finite() && a.tau_add_max >= 0.0) {
            return Err(bad(
                "actuators.tau_add_max",
                a.tau_add_max,
                "must be finite and not negative",
            ));
        }
        positive("actuators.tau_add_rate_max", a.tau_add_rate_max)?;
        if let Some(b) = &self.controller {
            positive("controller.road_friction", b.road_friction)?;
            positive("controller.mass_scale", b.mass_scale)?;
            positive(
                "controller.cornering_stiffness_scale",
                b.cornering_stiffness_scale,
            )?;
        }
        if let Some(s) = &self.sensors {
            s.validate()?;
        }
        let r = &self.run;
        positive("run.t_end", r.t_end)?;
        positive("run.output_dt", r.output_dt)?;
        positive("run.rtol", r.rtol)?;
        positive("run.atol", r.atol)?;
        positive("run.h_max", r.h_max)?;
        positive("run.max_roll_deviation", r.max_roll_deviation)?;
        if !(r.max_sideslip.is_finite() && r.max_sideslip > 0.0 && r.max_sideslip < 1.5) {
            return Err(bad(
                "run.max_sideslip",
                r.max_sideslip,
                "must be in (0, 1.5) rad",
            ));
        }
        if !(r.fall_angle.is_finite()
            && r.fall_angle > 0.0
            && r.fall_angle <= std::f64::consts::FRAC_PI_2)
        {
            return Err(bad(
                "run.fall_angle",
                r.fall_angle,
                "must be within (0, 90] deg (in rad)",
            ));
        }
        for &a in &r.report_angles {
            if !(a.is_finite() && a > 0.0 && a <= r.fall_angle) {
                return Err(bad(
                    "run.report_angles",
                    a,
                    "each must be positive and not above run.fall_angle (rad)",
                ));
            }
        }
        Ok(())
    }

    /// The parameter set the scenario names.
    ///
    /// # Errors
    /// The file cannot be read or does not validate.
    pub fn load_params(&self) -> Result<Params> {
        self.resolve_params(&self.params)
    }

    /// The controller's nominal parameters when the plant runs on `plant`:
    /// `plant` itself without a `[controller]` section; with one, its parameter
    /// set (the scenario's own if it names none, as in the file: axes that vary
    /// the plant do not reach it) with `dx` and `dy` scaled by its
    /// `road_friction`, its mass scaled by `mass_scale` and its cornering
    /// stiffnesses by `cornering_stiffness_scale`.
    ///
    /// # Errors
    /// The nominal set cannot be read or does not validate.
    pub fn nominal_params(&self, plant: &Params) -> Result<Params> {
        match &self.controller {
            None => Ok(plant.clone()),
            Some(b) => {
                let mut p = self.belief_base_params()?;
                b.scale(&mut p);
                p.validate()?;
                Ok(p)
            }
        }
    }

    /// The parameter set a `[controller]` section names (the scenario's own if
    /// none), before its friction scale.
    ///
    /// # Errors
    /// The file cannot be read or does not validate.
    pub fn belief_base_params(&self) -> Result<Params> {
        let name = self
            .controller
            .as_ref()
            .and_then(|b| b.params.as_deref())
            .unwrap_or(&self.params);
        self.resolve_params(name)
    }

    /// What the controller's nominal parameters are, for summaries: `"plant"`
    /// (no `[controller]` section: the plant's own) or the parameter set's name.
    pub fn nominal_label(&self) -> String {
        match &self.controller {
            None => "plant".into(),
            Some(b) => b.params.clone().unwrap_or_else(|| self.params.clone()),
        }
    }

    /// The friction scale the controller assumes (1 without a `[controller]`
    /// section: it knows the plant's).
    pub fn nominal_road_friction(&self) -> f64 {
        self.controller.as_ref().map_or(1.0, |b| b.road_friction)
    }

    fn resolve_params(&self, name: &str) -> Result<Params> {
        match name {
            "bonci2017" => Ok(Params::default()),
            "bonci2017-paper-load" => Ok(Params::paper_load()),
            "sharp1971" => Ok(Params::sharp1971()),
            file => {
                let path = match &self.base_dir {
                    Some(dir) => dir.join(file),
                    None => PathBuf::from(file),
                };
                Params::load(path)
            }
        }
    }

    /// Simulation settings of the run (DOPRI5, fall angle, end time, output rate).
    /// The `|phi|` reporting thresholds are added by the runner.
    pub fn settings(&self) -> Settings {
        Settings {
            integrator: Integrator::Dopri5 {
                rtol: self.run.rtol,
                atol: self.run.atol,
                h_max: self.run.h_max,
            },
            t_end: self.run.t_end,
            output_dt: self.run.output_dt,
            fall_angle: Some(self.run.fall_angle),
            max_steps: self.run.max_steps,
            min_step: self.run.min_step,
            ..Settings::default()
        }
    }

    /// The brake profile.
    pub fn brake_profile(&self) -> BrakeProfile {
        BrakeProfile {
            times: self.brake.times.clone(),
            torques: self.brake.torques.clone(),
            lock_guard_rate: self.brake.lock_guard_rate,
        }
    }

    /// The steering lock.
    pub fn steering_lock(&self) -> SteeringLock {
        SteeringLock {
            angle: self.steering_lock.angle,
            stiffness: self.steering_lock.stiffness,
            damping: self.steering_lock.damping,
        }
    }

    /// The rider about a turn.
    pub fn rider(&self, turn: TurnReference) -> RiderLaw {
        RiderLaw {
            gains: self.rider,
            turn,
        }
    }

    /// The full input law about a turn.
    pub fn law(&self, turn: TurnReference) -> LowsideLaw {
        LowsideLaw {
            rider: self.rider(turn),
            brake: self.brake_profile(),
            lock: self.steering_lock(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_scenarios_parse() {
        let r = Scenario::reference();
        assert_eq!(r.turn.speed, 40.0);
        assert!((r.turn.roll.to_degrees() + 40.0).abs() < 1e-12);
        let p = Scenario::paper_load();
        assert!((p.turn.roll.to_degrees() + 35.0).abs() < 1e-12);
        assert_eq!(p.load_params().unwrap().loads.zr, -1005.3);
    }

    #[test]
    fn brake_profile_matches_the_scenario() {
        let b = Scenario::reference().brake_profile();
        for (t, v) in [
            (0.0, 0.0),
            (5.0, 0.0),
            (5.5, -250.0),
            (6.0, -500.0),
            (6.25, -250.0),
            (6.5, 0.0),
            (9.0, 0.0),
        ] {
            assert!((b.demand(t) - v).abs() < 1e-9, "t = {t}");
        }
        // A locked wheel is not spun backwards; a rolling one gets the full demand.
        assert_eq!(b.applied(6.0, 0.0), 0.0);
        assert!((b.applied(6.0, 130.0) + 500.0).abs() < 1e-9);
    }

    #[test]
    fn lock_acts_only_beyond_the_angle() {
        let l = Scenario::reference().steering_lock();
        assert_eq!(l.torque(0.5, 1.0), 0.0);
        let d = 36f64.to_radians();
        let t = l.torque(d, 0.0);
        assert!((t + 5000.0 * 1f64.to_radians()).abs() < 1e-9);
        assert!((l.torque(-d, -2.0) - (5000.0 * 1f64.to_radians() + 100.0)).abs() < 1e-9);
    }
}
