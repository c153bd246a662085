//! Controller settings: a TOML file beside the scenario (`scenarios/mpc.toml`),
//! unknown keys rejected, every value validated. One file serves the
//! model-based controllers and the filter: the MPC (`motodyn-mpc`) reads all
//! of it, the LQR ([`crate::lqr`]) its rate, prediction model and tolerances,
//! the EKF ([`crate::ekf`]) its `[estimator]` section.
//!
//! Weights are given as tolerances: a cost term `((value - reference) / tol)^2`,
//! so a tolerance says how large a deviation costs as much as one unit.

use crate::error::{ControlError, Result};
use motodyn_model::ModelKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The shipped settings, `scenarios/mpc.toml`.
pub const MPC_TOML: &str = include_str!("../../../scenarios/mpc.toml");

/// The MPC as it was tuned on the envelope campaign, before the training
/// design (`scenarios/mpc-before-training.toml`).
pub const MPC_BEFORE_TRAINING_TOML: &str =
    include_str!("../../../scenarios/mpc-before-training.toml");

/// All controller settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSettings {
    /// Timing and model.
    pub mpc: Timing,
    /// Cost tolerances.
    pub tolerances: Tolerances,
    /// The LQR's cost tolerances (optional section; the MPC's `[tolerances]`
    /// if absent). The MPC was retuned on the training design (a brake that
    /// follows the demand to 5 N m, no pull of the slip); the LQR, with no
    /// bounds to hold the slip and the roll, keeps the weights it was designed
    /// with (with the MPC's, it lets the rider's brake through and falls).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lqr_tolerances: Option<Tolerances>,
    /// Hard and soft bounds.
    pub bounds: Bounds,
    /// The QP solver (optional section; these defaults if absent).
    #[serde(default)]
    pub solver: Solver,
    /// What the controller reads (optional section; the full state if absent).
    #[serde(default)]
    pub estimator: EstimatorSettings,
    /// How the MPC uses an estimate of the road's friction (optional section;
    /// these defaults if absent).
    #[serde(default)]
    pub friction: FrictionUse,
}

/// `[friction]`: the MPC and an estimated friction scale.
///
/// With an estimate `mu +- sd` (a scale on the nominal friction) the MPC weighs
/// it by what it knows, `w = clamp(1 - (sd / no_information_sd)^2, 0, 1)`: its
/// prediction model runs at `1 + w (mu - 1)` (the nominal when the estimate is
/// no better than the prior), and its front slip-angle bound at the lower
/// confidence limit `1 + w (mu - 1) - confidence sd` (the lateral force peaks at
/// a slip angle proportional to the friction: `By = C_alpha / (|Z| Cy Dy)`).
/// Without an estimate (the full state, an estimator without friction) or with
/// `use_estimate = false`: the nominal friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionUse {
    /// Use the estimator's friction scale (default true).
    #[serde(default = "d_true")]
    pub use_estimate: bool,
    /// Standard deviations below the weighed estimate for the bounds (default 1).
    #[serde(default = "d_confidence")]
    pub confidence: f64,
    /// An estimate with this standard deviation or more is no information
    /// (default 0.1, the filter's prior).
    #[serde(default = "d_friction_sd")]
    pub no_information_sd: f64,
}

fn d_true() -> bool {
    true
}
fn d_confidence() -> f64 {
    1.0
}

impl Default for FrictionUse {
    fn default() -> Self {
        Self {
            use_estimate: true,
            confidence: d_confidence(),
            no_information_sd: d_friction_sd(),
        }
    }
}

impl FrictionUse {
    /// The friction scales `(prediction, bounds)` for an estimate (`None`: the
    /// nominal, `(1, 1)`).
    pub fn scales(&self, estimate: Option<crate::estimator::Friction>) -> (f64, f64) {
        match estimate.filter(|f| self.use_estimate && f.scale.is_finite() && f.sd.is_finite()) {
            None => (1.0, 1.0),
            Some(f) => {
                let sd = f.sd.abs();
                let r = sd / self.no_information_sd;
                let w = (1.0 - r * r).clamp(0.0, 1.0);
                let mu = (1.0 + w * (f.scale - 1.0)).clamp(0.2, 3.0);
                let low = (mu - self.confidence * sd).clamp(0.2, mu);
                (mu, low)
            }
        }
    }
}

/// Which estimator a controller reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// The plant's true state (no estimator).
    #[default]
    Truth,
    /// The extended Kalman filter of [`crate::ekf`] on the scenario's sensors.
    Ekf,
}

/// `[estimator]`: the estimator and, for the filter, its tuning (process noise
/// as densities: the variance grows by `density^2` per second).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSettings {
    /// `"truth"` or `"ekf"`.
    pub kind: EstimatorKind,
    /// Unmodelled steering torque (the rider's deviations from its law), N m/sqrt(Hz).
    #[serde(default = "d_torque")]
    pub torque_noise: f64,
    /// On the forward and lateral speeds, m/s/sqrt(s).
    #[serde(default = "d_velocity")]
    pub velocity_noise: f64,
    /// On the yaw, roll and steer rates, rad/s/sqrt(s).
    #[serde(default = "d_rate")]
    pub rate_noise: f64,
    /// On the wheel spins, rad/s/sqrt(s).
    #[serde(default = "d_spin")]
    pub spin_noise: f64,
    /// On the four tyre-force states, N/sqrt(s).
    #[serde(default = "d_force")]
    pub force_noise: f64,
    /// Random walk of the friction scale, 1/sqrt(s).
    #[serde(default = "d_friction_walk")]
    pub friction_walk: f64,
    /// Standard deviation of the friction scale at the start.
    #[serde(default = "d_friction_sd")]
    pub initial_friction_sd: f64,
}

fn d_torque() -> f64 {
    5.0
}
fn d_velocity() -> f64 {
    0.2
}
fn d_rate() -> f64 {
    0.05
}
fn d_spin() -> f64 {
    2.0
}
fn d_force() -> f64 {
    500.0
}
fn d_friction_walk() -> f64 {
    0.05
}
fn d_friction_sd() -> f64 {
    0.1
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        Self {
            kind: EstimatorKind::Truth,
            torque_noise: d_torque(),
            velocity_noise: d_velocity(),
            rate_noise: d_rate(),
            spin_noise: d_spin(),
            force_noise: d_force(),
            friction_walk: d_friction_walk(),
            initial_friction_sd: d_friction_sd(),
        }
    }
}

/// Clarabel's settings for the MPC's QP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// Gap and feasibility tolerances (the KKT-ratio tolerance is `max(tol, 1e-6)`).
    pub tol: f64,
    /// Iterative refinement of the KKT solves.
    pub iterative_refinement: bool,
    /// How the QP is posed: `"condensed"` (states eliminated, the default) or
    /// `"sparse"` (states kept, dynamics as equality rows). The same problem.
    #[serde(default)]
    pub form: QpForm,
}

impl Default for Solver {
    /// 1e-4 and no refinement: a solution is applied for one control period and
    /// the next step solves again. Against 1e-6 with refinement they moved the
    /// reference lowside's brake ratio by < 0.001 and made the step ~35 % faster
    /// (`cargo bench -p motodyn-mpc`).
    fn default() -> Self {
        Self {
            tol: 1e-4,
            iterative_refinement: false,
            form: QpForm::Condensed,
        }
    }
}

/// Control rate, horizon, prediction model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Horizon in prediction steps.
    pub horizon: usize,
    /// Prediction step (s); may be longer than the control period.
    pub prediction_step: f64,
    /// Prediction model: "s3", "s2" or "s".
    pub prediction_model: ModelKind,
    /// Time constant (s) of the model-error estimate (offset-free MPC): the
    /// prediction adds a constant disturbance, the low-passed difference between
    /// how the state moved over the last control period and how the prediction
    /// model said it would. 0 turns it off. Optional, default 0.3 s.
    #[serde(default = "d_disturbance_tc")]
    pub disturbance_time_constant: f64,
    /// Optional, default false: the yaw-rate reference follows the speed the
    /// braking leaves, `psid_t x1_t / x1` (the steady turn at the turn's roll
    /// at the speed now: `psid = g tan(phi) / x1` for a point mass), instead
    /// of the turn's yaw rate at its initial speed, which at a lower speed
    /// asks for a wider path than the roll holds.
    #[serde(default)]
    pub yaw_rate_follows_speed: bool,
}

fn d_disturbance_tc() -> f64 {
    0.3
}

/// Cost tolerances (a deviation of one tolerance costs 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// Roll about the turn's roll (rad).
    pub roll: f64,
    /// Yaw rate about the turn's (rad/s).
    pub yaw_rate: f64,
    /// Rear longitudinal slip about its target (-).
    pub rear_slip: f64,
    /// Applied brake about the rider's demand (N m).
    pub brake: f64,
    /// Added steering torque (N m).
    pub tau_add: f64,
    /// Change of the brake per prediction step (N m).
    pub brake_rate: f64,
    /// Change of the added steering torque per prediction step (N m).
    pub tau_add_rate: f64,
    /// Optional (the MPC's alone; absent: these tolerances in every turn):
    /// the roll's, the yaw rate's and the brake's tolerances move with the
    /// believed turn's tyre utilization, from these at the first of
    /// `near_limit.utilization` to `near_limit`'s at the second
    /// (geometrically between). With grip to spare the brake follows the
    /// rider's demand; near the road's limit the roll is held tightly and the
    /// brake is a means, traded for it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near_limit: Option<NearLimit>,
}

/// The lowest speed at which the believed turn holds ([`Bounds::speed_floor`]).
///
/// At `reset` the MPC sweeps its prediction model (the bike with the rider's
/// law and its integrator, linearized at the steady turn of the turn's roll)
/// down from the turn's speed in steps of 0.25 m/s: the floor is the lowest
/// speed from which every speed up to the turn's has no mode growing faster
/// than `growth_rate`, and has a steady turn at all. Below it the rider's loop
/// loses the roll within seconds, after the braking and beyond the MPC's
/// horizon. The brake let through is the rider's demand down to the floor plus
/// `2 margin`, none at the floor plus `margin`, and linear between.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedFloor {
    /// A mode growing faster than this (1/s) is unstable (a mode at 0.05 1/s
    /// doubles in 14 s, beyond a run).
    pub growth_rate: f64,
    /// Speed over the floor (m/s) where the brake ends; it fades in over the
    /// next `margin`.
    pub margin: f64,
    /// A turn whose loop already grows faster than `growth_rate` at its own
    /// speed: `false` (the default), its floor is its speed and it gets no
    /// brake; `true`, it gets no floor (the brake follows the other rules).
    #[serde(default)]
    pub unstable_turn_brakes: bool,
}

/// The tolerances near the road's limit ([`Tolerances::near_limit`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NearLimit {
    /// `[from, to]`: the busier tyre's force over its peak force in the
    /// believed turn (-) where the tolerances start moving and where they
    /// have reached these.
    pub utilization: [f64; 2],
    /// Roll about the turn's (rad) at and above `utilization[1]`.
    pub roll: f64,
    /// Yaw rate about the turn's (rad/s) at and above `utilization[1]`.
    pub yaw_rate: f64,
    /// Applied brake about the rider's demand (N m) at and above
    /// `utilization[1]`.
    pub brake: f64,
}

impl Tolerances {
    /// The roll's (rad), the yaw rate's (rad/s) and the brake's (N m)
    /// tolerances in a turn of tyre utilization `u` ([`Tolerances::near_limit`]).
    pub fn at_utilization(&self, u: f64) -> [f64; 3] {
        let here = [self.roll, self.yaw_rate, self.brake];
        match self.near_limit {
            Some(n) if u.is_finite() => {
                let [lo, hi] = n.utilization;
                let s = ((u - lo) / (hi - lo)).clamp(0.0, 1.0);
                let there = [n.roll, n.yaw_rate, n.brake];
                std::array::from_fn(|i| here[i] * (there[i] / here[i]).powf(s))
            }
            _ => here,
        }
    }
}

/// Bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    /// |tau_add| limit (N m), hard.
    pub tau_add_max: f64,
    /// |d tau_add / dt| limit (N m/s), hard.
    pub tau_add_rate_max: f64,
    /// |alpha_eq front| soft limit (rad).
    pub alpha_eq_front_max: f64,
    /// Headroom over the steady turn (rad), optional: the limit in a run is
    /// `max(alpha_eq_front_max, |alpha_eq,f of the turn| + margin)`, so
    /// that a turn that already uses the front tyre near the limit (high roll, high
    /// friction) is not held to a bound it breaks at rest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_eq_front_margin: Option<f64>,
    /// What "the turn's" slip angle of the margin is: tracked from the state
    /// while the rider does not brake (low-passed over 0.5 s, held from the
    /// brake's onset; `true`, the default), or the believed trim's alone
    /// (`false`, as before the honest MPC: on a road less grippy than believed
    /// that put the bound below what the steady turn needs).
    #[serde(default = "d_true")]
    pub alpha_eq_front_margin_tracks: bool,
    /// Whether the MPC adds steering torque before the rider first brakes.
    /// `false` (the default) holds it at 0 until then: with no brake to
    /// protect, the MPC can only add harm. Near the plant's limit, on a road
    /// less grippy than believed, the filter's lateral speed is biased in a
    /// way no sensor here can reveal in a steady turn (the friction and the
    /// sideslip trade off: 1.9 against 3.5 m/s at 40 m/s and 44 deg with
    /// friction 1.0 believed 1.2), and the MPC steering on that estimate
    /// leaned the bike past the limit, where the rider alone holds
    /// (`crates/mpc/tests/do_no_harm.rs`). `true`: it steers from the first step.
    #[serde(default)]
    pub tau_add_before_braking: bool,
    /// `[full, none]`, optional: the added steering torque's authority falls
    /// linearly from `tau_add_max` where the turn uses `full` of the busier
    /// tyre's grip (force over peak force, at the believed trim) to 0 where it
    /// uses `none`. Absent: the full `tau_add_max` in every turn. A turn that
    /// uses 93-97 % of its grip (44-50 deg of roll) has none to give the
    /// steering: with 10 N m the MPC leaned such turns down where a constant
    /// brake cap holds, with 2 N m it held them (`campaigns/lowside-wide.toml`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_add_utilization: Option<[f64; 2]>,
    /// Optional, rad: a soft bound on the rear frame's sideslip beyond the
    /// turn's own, `|y1 - y1_t| <= tan(sideslip_max) x1_t` (`y1_t`, `x1_t` the
    /// turn's, tracked from the state until the rider brakes and held from
    /// then): the loop calls a run past `run.max_sideslip` (5 deg) a slide.
    /// Absent: no such row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sideslip_max: Option<f64>,
    /// Optional (absent: the brake follows the demand at any speed): the speed
    /// below which the rider's loop cannot hold the turn's roll, and the brake
    /// let through fading above it ([`SpeedFloor`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_floor: Option<SpeedFloor>,
    /// Rear lambda soft lower limit (-).
    pub lambda_rear_min: f64,
    /// |phi - phi_t| soft limit (rad).
    pub roll_band: f64,
    /// Rear lambda target of the slip cost (-).
    pub lambda_rear_target: f64,
    /// Linear slack penalty (per unit of the row's scale).
    pub slack_linear: f64,
    /// Quadratic slack penalty.
    pub slack_quadratic: f64,
}

fn bad(field: &'static str, value: f64, rule: &'static str) -> ControlError {
    ControlError::InvalidSetting { field, value, rule }
}

fn positive(field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "must be finite and positive"))
    }
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self::from_toml_str(MPC_TOML, "scenarios/mpc.toml")
            .expect("the shipped controller settings are valid (tested)")
    }
}

impl MpcSettings {
    /// The MPC as it was before the training design
    /// (`scenarios/mpc-before-training.toml`): the figures and the causes shown
    /// with it stay reproducible.
    pub fn before_training() -> Self {
        Self::from_toml_str(
            MPC_BEFORE_TRAINING_TOML,
            "scenarios/mpc-before-training.toml",
        )
        .expect("the kept controller settings are valid (tested)")
    }

    /// Parse and validate.
    ///
    /// # Errors
    /// [`ControlError::Parse`] (with the key and line), [`ControlError::InvalidSetting`].
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        let s: MpcSettings = toml::from_str(text).map_err(|e| ControlError::Parse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        s.validate().map_err(|e| ControlError::InFile {
            path: origin.to_string(),
            source: Box::new(e),
        })?;
        Ok(s)
    }

    /// Read a file.
    ///
    /// # Errors
    /// As [`MpcSettings::from_toml_str`], plus [`ControlError::Io`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ControlError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The settings as TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("settings serialize")
    }

    /// Check every rule.
    ///
    /// # Errors
    /// [`ControlError::InvalidSetting`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let m = &self.mpc;
        // An ECU's rate: 1 Hz to 1 kHz (the shipped one is 100 Hz; 1 MHz took
        // 14 s for 0.05 s of run, 1e308 Hz could not be allocated).
        if !(m.rate_hz.is_finite() && (1.0..=1000.0).contains(&m.rate_hz)) {
            return Err(bad("mpc.rate_hz", m.rate_hz, "must be 1 to 1000 Hz"));
        }
        positive("mpc.prediction_step", m.prediction_step)?;
        if m.horizon == 0 || m.horizon > 200 {
            return Err(bad(
                "mpc.horizon",
                m.horizon as f64,
                "must be 1 to 200 steps",
            ));
        }
        if !matches!(
            m.prediction_model,
            ModelKind::S3 | ModelKind::S2 | ModelKind::S
        ) {
            return Err(bad(
                "mpc.prediction_model",
                f64::NAN,
                "must be s3, s2 or s (a 13-state model)",
            ));
        }
        if !(m.disturbance_time_constant.is_finite() && m.disturbance_time_constant >= 0.0) {
            return Err(bad(
                "mpc.disturbance_time_constant",
                m.disturbance_time_constant,
                "must be finite and not negative (s; 0 turns it off)",
            ));
        }
        let lqr = self.lqr_tolerances.as_ref();
        for (t, section) in [(Some(&self.tolerances), 0), (lqr, 1)] {
            let Some(t) = t else { continue };
            let name = |f: &'static str, g: &'static str| if section == 0 { f } else { g };
            for (f, v) in [
                (name("tolerances.roll", "lqr_tolerances.roll"), t.roll),
                (
                    name("tolerances.yaw_rate", "lqr_tolerances.yaw_rate"),
                    t.yaw_rate,
                ),
                (
                    name("tolerances.rear_slip", "lqr_tolerances.rear_slip"),
                    t.rear_slip,
                ),
                (name("tolerances.brake", "lqr_tolerances.brake"), t.brake),
                (
                    name("tolerances.tau_add", "lqr_tolerances.tau_add"),
                    t.tau_add,
                ),
                (
                    name("tolerances.brake_rate", "lqr_tolerances.brake_rate"),
                    t.brake_rate,
                ),
                (
                    name("tolerances.tau_add_rate", "lqr_tolerances.tau_add_rate"),
                    t.tau_add_rate,
                ),
            ] {
                positive(f, v)?;
            }
            if let Some(n) = t.near_limit {
                let f = name("tolerances.near_limit", "lqr_tolerances.near_limit");
                if section == 1 {
                    return Err(bad(
                        f,
                        n.brake,
                        "is the MPC's alone: the LQR's weights are constant",
                    ));
                }
                let [lo, hi] = n.utilization;
                if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.5) {
                    return Err(bad(
                        "tolerances.near_limit.utilization",
                        if lo.is_finite() { hi } else { lo },
                        "must be [from, to] with 0 <= from < to <= 1.5",
                    ));
                }
                positive("tolerances.near_limit.roll", n.roll)?;
                positive("tolerances.near_limit.yaw_rate", n.yaw_rate)?;
                positive("tolerances.near_limit.brake", n.brake)?;
            }
        }
        let b = &self.bounds;
        if !(b.tau_add_max.is_finite() && b.tau_add_max >= 0.0) {
            return Err(bad(
                "bounds.tau_add_max",
                b.tau_add_max,
                "must be finite and not negative",
            ));
        }
        positive("bounds.tau_add_rate_max", b.tau_add_rate_max)?;
        positive("bounds.alpha_eq_front_max", b.alpha_eq_front_max)?;
        let t = self.solver.tol;
        if !(t.is_finite() && t > 0.0 && t <= 1e-2) {
            return Err(bad("solver.tol", t, "must be within (0, 1e-2]"));
        }
        if let Some(m) = b.alpha_eq_front_margin {
            positive("bounds.alpha_eq_front_margin", m)?;
        }
        if let Some([lo, hi]) = b.tau_add_utilization
            && !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.5)
        {
            return Err(bad(
                "bounds.tau_add_utilization",
                if lo.is_finite() { hi } else { lo },
                "must be [full, none] with 0 <= full < none <= 1.5",
            ));
        }
        positive("bounds.roll_band", b.roll_band)?;
        if let Some(f) = b.speed_floor {
            positive("bounds.speed_floor.growth_rate", f.growth_rate)?;
            positive("bounds.speed_floor.margin", f.margin)?;
        }
        let e = &self.estimator;
        for (f, v) in [
            ("estimator.torque_noise", e.torque_noise),
            ("estimator.velocity_noise", e.velocity_noise),
            ("estimator.rate_noise", e.rate_noise),
            ("estimator.spin_noise", e.spin_noise),
            ("estimator.force_noise", e.force_noise),
            ("estimator.friction_walk", e.friction_walk),
            ("estimator.initial_friction_sd", e.initial_friction_sd),
        ] {
            positive(f, v)?;
        }
        let f = &self.friction;
        if !(f.confidence.is_finite() && f.confidence >= 0.0) {
            return Err(bad(
                "friction.confidence",
                f.confidence,
                "must be finite and not negative",
            ));
        }
        positive("friction.no_information_sd", f.no_information_sd)?;
        positive("bounds.slack_linear", b.slack_linear)?;
        positive("bounds.slack_quadratic", b.slack_quadratic)?;
        if !(b.lambda_rear_min.is_finite() && b.lambda_rear_min < 0.0 && b.lambda_rear_min > -1.0) {
            return Err(bad(
                "bounds.lambda_rear_min",
                b.lambda_rear_min,
                "must be within (-1, 0)",
            ));
        }
        if !(b.lambda_rear_target.is_finite() && b.lambda_rear_target.abs() < 1.0) {
            return Err(bad(
                "bounds.lambda_rear_target",
                b.lambda_rear_target,
                "must be within (-1, 1)",
            ));
        }
        if let Some(v) = b.sideslip_max
            && !(v.is_finite() && v > 0.0 && v < 1.5)
        {
            return Err(bad("bounds.sideslip_max", v, "must be within (0, 1.5) rad"));
        }
        Ok(())
    }

    /// Control period (s).
    pub fn period(&self) -> f64 {
        1.0 / self.mpc.rate_hz
    }
}

/// How the QP is posed to Clarabel. Both are the same problem.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QpForm {
    /// States and inputs as variables, the dynamics as equality rows.
    Sparse,
    /// The states eliminated through the dynamics: inputs and slacks only, the
    /// soft rows of step `k` dense in `u_0 .. u_{k-1}`.
    #[default]
    Condensed,
}
