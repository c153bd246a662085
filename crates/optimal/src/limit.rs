//! The physical limit of the lowside: the most forward speed any controller with
//! the loop's authority could take off without a fall, by direct multiple
//! shooting (docs/OPTIMAL.md).
//!
//! The plant is the closed loop's: the bike (S or S3) with the rider's steering
//! law about the plant's own turn, its integrator, the steering lock and the
//! wheel-lock guard inside ([`Prediction`]). The controls are held over each
//! control period, as the loop holds every controller's: the brake command `c_k`
//! and the added steering torque `tau_k`. Within a period the brake applied
//! before the guard is `max(c_k, d(t))`, `d` the rider's demand, as the loop's
//! plant law applies it; `c_k` lies in `[min d over the period, 0]`, so that
//! every command the loop lets through (`[d(t_k), 0]`) and the rider's own
//! demand (`c_k` at the period's least demand) are feasible: the limit bounds
//! every controller's run from above.
//!
//! Transcription: nodes at the control steps from the first step of braking to
//! the run's end; each period integrated by `substeps` classical Runge-Kutta
//! steps, differentiated exactly (the stages' Jacobians from
//! [`Prediction::linearize`], chained); the continuity of the nodes as
//! equality constraints, scaled by the states' typical sizes. The roll stays
//! within `run.max_roll_deviation` of the turn's at every node and within 5 deg
//! of it at the end; the rear wheel spins forward; `tau_k` within
//! `[actuators]` and its rate. Objective: the forward speed at the end.
//! Hessian: IPOPT's limited-memory BFGS (second derivatives of the shooting map
//! would cost 136 directions per period against 16).

use crate::nlp::{Eval, EvalFailed, Nlp};
use motodyn_control::prediction::{NV, NXA, Prediction, V_TAU, V_TRW};
use motodyn_linearize::trim::{TrimOptions, TurnTrim, steady_turn};
use motodyn_model::Bike;
use motodyn_model::laws::BrakeProfile;
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

type Xa = SVector<f64, NXA>;
type Ja = SMatrix<f64, NXA, NXA>;
type Jv = SMatrix<f64, NXA, NV>;

/// One period's shooting map at a point: the state at its end, and the states
/// after each of its Runge-Kutta steps but the last, each with its derivatives
/// in the period's start state and controls, and with the front tyre's slip
/// (value and gradient) at it; the front slip at the period's start node too.
#[derive(Debug, Clone)]
struct Period {
    end: Xa,
    jacobians: (Ja, Jv),
    inner: Vec<(Xa, (Ja, Jv), FrontSlip)>,
    /// The front slip at the period's start state (the node's).
    node_slip: FrontSlip,
}

/// The front tyre's equivalent slip angle (rad) and its gradient over the states.
pub type FrontSlip = (f64, [f64; NXA]);

/// The maps of every period at one point, and the front slip at the last node.
#[derive(Debug, Clone)]
struct Maps {
    x: Vec<f64>,
    periods: Vec<Period>,
    last_slip: FrontSlip,
    /// Whether every value (states, slips) is finite: the constraints can be
    /// evaluated.
    values_finite: bool,
    /// Whether every derivative is finite too: the Jacobian can be evaluated.
    jacobians_finite: bool,
}

/// Typical sizes of the states in the NLP (its variables are these units).
pub const STATE_SCALE: [f64; NXA] = [
    0.1, 0.1, 10.0, 1.0, 1.0, 1.0, 1.0, 100.0, 100.0, 1000.0, 1000.0, 1000.0, 1000.0, 0.1,
];
/// The typical size of the front tyre's equivalent slip angle (rad).
const ALPHA_SCALE: f64 = 0.1;
/// Typical sizes of the controls (N m).
pub const CONTROL_SCALE: [f64; NV] = [100.0, 10.0];
const BLOCK: usize = NXA + NV;
const INF: f64 = 1e20;

/// The problem's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitSettings {
    /// Control period (s): the loop's and the MPC's, 0.01.
    pub period: f64,
    /// Runge-Kutta steps per period.
    pub substeps: usize,
    /// The band about the turn's roll at the end (rad), 5 deg.
    pub final_band: f64,
    /// The least rear spin (rad/s): the wheel turns forward.
    pub min_rear_spin: f64,
    /// How far inside the roll bands the nodes stay (rad): the optimum rides on
    /// a band's edge, and the loop's run of its controls (another integrator)
    /// must not cross it. 1e-3 rad (0.06 deg). The front tyre's peak slip
    /// angle and the sideslip bound keep the same margin (the loop's slide
    /// rules).
    pub band_margin: f64,
    /// The largest sideslip of the rear frame (rad) beyond the turn's own:
    /// `|y1 - y1(t_0)| <= tan(max_sideslip) x1(t_0)` at every node, 5 deg (the
    /// scenario's `run.max_sideslip` in `motodyn optimal` and campaigns, the
    /// loop's slide rule; a steady turn has a sideslip of its own, 5.7 deg at
    /// 43 m/s and 48 deg of roll). The loop's verdict judges the roll alone;
    /// without this the optimum turns the bike across its path, the roll held,
    /// and slides it sideways (a forward speed of 1 m/s and a lateral one of 29
    /// on the reference, S3): a crash to any rider.
    pub max_sideslip: f64,
    /// The roll band and the front tyre's peak slip angle enforced at every
    /// Runge-Kutta step inside a period too, not only at the nodes (default
    /// true): a rule kept at the nodes alone may be broken between them, and
    /// a finer control grid, with more nodes, would keep it at more instants.
    /// With the rules at every step, grids of 0.01 s and 0.005 s with the same
    /// step give limits within 0.1 % (docs/OPTIMAL.md, the control grid).
    pub inner_rules: bool,
}

impl Default for LimitSettings {
    fn default() -> Self {
        Self {
            period: 0.01,
            substeps: 4,
            final_band: 5f64.to_radians(),
            min_rear_spin: 0.0,
            band_margin: 1e-3,
            max_sideslip: 5f64.to_radians(),
            inner_rules: true,
        }
    }
}

/// The least demand over `[t0, t1]` (N m, at most 0). The demand is piecewise
/// linear: its least value is at an end or at a knot inside.
fn least_demand(brake: &BrakeProfile, t0: f64, t1: f64) -> f64 {
    let knots = brake.times.iter().filter(|&&t| t0 < t && t < t1);
    [t0, t1]
        .iter()
        .chain(knots)
        .map(|&t| brake.demand(t))
        .fold(0.0_f64, f64::min)
}

/// What the brake command of a period may be. The loop lets a command through
/// in `[d(t_k), 0]` or passes the rider's demand `d(t)`; while the demand ramps
/// up, `d(t)` falls below `d(t_k)` within the period, and the two are apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BrakeSet {
    /// `[least demand over the period, 0]`: the loop's commands, the rider's
    /// demand (at the least demand), and on a ramp commands between that the
    /// loop would raise to `d(t_k)`. A relaxation: its optimum bounds every
    /// controller's run from above, but may not ride in the loop.
    Relaxed,
    /// The rider's demand passes (the command fixed at the period's least demand).
    Pass,
    /// A command the loop lets through: `[d(t_k), 0]`.
    Command,
}

/// The multiple-shooting NLP of the limit on one plant.
pub struct Limit<B> {
    model: Prediction<B>,
    brake: BrakeProfile,
    settings: LimitSettings,
    /// The plant's own turn.
    pub trim: TurnTrim,
    /// The nodes' times (s): `t[0]` the first control step of braking.
    pub times: Vec<f64>,
    /// The state at the first node (the turn, ridden without braking until then).
    pub start: Xa,
    band: f64,
    delta_max: f64,
    /// The front tyre's peak-force equivalent slip angle (rad).
    pub alpha_max: f64,
    tau_max: f64,
    tau_step: f64,
    start_point: Vec<f64>,
    sets: Vec<BrakeSet>,
    start_multipliers: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    /// The maps of the last point (values, Jacobians and slips), by period.
    cache: Option<Maps>,
}

/// Why the problem could not be posed.
#[derive(Debug, thiserror::Error)]
pub enum LimitError {
    /// No steady turn at the scenario's speed and roll.
    #[error("no steady turn: {0}")]
    NoTurn(#[from] motodyn_linearize::LinearizeError),
    /// The scenario has no braking, or its run ends before.
    #[error("the scenario has nothing to optimize: {0}")]
    NoBraking(String),
    /// The turn ridden without braking until the first node fell or diverged.
    #[error("the turn could not be ridden to the start of braking: {0}")]
    Start(String),
}

impl<B: Bike + Sync> Limit<B> {
    /// The problem for `scenario` on `bike` (the plant: the scenario's truth).
    pub fn new(scenario: &Scenario, bike: B, settings: LimitSettings) -> Result<Self, LimitError> {
        let trim = steady_turn(
            &bike,
            scenario.turn.speed,
            scenario.turn.roll,
            &TrimOptions::default(),
        )?;
        let alpha_max = bike
            .bike()
            .front_tyre()
            .peak_slip_y()
            .unwrap_or(f64::INFINITY);
        let model = Prediction::new(bike, scenario, trim.reference());
        let brake = scenario.brake_profile();
        let period = settings.period;
        let n_steps = (scenario.run.t_end / period).round() as usize;
        // The first control step whose period has a demand.
        let first = (0..n_steps)
            .find(|&k| least_demand(&brake, k as f64 * period, (k + 1) as f64 * period) < 0.0)
            .ok_or_else(|| {
                LimitError::NoBraking(format!(
                    "no brake demand before run.t_end = {} s",
                    scenario.run.t_end
                ))
            })?;
        let times: Vec<f64> = (first..=n_steps).map(|k| k as f64 * period).collect();
        let act = scenario.actuators;
        let mut me = Self {
            model,
            brake,
            band: scenario.run.max_roll_deviation,
            delta_max: scenario.steering_lock.angle + 0.1,
            alpha_max,
            tau_max: act.tau_add_max,
            tau_step: act.tau_add_rate_max * period,
            trim,
            times,
            start: Xa::zeros(),
            settings,
            start_point: Vec::new(),
            sets: Vec::new(),
            start_multipliers: None,
            cache: None,
        };
        // Ride the turn to the first node without braking or steering (the loop's
        // run starts at t = 0 in the turn).
        let mut xa = Xa::from_fn(|i, _| if i < NX { me.trim.x[i] } else { 0.0 });
        for k in 0..first {
            xa = me.map(&xa, &[0.0, 0.0], k as f64 * period);
            if !xa.iter().all(|v| v.is_finite()) {
                return Err(LimitError::Start(format!(
                    "the state is not finite at t = {} s",
                    (k + 1) as f64 * period
                )));
            }
        }
        me.start = xa;
        me.sets = vec![BrakeSet::Relaxed; me.intervals()];
        let controls = vec![[0.0, 0.0]; me.intervals()];
        me.start_point = me.point_from_controls(&controls);
        Ok(me)
    }

    /// The front tyre's equivalent slip angle at a node's state (rad) and its
    /// gradient over the bike's states.
    pub fn front_slip(&self, xa: &Xa) -> FrontSlip {
        let x = SVector::<f64, NX>::from_fn(|i, _| xa[i]);
        let (v, g) = self.model.slip_gradients(&x);
        (v[1], g[1])
    }

    /// Periods in the problem.
    pub fn intervals(&self) -> usize {
        self.times.len() - 1
    }

    /// The turn's roll (rad).
    pub fn turn_roll(&self) -> f64 {
        self.trim.roll
    }

    /// The bounds on the brake command of period `k` in its set (see
    /// [`BrakeSet`]; all start [`BrakeSet::Relaxed`]).
    pub fn brake_bounds(&self, k: usize) -> (f64, f64) {
        let low = least_demand(&self.brake, self.times[k], self.times[k + 1]);
        match self.sets[k] {
            BrakeSet::Relaxed => (low, 0.0),
            BrakeSet::Pass => (low, low),
            BrakeSet::Command => (self.brake.demand(self.times[k]).min(0.0), 0.0),
        }
    }

    /// The periods' brake sets.
    pub fn brake_sets(&self) -> &[BrakeSet] {
        &self.sets
    }

    /// Restricts every period's brake to what the loop can ride, by the command
    /// of point `w` (a relaxed solution): a command at or above `d(t_k)` stays a
    /// command; one below goes to the nearer of the rider's demand (pass) and
    /// `d(t_k)`. Returns `w` with its commands moved into their sets, to start
    /// the restricted solve from.
    pub fn restrict(&mut self, w: &[f64]) -> Vec<f64> {
        let mut out = w.to_vec();
        for k in 0..self.intervals() {
            let low = least_demand(&self.brake, self.times[k], self.times[k + 1]);
            let d = self.brake.demand(self.times[k]).min(0.0);
            let c = Self::control_at(w, k)[0];
            let (set, c) = if c >= d {
                (BrakeSet::Command, c)
            } else if c - low < d - c {
                (BrakeSet::Pass, low)
            } else {
                (BrakeSet::Command, d)
            };
            self.sets[k] = set;
            out[k * BLOCK + NXA] = c / CONTROL_SCALE[0];
        }
        self.cache = None;
        out
    }

    fn applied(&self, c: f64, t: f64) -> (f64, f64) {
        let d = self.brake.demand(t);
        if c >= d { (c, 1.0) } else { (d, 0.0) }
    }

    /// One period by `substeps` Runge-Kutta steps: the state at its end.
    pub fn map(&self, xa: &Xa, v: &[f64; 2], t0: f64) -> Xa {
        *self.map_steps(xa, v, t0).last().expect("at least one step")
    }

    /// [`Limit::map`]'s state after each of its Runge-Kutta steps.
    pub fn map_steps(&self, xa: &Xa, v: &[f64; 2], t0: f64) -> Vec<Xa> {
        let m = self.settings.substeps;
        let h = self.settings.period / m as f64;
        let f = |x: &Xa, t: f64| {
            let (c, _) = self.applied(v[V_TRW], t);
            self.model.rhs(x, &SVector::<f64, NV>::new(c, v[V_TAU]))
        };
        let mut x = *xa;
        let mut steps = Vec::with_capacity(m);
        for i in 0..m {
            let t = t0 + i as f64 * h;
            let k1 = f(&x, t);
            let k2 = f(&(x + k1 * (h / 2.0)), t + h / 2.0);
            let k3 = f(&(x + k2 * (h / 2.0)), t + h / 2.0);
            let k4 = f(&(x + k3 * h), t + h);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            steps.push(x);
        }
        steps
    }

    /// [`Limit::map`] and its exact derivatives in the start state and the
    /// controls (forward differentiation of the Runge-Kutta steps, each stage's
    /// Jacobian from [`Prediction::linearize`]).
    pub fn map_with_jacobians(&self, xa: &Xa, v: &[f64; 2], t0: f64) -> (Xa, Ja, Jv) {
        *self
            .map_steps_with_jacobians(xa, v, t0)
            .last()
            .expect("at least one step")
    }

    /// [`Limit::map_with_jacobians`] after each Runge-Kutta step.
    pub fn map_steps_with_jacobians(&self, xa: &Xa, v: &[f64; 2], t0: f64) -> Vec<(Xa, Ja, Jv)> {
        let m = self.settings.substeps;
        let h = self.settings.period / m as f64;
        // Stage: value, d/dxa0, d/dv of the rate at (x, t) with x's own derivatives.
        let stage = |x: &Xa, sx: &Ja, sv: &Jv, t: f64| -> (Xa, Ja, Jv) {
            let (c, dc) = self.applied(v[V_TRW], t);
            let (f, a, b) = self
                .model
                .linearize(x, &SVector::<f64, NV>::new(c, v[V_TAU]));
            let mut bv = b;
            for i in 0..NXA {
                bv[(i, V_TRW)] *= dc;
            }
            (f, a * sx, a * sv + bv)
        };
        let (mut x, mut sx, mut sv) = (*xa, Ja::identity(), Jv::zeros());
        let mut steps = Vec::with_capacity(m);
        for i in 0..m {
            let t = t0 + i as f64 * h;
            let (k1, a1, b1) = stage(&x, &sx, &sv, t);
            let (k2, a2, b2) = stage(
                &(x + k1 * (h / 2.0)),
                &(sx + a1 * (h / 2.0)),
                &(sv + b1 * (h / 2.0)),
                t + h / 2.0,
            );
            let (k3, a3, b3) = stage(
                &(x + k2 * (h / 2.0)),
                &(sx + a2 * (h / 2.0)),
                &(sv + b2 * (h / 2.0)),
                t + h / 2.0,
            );
            let (k4, a4, b4) = stage(&(x + k3 * h), &(sx + a3 * h), &(sv + b3 * h), t + h);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            sx += (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
            sv += (b1 + b2 * 2.0 + b3 * 2.0 + b4) * (h / 6.0);
            steps.push((x, sx, sv));
        }
        steps
    }

    fn state_at(w: &[f64], k: usize) -> Xa {
        Xa::from_fn(|i, _| w[k * BLOCK + i] * STATE_SCALE[i])
    }
    fn control_at(w: &[f64], k: usize) -> [f64; 2] {
        [
            w[k * BLOCK + NXA] * CONTROL_SCALE[0],
            w[k * BLOCK + NXA + 1] * CONTROL_SCALE[1],
        ]
    }

    /// The NLP's point (scaled) from the nodes' states and the controls.
    pub fn point(&self, states: &[Xa], controls: &[[f64; 2]]) -> Vec<f64> {
        let n = self.intervals();
        let mut w = vec![0.0; n * BLOCK + NXA];
        for (k, s) in states.iter().enumerate().take(n + 1) {
            for i in 0..NXA {
                w[k * BLOCK + i] = s[i] / STATE_SCALE[i];
            }
        }
        for (k, c) in controls.iter().enumerate().take(n) {
            w[k * BLOCK + NXA] = c[0] / CONTROL_SCALE[0];
            w[k * BLOCK + NXA + 1] = c[1] / CONTROL_SCALE[1];
        }
        w
    }

    /// The nodes simulated from the start under `controls`, as a point.
    pub fn point_from_controls(&self, controls: &[[f64; 2]]) -> Vec<f64> {
        let mut states = vec![self.start];
        for (k, c) in controls.iter().enumerate() {
            let next = self.map(&states[k], c, self.times[k]);
            states.push(if next.iter().all(|v| v.is_finite()) {
                next
            } else {
                states[k]
            });
        }
        self.point(&states, controls)
    }

    /// A closed-loop run's nodes and commands as a point (to start from it): the
    /// samples at the nodes' times, the brake command as the loop applied it at
    /// the node (the applied torque over the wheel-lock guard's factor, the
    /// demand where the wheel is locked), the added steering torque. After a fall
    /// the last sample stands for the nodes left.
    pub fn point_from_run(&self, run: &motodyn_control::ClosedLoopRun) -> Vec<f64> {
        let rate = self.brake.lock_guard_rate;
        let nearest = |t: f64| {
            run.samples
                .iter()
                .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
                .expect("a run has samples")
        };
        let states: Vec<Xa> = self
            .times
            .iter()
            .map(|&t| {
                let s = nearest(t);
                Xa::from_fn(|i, _| if i < NX { s.x[i] } else { s.z })
            })
            .collect();
        let controls: Vec<[f64; 2]> = (0..self.intervals())
            .map(|k| {
                let s = nearest(self.times[k]);
                let guard = (s.x[THRD] / rate).tanh();
                let c = if guard > 0.5 {
                    s.trw_applied / guard
                } else {
                    s.trw_demand
                };
                let (lo, hi) = self.brake_bounds(k);
                let tau = if k == 0 {
                    self.tau_max.min(self.tau_step)
                } else {
                    self.tau_max
                };
                [c.clamp(lo, hi), s.tau_add.clamp(-tau, tau)]
            })
            .collect();
        self.point(&states, &controls)
    }

    /// Start the solve from `point` (see [`Limit::point`]).
    pub fn start_from(&mut self, point: Vec<f64>) {
        self.start_point = point;
    }

    /// The nodes' states and the controls of a point.
    pub fn trajectory(&self, w: &[f64]) -> (Vec<Xa>, Vec<[f64; 2]>) {
        let n = self.intervals();
        (
            (0..=n).map(|k| Self::state_at(w, k)).collect(),
            (0..n).map(|k| Self::control_at(w, k)).collect(),
        )
    }

    /// The maps of every period at `w` with their Jacobians and the front
    /// slips, in one parallel pass (cached). The Jacobians are computed with
    /// the values: IPOPT asks for them at almost every point whose constraints
    /// it evaluates (a trial point it accepts), and the Jacobian's pass
    /// computes the values again anyway.
    fn maps(&mut self, w: &[f64]) -> &Maps {
        if self.cache.as_ref().is_none_or(|m| m.x.as_slice() != w) {
            let n = self.intervals();
            let me = &*self;
            let periods: Vec<Period> = (0..n)
                .into_par_iter()
                .map(|k| {
                    let (x, v, t) = (Self::state_at(w, k), Self::control_at(w, k), me.times[k]);
                    let mut steps: Vec<(Xa, (Ja, Jv), FrontSlip)> = me
                        .map_steps_with_jacobians(&x, &v, t)
                        .into_iter()
                        .map(|(e, a, b)| (e, (a, b), (f64::NAN, [f64::NAN; NXA])))
                        .collect();
                    let (end, jacobians, _) = steps.pop().expect("at least one step");
                    if me.inner_rows() > 0 {
                        for q in &mut steps {
                            q.2 = me.front_slip(&q.0);
                        }
                    }
                    Period {
                        end,
                        jacobians,
                        inner: steps,
                        node_slip: me.front_slip(&x),
                    }
                })
                .collect();
            let last_slip = self.front_slip(&Self::state_at(w, n));
            let finite = |v: &[f64]| v.iter().all(|v| v.is_finite());
            let inner = self.inner_rows() > 0;
            let values_finite = periods.iter().all(|p| {
                finite(p.end.as_slice())
                    && p.node_slip.0.is_finite()
                    && p.inner
                        .iter()
                        .all(|q| finite(q.0.as_slice()) && (!inner || q.2.0.is_finite()))
            }) && last_slip.0.is_finite();
            let jacobians_finite = values_finite
                && periods.iter().all(|p| {
                    let jac = |(a, b): &(Ja, Jv)| finite(a.as_slice()) && finite(b.as_slice());
                    jac(&p.jacobians)
                        && finite(&p.node_slip.1[..NX])
                        && p.inner
                            .iter()
                            .all(|q| jac(&q.1) && (!inner || finite(&q.2.1[..NX])))
                })
                && finite(&last_slip.1[..NX]);
            self.cache = Some(Maps {
                x: w.to_vec(),
                periods,
                last_slip,
                values_finite,
                jacobians_finite,
            });
        }
        self.cache.as_ref().expect("the maps were just cached")
    }

    /// Rows of inner rules per period: the front slip and the roll after each
    /// Runge-Kutta step but the last (the next node's).
    fn inner_rows(&self) -> usize {
        if self.settings.inner_rules {
            2 * (self.settings.substeps - 1)
        } else {
            0
        }
    }

    /// The first inner rule's row.
    fn inner_offset(&self) -> usize {
        let n = self.intervals();
        n * NXA + n.saturating_sub(1) + n
    }

    /// The objective's scale: the forward speed in units of 10 m/s.
    const OBJECTIVE: f64 = STATE_SCALE[X1];
}

impl<B: Bike + Sync> Nlp for Limit<B> {
    fn num_variables(&self) -> usize {
        self.intervals() * BLOCK + NXA
    }
    fn num_constraints(&self) -> usize {
        let n = self.intervals();
        n * NXA + n.saturating_sub(1) + n + n * self.inner_rows()
    }
    fn bounds(&self, l: &mut [f64], u: &mut [f64]) {
        let n = self.intervals();
        l.fill(-INF);
        u.fill(INF);
        for i in 0..NXA {
            l[i] = self.start[i] / STATE_SCALE[i];
            u[i] = l[i];
        }
        let phi_t = self.turn_roll();
        for k in 1..=n {
            let band = if k == n {
                self.settings.final_band
            } else {
                self.band
            } - self.settings.band_margin;
            l[k * BLOCK + PHI] = (phi_t - band) / STATE_SCALE[PHI];
            u[k * BLOCK + PHI] = (phi_t + band) / STATE_SCALE[PHI];
            l[k * BLOCK + THRD] = self.settings.min_rear_spin / STATE_SCALE[THRD];
            // Bounds a real run never meets, to keep the iterates physical (an
            // iterate far off can otherwise reach states where the model has no
            // meaning and its evaluation fails): the front wheel spins forward,
            // the speed stays between 1 m/s and 1 m/s above the start's, the
            // steering within 0.1 rad past the lock (where its spring of
            // thousands of N m/rad pushes back).
            l[k * BLOCK + THFD] = 0.0;
            l[k * BLOCK + X1] = 1.0 / STATE_SCALE[X1];
            u[k * BLOCK + X1] = (self.start[X1] + 1.0) / STATE_SCALE[X1];
            let slide =
                (self.settings.max_sideslip - self.settings.band_margin).tan() * self.start[X1];
            l[k * BLOCK + Y1] = (self.start[Y1] - slide) / STATE_SCALE[Y1];
            u[k * BLOCK + Y1] = (self.start[Y1] + slide) / STATE_SCALE[Y1];
            l[k * BLOCK + DELTA] = -self.delta_max / STATE_SCALE[DELTA];
            u[k * BLOCK + DELTA] = self.delta_max / STATE_SCALE[DELTA];
        }
        for k in 0..n {
            let (lo, hi) = self.brake_bounds(k);
            l[k * BLOCK + NXA] = lo / CONTROL_SCALE[0];
            u[k * BLOCK + NXA] = hi / CONTROL_SCALE[0];
            // Before the first node no torque was added: its rate bounds the first.
            let tau = if k == 0 {
                self.tau_max.min(self.tau_step)
            } else {
                self.tau_max
            };
            l[k * BLOCK + NXA + 1] = -tau / CONTROL_SCALE[1];
            u[k * BLOCK + NXA + 1] = tau / CONTROL_SCALE[1];
        }
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        let n = self.intervals();
        l[..n * NXA].fill(0.0);
        u[..n * NXA].fill(0.0);
        let rate = n * NXA..n * NXA + n.saturating_sub(1);
        l[rate.clone()].fill(-self.tau_step / CONTROL_SCALE[1]);
        u[rate].fill(self.tau_step / CONTROL_SCALE[1]);
        let front = n * NXA + n.saturating_sub(1)..self.inner_offset();
        // The loop calls a run past the peak a slide: the optimum rides the
        // peak, and its replay (another integrator) must not cross it.
        let alpha_max = self.alpha_max - self.settings.band_margin;
        l[front.clone()].fill(-alpha_max / ALPHA_SCALE);
        u[front].fill(alpha_max / ALPHA_SCALE);
        let phi_t = self.turn_roll();
        let band = self.band - self.settings.band_margin;
        for r in (self.inner_offset()..self.num_constraints()).step_by(2) {
            (l[r], u[r]) = (-alpha_max / ALPHA_SCALE, alpha_max / ALPHA_SCALE);
            (l[r + 1], u[r + 1]) = (
                (phi_t - band) / STATE_SCALE[PHI],
                (phi_t + band) / STATE_SCALE[PHI],
            );
        }
    }
    fn initial_point(&self, w: &mut [f64]) {
        w.copy_from_slice(&self.start_point);
    }
    fn initial_multipliers(&self) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        self.start_multipliers.clone()
    }
    fn objective(&mut self, w: &[f64], _: bool) -> Eval<f64> {
        let n = self.intervals();
        Ok(w[n * BLOCK + X1] * STATE_SCALE[X1] / Self::OBJECTIVE)
    }
    fn gradient(&mut self, _: &[f64], _: bool, g: &mut [f64]) -> Eval {
        let n = self.intervals();
        g.fill(0.0);
        g[n * BLOCK + X1] = STATE_SCALE[X1] / Self::OBJECTIVE;
        Ok(())
    }
    fn constraints(&mut self, w: &[f64], _: bool, g: &mut [f64]) -> Eval {
        let n = self.intervals();
        let rows = self.inner_rows();
        let inner_off = self.inner_offset();
        let off = n * NXA + n.saturating_sub(1);
        let maps = self.maps(w);
        if !maps.values_finite {
            return Err(EvalFailed);
        }
        for (k, p) in maps.periods.iter().enumerate() {
            for i in 0..NXA {
                g[k * NXA + i] = p.end[i] / STATE_SCALE[i] - w[(k + 1) * BLOCK + i];
            }
            // The front slip at node k + 1 (the next period's start, or the last).
            let next = maps
                .periods
                .get(k + 1)
                .map_or(maps.last_slip.0, |q| q.node_slip.0);
            g[off + k] = next / ALPHA_SCALE;
            if rows == 0 {
                continue;
            }
            for (j, (x, _, slip)) in p.inner.iter().enumerate() {
                let r = inner_off + k * rows + 2 * j;
                g[r] = slip.0 / ALPHA_SCALE;
                g[r + 1] = x[PHI] / STATE_SCALE[PHI];
            }
        }
        for k in 1..n {
            g[n * NXA + k - 1] = w[k * BLOCK + NXA + 1] - w[(k - 1) * BLOCK + NXA + 1];
        }
        Ok(())
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        let n = self.intervals();
        let mut s = Vec::with_capacity(n * NXA * (BLOCK + 1) + 2 * n);
        for k in 0..n {
            for i in 0..NXA {
                let row = k * NXA + i;
                s.extend((0..BLOCK).map(|j| (row, k * BLOCK + j)));
                s.push((row, (k + 1) * BLOCK + i));
            }
        }
        for k in 1..n {
            s.push((n * NXA + k - 1, k * BLOCK + NXA + 1));
            s.push((n * NXA + k - 1, (k - 1) * BLOCK + NXA + 1));
        }
        let off = n * NXA + n.saturating_sub(1);
        for k in 1..=n {
            s.extend((0..NX).map(|j| (off + k - 1, k * BLOCK + j)));
        }
        // The inner rules: each depends on its period's start state and controls.
        let rows = self.inner_rows();
        for k in 0..n {
            for r in 0..rows {
                let row = self.inner_offset() + k * rows + r;
                s.extend((0..BLOCK).map(|j| (row, k * BLOCK + j)));
            }
        }
        s
    }
    fn jacobian_values(&mut self, w: &[f64], _: bool, values: &mut [f64]) -> Eval {
        let n = self.intervals();
        let inner_rules = self.inner_rows() > 0;
        let maps = self.maps(w);
        if !maps.jacobians_finite {
            return Err(EvalFailed);
        }
        let mut p = 0;
        for m in &maps.periods {
            let (a, b) = &m.jacobians;
            for i in 0..NXA {
                for j in 0..NXA {
                    values[p] = a[(i, j)] * STATE_SCALE[j] / STATE_SCALE[i];
                    p += 1;
                }
                for j in 0..NV {
                    values[p] = b[(i, j)] * CONTROL_SCALE[j] / STATE_SCALE[i];
                    p += 1;
                }
                values[p] = -1.0;
                p += 1;
            }
        }
        for _ in 1..n {
            values[p] = 1.0;
            values[p + 1] = -1.0;
            p += 2;
        }
        // The front slip at nodes 1..=n: the next period's start, or the last.
        for k in 1..=n {
            let grad = maps
                .periods
                .get(k)
                .map_or(&maps.last_slip.1, |q| &q.node_slip.1);
            for j in 0..NX {
                values[p] = grad[j] * STATE_SCALE[j] / ALPHA_SCALE;
                p += 1;
            }
        }
        // The inner rules' rows: the front slip's gradient and the roll's row
        // of each step's derivatives, chained.
        if inner_rules {
            for m in &maps.periods {
                for (_, (a, b), (_, grad)) in &m.inner {
                    for (row, scale) in [(None, ALPHA_SCALE), (Some(PHI), STATE_SCALE[PHI])] {
                        let d = |col: &dyn Fn(usize) -> f64| match row {
                            None => (0..NX).map(|i| grad[i] * col(i)).sum::<f64>(),
                            Some(r) => col(r),
                        };
                        for jj in 0..NXA {
                            values[p] = d(&|i| a[(i, jj)]) * STATE_SCALE[jj] / scale;
                            p += 1;
                        }
                        for jj in 0..NV {
                            values[p] = d(&|i| b[(i, jj)]) * CONTROL_SCALE[jj] / scale;
                            p += 1;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// The controls of a solution as a controller, to ride them in the closed loop:
/// before the first node the rider's demand passes (there is none); at node `k`
/// the brake command `c_k` (the demand itself where the period passes it) and
/// `tau_k`, plus, with [`Replay::gains`], feedback on the added steering torque
/// `-K_k (xa - xa_k)` that keeps the loop's run on the solution's nodes.
///
/// Why feedback: the loop integrates by DOPRI5 at 1e-9, the transcription by
/// Runge-Kutta steps; an optimum rides the edges of what holds (the front tyre
/// at its peak, the roll at its band), where the rider's loop is barely stable,
/// and over seconds the open-loop controls amplify the integrators' difference
/// (the reference's 5 s: a fall at 9.04 s). The gains are a time-varying LQR on
/// the shooting maps' Jacobians along the solution.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The first node's time (s).
    pub first: f64,
    /// The control period (s).
    pub period: f64,
    /// `[c_k, tau_k]` per period (N m).
    pub controls: Vec<[f64; 2]>,
    /// The periods where the rider's demand passes.
    pub pass: Vec<bool>,
    /// The nodes' states (the solution's).
    pub nodes: Vec<Xa>,
    /// Feedback gains on the added steering torque per period (N m per unit of
    /// each state); empty: open loop.
    pub gains: Vec<[f64; NXA]>,
    /// The actuator's bound and step per period (N m).
    pub tau_limits: (f64, f64),
    last_tau: f64,
}

impl<B: Bike + Sync> Limit<B> {
    /// The controller that rides the controls of point `w`.
    pub fn replay(&self, w: &[f64]) -> Replay {
        let (_, controls) = self.trajectory(w);
        let lows: Vec<f64> = (0..self.intervals())
            .map(|k| least_demand(&self.brake, self.times[k], self.times[k + 1]))
            .collect();
        // An interior-point solution sits just inside its bounds (by about 1e-7
        // of the scale): a relaxed command within 1e-6 of the scale (1e-4 N m)
        // of the period's least demand is the demand. (A relaxed command between
        // that and d(t_k) the loop raises to d(t_k): the replay then differs;
        // see [`Limit::restrict`].)
        let pass = (0..self.intervals())
            .map(|k| match self.sets[k] {
                BrakeSet::Pass => true,
                BrakeSet::Command => false,
                BrakeSet::Relaxed => controls[k][0] <= lows[k] + 1e-6 * CONTROL_SCALE[0],
            })
            .collect();
        let (nodes, _) = self.trajectory(w);
        Replay {
            first: self.times[0],
            period: self.settings.period,
            pass,
            controls,
            nodes,
            gains: Vec::new(),
            tau_limits: (self.tau_max, self.tau_step),
            last_tau: 0.0,
        }
    }

    /// [`Limit::replay`] with tracking feedback: the gains of a time-varying
    /// LQR on the added steering torque, the Riccati recursion run backward on
    /// the shooting maps' Jacobians at the solution, weights the inverse squares
    /// of the states' and the torque's typical sizes (`STATE_SCALE`, 10 N m).
    pub fn tracking_replay(&self, w: &[f64]) -> Replay {
        let mut r = self.replay(w);
        let n = self.intervals();
        let q = Ja::from_diagonal(&Xa::from_fn(|i, _| STATE_SCALE[i].powi(-2)));
        let rw = CONTROL_SCALE[V_TAU].powi(-2);
        // The solve's last Jacobians are those at `w` when it ended there.
        let cached: Option<Vec<(Ja, Jv)>> = match &self.cache {
            Some(maps) if maps.x.as_slice() == w => {
                Some(maps.periods.iter().map(|m| m.jacobians).collect())
            }
            _ => None,
        };
        let lin = cached.unwrap_or_else(|| {
            (0..n)
                .into_par_iter()
                .map(|k| {
                    let (_, a, b) =
                        self.map_with_jacobians(&r.nodes[k], &r.controls[k], self.times[k]);
                    (a, b)
                })
                .collect()
        });
        let mut p = q;
        let mut gains = vec![[0.0; NXA]; n];
        for k in (0..n).rev() {
            let (a, b) = &lin[k];
            let bt = b.column(V_TAU).into_owned();
            let pb = p * bt;
            let s = rw + bt.dot(&pb);
            let ka = (pb.transpose() * a) / s;
            gains[k] = std::array::from_fn(|i| ka[i]);
            let ab = a - bt * ka;
            let mut next = q + a.transpose() * p * ab;
            next = (next + next.transpose()) * 0.5;
            p = next;
        }
        if gains.iter().flatten().all(|g| g.is_finite()) {
            r.gains = gains;
        }
        r
    }
}

impl motodyn_control::Controller for Replay {
    fn name(&self) -> &str {
        "limit"
    }
    fn period(&self) -> Option<f64> {
        Some(self.period)
    }
    fn reads_sensors(&self) -> bool {
        false
    }
    fn reset(
        &mut self,
        _: &motodyn_control::LoopContext<'_>,
    ) -> Result<(), motodyn_control::ControllerError> {
        self.last_tau = 0.0;
        Ok(())
    }
    fn step(
        &mut self,
        obs: &motodyn_control::Observation,
    ) -> Result<motodyn_control::Command, motodyn_control::ControllerError> {
        let k = ((obs.t - self.first) / self.period).round();
        if k < 0.0 || k as usize >= self.controls.len() {
            return Ok(motodyn_control::Command::PASS);
        }
        let k = k as usize;
        let [c, mut tau] = self.controls[k];
        if let Some(g) = self.gains.get(k) {
            let e = &obs.estimate;
            let node = &self.nodes[k];
            let dev: f64 = (0..NXA)
                .map(|i| {
                    let xi = if i < NX { e.x[i] } else { e.rider_integrator };
                    g[i] * (xi - node[i])
                })
                .sum();
            let (max, step) = self.tau_limits;
            tau = (tau - dev)
                .clamp(-max, max)
                .clamp(self.last_tau - step, self.last_tau + step);
        }
        self.last_tau = tau;
        let trw = if self.pass[k] { None } else { Some(c) };
        Ok(motodyn_control::Command {
            trw,
            tau_add: tau,
            solver: None,
        })
    }
}

/// A limit solved: the relaxed problem, then (where its optimum asks the loop for
/// a command it cannot let through) the problem restricted to what the loop
/// rides ([`Limit::restrict`]).
#[derive(Debug, Clone)]
pub struct LimitSolution {
    /// The solution that rides in the loop (the restricted one, or the relaxed
    /// one where no command had to move).
    pub solution: crate::Solution,
    /// The relaxed problem's speed drop (m/s), at least the restricted
    /// solution's (a feasible point of it): an upper bound for every
    /// controller with the loop's authority, as far as a local solve finds.
    pub relaxed_speed_drop: f64,
    /// The speed drop of [`LimitSolution::solution`] (m/s): the forward speed at
    /// the first node minus at the last.
    pub speed_drop: f64,
    /// Whether the restricted problem was solved (a command moved by more than
    /// 0.01 N m into the loop's sets, or the moved point violated a constraint
    /// by more than the tolerance).
    pub restricted: bool,
    /// Iterations of both solves.
    pub iterations: usize,
    /// Wall time of both solves (s).
    pub solve_s: f64,
}

impl<B: Bike + Sync> Limit<B> {
    /// The speed drop of point `w` (m/s).
    pub fn speed_drop(&self, w: &[f64]) -> f64 {
        let n = self.intervals();
        (w[X1] - w[n * BLOCK + X1]) * STATE_SCALE[X1]
    }

    /// Solves the relaxed problem from the start point, then the restricted one
    /// if its optimum needs it. Every period's set is reset to relaxed first.
    pub fn solve(
        &mut self,
        options: &crate::Options,
    ) -> Result<LimitSolution, crate::OptimalError> {
        self.sets.fill(BrakeSet::Relaxed);
        self.cache = None;
        let relaxed = crate::solve(self, options)?;
        let relaxed_speed_drop = self.speed_drop(&relaxed.x);
        let moved = self.restrict(&relaxed.x);
        let shift = (0..self.intervals())
            .map(|k| (moved[k * BLOCK + NXA] - relaxed.x[k * BLOCK + NXA]).abs())
            .fold(0.0, f64::max);
        // An interior-point solution at a bound sits inside it by about the
        // barrier parameter: a command moved by no more than 0.01 N m into its
        // set is that solution, checked again at the moved point (the violation
        // and the KKT residual of the restricted problem there).
        if shift <= 1e-4 {
            let (kkt, violation, g) =
                crate::optimality(self, &moved, &relaxed.lambda, &relaxed.z_l, &relaxed.z_u);
            if violation <= options.constr_viol_tol.max(1e-6) {
                let mut solution = relaxed;
                solution.x = moved;
                solution.g = g;
                solution.kkt_residual = kkt;
                solution.max_violation = violation;
                return Ok(LimitSolution {
                    speed_drop: self.speed_drop(&solution.x),
                    relaxed_speed_drop,
                    restricted: false,
                    iterations: solution.iterations,
                    solve_s: solution.solve_s,
                    solution,
                });
            }
        }
        // From the relaxed solution, warm: its multipliers, a small barrier.
        let first = std::mem::replace(&mut self.start_point, moved);
        self.start_multipliers = Some((
            relaxed.lambda.clone(),
            relaxed.z_l.clone(),
            relaxed.z_u.clone(),
        ));
        let restricted = crate::solve(self, options);
        self.start_point = first;
        self.start_multipliers = None;
        let restricted = restricted?;
        let speed_drop = self.speed_drop(&restricted.x);
        Ok(LimitSolution {
            speed_drop,
            // Both solves are local: a restricted optimum is a feasible point
            // of the relaxed problem, so the relaxed problem's optimum is at
            // least its speed drop, even where the relaxed solve stopped at a
            // lower KKT point (3.6e-5 m/s lower on the 5.3 s S3 lowside from
            // the retuned MPC's run, tests/optimal.rs).
            relaxed_speed_drop: relaxed_speed_drop.max(speed_drop),
            restricted: true,
            iterations: relaxed.iterations + restricted.iterations,
            solve_s: relaxed.solve_s + restricted.solve_s,
            solution: restricted,
        })
    }
}
