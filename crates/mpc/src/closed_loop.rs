//! The closed loop: the plant (nonlinear S3 or S, adaptive DOPRI5) between control
//! steps, the rider always steering and demanding the brake as in the lowside
//! scenario, and one of three controllers deciding what reaches the wheel:
//!
//! - `Rider`: nothing between the rider and the bike;
//! - `FixedCap(cap)`: the rear brake clipped to `-cap`;
//! - `Mpc`: the model-predictive controller ([`crate::controller`]), which may take
//!   brake away (never add it) and add a bounded steering torque.
//!
//! The controller sees the plant's state (13 states and the rider's integrator) at
//! each control step; its decision is held until the next. Inside a control period
//! the rider's torque, the steering lock and the wheel-lock guard act continuously,
//! and the applied brake is `max(command, demand(t)) tanh(thrd / rate)`, so it never
//! exceeds the rider's demand even while that ramps.

use crate::controller::{Decision, Mpc, Prediction};
use crate::error::{MpcError, Result};
use crate::settings::MpcSettings;
use clarabel::solver::SolverStatus;
use motodyn_linearize::trim::{TrimOptions, TurnTrim, steady_turn};
use motodyn_model::scenario::{BrakeProfile, RiderLaw, Scenario, SteeringLock};
use motodyn_model::simulate::{InputLaw, Integrator, Outcome, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Bike, ModelKind, S, S2, S3};
use nalgebra::SVector;
use std::collections::BTreeMap;

/// Which controller.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerKind {
    /// The rider alone.
    Rider,
    /// The rear brake clipped to this torque (N m, positive).
    FixedCap(f64),
    /// The MPC with these settings.
    Mpc(MpcSettings),
}

impl ControllerKind {
    /// Short name for reports: "rider", "fixed_cap", "mpc".
    pub fn name(&self) -> &'static str {
        match self {
            Self::Rider => "rider",
            Self::FixedCap(_) => "fixed_cap",
            Self::Mpc(_) => "mpc",
        }
    }
}

/// The plant's input law over one control period.
struct PlantLaw {
    rider: RiderLaw,
    lock: SteeringLock,
    brake: BrakeProfile,
    t0: f64,
    z0: f64,
    /// Brake command (N m, <= 0) or `None` for the rider's demand.
    trw_cmd: Option<f64>,
    tau_add: f64,
}

impl PlantLaw {
    fn applied(&self, t: f64, thrd: f64) -> f64 {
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
        vec!["rider_int_phi".into()]
    }
    fn internal_initial(&self) -> Vec<f64> {
        vec![self.z0]
    }
    fn input(&self, t: f64, x: &SVector<f64, NX>, z: &[f64]) -> SVector<f64, NU> {
        let tau = self.rider.torque(x, z[0]) + self.lock.torque(x[DELTA], x[DELTAD]) + self.tau_add;
        SVector::<f64, NU>::new(tau, self.applied(t, x[THRD]))
    }
    fn internal_rates(&self, _t: f64, x: &SVector<f64, NX>, _z: &[f64], dz: &mut [f64]) {
        dz[0] = self.rider.integral_rate(x);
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
}

/// Figures of the controller.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QpStats {
    /// Per-step QP solve times (s).
    pub solve_times: Vec<f64>,
    /// Per-step total step times (s).
    pub step_times: Vec<f64>,
    /// Per-step iterations.
    pub iterations: Vec<u32>,
    /// Status counts.
    pub statuses: BTreeMap<String, usize>,
    /// Fallbacks used.
    pub fallbacks: usize,
    /// QP size (variables, constraints).
    pub size: Option<(usize, usize)>,
}

/// A closed-loop run.
#[derive(Debug, Clone)]
pub struct ClosedLoopRun {
    /// Plant model name.
    pub plant: &'static str,
    /// Controller name.
    pub controller: &'static str,
    /// The plant's turn.
    pub trim: TurnTrim,
    /// Samples at the control rate (and the fall).
    pub samples: Vec<Sample>,
    /// Fall time (s), if it fell.
    pub fall_time: Option<f64>,
    /// Controller figures (MPC only).
    pub qp: Option<QpStats>,
}

fn status_name(s: SolverStatus) -> String {
    format!("{s:?}")
}

/// Run `controller` on `plant` in `scenario` (its first model entry is ignored: the
/// plant is given here).
///
/// # Errors
/// The plant's turn does not exist; a simulation fails; the QP cannot be set up.
pub fn run(
    scenario: &Scenario,
    plant: ModelKind,
    controller: &ControllerKind,
) -> Result<ClosedLoopRun> {
    let params = scenario.load_params()?;
    match plant {
        ModelKind::S3 => run_with(scenario, &S3::new(params.clone())?, controller, &params),
        ModelKind::S => run_with(scenario, &S::new(params.clone())?, controller, &params),
        ModelKind::S2 => run_with(scenario, &S2::new(params.clone())?, controller, &params),
        _ => Err(MpcError::InvalidSetting {
            field: "plant",
            value: f64::NAN,
            rule: "the plant must be s3, s or s2",
        }),
    }
}

fn run_with<P: Bike>(
    scenario: &Scenario,
    plant: &P,
    controller: &ControllerKind,
    params: &motodyn_model::Params,
) -> Result<ClosedLoopRun> {
    let trim = steady_turn(
        plant,
        scenario.turn.speed,
        scenario.turn.roll,
        &TrimOptions::default(),
    )?;
    let turn = trim.reference();
    let setup = Setup {
        scenario,
        plant,
        rider: scenario.rider(turn),
        lock: scenario.steering_lock(),
        brake: scenario.brake_profile(),
        controller,
        trim,
    };
    match controller {
        ControllerKind::Mpc(settings) => match settings.mpc.prediction_model {
            ModelKind::S2 => loop_with(setup, Some(&S2::new(params.clone())?)),
            ModelKind::S => loop_with(setup, Some(&S::new(params.clone())?)),
            _ => loop_with(setup, Some(&S3::new(params.clone())?)),
        },
        _ => loop_with::<P, S3>(setup, None),
    }
}

/// Everything a closed-loop run needs besides the prediction model.
struct Setup<'a, P> {
    scenario: &'a Scenario,
    plant: &'a P,
    trim: TurnTrim,
    rider: RiderLaw,
    lock: SteeringLock,
    brake: BrakeProfile,
    controller: &'a ControllerKind,
}

fn loop_with<P: Bike, B: Bike>(
    setup: Setup<'_, P>,
    predictor: Option<&B>,
) -> Result<ClosedLoopRun> {
    let Setup {
        scenario,
        plant,
        trim,
        rider,
        lock,
        brake,
        controller,
    } = setup;
    let period = match controller {
        ControllerKind::Mpc(s) => s.period(),
        _ => 0.01,
    };
    let mut mpc = match (controller, predictor) {
        (ControllerKind::Mpc(s), Some(b)) => Some(Mpc::new(
            s.clone(),
            Prediction::new(b, scenario, trim.reference()),
        )),
        _ => None,
    };
    let mut stats = mpc.as_ref().map(|_| QpStats::default());
    let base = scenario.settings();
    let (rtol, atol, h_max) = match base.integrator {
        Integrator::Dopri5 { rtol, atol, h_max } => (rtol, atol, h_max),
        Integrator::Rk4 { h } => (1e-9, 1e-9, h),
    };
    let mut x = trim.x;
    let mut pose = [0.0; 3];
    let mut z = 0.0;
    let mut t = 0.0;
    let mut samples = Vec::new();
    let mut fall_time = None;
    let n_steps = (scenario.run.t_end / period).round() as usize;
    let mut law = PlantLaw {
        rider,
        lock,
        brake: brake.clone(),
        t0: 0.0,
        z0: 0.0,
        trw_cmd: None,
        tau_add: 0.0,
    };
    let record = |t: f64, x: &SVector<f64, NX>, pose: [f64; 3], z: f64, law: &PlantLaw| {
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
        }
    };
    for _ in 0..n_steps {
        let demand = brake.demand(t);
        let (trw_cmd, tau_add) = match controller {
            ControllerKind::Rider => (None, 0.0),
            ControllerKind::FixedCap(cap) => (Some(demand.max(-cap.abs())), 0.0),
            ControllerKind::Mpc(_) => {
                let Some(m) = mpc.as_mut() else {
                    return Err(no_predictor());
                };
                let d: Decision = m.step(&x, z, demand)?;
                if let Some(s) = stats.as_mut() {
                    s.solve_times.push(d.solve_time);
                    s.step_times.push(d.step_time);
                    s.iterations.push(d.iterations);
                    *s.statuses.entry(status_name(d.status)).or_insert(0) += 1;
                    s.fallbacks += usize::from(d.fallback);
                }
                (Some(d.trw_cmd), d.tau_add)
            }
        };
        law.t0 = t;
        law.z0 = z;
        law.trw_cmd = trw_cmd;
        law.tau_add = tau_add;
        samples.push(record(t, &x, pose, z, &law));
        let settings = Settings {
            integrator: Integrator::Dopri5 {
                rtol,
                atol,
                h_max: h_max.min(period),
            },
            t_end: period,
            output_dt: period,
            fall_angle: Some(scenario.run.fall_angle),
            ..Settings::default()
        };
        let tr = simulate(plant, &x, pose, &law, &settings)?;
        let (Some(xe), Some(pe), Some(ze)) = (tr.x.last(), tr.pose.last(), tr.internal.last())
        else {
            break;
        };
        x = *xe;
        pose = *pe;
        z = ze[0];
        if let Outcome::Fell { t: tf } = tr.outcome {
            fall_time = Some(t + tf);
            samples.push(record(t + tf, &x, pose, z, &law));
            break;
        }
        t += period;
    }
    if fall_time.is_none() {
        samples.push(record(t, &x, pose, z, &law));
    }
    if let (Some(s), Some(m)) = (stats.as_mut(), mpc.as_ref()) {
        s.size = m.qp_size();
    }
    Ok(ClosedLoopRun {
        plant: plant.name(),
        controller: controller.name(),
        trim,
        samples,
        fall_time,
        qp: stats,
    })
}

fn no_predictor() -> MpcError {
    MpcError::InvalidSetting {
        field: "controller",
        value: f64::NAN,
        rule: "an MPC run needs its prediction model",
    }
}

impl ClosedLoopRun {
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
