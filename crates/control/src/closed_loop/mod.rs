//! The closed loop: the plant (nonlinear S3, S or S2, adaptive DOPRI5) between
//! control steps, the rider always steering and demanding the brake as in the
//! lowside scenario, and a [`Controller`] deciding what reaches the wheel.
//!
//! The loop is generic over the controller and knows none by name. At each control
//! step it hands the controller an [`Observation`](crate::controller::Observation) (time, the plant's 13 states,
//! the rider's integrator, brake demand and steering torque), enforces the rules
//! of every controller on the [`Command`] (the scenario's `[actuators]`: never more
//! brake than the rider, never drive, `|tau_add|` and its rate bounded), counts the
//! clamps, and holds the command over the period. Inside a control period the
//! rider's torque, the steering lock and the wheel-lock guard act continuously,
//! and the applied brake is `max(command, demand(t)) tanh(thrd / rate)`, so it
//! never exceeds the rider's demand even while that ramps.
//!
//! The loop itself ([`run_believing`]) reads as it runs: prepare (the plant's
//! trim, the controller's belief, the sensors, resets), warm up (the
//! estimator's sensors on the bike in its turn), a control step after another
//! (read, estimate, decide, enforce, record, ride the period), finish (the
//! verdict); the steps are in `steps.rs`.

mod caps;
mod outcome;
mod plant;
mod steps;

pub use caps::CapRuns;

pub use outcome::{Clamps, ClosedLoopRun, Sample, Slide, SlideKind, SolverStats};
pub use plant::PlantLaw;

use crate::controller::{Command, Controller};
use crate::error::{ControlError, Result};
use crate::estimator::Knowledge;
use motodyn_linearize::LinearizeError;
use motodyn_linearize::trim::{TrimOptions, TurnTrim, steady_turn};
use motodyn_model::scenario::Scenario;
use motodyn_model::{Bike, ModelKind, Params, S, S2, S3};
use steps::run_on;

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
/// `truth`; the controller is told `nominal` ([`LoopContext::params`](crate::controller::LoopContext::params)) and the
/// steady turn of the plant's model class with those parameters at the
/// scenario's speed and roll ([`LoopContext::trim`](crate::controller::LoopContext::trim)), never the plant's own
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
        _ => Err(ControlError::InvalidSetting {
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
        Err(ControlError::Linearize(LinearizeError::NoSuchTurn { .. })) => {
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
