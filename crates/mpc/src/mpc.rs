//! The lowside MPC: at each control step, linearize the prediction model
//! (with the rider inside) about the current state and the last input, discretize it
//! exactly with its affine term, update the QP and solve it.
//!
//! The prediction model ([`motodyn_control::prediction`]) is what the controller knows of the
//! rider and the bike, with the rider's brake demand held at its current value over the horizon: the
//! brake command is bounded to `[demand, 0]` (the controller only takes brake away)
//! and its cost pulls it toward the demand. The rear slip and the front equivalent
//! slip angle enter through their gradients (AD through the tyre kinematics).
//!
//! Fallback when a QP does not return a usable solution: the previous plan shifted
//! by one control step if there is one, else the rider's inputs; counted.
//!
//! [`Mpc`] is the controller on one prediction model; [`MpcController`] is the
//! closed loop's [`Controller`] that builds it from the loop's context.

use crate::qp::{MpcQp, OutputCost, QpData, QpShape, SoftRow};
use clarabel::solver::SolverStatus;
use motodyn_control::controller::{
    Command, Controller, ControllerError, LoopContext, Observation, SolverReport,
};
use motodyn_control::error::Result;
use motodyn_control::prediction::{
    Linearized, ND, NV, NXA, Prediction, V_SCALE, V_TAU, V_TRW, XA_SCALE, discretize_fixed,
};
use motodyn_control::settings::MpcSettings;
use motodyn_model::state::*;
use motodyn_model::{Bike, ModelKind, S, S2, S3};
use nalgebra::{DMatrix, DVector, SVector};
use std::time::Instant;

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
pub struct Mpc<B> {
    /// Settings.
    pub settings: MpcSettings,
    /// The prediction model.
    pub prediction: Prediction<B>,
    qp: Option<MpcQp>,
    data: QpData,
    last: [f64; NV],
    /// The last solved plan (inputs per prediction step) and whether it is valid.
    plan: Vec<[f64; NV]>,
    plan_valid: bool,
    plan_age: usize,
    /// The model-error estimate added to the prediction's drift.
    disturbance: SVector<f64, NXA>,
    /// The last step's state and the prediction model's drift there with the
    /// inputs it decided.
    previous: Option<(SVector<f64, NXA>, SVector<f64, NXA>)>,
    /// The prediction model's parameters at friction scale 1.
    nominal: motodyn_model::Params,
    /// Friction scales now in use: prediction model, bounds.
    friction: (f64, f64),
    /// The front slip-angle bound is never below the turn's own `|alpha_eq,f|`
    /// plus this margin (rad; `bounds.alpha_eq_front_margin`).
    alpha_margin: Option<f64>,
    /// The turn's own `|alpha_eq,f|` (rad): from the believed trim at the start,
    /// then low-passed (0.5 s) from the state while the rider does not brake,
    /// and held from the brake's onset. (From the trim alone, a road less grippy
    /// than believed put the bound below what the steady turn needs, and the MPC
    /// leaned the bike in to obey it.)
    alpha_turn: f64,
    /// The turn's own `(x1, y1)` (m/s) for `bounds.sideslip_max` and
    /// `mpc.yaw_rate_follows_speed`: from the
    /// first step, low-passed (0.5 s) from the state while the rider does not
    /// brake, held from the brake's onset.
    turn_velocity: Option<(f64, f64)>,
    /// The believed turn's tyre utilization at friction scale 1 (the busier
    /// tyre's force over its peak force; NaN: not given).
    turn_utilization: f64,
    /// The share of `bounds.tau_add_max` the turn's tyre utilization leaves
    /// (0 to 1).
    authority: f64,
    /// The roll's (rad), yaw rate's (rad/s) and brake's (N m) tolerances in
    /// this turn: `[tolerances]`, or moved with the turn's tyre utilization by
    /// `tolerances.near_limit`.
    turn_tolerances: [f64; 3],
    /// The believed turn's speed floor (m/s, `bounds.speed_floor`), found at
    /// `reset` ([`speed_floor`]) and again when the prediction model's friction
    /// has moved by more than 0.02 since.
    speed_floor: Option<f64>,
    /// The turn the floor is swept at (speed m/s, roll rad) and the prediction
    /// model's friction scale it was swept with.
    floor_at: Option<(f64, f64, f64)>,
    /// The floor's searches and their trims.
    floor_search: FloorSearch,
    /// Whether the rider has braked in this run (the added steering torque is
    /// held at 0 until then unless `bounds.tau_add_before_braking`).
    armed: bool,
}

impl<B> std::fmt::Debug for Mpc<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpc")
            .field("settings", &self.settings)
            .field("qp", &self.qp)
            .finish()
    }
}

impl<B: Bike> Mpc<B> {
    /// A controller with these settings and prediction model.
    pub fn new(settings: MpcSettings, prediction: Prediction<B>) -> Self {
        let horizon = settings.mpc.horizon;
        let mut data = Self::empty_data();
        data.soft.truncate(Self::soft_rows(&settings));
        Self {
            qp: None,
            data,
            last: [0.0; NV],
            plan: vec![[0.0; NV]; horizon],
            plan_valid: false,
            plan_age: 0,
            disturbance: SVector::zeros(),
            previous: None,
            nominal: prediction.bike.bike().params().clone(),
            friction: (1.0, 1.0),
            alpha_margin: None,
            alpha_turn: 0.0,
            turn_velocity: None,
            armed: false,
            turn_utilization: f64::NAN,
            authority: 1.0,
            turn_tolerances: settings.tolerances.at_utilization(0.0),
            speed_floor: None,
            floor_at: None,
            floor_search: FloorSearch::default(),
            settings,
            prediction,
        }
    }

    /// The added steering torque's limit (N m): `bounds.tau_add_max` times the
    /// turn's authority ([`Mpc::with_turn_utilization`]).
    fn tau_add_limit(&self) -> f64 {
        self.settings.bounds.tau_add_max * self.authority
    }

    /// The turn's tyre utilization (0 to 1, the busier tyre's force over its
    /// peak force, [`motodyn_model::S::utilization`]) on the road as designed
    /// (friction scale 1): the added steering torque's authority falls
    /// linearly from `bounds.tau_add_max` at the first of
    /// `bounds.tau_add_utilization` to 0 at the second, and the roll's, yaw
    /// rate's and brake's tolerances are `tolerances.at_utilization(u)`
    /// (`tolerances.near_limit`). With a friction estimate the utilization in
    /// use is `u` over the prediction model's friction scale (the estimate
    /// weighed by what the filter knows, [`Mpc::set_friction`]): the turn's
    /// forces are what the turn needs, and both peaks scale with the magic
    /// formula's `Dx` and `Dy`. On the 200-case honest training design
    /// (`campaigns/lowside-wide-honest-train.toml`, 154 cases where a cap
    /// holds) the MPC reading the filter fails in 5 and reaches the best cap
    /// less 0.02 in 119 with the designed road's utilization throughout, in 3
    /// and 121 with this. Over the bounds' scale instead (the estimate less a
    /// standard deviation) a filter that knows nothing yet puts every turn
    /// 11 % nearer the limit than designed, and the MPC traded brake for roll
    /// in turns the oracle brakes through: 3 and 115.
    pub fn with_turn_utilization(mut self, u: f64) -> Self {
        self.turn_utilization = u;
        self.apply_utilization();
        self
    }

    /// The turn's tyre utilization in use: at friction scale 1 over the
    /// prediction model's friction scale (NaN if not given).
    pub fn turn_utilization(&self) -> f64 {
        self.turn_utilization / self.friction.0
    }

    /// The roll's (rad), yaw rate's (rad/s) and brake's (N m) tolerances in
    /// use in this turn.
    pub fn turn_tolerances(&self) -> [f64; 3] {
        self.turn_tolerances
    }

    /// The tolerances and the steering's authority of the utilization in use.
    fn apply_utilization(&mut self) {
        let u = self.turn_utilization();
        self.turn_tolerances = self.settings.tolerances.at_utilization(u);
        self.authority = match self.settings.bounds.tau_add_utilization {
            Some([lo, hi]) if u.is_finite() => ((hi - u) / (hi - lo)).clamp(0.0, 1.0),
            _ => 1.0,
        };
    }

    /// With `bounds.speed_floor`: the believed turn's floor, swept down from
    /// `speed` (m/s) at `roll` (rad) by [`speed_floor`].
    pub fn with_speed_floor(mut self, speed: f64, roll: f64) -> Self {
        if let Some(f) = self.settings.bounds.speed_floor {
            self.speed_floor = floor_of(
                &mut self.floor_search,
                &self.prediction,
                (speed, roll),
                f,
                None,
            );
            self.floor_at = Some((speed, roll, self.friction.0));
        }
        self
    }

    /// The speed floor in use (m/s), if any.
    pub fn speed_floor(&self) -> Option<f64> {
        self.speed_floor
    }

    /// The share of the rider's brake demand let through at forward speed
    /// `x1` (m/s): 1 without a floor, else fading from the floor plus twice
    /// the margin to none at the floor plus the margin.
    fn brake_allowed(&self, x1: f64) -> f64 {
        match (self.speed_floor, self.settings.bounds.speed_floor) {
            (Some(v), Some(f)) if x1.is_finite() => {
                ((x1 - v - f.margin) / f.margin).clamp(0.0, 1.0)
            }
            _ => 1.0,
        }
    }

    /// The front slip-angle bound is never below the turn's own `|alpha_eq,f|`
    /// (starting from `at_trim`, rad) plus `margin` (rad).
    pub fn with_alpha_margin(mut self, at_trim: f64, margin: f64) -> Self {
        self.alpha_turn = at_trim;
        self.alpha_margin = Some(margin);
        self
    }

    /// The friction scales in use: `(prediction model, bounds)`.
    pub fn friction(&self) -> (f64, f64) {
        self.friction
    }

    /// Take an estimate of the road's friction (a scale on the nominal, with its
    /// standard deviation; `None`: the nominal) for the next steps, as the
    /// settings' `[friction]` say ([`motodyn_control::settings::FrictionUse::scales`]).
    /// The prediction model is rebuilt when its scale moves by more than 0.002.
    ///
    /// # Errors
    /// The scaled parameters do not validate (not for a scale in [0.2, 3]).
    pub fn set_friction(
        &mut self,
        estimate: Option<motodyn_control::estimator::Friction>,
    ) -> Result<()> {
        let (mu, low) = self.settings.friction.scales(estimate);
        if (mu - self.friction.0).abs() > 0.002 {
            let mut p = self.nominal.clone();
            p.scale_friction(mu);
            self.prediction.bike = self.prediction.bike.with_params(p)?;
            self.friction.0 = mu;
            // The floor of the road as now believed.
            if let (Some((speed, roll, at)), Some(f)) =
                (self.floor_at, self.settings.bounds.speed_floor)
                && (mu - at).abs() > 0.02
            {
                self.speed_floor = floor_of(
                    &mut self.floor_search,
                    &self.prediction,
                    (speed, roll),
                    f,
                    Some(self.speed_floor),
                );
                self.floor_at = Some((speed, roll, mu));
            }
            // The model-error estimate is relative to the model: keep the
            // corrected drift at the last state (model plus disturbance) as it
            // was, so that only what the new friction changes elsewhere (the
            // slopes, the force peaks) is new.
            if let Some((x_prev, f_prev)) = &mut self.previous {
                let v = SVector::<f64, NV>::from(self.last);
                let f_new = self.prediction.rhs(x_prev, &v);
                self.disturbance += *f_prev - f_new;
                *f_prev = f_new;
            }
        }
        self.friction.1 = low;
        self.apply_utilization();
        Ok(())
    }

    /// The model-error estimate (the disturbance added to the prediction's
    /// drift, per prediction state).
    pub fn disturbance(&self) -> &SVector<f64, NXA> {
        &self.disturbance
    }

    /// The QP, once built (after the first step).
    pub fn qp(&self) -> Option<&MpcQp> {
        self.qp.as_ref()
    }

    /// The QP's size (variables, constraints), once built.
    pub fn qp_size(&self) -> Option<(usize, usize)> {
        self.qp.as_ref().map(MpcQp::size)
    }

    /// The QP data of one step, written into `d` (its vectors keep their sizes, so
    /// nothing is allocated after the first step).
    /// `linearized` is the prediction model's at `xa` and the last input, and
    /// `alpha_max` the front slip-angle bound of this step.
    fn update_data(
        &mut self,
        xa: &SVector<f64, NXA>,
        demand: f64,
        linearized: &Linearized,
        slips: &([f64; 2], [[f64; NXA]; 2]),
        alpha_max: f64,
        tau_max: f64,
    ) {
        let (s, prediction, last) = (&self.settings, &self.prediction, &self.last);
        let d = &mut self.data;
        let h = s.mpc.prediction_step;
        let v0 = SVector::<f64, NV>::from(*last);
        let (f0, a, b) = linearized;
        let c = f0 + self.disturbance - a * xa - b * v0;
        let e = discretize_fixed(a, b, &c, h);
        d.ad.copy_from(&e.fixed_view::<NXA, NXA>(0, 0));
        d.bd.copy_from(&e.fixed_view::<NXA, NV>(0, NXA));
        d.cd.copy_from(&e.fixed_view::<NXA, 1>(0, ND));
        d.x0.copy_from(xa);
        let ([lam0, alpha0], [g_lam, g_alpha]) = *slips;
        let gx = |g: &[f64; NXA]| g.iter().zip(xa.iter()).map(|(a, b)| a * b).sum::<f64>();
        let turn = &prediction.rider.turn;
        let t = &s.tolerances;
        let bd = &s.bounds;
        d.q.fill(0.0);
        d.x_ref.fill(0.0);
        let [tol_roll, tol_yaw_rate, tol_brake] = self.turn_tolerances;
        d.q[PHI] = 1.0 / (tol_roll * tol_roll);
        d.x_ref[PHI] = turn.phi;
        d.q[PSID] = 1.0 / (tol_yaw_rate * tol_yaw_rate);
        d.x_ref[PSID] = match self.turn_velocity {
            // The turn's roll at the speed now (at most three times the turn's
            // yaw rate: below a third of the speed the reference stops growing).
            Some((x1_t, _)) if s.mpc.yaw_rate_follows_speed && xa[X1].is_finite() => {
                turn.psid * (x1_t / xa[X1].abs().max(x1_t.abs() / 3.0))
            }
            _ => turn.psid,
        };
        let lam_off = lam0 - gx(&g_lam);
        let alpha_off = alpha0 - gx(&g_alpha);
        let demand = demand.min(0.0);
        d.outputs[0].g.copy_from_slice(&g_lam);
        d.outputs[0].target = bd.lambda_rear_target - lam_off;
        d.outputs[0].weight = 1.0 / (t.rear_slip * t.rear_slip);
        d.r[V_TRW] = 1.0 / (tol_brake * tol_brake);
        d.r[V_TAU] = 1.0 / (t.tau_add * t.tau_add);
        d.u_ref[V_TRW] = demand;
        d.u_ref[V_TAU] = 0.0;
        d.rd[V_TRW] = 1.0 / (t.brake_rate * t.brake_rate);
        d.rd[V_TAU] = 1.0 / (t.tau_add_rate * t.tau_add_rate);
        d.u_prev.copy_from_slice(last);
        // A small band keeps the interior non-empty when the rider does not brake;
        // the command is clamped to [demand, 0] after the solve.
        d.u_lo[V_TRW] = demand - 1.0;
        d.u_hi[V_TRW] = 1.0;
        d.u_lo[V_TAU] = -tau_max;
        d.u_hi[V_TAU] = tau_max;
        d.rate[0] = bd.tau_add_rate_max * h;
        let soft = &mut d.soft;
        soft[0].g.copy_from_slice(&g_alpha);
        soft[0].lo = -alpha_max - alpha_off;
        soft[0].hi = alpha_max - alpha_off;
        soft[0].scale = 0.1;
        soft[1].g.copy_from_slice(&g_lam);
        soft[1].lo = bd.lambda_rear_min - lam_off;
        soft[1].hi = 10.0 - lam_off;
        soft[1].scale = 0.05;
        soft[2].g.fill(0.0);
        soft[2].g[PHI] = 1.0;
        soft[2].lo = turn.phi - bd.roll_band;
        soft[2].hi = turn.phi + bd.roll_band;
        soft[2].scale = 0.1;
        if let (Some(max), Some((x1, y1))) = (bd.sideslip_max, self.turn_velocity) {
            let side = max.tan() * x1.abs();
            soft[3].g.fill(0.0);
            soft[3].g[Y1] = 1.0;
            soft[3].lo = y1 - side;
            soft[3].hi = y1 + side;
            soft[3].scale = 1.0;
        }
        d.rho1 = bd.slack_linear;
        d.rho2 = bd.slack_quadratic;
    }

    /// Update the model-error estimate from the state now and the last step's.
    ///
    /// Over the last control period `T` the state went from `x_prev` to `xa`; the
    /// prediction model (without the disturbance) said it would move at
    /// `f(x_prev, u)` at the start and `f(xa, u)` at the end, `u` the inputs
    /// decided then (`f0`, since the linearization point is the last input). The
    /// residual `(xa - x_prev) / T - (f(x_prev, u) + f(xa, u)) / 2` (trapezoid)
    /// is what the model gets wrong; its low-pass with the settings' time
    /// constant is the disturbance. At a state the plant holds steady and the
    /// nominal model does not (a road less grippy than believed, a heavier
    /// bike), it converges to minus the nominal model's drift there, so the
    /// prediction no longer sees a motion that is not happening.
    fn update_disturbance(&mut self, xa: &SVector<f64, NXA>, f0: &SVector<f64, NXA>) {
        let tc = self.settings.mpc.disturbance_time_constant;
        if tc <= 0.0 {
            return;
        }
        let Some((x_prev, f_prev)) = &self.previous else {
            // The first step: the loop starts in a steady turn
            // ([`motodyn_control::controller::LoopContext`]), so whatever drift the model
            // predicts there is its error.
            if f0.iter().all(|f| f.is_finite()) {
                self.disturbance = -f0;
            }
            return;
        };
        let period = self.settings.period();
        let residual = (xa - x_prev) / period - (f_prev + f0) * 0.5;
        if residual.iter().all(|r| r.is_finite()) {
            let a = period / (tc + period);
            self.disturbance += (residual - self.disturbance) * a;
        }
    }

    /// QP data of the right sizes, to be filled by `update_data`.
    fn empty_data() -> QpData {
        let row = || SoftRow {
            g: vec![0.0; NXA],
            lo: 0.0,
            hi: 0.0,
            scale: 1.0,
        };
        QpData {
            ad: DMatrix::zeros(NXA, NXA),
            bd: DMatrix::zeros(NXA, NV),
            cd: DVector::zeros(NXA),
            x0: DVector::zeros(NXA),
            q: vec![0.0; NXA],
            x_ref: vec![0.0; NXA],
            outputs: vec![OutputCost {
                g: vec![0.0; NXA],
                target: 0.0,
                weight: 0.0,
            }],
            r: vec![0.0; NV],
            u_ref: vec![0.0; NV],
            rd: vec![0.0; NV],
            u_prev: vec![0.0; NV],
            u_lo: vec![0.0; NV],
            u_hi: vec![0.0; NV],
            rate: vec![0.0],
            soft: vec![row(), row(), row(), row()],
            rho1: 0.0,
            rho2: 0.0,
        }
    }

    /// The soft rows: the front slip angle, the rear slip, the roll band and,
    /// with `bounds.sideslip_max`, the sideslip.
    fn soft_rows(settings: &MpcSettings) -> usize {
        3 + usize::from(settings.bounds.sideslip_max.is_some())
    }

    /// The QP's shape for these settings.
    pub fn shape(&self) -> QpShape {
        let n_soft = Self::soft_rows(&self.settings);
        QpShape {
            nx: NXA,
            nu: NV,
            n: self.settings.mpc.horizon,
            n_soft,
            n_out: 1,
            rate_limited: vec![false, true],
            // What the rows can depend on: alpha_eq,f on the lateral kinematics and
            // x1 (not on spins, forces or the rider's integrator); lambda_r on x1
            // and thrd; the roll band on phi.
            soft_masks: vec![
                mask(&[PHI, DELTA, X1, Y1, PSID, PHID, DELTAD]),
                mask(&[X1, THRD]),
                mask(&[PHI]),
                mask(&[Y1]),
            ]
            .into_iter()
            .take(n_soft)
            .collect(),
            // The rear slip has only a lower bound.
            soft_sides: vec![(true, true), (true, false), (true, true), (true, true)]
                .into_iter()
                .take(n_soft)
                .collect(),
            output_masks: vec![mask(&[X1, THRD])],
            weighted: mask(&[PHI, PSID]),
            x_scale: XA_SCALE.to_vec(),
            u_scale: V_SCALE.to_vec(),
            tol: self.settings.solver.tol,
            refine: self.settings.solver.iterative_refinement,
            form: self.settings.solver.form,
        }
    }

    /// One control step at state `x`, rider integrator `z`, brake demand `demand`.
    ///
    /// # Errors
    /// Clarabel refusing the first setup or an update (a bug, not a hard QP: a QP
    /// that does not solve falls back and is counted).
    pub fn step(&mut self, x: &SVector<f64, NX>, z: f64, demand: f64) -> Result<Decision> {
        let start = Instant::now();
        self.armed |= demand < 0.0 || self.settings.bounds.tau_add_before_braking;
        let xa = SVector::<f64, NXA>::from_fn(|i, _| if i < NX { x[i] } else { z });
        let v0 = SVector::<f64, NV>::from(self.last);
        let lin = self.prediction.linearize(&xa, &v0);
        // The model error as seen over the last period, then this step's QP.
        self.update_disturbance(&xa, &lin.0);
        // The slips and their gradients once per step: the QP's rows and the
        // turn's slip angle below.
        let slips = self
            .prediction
            .slip_gradients(&xa.fixed_rows::<NX>(0).into_owned());
        if demand >= 0.0
            && self.alpha_margin.is_some()
            && self.settings.bounds.alpha_eq_front_margin_tracks
        {
            let now = slips.0[1].abs();
            if now.is_finite() {
                let period = self.settings.period();
                self.alpha_turn += (now - self.alpha_turn) * (period / (0.5 + period));
            }
        }
        if self.settings.bounds.sideslip_max.is_some() || self.settings.mpc.yaw_rate_follows_speed {
            let now = (xa[X1], xa[Y1]);
            self.turn_velocity = match self.turn_velocity {
                None => Some(now),
                Some((x1, y1)) if demand >= 0.0 && now.0.is_finite() && now.1.is_finite() => {
                    let a = self.settings.period() / (0.5 + self.settings.period());
                    Some((x1 + (now.0 - x1) * a, y1 + (now.1 - y1) * a))
                }
                held => held,
            };
        }
        let floor = self.alpha_margin.map_or(0.0, |m| self.alpha_turn + m);
        let alpha_max = (self.settings.bounds.alpha_eq_front_max * self.friction.1).max(floor);
        let tau_max = self.tau_add_limit();
        // The rider's demand as far as the speed floor lets it through.
        let demand = demand.min(0.0) * self.brake_allowed(xa[X1]);
        self.update_data(&xa, demand, &lin, &slips, alpha_max, tau_max);
        let t_qp = Instant::now();
        if self.qp.is_none() {
            self.qp = Some(MpcQp::new(self.shape(), &self.data)?);
        }
        let Some(qp) = self.qp.as_mut() else {
            return Err(motodyn_control::error::ControlError::Solver(
                "the QP was not built".into(),
            ));
        };
        let sol = qp.solve(&self.data)?;
        let solve_time = t_qp.elapsed().as_secs_f64();
        let (status, iterations) = (sol.status, sol.iterations);
        let demand = demand.min(0.0);
        let usable = sol.ok() && sol.u.iter().flatten().all(|v| v.is_finite());
        if usable {
            for (p, u) in self.plan.iter_mut().zip(&sol.u) {
                *p = [u[V_TRW], u[V_TAU]];
            }
            self.plan_valid = true;
            self.plan_age = 0;
        }
        let (mut trw, mut tau, fallback) = if usable {
            (self.plan[0][V_TRW], self.plan[0][V_TAU], false)
        } else {
            // Previous plan shifted by the control steps elapsed since it was made.
            let per = (self.settings.mpc.prediction_step * self.settings.mpc.rate_hz).max(1.0);
            self.plan_age += 1;
            let k = (self.plan_age as f64 / per).round() as usize;
            match self.plan.get(k).filter(|_| self.plan_valid) {
                Some(u) => (u[V_TRW], u[V_TAU], true),
                None => (demand, 0.0, true),
            }
        };
        // Never more brake than the rider, never drive; the torque within its limits.
        trw = trw.clamp(demand, 0.0);
        tau = if self.armed {
            tau.clamp(-tau_max, tau_max)
        } else {
            0.0
        };
        self.last = [trw, tau];
        // The drift at this state with the inputs now decided (the model is
        // affine in them), for the next step's model-error estimate.
        let dv = SVector::<f64, NV>::new(trw, tau) - v0;
        self.previous = Some((xa, lin.0 + lin.2 * dv));
        Ok(Decision {
            trw_cmd: trw,
            tau_add: tau,
            status,
            iterations,
            solve_time,
            step_time: start.elapsed().as_secs_f64(),
            fallback,
        })
    }
}

/// The name of a solver status, as Clarabel's `Debug` spells it.
pub fn status_name(s: SolverStatus) -> &'static str {
    match s {
        SolverStatus::Unsolved => "Unsolved",
        SolverStatus::Solved => "Solved",
        SolverStatus::PrimalInfeasible => "PrimalInfeasible",
        SolverStatus::DualInfeasible => "DualInfeasible",
        SolverStatus::AlmostSolved => "AlmostSolved",
        SolverStatus::AlmostPrimalInfeasible => "AlmostPrimalInfeasible",
        SolverStatus::AlmostDualInfeasible => "AlmostDualInfeasible",
        SolverStatus::MaxIterations => "MaxIterations",
        SolverStatus::MaxTime => "MaxTime",
        SolverStatus::NumericalError => "NumericalError",
        SolverStatus::InsufficientProgress => "InsufficientProgress",
        SolverStatus::CallbackTerminated => "CallbackTerminated",
    }
}

/// The floor in use for `bounds.speed_floor = f`: [`FloorSearch::sweep`], or
/// when found again (`again`: the floor in use before, if any)
/// [`FloorSearch::near`] it; none for a turn already unstable at its own
/// speed when
/// `f.unstable_turn_brakes`. ([`speed_floor`] says so by returning the turn's
/// speed, which it also returns for a turn stable at its speed and not
/// 0.25 m/s below: on the sweep's grid the two are one case, and both get no
/// floor here.)
fn floor_of<B: Bike>(
    search: &mut FloorSearch,
    prediction: &Prediction<B>,
    (speed, roll): (f64, f64),
    f: motodyn_control::settings::SpeedFloor,
    again: Option<Option<f64>>,
) -> Option<f64> {
    let floor = match again {
        Some(near) => search.near(prediction, speed, roll, f.growth_rate, near),
        None => search.sweep(prediction, speed, roll, f.growth_rate),
    };
    (!(f.unstable_turn_brakes && floor >= speed)).then_some(floor)
}

/// The speed floor's sweep step (m/s).
const FLOOR_STEP: f64 = 0.25;

/// Whether the prediction model's steady turn `t`, linearized with the
/// rider's law and its integrator inside (no brake, no added torque), has no
/// mode growing faster than `growth_rate` (1/s).
fn turn_is_stable<B: Bike>(
    prediction: &Prediction<B>,
    t: &motodyn_linearize::trim::TurnTrim,
    growth_rate: f64,
) -> bool {
    let xa = SVector::<f64, NXA>::from_fn(|i, _| if i < NX { t.x[i] } else { 0.0 });
    let (_, a, _) = prediction.linearize(&xa, &SVector::zeros());
    let a = DMatrix::from_fn(NXA, NXA, |i, j| a[(i, j)]);
    motodyn_linearize::eigen::eigenvalues(&a)
        .is_ok_and(|ev| ev.iter().all(|l| l.re.is_finite() && l.re <= growth_rate))
}

/// The lowest speed (m/s) from which the prediction model's steady turns at
/// `roll` (rad), swept up in steps of 0.25 m/s to `speed`, all exist and have
/// no mode growing faster than `growth_rate` (1/s): the model linearized with
/// the rider's law and its integrator inside, no brake and no added torque.
/// `speed` itself if the turn there is already unstable; never below the
/// tyre's low-speed threshold.
pub fn speed_floor<B: Bike>(
    prediction: &Prediction<B>,
    speed: f64,
    roll: f64,
    growth_rate: f64,
) -> f64 {
    FloorSearch::default().sweep(prediction, speed, roll, growth_rate)
}

/// The speed floor's searches for one turn, with the trims they found: each
/// search starts Newton from the trim found before nearest in speed (a
/// trim from straight running, by continuation in roll, costs many; on a
/// road believed a little otherwise the old trim is a close start).
#[derive(Debug, Clone, Default)]
pub struct FloorSearch {
    trims: Vec<motodyn_linearize::trim::TurnTrim>,
}

impl FloorSearch {
    /// Whether the steady turn at `v` (m/s) and `roll` (rad) exists and is
    /// stable; its trim starts from the nearest trim found before and is kept
    /// (replacing one at the same speed).
    fn stable_at<B: Bike>(
        &mut self,
        prediction: &Prediction<B>,
        v: f64,
        roll: f64,
        growth_rate: f64,
    ) -> bool {
        use motodyn_linearize::trim::{TrimOptions, steady_turn, steady_turn_from};
        let opts = TrimOptions::default();
        let guess = self
            .trims
            .iter()
            .filter(|t| t.roll == roll)
            .min_by(|a, b| (a.speed - v).abs().total_cmp(&(b.speed - v).abs()));
        let Ok(t) = (match guess {
            Some(g) => steady_turn_from(&prediction.bike, v, roll, g, &opts),
            None => steady_turn(&prediction.bike, v, roll, &opts),
        }) else {
            return false;
        };
        let stable = turn_is_stable(prediction, &t, growth_rate);
        match self
            .trims
            .iter_mut()
            .find(|k| (k.speed - v).abs() < 1e-9 && k.roll == roll)
        {
            Some(k) => *k = t,
            None => self.trims.push(t),
        }
        stable
    }

    /// [`speed_floor`], keeping the trims: the search from the turn's speed
    /// down ([`FloorSearch::near`] with no floor before).
    pub fn sweep<B: Bike>(
        &mut self,
        prediction: &Prediction<B>,
        speed: f64,
        roll: f64,
        growth_rate: f64,
    ) -> f64 {
        self.near(prediction, speed, roll, growth_rate, None)
    }

    /// [`speed_floor`] searched from a floor found before, `near` (m/s; on
    /// the sweep's grid below `speed`, as [`speed_floor`] gives; `None`: none
    /// was found, the turn was unstable at its speed, and the search starts
    /// at `speed`), for the same turn on a road believed otherwise: inside a
    /// control step, as the friction estimate moves. The turn at `speed` is
    /// checked; from a stable turn at `near` the search steps down while the
    /// turns stay stable, as the sweep; from an unstable one it steps up three
    /// times, then bisects on the grid between there and `speed`. Each trim
    /// starts from the nearest one found before. Where the sweep takes one
    /// trim per 0.25 m/s from the turn's speed (about 200 from 55 m/s), this
    /// takes a few as the floor moves a little, and about 10 as it moves up
    /// far. (A search stepping one by one, each trim from straight running,
    /// took control steps of up to 1 s on the wide honest campaign; bisecting
    /// over the whole grid probes the slowest turns, whose trims cost the
    /// most.) The same as the sweep
    /// where the turns are unstable below the floor and stable from it to
    /// `speed` (one change of stability between `near` and `speed`), as in
    /// every turn of
    /// `crates/mpc/tests/closed_loop.rs::the_speed_floor_searched_from_the_last_one_is_the_sweeps`.
    pub fn near<B: Bike>(
        &mut self,
        prediction: &Prediction<B>,
        speed: f64,
        roll: f64,
        growth_rate: f64,
        near: Option<f64>,
    ) -> f64 {
        let Some(k_max) = grid_size(prediction, speed, roll) else {
            return speed;
        };
        if !self.stable_at(prediction, speed, roll, growth_rate) {
            return speed;
        }
        let grid = |k: usize| speed - k as f64 * FLOOR_STEP;
        let k_near = near.map_or(0, |v| {
            (((speed - v) / FLOOR_STEP).round().max(0.0) as usize).min(k_max)
        });
        let stable = |k: usize, s: &mut Self| s.stable_at(prediction, grid(k), roll, growth_rate);
        if k_near == 0 || stable(k_near, self) {
            // Down from `near` while the turns stay stable, as the sweep.
            let mut k = k_near;
            while k < k_max && stable(k + 1, self) {
                k += 1;
            }
            return grid(k);
        }
        // Up: a few steps, then bisection between a stable grid point
        // (k_stable, `speed` at worst) and an unstable one below it
        // (k_unstable); the floor is the lowest stable point above an
        // unstable one.
        let mut k_unstable = k_near;
        for _ in 0..3 {
            if k_unstable == 1 {
                return speed;
            }
            if stable(k_unstable - 1, self) {
                return grid(k_unstable - 1);
            }
            k_unstable -= 1;
        }
        let mut k_stable = 0;
        while k_unstable - k_stable > 1 {
            let k = (k_stable + k_unstable) / 2;
            if stable(k, self) {
                k_stable = k;
            } else {
                k_unstable = k;
            }
        }
        grid(k_stable)
    }
}

/// The number of the sweep's grid points below `speed` (speed - k 0.25 for k
/// = 1 ..= it, above the tyre's low-speed threshold), or `None` if the floor
/// does not apply (a speed or roll not finite, or at or below the threshold).
fn grid_size<B: Bike>(prediction: &Prediction<B>, speed: f64, roll: f64) -> Option<usize> {
    let v_min = prediction.bike.bike().params().magic_formula.v_min.max(0.5);
    (speed.is_finite() && roll.is_finite() && speed > v_min)
        .then(|| ((speed - v_min) / FLOOR_STEP - 1e-9).floor().max(0.0) as usize)
}

/// The MPC with the turn's slip-angle margin, if the settings give one.
fn margined<B: Bike>(
    m: Mpc<B>,
    at_trim: f64,
    margin: Option<f64>,
    utilization: f64,
    (speed, roll): (f64, f64),
) -> Mpc<B> {
    let m = m
        .with_turn_utilization(utilization)
        .with_speed_floor(speed, roll);
    match margin {
        Some(g) => m.with_alpha_margin(at_trim, g),
        None => m,
    }
}

/// An [`Mpc`] over any of the prediction models, behind one type.
trait MpcStep {
    fn step(&mut self, x: &SVector<f64, NX>, z: f64, demand: f64) -> Result<Decision>;
    fn set_friction(
        &mut self,
        estimate: Option<motodyn_control::estimator::Friction>,
    ) -> Result<()>;
}

impl<B: Bike> MpcStep for Mpc<B> {
    fn step(&mut self, x: &SVector<f64, NX>, z: f64, demand: f64) -> Result<Decision> {
        Mpc::step(self, x, z, demand)
    }
    fn set_friction(
        &mut self,
        estimate: Option<motodyn_control::estimator::Friction>,
    ) -> Result<()> {
        Mpc::set_friction(self, estimate)
    }
}

/// The MPC as a [`Controller`]: on `reset`, the prediction model
/// (`mpc.prediction_model` of the settings, with the plant's parameters and the
/// scenario's rider, lock and guard about the plant's turn); every step
/// [`Mpc::step`]. Its control period is the settings' `mpc.rate_hz`.
pub struct MpcController {
    settings: MpcSettings,
    inner: Option<Box<dyn MpcStep + Send>>,
}

impl std::fmt::Debug for MpcController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcController")
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

impl MpcController {
    /// An MPC with these settings (built on `reset`).
    pub fn new(settings: MpcSettings) -> Self {
        Self {
            settings,
            inner: None,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }
}

impl Controller for MpcController {
    fn name(&self) -> &str {
        "mpc"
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
        let settings = self.settings.clone();
        let s_model = S::new(p.clone())?;
        let at_trim = s_model.tyres(&ctx.trim.x).front.alpha_eq.abs();
        let margin = settings.bounds.alpha_eq_front_margin;
        // The busier tyre's share of its grip in the believed turn.
        let [ur, uf] = s_model.utilization(&ctx.trim.x);
        let utilization = ur.max(uf);
        let turn_at = (ctx.trim.x[X1], turn.phi);
        self.inner = Some(match settings.mpc.prediction_model {
            ModelKind::S2 => Box::new(margined(
                Mpc::new(settings, Prediction::new(S2::new(p)?, s, turn)),
                at_trim,
                margin,
                utilization,
                turn_at,
            )),
            ModelKind::S => Box::new(margined(
                Mpc::new(settings, Prediction::new(S::new(p)?, s, turn)),
                at_trim,
                margin,
                utilization,
                turn_at,
            )),
            _ => Box::new(margined(
                Mpc::new(settings, Prediction::new(S3::new(p)?, s, turn)),
                at_trim,
                margin,
                utilization,
                turn_at,
            )),
        });
        Ok(())
    }

    fn step(&mut self, obs: &Observation) -> std::result::Result<Command, ControllerError> {
        let m = self
            .inner
            .as_mut()
            .ok_or("the MPC was stepped before reset")?;
        let e = &obs.estimate;
        m.set_friction(e.friction)?;
        let d = m.step(&e.x, e.rider_integrator, obs.brake_demand)?;
        Ok(Command {
            trw: Some(d.trw_cmd),
            tau_add: d.tau_add,
            solver: Some(SolverReport {
                solve_time: d.solve_time,
                iterations: d.iterations,
                status: status_name(d.status),
                fallback: d.fallback,
            }),
        })
    }
}
