//! The infinite-horizon discrete LQR, designed from the linearization of the
//! same prediction model the MPC uses ([`crate::prediction`]: S3 with the rider,
//! the steering lock and the wheel-lock guard inside) and weighing the same
//! outputs with the settings file's tolerances (`scenarios/mpc.toml`: its
//! `[lqr_tolerances]`, the weights it was designed with; the MPC's
//! `[tolerances]` where that section is absent):
//!
//! `J = sum ((phi - phi_t)/tol_roll)^2 + ((psid - psid_t)/tol_yaw)^2
//!        + ((lambda_r - lambda_target)/tol_slip)^2
//!        + ((Trw_cmd - demand)/tol_brake)^2 + (tau_add/tol_tau)^2`
//!
//! over `xa+ = Ad xa + Bd v`, the exact zero-order-hold discretization at the
//! control period of the model linearized at a point, in deviations from the
//! plant's trim (`xa_t`, the rider's integrator zero) and from the reference input
//! `r = [demand, 0]`:
//!
//! `v = r - K (xa - xa_t)`,
//!
//! `K` from the Riccati equation ([`crate::riccati`]). As in the MPC, the rider's
//! demand now is taken as held; the slip is weighed about its value at the trim
//! (the MPC's `lambda_rear_target` needs the QP's horizon: an infinite-horizon
//! feedforward toward it goes through the slow forward-speed mode, whose closed-loop
//! eigenvalue is within 1e-6 of 1, and asks for tens of kN m). The design is done in
//! the MPC's scaled coordinates (states and inputs divided by their typical sizes).
//!
//! [`Schedule::Fixed`] designs once, at the plant's trim; [`Schedule::EveryStep`]
//! re-designs at the current state and last command every step. The LQR has no
//! constraints: its command is clipped by the closed loop's rules.
//!
//! What they do in the reference lowside (`cargo run --release --example
//! mpc_lowside`, tests in `crates/mpc/tests/closed_loop.rs`): the fixed gain keeps the bike up
//! on plants S3 and S with brake ratios 0.224 and 0.220 (the fixed cap 0.26, the
//! MPC 0.399 and 0.386), passing the front tyre's peak (13.9 deg of alpha_eq).
//! Designed every step it brakes 0.325 on plant S3 but falls on plant S at 7.33 s,
//! after the braking, with the added torque saturated at 30 N m. (Its weights
//! come from `scenarios/mpc.toml`'s `[lqr_tolerances]`; its torque limit is the
//! scenario's, 30 N m, not the MPC's 10.) The fixed gain is the one
//! shipped as `lqr`: it is the one that holds on both plants.

use crate::controller::{Command, Controller, ControllerError, LoopContext, Observation};
use crate::error::Result;
use crate::prediction::{
    NV, NXA, Prediction, V_SCALE, V_TAU, V_TRW, XA_SCALE, Z, discretize_fixed,
};
use crate::riccati::{Dare, solve_dare};
use crate::settings::MpcSettings;
use motodyn_model::state::*;
use motodyn_model::{Bike, ModelKind, S, S2, S3};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// When the gain is designed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schedule {
    /// Once, at the plant's trim.
    Fixed,
    /// At the current state and last command, every control step.
    EveryStep,
}

/// One LQR design: `v = r - K (xa - xa_t)`, `r = [brake demand, 0]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrDesign {
    /// The gain (N m per unit of each prediction state).
    pub k: SMatrix<f64, NV, NXA>,
    /// The Riccati solution (scaled coordinates).
    pub dare: Dare,
    /// Largest |eigenvalue| of the closed loop `Ad - Bd K` (< 1: stable).
    pub spectral_radius: f64,
}

impl LqrDesign {
    /// The command at prediction state `xa` about `xa_t` with reference input `r`.
    pub fn command(
        &self,
        xa: &SVector<f64, NXA>,
        xa_t: &SVector<f64, NXA>,
        r: &SVector<f64, NV>,
    ) -> SVector<f64, NV> {
        r - self.k * (xa - xa_t)
    }
}

/// Design the LQR of `prediction` linearized at `(xa0, v0)`, discretized at `h`,
/// with the tolerances of `settings`.
///
/// # Errors
/// The Riccati equation has no stabilizing solution.
pub fn design<B: Bike>(
    prediction: &Prediction<B>,
    settings: &MpcSettings,
    xa0: &SVector<f64, NXA>,
    v0: &SVector<f64, NV>,
    h: f64,
) -> Result<LqrDesign> {
    let (_, a, b) = prediction.linearize(xa0, v0);
    let e = discretize_fixed(&a, &b, &SVector::zeros(), h);
    let sx = SVector::<f64, NXA>::from(XA_SCALE);
    let su = SVector::<f64, NV>::from(V_SCALE);
    // Scaled: xa = Sx x~, v = Su v~.
    let ad = DMatrix::from_fn(NXA, NXA, |i, j| e[(i, j)] * sx[j] / sx[i]);
    let bd = DMatrix::from_fn(NXA, NV, |i, j| e[(i, NXA + j)] * su[j] / sx[i]);
    // Outputs: roll, yaw rate, rear slip (its gradient at the design point).
    let x = xa0.fixed_rows::<NX>(0).into_owned();
    let (_, [g_lam, _]) = prediction.slip_gradients(&x);
    let t = settings
        .lqr_tolerances
        .as_ref()
        .unwrap_or(&settings.tolerances);
    let mut cm = DMatrix::<f64>::zeros(3, NXA);
    cm[(0, PHI)] = sx[PHI] / t.roll;
    cm[(1, PSID)] = sx[PSID] / t.yaw_rate;
    for j in 0..NXA {
        cm[(2, j)] = g_lam[j] * sx[j] / t.rear_slip;
    }
    let q = cm.transpose() * &cm;
    let r = DMatrix::from_diagonal(&DVector::from_vec(vec![
        (su[V_TRW] / t.brake).powi(2),
        (su[V_TAU] / t.tau_add).powi(2),
    ]));
    let dare = solve_dare(&ad, &bd, &q, &r)?;
    let acl = &ad - &bd * &dare.k;
    let spectral_radius = acl
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    // Back to physical units: v = Su v~, x~ = Sx^-1 xa.
    let k = SMatrix::<f64, NV, NXA>::from_fn(|i, j| su[i] * dare.k[(i, j)] / sx[j]);
    Ok(LqrDesign {
        k,
        dare,
        spectral_radius,
    })
}

/// An [`LqrDesign`] over any of the prediction models, behind one type.
trait Designer {
    fn design(
        &self,
        s: &MpcSettings,
        xa: &SVector<f64, NXA>,
        v: &SVector<f64, NV>,
        h: f64,
    ) -> Result<LqrDesign>;
}

impl<B: Bike> Designer for Prediction<B> {
    fn design(
        &self,
        s: &MpcSettings,
        xa: &SVector<f64, NXA>,
        v: &SVector<f64, NV>,
        h: f64,
    ) -> Result<LqrDesign> {
        design(self, s, xa, v, h)
    }
}

/// The LQR as a [`Controller`]. Its weights, lambda target, prediction model and
/// control rate are those of an MPC settings file (`scenarios/mpc.toml`).
pub struct LqrController {
    settings: MpcSettings,
    schedule: Schedule,
    prediction: Option<Box<dyn Designer + Send>>,
    design: Option<LqrDesign>,
    xa_t: SVector<f64, NXA>,
    period: f64,
    last: SVector<f64, NV>,
    tau_max: f64,
}

impl std::fmt::Debug for LqrController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LqrController")
            .field("schedule", &self.schedule)
            .field("design", &self.design)
            .finish_non_exhaustive()
    }
}

impl LqrController {
    /// An LQR with the weights of `settings`, designed as `schedule` says.
    pub fn new(settings: MpcSettings, schedule: Schedule) -> Self {
        Self {
            settings,
            schedule,
            prediction: None,
            design: None,
            xa_t: SVector::zeros(),
            period: 0.0,
            last: SVector::zeros(),
            tau_max: 0.0,
        }
    }

    /// The current design (after `reset`).
    pub fn design(&self) -> Option<&LqrDesign> {
        self.design.as_ref()
    }
}

impl Controller for LqrController {
    fn name(&self) -> &str {
        match self.schedule {
            Schedule::Fixed => "lqr",
            Schedule::EveryStep => "lqr_scheduled",
        }
    }

    fn period(&self) -> Option<f64> {
        Some(self.settings.period())
    }

    /// It reads the state (true or estimated), never the readings.
    fn reads_sensors(&self) -> bool {
        false
    }

    fn reset(&mut self, ctx: &LoopContext<'_>) -> std::result::Result<(), ControllerError> {
        let (p, s, turn) = (ctx.params.clone(), ctx.scenario, ctx.turn());
        let pred: Box<dyn Designer + Send> = match self.settings.mpc.prediction_model {
            ModelKind::S2 => Box::new(Prediction::new(S2::new(p)?, s, turn)),
            ModelKind::S => Box::new(Prediction::new(S::new(p)?, s, turn)),
            _ => Box::new(Prediction::new(S3::new(p)?, s, turn)),
        };
        self.period = ctx.period;
        self.tau_max = ctx.actuators().tau_add_max;
        self.last = SVector::zeros();
        self.xa_t = SVector::<f64, NXA>::from_fn(|i, _| if i < NX { ctx.trim.x[i] } else { 0.0 });
        self.design = Some(pred.design(&self.settings, &self.xa_t, &self.last, self.period)?);
        self.prediction = Some(pred);
        Ok(())
    }

    fn step(&mut self, obs: &Observation) -> std::result::Result<Command, ControllerError> {
        let xa = SVector::<f64, NXA>::from_fn(|i, _| {
            if i == Z {
                obs.estimate.rider_integrator
            } else {
                obs.estimate.x[i]
            }
        });
        let demand = obs.brake_demand.min(0.0);
        if self.schedule == Schedule::EveryStep {
            let pred = self.prediction.as_ref().ok_or("LQR stepped before reset")?;
            // Linearize at the command as the loop will have applied it.
            let v = SVector::<f64, NV>::new(
                self.last[V_TRW].clamp(demand, 0.0),
                self.last[V_TAU].clamp(-self.tau_max, self.tau_max),
            );
            self.design = Some(pred.design(&self.settings, &xa, &v, self.period)?);
        }
        let d = self.design.as_ref().ok_or("LQR stepped before reset")?;
        let v = d.command(&xa, &self.xa_t, &SVector::<f64, NV>::new(demand, 0.0));
        self.last = v;
        Ok(Command {
            trw: Some(v[V_TRW]),
            tau_add: v[V_TAU],
            solver: None,
        })
    }
}
