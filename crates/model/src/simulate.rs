//! Simulation: adaptive Dormand-Prince 5(4) with error control and dense output, or
//! fixed-step RK4; events located on the dense output; inputs as functions of time and
//! state (with internal states, e.g. a rider's integrator); output sampled at a
//! chosen rate.
//!
//! The integrated vector is `[x (model states), pose (psi, X, Y, if the model has
//! one), z (the input law's internal states)]`. A NaN or infinity stops the run with
//! [`ModelError::NonFiniteState`] naming the entry, the time and the model. A fall or
//! a user event is an [`Outcome`], not an error.

use crate::error::{ModelError, Result};
use crate::models::{Model, check_finite};
use nalgebra::SVector;

/// Which integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrator {
    /// Dormand-Prince 5(4), error per step `|e_i| <= atol + rtol |y_i|` (RMS norm).
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (in the units of each entry).
        atol: f64,
        /// Largest step (s).
        h_max: f64,
    },
    /// Classic fixed-step Runge-Kutta 4 with step `h` (s); cubic Hermite output.
    Rk4 {
        /// Step (s).
        h: f64,
    },
}

impl Default for Integrator {
    fn default() -> Self {
        Self::Dopri5 {
            rtol: 1e-8,
            atol: 1e-8,
            h_max: 0.02,
        }
    }
}

/// What an event watches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventSignal {
    /// Model state `i`.
    State(usize),
    /// |model state `i`|.
    AbsState(usize),
}

/// An event: `signal` crosses `level` upward (from below to at or above).
#[derive(Debug, Clone, PartialEq)]
pub struct Threshold {
    /// Name reported in [`EventHit`] and [`Outcome::Stopped`].
    pub name: String,
    /// What is watched.
    pub signal: EventSignal,
    /// Level.
    pub level: f64,
    /// Stop the run when it happens.
    pub terminal: bool,
}

/// Settings of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Integrator.
    pub integrator: Integrator,
    /// End time (s); the run starts at 0.
    pub t_end: f64,
    /// Output sample interval (s).
    pub output_dt: f64,
    /// Stop with [`Outcome::Fell`] when |phi| reaches this angle (rad); `None` for no
    /// fall detection. Default 89 deg.
    pub fall_angle: Option<f64>,
    /// Further events.
    pub thresholds: Vec<Threshold>,
    /// The step budget: the largest number of steps (accepted and rejected) of
    /// the run; past it the run stops with [`ModelError::StepBudget`]. Default
    /// 500 000 (seconds of computing; the reference lowside takes about 2 000,
    /// a rider with steering damping 1000 N m s/rad about 5 500).
    pub max_steps: usize,
    /// The smallest adaptive step (s); an error estimate that needs a smaller
    /// one stops the run with [`ModelError::StepSizeTooSmall`]. Default 1e-9 s
    /// (the fastest mode of the models, the front tyre's relaxation at low
    /// speed or the castering mode near -250 /s, needs steps above 1e-5 s).
    pub min_step: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            integrator: Integrator::default(),
            t_end: 10.0,
            output_dt: 0.01,
            fall_angle: Some(89f64.to_radians()),
            thresholds: Vec::new(),
            max_steps: 500_000,
            min_step: 1e-9,
        }
    }
}

impl Settings {
    /// Check the settings.
    ///
    /// # Errors
    /// [`ModelError::InvalidSetting`] naming the setting.
    pub fn validate(&self) -> Result<()> {
        let bad = |field, value, rule| Err(ModelError::InvalidSetting { field, value, rule });
        if !(self.t_end.is_finite() && self.t_end > 0.0) {
            return bad("t_end", self.t_end, "must be finite and positive (s)");
        }
        if !(self.output_dt.is_finite() && self.output_dt > 0.0) {
            return bad(
                "output_dt",
                self.output_dt,
                "must be finite and positive (s)",
            );
        }
        if self.max_steps == 0 {
            return bad("max_steps", 0.0, "must be at least 1");
        }
        if !(self.min_step.is_finite() && self.min_step > 0.0) {
            return bad("min_step", self.min_step, "must be finite and positive (s)");
        }
        match self.integrator {
            Integrator::Dopri5 { rtol, atol, h_max } => {
                if !(rtol.is_finite() && rtol > 0.0) {
                    return bad("rtol", rtol, "must be finite and positive");
                }
                if !(atol.is_finite() && atol > 0.0) {
                    return bad("atol", atol, "must be finite and positive");
                }
                if !(h_max.is_finite() && h_max > 0.0) {
                    return bad("h_max", h_max, "must be finite and positive (s)");
                }
            }
            Integrator::Rk4 { h } => {
                if !(h.is_finite() && h > 0.0) {
                    return bad("h", h, "must be finite and positive (s)");
                }
            }
        }
        if let Some(a) = self.fall_angle
            && !(a.is_finite() && a > 0.0)
        {
            return bad("fall_angle", a, "must be finite and positive (rad)");
        }
        Ok(())
    }
}

/// Inputs as a function of time, state and the law's own internal states.
pub trait InputLaw<const NX: usize, const NU: usize> {
    /// Names of the internal states (none by default).
    fn internal_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// Initial values of the internal states.
    fn internal_initial(&self) -> Vec<f64> {
        Vec::new()
    }
    /// The inputs at time `t`, state `x`, internal states `z`.
    fn input(&self, t: f64, x: &SVector<f64, NX>, z: &[f64]) -> SVector<f64, NU>;
    /// Rates of the internal states.
    fn internal_rates(&self, _t: f64, _x: &SVector<f64, NX>, _z: &[f64], _dz: &mut [f64]) {}
}

/// An input law from a closure `(t, x) -> u`.
pub struct FnInput<F>(pub F);

impl<F, const NX: usize, const NU: usize> InputLaw<NX, NU> for FnInput<F>
where
    F: Fn(f64, &SVector<f64, NX>) -> SVector<f64, NU>,
{
    fn input(&self, t: f64, x: &SVector<f64, NX>, _z: &[f64]) -> SVector<f64, NU> {
        (self.0)(t, x)
    }
}

/// Constant inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantInput<const NU: usize>(pub SVector<f64, NU>);

impl<const NX: usize, const NU: usize> InputLaw<NX, NU> for ConstantInput<NU> {
    fn input(&self, _t: f64, _x: &SVector<f64, NX>, _z: &[f64]) -> SVector<f64, NU> {
        self.0
    }
}

/// An event that happened.
#[derive(Debug, Clone, PartialEq)]
pub struct EventHit {
    /// Event name ("fall" for the fall).
    pub name: String,
    /// Time (s), located to 1e-10 s on the dense output.
    pub t: f64,
}

/// How a run ended.
#[must_use]
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Reached the end time.
    Completed,
    /// |phi| reached the fall angle at `t`.
    Fell {
        /// Time (s).
        t: f64,
    },
    /// A terminal user event.
    Stopped {
        /// Event name.
        event: String,
        /// Time (s).
        t: f64,
    },
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
}

/// The result of a run: samples at the output rate (plus the final or event time).
#[derive(Debug, Clone)]
pub struct Trajectory<const NX: usize, const NU: usize> {
    /// Model name.
    pub model: &'static str,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// States.
    pub x: Vec<SVector<f64, NX>>,
    /// Inputs.
    pub u: Vec<SVector<f64, NU>>,
    /// Pose `[psi, X, Y]` (empty if the model has none).
    pub pose: Vec<[f64; 3]>,
    /// The input law's internal states.
    pub internal: Vec<Vec<f64>>,
    /// Names of the internal states.
    pub internal_names: Vec<String>,
    /// Events in time order (non-terminal ones and the terminal one).
    pub events: Vec<EventHit>,
    /// How the run ended.
    pub outcome: Outcome,
    /// Counters.
    pub stats: Stats,
}

impl<const NX: usize, const NU: usize> Trajectory<NX, NU> {
    /// First time the named event happened.
    pub fn event_time(&self, name: &str) -> Option<f64> {
        self.events.iter().find(|e| e.name == name).map(|e| e.t)
    }
}

// Dormand-Prince 5(4) tableau and Hairer's dense output (DOPRI5, contd5).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Dense output over one step: `y(t0 + theta h)` for theta in [0, 1]. The buffers
/// are allocated once per run and refilled each step.
struct Dense {
    /// DOPRI5's 4th-order continuous extension (`r` = rcont1..5) or, for RK4, a cubic
    /// Hermite from the end values and slopes (`r` = y0, y1, f0, f1).
    hermite: bool,
    h: f64,
    r: [Vec<f64>; 5],
}

impl Dense {
    fn component(&self, i: usize, th: f64) -> f64 {
        let r = &self.r;
        if self.hermite {
            let (t2, t3) = (th * th, th * th * th);
            let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
            let h10 = t3 - 2.0 * t2 + th;
            let h01 = -2.0 * t3 + 3.0 * t2;
            let h11 = t3 - t2;
            h00 * r[0][i] + h10 * self.h * r[2][i] + h01 * r[1][i] + h11 * self.h * r[3][i]
        } else {
            let th1 = 1.0 - th;
            r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])))
        }
    }

    fn fill(&self, th: f64, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.component(i, th);
        }
    }
}

struct System<'a, M, L, const NX: usize, const NU: usize> {
    model: &'a M,
    law: &'a L,
    has_pose: bool,
    evals: usize,
}

impl<M: Model<NX, NU>, L: InputLaw<NX, NU>, const NX: usize, const NU: usize>
    System<'_, M, L, NX, NU>
{
    fn split<'y>(&self, y: &'y [f64]) -> (SVector<f64, NX>, f64, &'y [f64]) {
        let x = SVector::<f64, NX>::from_column_slice(&y[..NX]);
        let np = if self.has_pose { 3 } else { 0 };
        let psi = if self.has_pose { y[NX] } else { 0.0 };
        (x, psi, &y[NX + np..])
    }

    fn input(&self, t: f64, y: &[f64]) -> SVector<f64, NU> {
        let (x, _, z) = self.split(y);
        self.law.input(t, &x, z)
    }

    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.evals += 1;
        let (x, psi, z) = self.split(y);
        let u = self.law.input(t, &x, z);
        let dx = self.model.rhs(&x, &u);
        dy[..NX].copy_from_slice(dx.as_slice());
        let mut k = NX;
        if self.has_pose {
            let pr = self.model.pose_rates(&x, psi).unwrap_or([0.0; 3]);
            dy[NX..NX + 3].copy_from_slice(&pr);
            k += 3;
        }
        self.law.internal_rates(t, &x, z, &mut dy[k..]);
    }
}

fn event_value(sig: EventSignal, y: &[f64]) -> f64 {
    match sig {
        EventSignal::State(i) => y[i],
        EventSignal::AbsState(i) => y[i].abs(),
    }
}

fn event_index(sig: EventSignal) -> usize {
    match sig {
        EventSignal::State(i) | EventSignal::AbsState(i) => i,
    }
}

/// Simulate `model` from `x0` (and the pose `pose0 = [psi, X, Y]` of A, if the model
/// has one) under the input law `law`, from t = 0 to `settings.t_end`.
///
/// # Errors
/// Bad settings or initial state; a NaN or infinity during the run (naming the
/// entry, the time and the model); a step size that collapses.
pub fn simulate<M, L, const NX: usize, const NU: usize>(
    model: &M,
    x0: &SVector<f64, NX>,
    pose0: [f64; 3],
    law: &L,
    settings: &Settings,
) -> Result<Trajectory<NX, NU>>
where
    M: Model<NX, NU>,
    L: InputLaw<NX, NU>,
{
    settings.validate()?;
    let name = model.name();
    check_finite(name, model.state_names(), x0, 0.0)?;
    for (i, t) in settings.thresholds.iter().enumerate() {
        if event_index(t.signal) >= NX {
            return Err(ModelError::InvalidSetting {
                field: "thresholds.signal",
                value: i as f64,
                rule: "event watches a state index beyond the model's states",
            });
        }
    }
    let has_pose = model.pose_rates(x0, pose0[0]).is_some();
    let internal_names = law.internal_names();
    let z0 = law.internal_initial();
    if z0.len() != internal_names.len() {
        return Err(ModelError::Dimension {
            what: "input law internal states",
            expected: internal_names.len(),
            got: z0.len(),
        });
    }
    let mut names: Vec<String> = model
        .state_names()
        .iter()
        .map(|s| format!("state {s}"))
        .collect();
    if has_pose {
        names.extend(crate::state::POSE_NAMES.iter().map(|s| format!("pose {s}")));
    }
    names.extend(
        internal_names
            .iter()
            .map(|s| format!("input-law state {s}")),
    );

    let mut y: Vec<f64> = x0.iter().copied().collect();
    if has_pose {
        y.extend_from_slice(&pose0);
    }
    y.extend_from_slice(&z0);
    let n = y.len();

    // Events: the fall first, then the user's.
    let mut events: Vec<Threshold> = Vec::new();
    if let Some(a) = settings.fall_angle {
        let phi = model.state_names().iter().position(|s| *s == "phi");
        if let Some(i) = phi {
            events.push(Threshold {
                name: "fall".into(),
                signal: EventSignal::AbsState(i),
                level: a,
                terminal: true,
            });
        }
    }
    events.extend(settings.thresholds.iter().cloned());

    let mut sys = System {
        model,
        law,
        has_pose,
        evals: 0,
    };
    let mut traj = Trajectory {
        model: name,
        t: Vec::new(),
        x: Vec::new(),
        u: Vec::new(),
        pose: Vec::new(),
        internal: Vec::new(),
        internal_names,
        events: Vec::new(),
        outcome: Outcome::Completed,
        stats: Stats::default(),
    };
    let record = |traj: &mut Trajectory<NX, NU>, sys: &System<M, L, NX, NU>, t: f64, y: &[f64]| {
        let (x, _, z) = sys.split(y);
        traj.t.push(t);
        traj.x.push(x);
        traj.u.push(sys.input(t, y));
        if sys.has_pose {
            traj.pose.push([y[NX], y[NX + 1], y[NX + 2]]);
        }
        traj.internal.push(z.to_vec());
    };
    let nonfinite = |names: &[String], y: &[f64], t: f64| -> Option<ModelError> {
        y.iter()
            .position(|v| !v.is_finite())
            .map(|i| ModelError::NonFiniteState {
                model: name,
                state: names[i].clone(),
                value: y[i],
                time: t,
            })
    };

    record(&mut traj, &sys, 0.0, &y);
    let mut g_prev: Vec<f64> = events
        .iter()
        .map(|e| event_value(e.signal, &y) - e.level)
        .collect();
    let t_end = settings.t_end;
    let mut next_out = 1usize;
    let out_time = |k: usize| (k as f64 * settings.output_dt).min(t_end);
    // How far past a step's end a sample time may fall and still be written
    // there: rounding of k * output_dt, relative to the sample spacing and the
    // run's length. An absolute 1e-12 s let an output_dt below it write 1e-12 /
    // output_dt samples at the end (a fuzzed 4.8e-152 s ran out of memory).
    let slack = 1e-9 * settings.output_dt + 4.0 * f64::EPSILON * t_end;
    let same_time = |a: f64, b: f64| (a - b).abs() <= slack;

    let mut t = 0.0;
    let mut f0 = vec![0.0; n];
    sys.rhs(t, &y, &mut f0);
    if let Some(e) = nonfinite(&names, &f0, t) {
        return Err(match e {
            ModelError::NonFiniteState {
                model,
                state,
                value,
                time,
            } => ModelError::NonFiniteState {
                model,
                state: format!("d/dt of {state}"),
                value,
                time,
            },
            other => other,
        });
    }
    let mut k: [Vec<f64>; 7] = std::array::from_fn(|_| vec![0.0; n]);
    let mut ytmp = vec![0.0; n];
    let mut ynew = vec![0.0; n];
    let mut buf = vec![0.0; n];
    let (mut h, fixed) = match settings.integrator {
        Integrator::Dopri5 { h_max, .. } => (h_max.min(1e-4), false),
        Integrator::Rk4 { h } => (h, true),
    };
    let mut steps = 0usize;
    let mut dense = Dense {
        hermite: fixed,
        h,
        r: std::array::from_fn(|_| vec![0.0; n]),
    };
    let mut g_new = vec![0.0; events.len()];
    let mut hits: Vec<(f64, usize)> = Vec::with_capacity(events.len());

    while t < t_end {
        steps += 1;
        if steps > settings.max_steps {
            // The state that moves fastest relative to its size.
            let fastest = (0..n)
                .max_by(|&a, &b| {
                    let r = |i: usize| (f0[i] / y[i].abs().max(1.0)).abs();
                    r(a).total_cmp(&r(b))
                })
                .unwrap_or(0);
            return Err(ModelError::StepBudget {
                model: name,
                time: t,
                steps: settings.max_steps,
                state: names[fastest].clone(),
            });
        }
        let last = t + h >= t_end;
        if last {
            h = t_end - t;
        }
        let t_new;
        if fixed {
            // RK4
            let k1 = &f0;
            for i in 0..n {
                ytmp[i] = y[i] + 0.5 * h * k1[i];
            }
            sys.rhs(t + 0.5 * h, &ytmp, &mut k[1]);
            for i in 0..n {
                ytmp[i] = y[i] + 0.5 * h * k[1][i];
            }
            sys.rhs(t + 0.5 * h, &ytmp, &mut k[2]);
            for i in 0..n {
                ytmp[i] = y[i] + h * k[2][i];
            }
            sys.rhs(t + h, &ytmp, &mut k[3]);
            for i in 0..n {
                ynew[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
            }
            t_new = if last { t_end } else { t + h };
            if let Some(e) = nonfinite(&names, &ynew, t_new) {
                return Err(e);
            }
            sys.rhs(t_new, &ynew, &mut k[4]);
            dense.hermite = true;
            dense.h = h;
            dense.r[0].copy_from_slice(&y);
            dense.r[1].copy_from_slice(&ynew);
            dense.r[2].copy_from_slice(&f0);
            dense.r[3].copy_from_slice(&k[4]);
            traj.stats.accepted += 1;
        } else {
            let Integrator::Dopri5 { rtol, atol, h_max } = settings.integrator else {
                unreachable!()
            };
            k[0].copy_from_slice(&f0);
            macro_rules! stage {
                ($dst:expr, $c:expr, [$($a:expr => $j:expr),*]) => {{
                    for i in 0..n {
                        ytmp[i] = y[i] + h * (0.0 $(+ $a * k[$j][i])*);
                    }
                    let (head, tail) = k.split_at_mut($dst);
                    let _ = head;
                    sys.rhs(t + $c * h, &ytmp, &mut tail[0]);
                }};
            }
            stage!(1, C2, [A21 => 0]);
            stage!(2, C3, [A31 => 0, A32 => 1]);
            stage!(3, C4, [A41 => 0, A42 => 1, A43 => 2]);
            stage!(4, C5, [A51 => 0, A52 => 1, A53 => 2, A54 => 3]);
            stage!(5, 1.0, [A61 => 0, A62 => 1, A63 => 2, A64 => 3, A65 => 4]);
            for i in 0..n {
                ynew[i] = y[i]
                    + h * (A71 * k[0][i]
                        + A73 * k[2][i]
                        + A74 * k[3][i]
                        + A75 * k[4][i]
                        + A76 * k[5][i]);
            }
            sys.rhs(t + h, &ynew, &mut buf);
            k[6].copy_from_slice(&buf);
            let mut err = 0.0;
            let mut worst = (0usize, 0.0f64);
            for i in 0..n {
                let e = h
                    * (E1 * k[0][i]
                        + E3 * k[2][i]
                        + E4 * k[3][i]
                        + E5 * k[4][i]
                        + E6 * k[5][i]
                        + E7 * k[6][i]);
                let sc = atol + rtol * y[i].abs().max(ynew[i].abs());
                let r = (e / sc).powi(2);
                if r.is_nan() || r > worst.1 {
                    worst = (i, r);
                }
                err += r;
            }
            err = (err / n as f64).sqrt();
            if !err.is_finite() || err > 1.0 {
                traj.stats.rejected += 1;
                let fac = if err.is_finite() {
                    (0.9 * err.powf(-0.2)).max(0.2)
                } else {
                    0.25
                };
                h *= fac;
                if h < settings.min_step.max(1e-14 * t.abs().max(1.0)) {
                    if let Some(e) = nonfinite(&names, &ynew, t) {
                        return Err(e);
                    }
                    return Err(ModelError::StepSizeTooSmall {
                        model: name,
                        time: t,
                        step: h,
                        min_step: settings.min_step,
                        state: names[worst.0].clone(),
                    });
                }
                continue;
            }
            traj.stats.accepted += 1;
            t_new = if last { t_end } else { t + h };
            dense.hermite = false;
            dense.h = h;
            let r = &mut dense.r;
            for i in 0..n {
                let dy = ynew[i] - y[i];
                let bspl = h * k[0][i] - dy;
                r[0][i] = y[i];
                r[1][i] = dy;
                r[2][i] = bspl;
                r[3][i] = dy - h * k[6][i] - bspl;
                r[4][i] = h
                    * (D1 * k[0][i]
                        + D3 * k[2][i]
                        + D4 * k[3][i]
                        + D5 * k[4][i]
                        + D6 * k[5][i]
                        + D7 * k[6][i]);
            }
            // next step size
            let fac = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            h = (h * fac).min(h_max);
        }
        let h_step = t_new - t;

        // Events in this step: the earliest upward crossing.
        let mut first: Option<(f64, usize)> = None;
        for (g, e) in g_new.iter_mut().zip(&events) {
            *g = event_value(e.signal, &ynew) - e.level;
        }
        hits.clear();
        for (j, e) in events.iter().enumerate() {
            if g_prev[j] < 0.0 && g_new[j] >= 0.0 {
                let idx = event_index(e.signal);
                let g = |th: f64| {
                    let v = dense.component(idx, th);
                    let v = if matches!(e.signal, EventSignal::AbsState(_)) {
                        v.abs()
                    } else {
                        v
                    };
                    v - e.level
                };
                let (mut lo, mut hi) = (0.0f64, 1.0f64);
                for _ in 0..200 {
                    if (hi - lo) * h_step < 1e-11 {
                        break;
                    }
                    let mid = 0.5 * (lo + hi);
                    if g(mid) >= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                hits.push((t + hi * h_step, j));
            }
        }
        hits.sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(te, j) in &hits {
            if first.is_none() {
                traj.events.push(EventHit {
                    name: events[j].name.clone(),
                    t: te,
                });
                if events[j].terminal {
                    first = Some((te, j));
                }
            }
        }
        let stop_at = first.map(|(te, _)| te);
        // Output samples up to the step end (or the terminal event).
        let horizon = stop_at.unwrap_or(t_new);
        while next_out as f64 * settings.output_dt <= horizon + slack && out_time(next_out) <= t_end
        {
            let to = out_time(next_out);
            if to > horizon {
                break;
            }
            dense.fill(((to - t) / h_step).clamp(0.0, 1.0), &mut buf);
            record(&mut traj, &sys, to, &buf);
            next_out += 1;
        }
        if let Some((te, j)) = first {
            if traj.t.last().is_none_or(|&tl| !same_time(tl, te)) {
                dense.fill(((te - t) / h_step).clamp(0.0, 1.0), &mut buf);
                record(&mut traj, &sys, te, &buf);
            }
            traj.outcome = if events[j].name == "fall" && j == 0 && settings.fall_angle.is_some() {
                Outcome::Fell { t: te }
            } else {
                Outcome::Stopped {
                    event: events[j].name.clone(),
                    t: te,
                }
            };
            traj.stats.rhs_evals = sys.evals;
            return Ok(traj);
        }
        if let Some(e) = nonfinite(&names, &ynew, t_new) {
            return Err(e);
        }
        y.copy_from_slice(&ynew);
        g_prev.copy_from_slice(&g_new);
        t = t_new;
        if fixed {
            f0.copy_from_slice(&k[4]);
            if !last {
                let Integrator::Rk4 { h: h0 } = settings.integrator else {
                    unreachable!()
                };
                h = h0;
            }
        } else {
            f0.copy_from_slice(&k[6]);
        }
    }
    if traj.t.last().is_none_or(|&tl| !same_time(tl, t_end)) {
        record(&mut traj, &sys, t_end, &y);
    }
    traj.stats.rhs_evals = sys.evals;
    Ok(traj)
}
