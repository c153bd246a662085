//! The closed loop: the plant (nonlinear S3, S or S2, adaptive DOPRI5) between
//! control steps, the rider always steering and demanding the brake as in the
//! lowside scenario, and a [`Controller`] deciding what reaches the wheel.
//!
//! The loop is generic over the controller and knows none by name. At each control
//! step it hands the controller an [`Observation`] (time, the plant's 13 states,
//! the rider's integrator, brake demand and steering torque), enforces the rules
//! of every controller on the [`Command`] (the scenario's `[actuators]`: never more
//! brake than the rider, never drive, `|tau_add|` and its rate bounded), counts the
//! clamps, and holds the command over the period. Inside a control period the
//! rider's torque, the steering lock and the wheel-lock guard act continuously,
//! and the applied brake is `max(command, demand(t)) tanh(thrd / rate)`, so it
//! never exceeds the rider's demand even while that ramps.

use crate::controller::{Command, Controller, DEFAULT_PERIOD, LoopContext, Observation};
use crate::error::{MpcError, Result};
use crate::estimator::{Estimate, Knowledge};
use crate::sensing::{AtSample, SensorSim};
use motodyn_linearize::LinearizeError;
use motodyn_linearize::trim::{TrimOptions, TurnTrim, steady_turn};
use motodyn_model::laws::{BrakeProfile, RiderLaw, SteeringLock};
use motodyn_model::scenario::Scenario;
use motodyn_model::sensors::SensorSuite;
use motodyn_model::simulate::{InputLaw, Integrator, Outcome, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Bike, ModelError, ModelKind, Params, S, S2, S3};
use nalgebra::SVector;
use std::collections::BTreeMap;
use std::time::Instant;

/// The plant's input law over one control period (also the scenario plant
/// FMU's, `crates/fmu`): the rider's torque, the steering lock and the added
/// torque steer; the brake is the command held, never more than the rider's
/// demand, through the wheel-lock guard. Time `t` is counted from `t0`.
#[derive(Debug, Clone)]
pub struct PlantLaw {
    /// The rider (about the plant's own turn).
    pub rider: RiderLaw,
    /// The steering lock.
    pub lock: SteeringLock,
    /// The rider's brake demand and the wheel-lock guard.
    pub brake: BrakeProfile,
    /// The period's start (s).
    pub t0: f64,
    /// The rider's integrator at `t0` (rad s).
    pub z0: f64,
    /// Brake command (N m, <= 0) or `None` for the rider's demand.
    pub trw_cmd: Option<f64>,
    /// Added steering torque (N m).
    pub tau_add: f64,
    /// The wheels' angles (rad) at `t0`, integrated beside the plant when wheel
    /// sensors count teeth; `None` otherwise (the integrated vector, and so the
    /// run, is then the same as without sensors).
    pub wheels0: Option<[f64; 2]>,
}

impl PlantLaw {
    /// The applied rear torque `t` after `t0` with the rear wheel's spin `thrd`.
    pub fn applied(&self, t: f64, thrd: f64) -> f64 {
        let demand = self.brake.demand(self.t0 + t);
        let cmd = match self.trw_cmd {
            Some(c) => c.max(demand).min(0.0_f64.max(demand)),
            None => demand,
        };
        cmd * self.brake.guard(thrd)
    }
}

impl InputLaw<NX, NU> for PlantLaw {
    fn internal_names(&self) -> Vec<String> {
        let mut v = vec!["rider_int_phi".to_string()];
        if self.wheels0.is_some() {
            v.extend(["theta_r".to_string(), "theta_f".to_string()]);
        }
        v
    }
    fn internal_initial(&self) -> Vec<f64> {
        match self.wheels0 {
            Some([r, f]) => vec![self.z0, r, f],
            None => vec![self.z0],
        }
    }
    fn input(&self, t: f64, x: &SVector<f64, NX>, z: &[f64]) -> SVector<f64, NU> {
        let tau = self.rider.torque(x, z[0]) + self.lock.torque(x[DELTA], x[DELTAD]) + self.tau_add;
        SVector::<f64, NU>::new(tau, self.applied(t, x[THRD]))
    }
    fn internal_rates(&self, _t: f64, x: &SVector<f64, NX>, _z: &[f64], dz: &mut [f64]) {
        dz[0] = self.rider.integral_rate(x);
        if self.wheels0.is_some() {
            dz[1] = x[THRD];
            dz[2] = x[THFD];
        }
    }
}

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
    /// Plant model name.
    pub plant: &'static str,
    /// Controller name.
    pub controller: String,
    /// The plant's turn.
    pub trim: TurnTrim,
    /// What the controller's nominal parameters were: `"plant"` (the plant's
    /// own: the scenario has no `[controller]` section) or the parameter set it
    /// names ([`Scenario::nominal_label`]).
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

/// Run `controller` on `plant` in `scenario` (its `models` list is ignored: the
/// plant is given here).
///
/// # Errors
/// The plant's turn does not exist; a simulation fails; the controller fails to
/// reset or at a step, or returns a command that is not a number.
pub fn run<C: Controller + ?Sized>(
    scenario: &Scenario,
    plant: ModelKind,
    controller: &mut C,
) -> Result<ClosedLoopRun> {
    run_with(scenario, &scenario.load_params()?, plant, controller)
}

/// [`run`] with these plant parameters instead of the scenario's parameter set
/// (campaigns vary them); the controller's nominal parameters are
/// [`Scenario::nominal_params`] of them (the plant's own without a `[controller]`
/// section).
///
/// # Errors
/// As [`run`].
pub fn run_with<C: Controller + ?Sized>(
    scenario: &Scenario,
    params: &Params,
    plant: ModelKind,
    controller: &mut C,
) -> Result<ClosedLoopRun> {
    let nominal = scenario.nominal_params(params)?;
    run_believing(
        scenario,
        params,
        &nominal,
        plant,
        controller,
        Knowledge::FullState,
    )
}

/// The closed loop with the truth and the belief apart: the plant runs on
/// `truth`; the controller is told `nominal` ([`LoopContext::params`]) and the
/// steady turn of the plant's model class with those parameters at the
/// scenario's speed and roll ([`LoopContext::trim`]), never the plant's own
/// trim. The run starts from the plant's trim, and the rider (part of the
/// plant) regulates about it.
///
/// `knowledge` says what the controller reads: the plant's true state, or an
/// estimator's estimate from the scenario's `[sensors]` (which then must not be
/// ideal: an estimator needs readings).
///
/// # Errors
/// As [`run`]; also the controller's model has no steady turn at the
/// scenario's speed and roll; bad sensors; an estimator that fails, or whose
/// estimate is not finite.
pub fn run_believing<C: Controller + ?Sized>(
    scenario: &Scenario,
    truth: &Params,
    nominal: &Params,
    plant: ModelKind,
    controller: &mut C,
    knowledge: Knowledge<'_>,
) -> Result<ClosedLoopRun> {
    let (p, k) = ((truth, nominal), knowledge);
    match plant {
        ModelKind::S3 => run_on(scenario, (plant, &S3::new(p.0.clone())?), p, controller, k),
        ModelKind::S => run_on(scenario, (plant, &S::new(p.0.clone())?), p, controller, k),
        ModelKind::S2 => run_on(scenario, (plant, &S2::new(p.0.clone())?), p, controller, k),
        _ => Err(MpcError::InvalidSetting {
            field: "plant",
            value: f64::NAN,
            rule: "the plant must be s3, s or s2",
        }),
    }
}

/// How far above the least friction at which the nominal model holds the
/// scenario's turn a controller's raised belief is set (see [`nominal_trim`]).
pub const RAISED_FRICTION_MARGIN: f64 = 1.05;

/// The steady turn the controller believes in, and the parameters it is told:
/// the plant's model class with the nominal parameters (the plant's own trim
/// when they are the truth). When the nominal model cannot hold the scenario's
/// roll at its speed (a road believed less grippy than it is), the bike in that
/// steady turn shows the road holds at least that much: the belief's friction
/// is raised to [`RAISED_FRICTION_MARGIN`] times the least scale (found by
/// bisection to 0.1 %) at which the nominal model holds the turn, and the
/// believed turn is that model's at the scenario's roll.
///
/// # Errors
/// The nominal model has no such turn even with its friction raised 4-fold.
pub fn nominal_trim<P: Bike>(
    (kind, plant): (ModelKind, &P),
    nominal: &Params,
    scenario: &Scenario,
    plant_trim: &TurnTrim,
) -> Result<(TurnTrim, Option<Params>)> {
    if plant.bike().params() == nominal {
        return Ok((plant_trim.clone(), None));
    }
    let (v, o) = (scenario.turn.speed, TrimOptions::default());
    let at = |p: &Params| -> Result<TurnTrim> {
        let phi = scenario.turn.roll;
        Ok(match kind {
            ModelKind::S3 => steady_turn(&S3::new(p.clone())?, v, phi, &o)?,
            ModelKind::S2 => steady_turn(&S2::new(p.clone())?, v, phi, &o)?,
            _ => steady_turn(&S::new(p.clone())?, v, phi, &o)?,
        })
    };
    let scaled = |k: f64| {
        let mut p = nominal.clone();
        p.scale_friction(k);
        p
    };
    match at(nominal) {
        Err(MpcError::Linearize(LinearizeError::NoSuchTurn { .. })) => {
            let holds = |k: f64| at(&scaled(k)).is_ok();
            let (mut lo, mut hi) = (1.0, 1.25);
            while !holds(hi) {
                lo = hi;
                hi *= 1.25;
                if hi > 4.0 {
                    return at(nominal).map(|t| (t, None));
                }
            }
            while hi / lo > 1.001 {
                let mid = (lo * hi).sqrt();
                if holds(mid) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let p = scaled(hi * RAISED_FRICTION_MARGIN);
            Ok((at(&p)?, Some(p)))
        }
        other => other.map(|t| (t, None)),
    }
}

/// The loop's rules on one command with the rider's demand `demand` now and the
/// previous step's `tau_prev`; `limits` = (|tau_add| bound, its change per
/// period). Returns the command as applied and counts the clamps.
pub fn enforce(
    cmd: &Command,
    demand: f64,
    tau_prev: f64,
    limits: (f64, f64),
    clamps: &mut Clamps,
) -> (Option<f64>, f64) {
    let changed = |a: f64, b: f64| (a - b).abs() > 1e-12 * (1.0 + b.abs());
    let trw = cmd.trw.map(|c| {
        let ok = c.max(demand).min(demand.max(0.0));
        clamps.brake += usize::from(changed(ok, c));
        ok
    });
    let (max, step) = limits;
    let tau = cmd.tau_add.clamp(-max, max);
    clamps.tau_add += usize::from(changed(tau, cmd.tau_add));
    let rated = tau.clamp(tau_prev - step, tau_prev + step);
    clamps.tau_add_rate += usize::from(changed(rated, tau));
    (trw, rated)
}

fn run_on<P: Bike, C: Controller + ?Sized>(
    scenario: &Scenario,
    (kind, plant): (ModelKind, &P),
    (truth, nominal): (&Params, &Params),
    controller: &mut C,
    mut knowledge: Knowledge<'_>,
) -> Result<ClosedLoopRun> {
    let started = Instant::now();
    let suite = match &scenario.sensors {
        Some(s) => s.resolve(truth)?,
        None => None,
    };
    if suite.is_none() && matches!(knowledge, Knowledge::Estimated(_)) {
        return Err(MpcError::InvalidSetting {
            field: "sensors.preset",
            value: f64::NAN,
            rule: "an estimator needs sensors: [sensors] preset = \"production\"",
        });
    }
    let trim = steady_turn(
        plant,
        scenario.turn.speed,
        scenario.turn.roll,
        &TrimOptions::default(),
    )?;
    // An estimator's sensors start before the run, on the plant in its turn
    // (the warm-up below), with the wheels' angles continuous at 0.
    let warm_up = match (&suite, &knowledge) {
        (Some(s), Knowledge::Estimated(_)) => s.warm_up,
        _ => 0.0,
    };
    let mut sensors = suite.as_ref().map(|s| {
        let sim = SensorSim::new(s, truth.loads.g);
        if warm_up > 0.0 {
            sim.starting_at(-warm_up, [-warm_up * trim.x[THRD], -warm_up * trim.x[THFD]])
        } else {
            sim
        }
    });
    let nominal_given_dx = nominal.magic_formula.dx;
    let (believed, raised) = nominal_trim((kind, plant), nominal, scenario, &trim)?;
    let nominal = raised.as_ref().unwrap_or(nominal);
    let name = controller.name().to_string();
    let period = controller.period().unwrap_or(DEFAULT_PERIOD);
    // At least 0.1 ms: a faster controller is not what a motorcycle runs, and
    // t_end / period steps must fit in memory.
    if !(period.is_finite() && period >= 1e-4 && period <= scenario.run.t_end) {
        return Err(MpcError::ControllerReset {
            controller: name,
            source: format!(
                "control period must be at least 1e-4 s (10 kHz) and within run.t_end, got {period:e} s"
            )
            .into(),
        });
    }
    let ctx = LoopContext {
        plant: kind,
        params: nominal,
        trim: &believed,
        scenario,
        period,
        sensors: suite.as_ref(),
        gyro_calibration: sensors.as_ref().and_then(SensorSim::gyro_calibration),
        readings_from: -warm_up,
    };
    controller
        .reset(&ctx)
        .map_err(|source| MpcError::ControllerReset {
            controller: name.clone(),
            source,
        })?;
    let information = knowledge.information();
    let estimator_name = knowledge.estimator();
    if let Knowledge::Estimated(e) = &mut knowledge {
        e.reset(&ctx).map_err(|source| MpcError::Estimator {
            estimator: estimator_name.clone(),
            t: 0.0,
            source,
        })?;
    }
    // The rider is part of the plant: it regulates about the plant's own turn.
    let rider = scenario.rider(trim.reference());
    if let (Some(sim), Knowledge::Estimated(e)) = (sensors.as_mut(), &mut knowledge) {
        warm_up_estimator(sim, &mut **e, plant, &trim, &rider, period, warm_up).map_err(
            |(t, source)| MpcError::Estimator {
                estimator: estimator_name.clone(),
                t,
                source,
            },
        )?;
    }
    let brake = ctx.brake();
    let act = ctx.actuators();
    let limits = (act.tau_add_max, act.tau_add_rate_max * period);
    let (rtol, atol, h_max) = match scenario.settings().integrator {
        Integrator::Dopri5 { rtol, atol, h_max } => (rtol, atol, h_max),
        Integrator::Rk4 { h } => (1e-9, 1e-9, h),
    };
    let settings = Settings {
        integrator: Integrator::Dopri5 {
            rtol,
            atol,
            h_max: h_max.min(period),
        },
        t_end: period,
        output_dt: period,
        fall_angle: Some(scenario.run.fall_angle),
        max_steps: scenario.run.max_steps,
        min_step: scenario.run.min_step,
        ..Settings::default()
    };
    let mut x = trim.x;
    let mut pose = [0.0; 3];
    let mut z = 0.0;
    let mut t = 0.0;
    let mut samples = Vec::new();
    let mut fall_time = None;
    let n_steps = (scenario.run.t_end / period).round() as usize;
    let mut step_times = Vec::with_capacity(n_steps);
    let mut solver: Option<SolverStats> = None;
    let mut clamps = Clamps::default();
    let mut law = PlantLaw {
        rider,
        lock: ctx.lock(),
        brake: brake.clone(),
        t0: 0.0,
        z0: 0.0,
        trw_cmd: None,
        tau_add: 0.0,
        wheels0: sensors.as_ref().map(|_| [0.0; 2]),
    };
    let record = |t: f64,
                  x: &SVector<f64, NX>,
                  pose: [f64; 3],
                  z: f64,
                  law: &PlantLaw,
                  estimate: Option<Estimate>| {
        let u = law.input(t - law.t0, x, &[z]);
        Sample {
            t,
            x: *x,
            pose,
            z,
            trw_demand: law.brake.demand(t),
            trw_applied: u[TRW],
            tau_add: law.tau_add,
            tau: u[TAU],
            signals: plant.signals(x, &u),
            estimate,
        }
    };
    let mut readings = Vec::new();
    let mut last_estimate = None;
    let mut estimator_times = Vec::new();
    let mut steps_used = 0usize;
    'steps: for _ in 0..n_steps {
        let demand = brake.demand(t);
        readings.clear();
        if let Some(s) = sensors.as_mut() {
            s.release(t, &mut readings);
        }
        let (estimate, tau_rider) = match &mut knowledge {
            Knowledge::FullState => (Estimate::exact(x, z), Some(rider.torque(&x, z))),
            Knowledge::Estimated(e) => {
                let fail = |source| MpcError::Estimator {
                    estimator: estimator_name.clone(),
                    t,
                    source,
                };
                let started = Instant::now();
                let est = e.update(t, &readings).map_err(fail)?;
                estimator_times.push(started.elapsed().as_secs_f64());
                check_estimate(&est).map_err(|m| fail(m.into()))?;
                (est, None)
            }
        };
        let recorded = matches!(knowledge, Knowledge::Estimated(_)).then_some(estimate);
        last_estimate = recorded;
        let obs = Observation {
            t,
            estimate,
            readings: &readings,
            brake_demand: demand,
            tau_rider,
        };
        let start = Instant::now();
        let cmd = controller
            .step(&obs)
            .map_err(|source| MpcError::ControllerStep {
                controller: name.clone(),
                t,
                source,
            })?;
        step_times.push(start.elapsed().as_secs_f64());
        for (what, value) in [("trw", cmd.trw.unwrap_or(0.0)), ("tau_add", cmd.tau_add)] {
            if !value.is_finite() {
                return Err(MpcError::BadCommand {
                    controller: name,
                    t,
                    what,
                    value,
                });
            }
        }
        if let Some(r) = cmd.solver {
            let s = solver.get_or_insert_with(SolverStats::default);
            s.solve_times.push(r.solve_time);
            s.iterations.push(r.iterations);
            *s.statuses.entry(r.status.to_string()).or_insert(0) += 1;
            s.fallbacks += usize::from(r.fallback);
        }
        let (trw_cmd, tau_add) = enforce(&cmd, demand, law.tau_add, limits, &mut clamps);
        law.t0 = t;
        law.z0 = z;
        law.trw_cmd = trw_cmd;
        law.tau_add = tau_add;
        samples.push(record(t, &x, pose, z, &law, recorded));
        // The period in segments ending at the sensors' samples (one segment
        // without sensors).
        // Offsets within the period, so that a period without samples is one
        // segment of exactly `period` (the run is then bit for bit the one
        // without sensors).
        let mut off = 0.0;
        loop {
            let due = sensors
                .as_ref()
                .and_then(SensorSim::next_sample)
                .filter(|(ts, _)| *ts - t <= period + 1e-9);
            let end = due.map_or(period, |(ts, _)| (ts - t).min(period));
            if end > off + 1e-12 {
                let tc = t + off;
                law.t0 = tc;
                law.z0 = z;
                // One step budget for the whole run, not one per segment.
                let seg = Settings {
                    t_end: end - off,
                    output_dt: end - off,
                    max_steps: settings.max_steps.saturating_sub(steps_used).max(1),
                    ..settings.clone()
                };
                let tr = simulate(plant, &x, pose, &law, &seg).map_err(|e| {
                    // The run's time, and the run's whole step budget.
                    let source = match e.later_by(tc) {
                        ModelError::StepBudget {
                            model, time, state, ..
                        } => ModelError::StepBudget {
                            model,
                            time,
                            steps: settings.max_steps,
                            state,
                        },
                        other => other,
                    };
                    MpcError::Plant {
                        t,
                        roll_deg: x[PHI].abs().to_degrees(),
                        off_turn_deg: (x[PHI] - trim.roll).abs().to_degrees(),
                        source,
                    }
                })?;
                steps_used += tr.stats.accepted + tr.stats.rejected;
                let (Some(xe), Some(pe), Some(ze)) =
                    (tr.x.last(), tr.pose.last(), tr.internal.last())
                else {
                    break 'steps;
                };
                x = *xe;
                pose = *pe;
                z = ze[0];
                if law.wheels0.is_some() {
                    law.wheels0 = Some([ze[1], ze[2]]);
                }
                if let Outcome::Fell { t: tf } = tr.outcome {
                    fall_time = Some(tc + tf);
                    samples.push(record(tc + tf, &x, pose, z, &law, last_estimate));
                    break 'steps;
                }
                off = end;
            }
            match (due, sensors.as_mut()) {
                (Some((ts, which)), Some(sim)) => {
                    let u = law.input(t + off - law.t0, &x, &[z]);
                    let at = AtSample {
                        x,
                        dx: plant.rhs(&x, &u),
                        wheel_angles: law.wheels0.unwrap_or([0.0; 2]),
                        trw: u[TRW],
                        tau_add: law.tau_add,
                    };
                    sim.sample(which, ts, &at);
                }
                _ => break,
            }
        }
        t += period;
    }
    if fall_time.is_none() {
        samples.push(record(t, &x, pose, z, &law, last_estimate));
    }
    let off = |s: &Sample| (s.x[PHI] - trim.roll).abs();
    let max_roll_deviation = samples.iter().map(off).fold(0.0, f64::max);
    let end_roll_deviation = samples.last().map_or(0.0, off);
    let near_fall = fall_time.is_none()
        && (max_roll_deviation > scenario.run.max_roll_deviation
            || end_roll_deviation > motodyn_model::scenario::NEAR_FALL_END_BAND);
    Ok(ClosedLoopRun {
        rear_peak_slip: motodyn_model::tyre::Tyre::rear(truth).peak_slip_x(),
        max_roll_deviation,
        end_roll_deviation,
        near_fall,
        plant: plant.name(),
        controller: name,
        trim,
        nominal: scenario.nominal_label(),
        nominal_road_friction: scenario.nominal_road_friction()
            * (nominal.magic_formula.dx / nominal_given_dx),
        information,
        estimator: estimator_name,
        true_friction_scale: truth.magic_formula.dx / nominal.magic_formula.dx,
        sensors: suite,
        period,
        samples,
        fall_time,
        step_times,
        estimator_times,
        solver,
        clamps,
        compute_s: started.elapsed().as_secs_f64(),
    })
}

/// The warm-up: the sensors read the plant held in its steady turn from
/// `-warm_up` to 0 (the rider's torque at the trim, no added torque, no brake),
/// and the estimator is updated every control period until the run's first
/// step, its estimates checked and dropped.
fn warm_up_estimator<P: Bike>(
    sim: &mut SensorSim,
    estimator: &mut dyn crate::estimator::Estimator,
    plant: &P,
    trim: &TurnTrim,
    rider: &RiderLaw,
    period: f64,
    warm_up: f64,
) -> std::result::Result<(), (f64, crate::controller::ControllerError)> {
    let x = trim.x;
    let u = SVector::<f64, NU>::new(rider.torque(&x, 0.0), 0.0);
    let dx = plant.rhs(&x, &u);
    let mut readings = Vec::new();
    let n = (warm_up / period).round() as usize;
    for k in 1..=n {
        let tk = -warm_up + k as f64 * period;
        while let Some((ts, which)) = sim.next_sample().filter(|(ts, _)| *ts <= tk + 1e-9) {
            let at = AtSample {
                x,
                dx,
                wheel_angles: [ts * x[THRD], ts * x[THFD]],
                trw: 0.0,
                tau_add: 0.0,
            };
            sim.sample(which, ts, &at);
        }
        if k == n {
            // The run's first step releases and reads from here.
            break;
        }
        readings.clear();
        sim.release(tk, &mut readings);
        let est = estimator.update(tk, &readings).map_err(|e| (tk, e))?;
        check_estimate(&est).map_err(|m| (tk, m.into()))?;
    }
    Ok(())
}

/// An estimate the controller may use: every number finite, every standard
/// deviation not negative.
fn check_estimate(e: &Estimate) -> std::result::Result<(), String> {
    if let Some(i) = e.x.iter().position(|v| !v.is_finite()) {
        return Err(format!("state {} = {}", STATE_NAMES[i], e.x[i]));
    }
    if !e.rider_integrator.is_finite() {
        return Err(format!("rider integrator = {}", e.rider_integrator));
    }
    if let Some(i) = e.sd.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(format!(
            "standard deviation of {} = {}",
            STATE_NAMES[i], e.sd[i]
        ));
    }
    if let Some(f) = e.friction
        && !(f.scale.is_finite() && f.sd.is_finite() && f.sd >= 0.0)
    {
        return Err(format!("friction {} +- {}", f.scale, f.sd));
    }
    Ok(())
}

impl ClosedLoopRun {
    /// The bike stayed up: no fall and no near fall.
    pub fn held(&self) -> bool {
        self.fall_time.is_none() && !self.near_fall
    }

    /// When the rider's brake demand first became nonzero (s), if it did.
    pub fn brake_onset(&self) -> Option<f64> {
        self.samples
            .iter()
            .find(|s| s.trw_demand < 0.0)
            .map(|s| s.t)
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
