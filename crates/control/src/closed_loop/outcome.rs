//! What a closed-loop run returns: its samples, the solver's figures, the
//! clamps, the verdict.

use crate::estimator::Estimate;
use motodyn_linearize::trim::TurnTrim;
use motodyn_model::sensors::SensorSuite;
use motodyn_model::state::*;
use nalgebra::SVector;
use std::collections::BTreeMap;

/// One control-period sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Plant state.
    pub x: SVector<f64, NX>,
    /// Pose `[psi, X, Y]`.
    pub pose: [f64; 3],
    /// The rider's integral of `phi - phi_t` (rad s).
    pub z: f64,
    /// Rider's brake demand (N m).
    pub trw_demand: f64,
    /// Applied rear torque (N m), after the guard.
    pub trw_applied: f64,
    /// Added steering torque (N m).
    pub tau_add: f64,
    /// Total steering torque (N m).
    pub tau: f64,
    /// Plant signals (`motodyn_model::models::SIGNAL_NAMES`).
    pub signals: Vec<f64>,
    /// What the estimator told the controller at this step (`None` with the
    /// full state).
    pub estimate: Option<Estimate>,
}

/// Figures of a controller's solver, aggregated over the run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SolverStats {
    /// Per-step solve times (s).
    pub solve_times: Vec<f64>,
    /// Per-step iterations.
    pub iterations: Vec<u32>,
    /// Status counts.
    pub statuses: BTreeMap<String, usize>,
    /// Fallbacks used.
    pub fallbacks: usize,
}

/// How often the loop clamped a command, per rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Clamps {
    /// Brake commands outside `[demand, 0]` (more brake than the rider, or drive).
    pub brake: usize,
    /// `|tau_add|` above the scenario's `actuators.tau_add_max`.
    pub tau_add: usize,
    /// `tau_add` changing faster than `actuators.tau_add_rate_max`.
    pub tau_add_rate: usize,
}

impl Clamps {
    /// All clamps.
    pub fn total(&self) -> usize {
        self.brake + self.tau_add + self.tau_add_rate
    }
}

/// How a run that kept its roll lost its grip (the optimal-control limit's
/// rules, `docs/OPTIMAL.md`: a controller's run that breaks them is a crash to any
/// rider, whatever its roll did).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlideKind {
    /// The rear frame's lateral speed left the turn's by more than
    /// `tan(run.max_sideslip)` times the forward speed at the start: the bike
    /// slid sideways off its path.
    Sideslip,
    /// The front tyre's equivalent slip angle passed the one where its lateral
    /// force peaks (`Tyre::peak_slip_y`): the front washed out.
    FrontPastPeak,
}

impl SlideKind {
    /// Its name in files: `"sideslip"` or `"front_past_peak"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sideslip => "sideslip",
            Self::FrontPastPeak => "front_past_peak",
        }
    }
}

/// When and how a run first slid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slide {
    /// The first sample's time past a rule (s).
    pub time: f64,
    /// The rule it broke there first (the sideslip when both).
    pub kind: SlideKind,
}

impl Slide {
    /// The first sample of `samples` past a rule: `|y1 - y1_0| > tan(max_sideslip) x1_0`
    /// (`x1_0`, `y1_0` the first sample's: the steady turn has a sideslip of its
    /// own), or `|alpha_eq,f| > front_peak` (rad; no rule when `None`, a tyre
    /// without an interior peak).
    pub fn first(samples: &[Sample], max_sideslip: f64, front_peak: Option<f64>) -> Option<Self> {
        let (x1_0, y1_0) = turn_velocity(samples)?;
        let lateral = max_sideslip.tan() * x1_0;
        let af = motodyn_model::models::SIGNAL_NAMES
            .iter()
            .position(|n| *n == "alpha_eq_f");
        samples.iter().find_map(|s| {
            let kind = if (s.x[Y1] - y1_0).abs() > lateral {
                SlideKind::Sideslip
            } else if let (Some(p), Some(i)) = (front_peak, af)
                && s.signals.get(i).is_some_and(|a| a.abs() > p)
            {
                SlideKind::FrontPastPeak
            } else {
                return None;
            };
            Some(Self { time: s.t, kind })
        })
    }
}

/// The turn's own `(|x1|, y1)`: the first sample's (the run starts in it).
fn turn_velocity(samples: &[Sample]) -> Option<(f64, f64)> {
    samples.first().map(|s| (s.x[X1].abs(), s.x[Y1]))
}

/// The largest sideslip beyond the turn's own over `samples`,
/// `atan(|y1 - y1_0| / x1_0)` (rad): what [`Slide::first`]'s sideslip rule
/// bounds (0 without samples).
pub fn peak_sideslip(samples: &[Sample]) -> f64 {
    turn_velocity(samples).map_or(0.0, |(x1_0, y1_0)| {
        samples
            .iter()
            .map(|s| (s.x[Y1] - y1_0).abs().atan2(x1_0))
            .fold(0.0, f64::max)
    })
}

/// A closed-loop run.
#[derive(Debug, Clone)]
pub struct ClosedLoopRun {
    /// The longitudinal slip at which the plant's rear tyre force peaks (its
    /// magic formula; null without an interior peak).
    pub rear_peak_slip: Option<f64>,
    /// Largest |phi - the turn's roll| (rad).
    pub max_roll_deviation: f64,
    /// |phi - the turn's roll| at the end (rad).
    pub end_roll_deviation: f64,
    /// No fall, but the roll left the turn's by more than the scenario's
    /// `run.max_roll_deviation`, or did not come back within 5 deg of it by the
    /// end.
    pub near_fall: bool,
    /// No fall and no near fall, but the run slid ([`Slide::first`] over its
    /// samples, with the scenario's `run.max_sideslip` and the plant's front
    /// tyre's peak).
    pub slide: Option<Slide>,
    /// The largest `|y1 - y1_0|` over the first sample's forward speed, as an
    /// angle (rad): what `run.max_sideslip` bounds (the sideslip beyond the
    /// turn's own).
    pub peak_sideslip: f64,
    /// Plant model name.
    pub plant: &'static str,
    /// Controller name.
    pub controller: String,
    /// The plant's turn.
    pub trim: TurnTrim,
    /// What the controller's nominal parameters were: `"plant"` (the plant's
    /// own: the scenario has no `[controller]` section) or the parameter set it
    /// names ([`Scenario::nominal_label`](motodyn_model::scenario::Scenario::nominal_label)).
    pub nominal: String,
    /// The friction scale the controller assumed (1 when it knew the plant's),
    /// raised where its model could not hold the turn (see `LoopContext::trim`).
    pub nominal_road_friction: f64,
    /// What it read: `"full_state"` or `"sensors"`.
    pub information: &'static str,
    /// Its estimator: `"truth"` with the full state.
    pub estimator: String,
    /// The plant's friction as a scale on the controller's nominal one (1 when
    /// it knows the road): what a friction estimate should find.
    pub true_friction_scale: f64,
    /// The sensors of the run (`None`: ideal, the true states).
    pub sensors: Option<SensorSuite>,
    /// The control period (s).
    pub period: f64,
    /// Samples at the control rate (and the fall).
    pub samples: Vec<Sample>,
    /// Fall time (s), if it fell.
    pub fall_time: Option<f64>,
    /// Per-step controller times (s), measured by the loop around `step`.
    pub step_times: Vec<f64>,
    /// Per-step estimator times (s), measured around `update` (empty with the
    /// full state).
    pub estimator_times: Vec<f64>,
    /// The controller's solver figures, if it reported any.
    pub solver: Option<SolverStats>,
    /// Commands the loop clamped.
    pub clamps: Clamps,
    /// Wall time of the trim and the closed loop (s), without output writing.
    pub compute_s: f64,
}

impl ClosedLoopRun {
    /// The bike stayed up and kept its grip: no fall, no near fall, no slide.
    pub fn held(&self) -> bool {
        self.fall_time.is_none() && !self.near_fall && self.slide.is_none()
    }

    /// When the rider's brake demand first became nonzero (s), if it did.
    pub fn brake_onset(&self) -> Option<f64> {
        self.samples
            .iter()
            .find(|s| s.trw_demand < 0.0)
            .map(|s| s.t)
    }

    /// The speed the braking took off (m/s): the forward speed `x1` at the start
    /// of braking (the last sample before the demand first becomes nonzero)
    /// minus at the run's last sample (its end, or the fall). `None` without
    /// braking.
    pub fn speed_drop(&self) -> Option<f64> {
        let i = self.samples.iter().position(|s| s.trw_demand < 0.0)?;
        let start = &self.samples[i.saturating_sub(1)];
        Some(start.x[X1] - self.samples.last()?.x[X1])
    }

    /// It fell before the rider started braking (or without any braking).
    pub fn fell_before_braking(&self) -> bool {
        match (self.fall_time, self.brake_onset()) {
            (Some(f), Some(b)) => f < b,
            (Some(_), None) => true,
            (None, _) => false,
        }
    }

    /// Applied over demanded brake impulse between `from` and `to` (s), trapezoidal
    /// over the samples.
    pub fn brake_impulse_ratio(&self, from: f64, to: f64) -> Option<f64> {
        let mut num = 0.0;
        let mut den = 0.0;
        for w in self.samples.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if b.t <= from || a.t >= to {
                continue;
            }
            let dt = b.t - a.t;
            num += 0.5 * (a.trw_applied + b.trw_applied) * dt;
            den += 0.5 * (a.trw_demand + b.trw_demand) * dt;
        }
        (den.abs() > 0.0).then(|| num / den)
    }

    /// Largest |value| of a function of the samples.
    pub fn peak(&self, f: impl Fn(&Sample) -> f64) -> f64 {
        self.samples.iter().map(|s| f(s).abs()).fold(0.0, f64::max)
    }
}
