//! The lowside controller: at each control step, linearize the prediction model
//! (with the rider inside) about the current state and the last input, discretize it
//! exactly with its affine term, update the QP and solve it.
//!
//! Prediction state `xa = [x (13 states of S3 / S2), z]` with `z` the rider's
//! integral of `phi - phi_t`; decision inputs `v = [Trw_cmd, tau_add]`. The
//! prediction model is what the controller knows of the rider and the bike:
//!
//! `tau = rider(x, z) + lock(delta, deltad) + tau_add`,
//! `Trw = Trw_cmd tanh(thrd / rate)` (the wheel-lock guard), `dz/dt = phi - phi_t`,
//!
//! with the rider's brake demand held at its current value over the horizon: the
//! brake command is bounded to `[demand, 0]` (the controller only takes brake away)
//! and its cost pulls it toward the demand. The rear slip and the front equivalent
//! slip angle enter through their gradients (AD through the tyre kinematics).
//!
//! Fallback when a QP does not return a usable solution: the previous plan shifted
//! by one control step if there is one, else the rider's inputs; counted.

use crate::error::Result;
use crate::qp::{MpcQp, OutputCost, QpData, QpShape, SoftRow};
use crate::settings::MpcSettings;
use clarabel::solver::SolverStatus;
use motodyn_linearize::jacobian::discretize;
use motodyn_model::scenario::{RiderLaw, SteeringLock};
use motodyn_model::state::*;
use motodyn_model::{Bike, Scalar};
use nalgebra::{Const, DMatrix, DVector, SVector, U1};
use num_dual::DualSVec64;
use std::time::Instant;

/// Prediction states: the 13 of the model and the rider's integrator.
pub const NXA: usize = NX + 1;
/// Index of the rider's integrator in the prediction state.
pub const Z: usize = NX;
/// Decision inputs.
pub const NV: usize = 2;
/// Input: rear torque command (N m), before the wheel-lock guard.
pub const V_TRW: usize = 0;
/// Input: added steering torque (N m).
pub const V_TAU: usize = 1;

/// Typical sizes of the prediction states (QP scaling).
pub const XA_SCALE: [f64; NXA] = [
    0.1, 0.1, 10.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 1000.0, 1000.0, 1000.0, 1000.0, 0.1,
];
/// Typical sizes of the inputs.
pub const V_SCALE: [f64; NV] = [100.0, 10.0];

/// The prediction model with the rider.
#[derive(Debug, Clone)]
pub struct Prediction<'a, B> {
    /// The bike model (S3 or S2).
    pub bike: &'a B,
    /// The rider's steering law.
    pub rider: RiderLaw,
    /// The steering lock.
    pub lock: SteeringLock,
    /// The wheel-lock guard rate (rad/s).
    pub guard_rate: f64,
}

impl<B: Bike> Prediction<'_, B> {
    /// `d xa / dt` on any scalar.
    pub fn rhs<T: Scalar>(&self, xa: &SVector<T, NXA>, v: &SVector<T, NV>) -> SVector<T, NXA> {
        let x = SVector::<T, NX>::from_fn(|i, _| xa[i]);
        let (g, r) = (&self.rider.gains, &self.rider.turn);
        let tau_rider = (x[PHI] - r.phi) * g.k_phi
            + (x[DELTA] - r.delta) * g.k_delta
            + (x[PSID] - r.psid) * g.k_psid
            + x[PHID] * g.k_phid
            + x[DELTAD] * g.k_deltad
            + xa[Z] * g.k_int
            + r.tau;
        let over = x[DELTA].re().abs() - self.lock.angle;
        let tau_lock = if over > 0.0 {
            let s = x[DELTA].re().signum();
            -(x[DELTA] * s - self.lock.angle) * (s * self.lock.stiffness)
                - x[DELTAD] * self.lock.damping
        } else {
            T::zero()
        };
        let guard = (x[THRD] * (1.0 / self.guard_rate)).tanh();
        let u = SVector::<T, NU>::new(tau_rider + tau_lock + v[V_TAU], v[V_TRW] * guard);
        let dx = self.bike.rhs(&x, &u);
        SVector::<T, NXA>::from_fn(|i, _| if i < NX { dx[i] } else { x[PHI] - r.phi })
    }

    /// `f(xa0, v0)`, `A`, `B` by automatic differentiation.
    pub fn linearize(
        &self,
        xa: &SVector<f64, NXA>,
        v: &SVector<f64, NV>,
    ) -> (SVector<f64, NXA>, DMatrix<f64>, DMatrix<f64>) {
        // One forward pass with the 14 states and 2 inputs as directions.
        const ND: usize = NXA + NV;
        let xd = SVector::<DualSVec64<ND>, NXA>::from_fn(|i, _| {
            DualSVec64::from_re(xa[i]).derivative(i)
        });
        let vd = SVector::<DualSVec64<ND>, NV>::from_fn(|i, _| {
            DualSVec64::from_re(v[i]).derivative(NXA + i)
        });
        let fx = self.rhs(&xd, &vd);
        let eps: Vec<SVector<f64, ND>> = fx
            .iter()
            .map(|d| d.eps.unwrap_generic(Const::<ND>, U1))
            .collect();
        let a = DMatrix::from_fn(NXA, NXA, |i, j| eps[i][j]);
        let b = DMatrix::from_fn(NXA, NV, |i, j| eps[i][NXA + j]);
        let f0 = fx.map(|d| d.re);
        (f0, a, b)
    }

    /// Value and gradient (over the prediction states) of the rear slip lambda_r and
    /// of the front equivalent slip angle alpha_eq,f.
    pub fn slip_gradients(&self, x: &SVector<f64, NX>) -> ([f64; 2], [Vec<f64>; 2]) {
        let xd =
            SVector::<DualSVec64<NX>, NX>::from_fn(|i, _| DualSVec64::from_re(x[i]).derivative(i));
        let ty = self.bike.bike().tyres(&xd);
        let grad = |d: &DualSVec64<NX>| {
            let e = d.eps.unwrap_generic(Const::<NX>, U1);
            let mut g: Vec<f64> = e.iter().copied().collect();
            g.push(0.0);
            g
        };
        (
            [ty.rear.lambda.re, ty.front.alpha_eq.re],
            [grad(&ty.rear.lambda), grad(&ty.front.alpha_eq)],
        )
    }
}

fn mask(states: &[usize]) -> Vec<bool> {
    (0..NXA).map(|i| states.contains(&i)).collect()
}

/// What one control step decided, with its figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Rear torque command (N m), before the guard.
    pub trw_cmd: f64,
    /// Added steering torque (N m).
    pub tau_add: f64,
    /// QP status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Time of the QP update and solve (s).
    pub solve_time: f64,
    /// Time of the whole step: linearization, discretization, QP (s).
    pub step_time: f64,
    /// The fallback was used.
    pub fallback: bool,
}

/// The controller.
pub struct Mpc<'a, B> {
    /// Settings.
    pub settings: MpcSettings,
    /// The prediction model.
    pub prediction: Prediction<'a, B>,
    qp: Option<MpcQp>,
    last: [f64; NV],
    plan: Option<Vec<Vec<f64>>>,
    plan_age: usize,
}

impl<B> std::fmt::Debug for Mpc<'_, B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpc")
            .field("settings", &self.settings)
            .field("qp", &self.qp)
            .finish()
    }
}

impl<'a, B: Bike> Mpc<'a, B> {
    /// A controller with these settings and prediction model.
    pub fn new(settings: MpcSettings, prediction: Prediction<'a, B>) -> Self {
        Self {
            settings,
            prediction,
            qp: None,
            last: [0.0; NV],
            plan: None,
            plan_age: 0,
        }
    }

    /// The QP's size (variables, constraints), once built.
    pub fn qp_size(&self) -> Option<(usize, usize)> {
        self.qp.as_ref().map(MpcQp::size)
    }

    /// The QP data of one step.
    fn data(&self, xa: &SVector<f64, NXA>, demand: f64) -> QpData {
        let s = &self.settings;
        let h = s.mpc.prediction_step;
        let v0 = SVector::<f64, NV>::from(self.last);
        let (f0, a, b) = self.prediction.linearize(xa, &v0);
        let x0 = DVector::from_column_slice(xa.as_slice());
        let c = DVector::from_column_slice(f0.as_slice())
            - &a * &x0
            - &b * DVector::from_column_slice(v0.as_slice());
        let d = discretize(&a, &b, Some(&c), h);
        let x = SVector::<f64, NX>::from_fn(|i, _| xa[i]);
        let ([lam0, alpha0], [g_lam, g_alpha]) = self.prediction.slip_gradients(&x);
        let gx = |g: &[f64]| g.iter().zip(xa.iter()).map(|(a, b)| a * b).sum::<f64>();
        let turn = &self.prediction.rider.turn;
        let t = &s.tolerances;
        let bd = &s.bounds;
        let mut q = vec![0.0; NXA];
        let mut x_ref = vec![0.0; NXA];
        q[PHI] = 1.0 / (t.roll * t.roll);
        x_ref[PHI] = turn.phi;
        q[PSID] = 1.0 / (t.yaw_rate * t.yaw_rate);
        x_ref[PSID] = turn.psid;
        let lam_off = lam0 - gx(&g_lam);
        let alpha_off = alpha0 - gx(&g_alpha);
        let mut e_phi = vec![0.0; NXA];
        e_phi[PHI] = 1.0;
        let demand = demand.min(0.0);
        QpData {
            ad: d.ad,
            bd: d.bd,
            cd: d.cd,
            x0,
            q,
            x_ref,
            outputs: vec![OutputCost {
                g: g_lam.clone(),
                target: bd.lambda_rear_target - lam_off,
                weight: 1.0 / (t.rear_slip * t.rear_slip),
            }],
            r: vec![1.0 / (t.brake * t.brake), 1.0 / (t.tau_add * t.tau_add)],
            u_ref: vec![demand, 0.0],
            rd: vec![
                1.0 / (t.brake_rate * t.brake_rate),
                1.0 / (t.tau_add_rate * t.tau_add_rate),
            ],
            u_prev: self.last.to_vec(),
            // A small band keeps the interior non-empty when the rider does not brake.
            u_lo: vec![demand - 1.0, -bd.tau_add_max],
            u_hi: vec![1.0, bd.tau_add_max],
            rate: vec![bd.tau_add_rate_max * h],
            soft: vec![
                SoftRow {
                    g: g_alpha,
                    lo: -bd.alpha_eq_front_max - alpha_off,
                    hi: bd.alpha_eq_front_max - alpha_off,
                    scale: 0.1,
                },
                SoftRow {
                    g: g_lam,
                    lo: bd.lambda_rear_min - lam_off,
                    hi: 10.0 - lam_off,
                    scale: 0.05,
                },
                SoftRow {
                    g: e_phi,
                    lo: turn.phi - bd.roll_band,
                    hi: turn.phi + bd.roll_band,
                    scale: 0.1,
                },
            ],
            rho1: bd.slack_linear,
            rho2: bd.slack_quadratic,
        }
    }

    /// The QP's shape for these settings.
    pub fn shape(&self) -> QpShape {
        QpShape {
            nx: NXA,
            nu: NV,
            n: self.settings.mpc.horizon,
            n_soft: 3,
            n_out: 1,
            rate_limited: vec![false, true],
            // What the rows can depend on: alpha_eq,f on the lateral kinematics and
            // x1 (not on spins, forces or the rider's integrator); lambda_r on x1
            // and thrd; the roll band on phi.
            soft_masks: vec![
                mask(&[PHI, DELTA, X1, Y1, PSID, PHID, DELTAD]),
                mask(&[X1, THRD]),
                mask(&[PHI]),
            ],
            output_masks: vec![mask(&[X1, THRD])],
            weighted: mask(&[PHI, PSID]),
            x_scale: XA_SCALE.to_vec(),
            u_scale: V_SCALE.to_vec(),
            tol: 1e-6,
        }
    }

    /// One control step at state `x`, rider integrator `z`, brake demand `demand`.
    ///
    /// # Errors
    /// Clarabel refusing the first setup or an update (a bug, not a hard QP: a QP
    /// that does not solve falls back and is counted).
    pub fn step(&mut self, x: &SVector<f64, NX>, z: f64, demand: f64) -> Result<Decision> {
        let start = Instant::now();
        let xa = SVector::<f64, NXA>::from_fn(|i, _| if i < NX { x[i] } else { z });
        let data = self.data(&xa, demand);
        let t_qp = Instant::now();
        let sol = match self.qp.as_mut() {
            Some(qp) => qp.solve(&data)?,
            None => {
                let mut qp = MpcQp::new(self.shape(), &data)?;
                let sol = qp.solve(&data)?;
                self.qp = Some(qp);
                sol
            }
        };
        let solve_time = t_qp.elapsed().as_secs_f64();
        let demand = demand.min(0.0);
        let (mut trw, mut tau, fallback) = if sol.ok() && sol.u[0].iter().all(|v| v.is_finite()) {
            self.plan = Some(sol.u.clone());
            self.plan_age = 0;
            (sol.u[0][V_TRW], sol.u[0][V_TAU], false)
        } else {
            // Previous plan shifted by the control steps elapsed since it was made.
            let per = (self.settings.mpc.prediction_step * self.settings.mpc.rate_hz).max(1.0);
            self.plan_age += 1;
            let k = (self.plan_age as f64 / per).round() as usize;
            match self.plan.as_ref().and_then(|p| p.get(k)) {
                Some(u) => (u[V_TRW], u[V_TAU], true),
                None => (demand, 0.0, true),
            }
        };
        // Never more brake than the rider, never drive; the torque within its limits.
        trw = trw.clamp(demand, 0.0);
        let m = self.settings.bounds.tau_add_max;
        tau = tau.clamp(-m, m);
        self.last = [trw, tau];
        Ok(Decision {
            trw_cmd: trw,
            tau_add: tau,
            status: sol.status,
            iterations: sol.iterations,
            solve_time,
            step_time: start.elapsed().as_secs_f64(),
            fallback,
        })
    }
}
