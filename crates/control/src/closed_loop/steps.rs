//! The closed loop's steps, in the order it runs them: [`Loop::prepare`],
//! [`Loop::warm_up`], [`Loop::step`] (read, estimate, decide, enforce,
//! [`Loop::record`], [`Loop::ride`] the period) until the run's end or a fall,
//! [`Loop::finish`].

use super::nominal_trim;
use super::outcome::{Clamps, ClosedLoopRun, Sample, Slide, SolverStats};
use super::plant::PlantLaw;
use crate::controller::{Controller, ControllerError, DEFAULT_PERIOD, LoopContext, Observation};
use crate::error::{ControlError, Result};
use crate::estimator::{Estimate, Estimator, Knowledge};
use crate::sensing::{AtSample, Reading, SensorSim};
use motodyn_linearize::trim::{TrimOptions, TurnTrim, steady_turn};
use motodyn_model::laws::RiderLaw;
use motodyn_model::scenario::Scenario;
use motodyn_model::sensors::SensorSuite;
use motodyn_model::simulate::{InputLaw, Integrator, Outcome, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Bike, ModelError, ModelKind, Params};
use nalgebra::SVector;
use std::time::Instant;

/// The loop on plant `plant` (of class `kind`): prepare, warm up, the control
/// steps, finish.
pub(super) fn run_on<P: Bike, C: Controller + ?Sized>(
    scenario: &Scenario,
    plant: (ModelKind, &P),
    params: (&Params, &Params),
    controller: &mut C,
    knowledge: Knowledge<'_>,
) -> Result<ClosedLoopRun> {
    let mut run = Loop::prepare(scenario, plant, params, controller, knowledge)?;
    run.warm_up()?;
    run.go()
}

/// Whether the run goes on after a control step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Flow {
    /// The next control step follows.
    Continue,
    /// The bike fell (or the integrator returned nothing): the run ends.
    Ended,
}

/// A closed-loop run under way: what was prepared, the controller, the
/// estimator, and the run's [`State`].
pub(super) struct Loop<'a, 'k, P: Bike, C: Controller + ?Sized> {
    scenario: &'a Scenario,
    plant: &'a P,
    truth: &'a Params,
    controller: &'a mut C,
    knowledge: Knowledge<'k>,
    started: Instant,
    pub(super) s: State,
}

/// Everything of a run under way but the controller and the estimator: the
/// prepared settings, the plant's state, what has been recorded. A copy taken
/// before a control step resumes there ([`Loop::resume`]) with another
/// controller whose commands so far would have been the same.
#[derive(Debug, Clone)]
pub(super) struct State {
    /// The controller's name, and its estimator's.
    name: String,
    estimator_name: String,
    information: &'static str,
    /// The friction scale of the nominal parameters as given, and as told
    /// (raised where the believed model could not hold the turn).
    nominal_given_dx: f64,
    nominal_dx: f64,
    suite: Option<SensorSuite>,
    sensors: Option<SensorSim>,
    /// The plant's own turn: the run starts there, the rider regulates about it.
    trim: TurnTrim,
    /// How long the estimator's sensors read before the run (s; 0 without).
    warm_up_time: f64,
    period: f64,
    pub(super) n_steps: usize,
    /// Control steps done.
    pub(super) k: usize,
    /// `(|tau_add| bound, its change per period)`.
    limits: (f64, f64),
    /// The plant's integrator settings over one period.
    settings: Settings,
    /// The input law of the current period: rider, lock, guard, the command.
    pub(super) law: PlantLaw,
    // The plant's state.
    pub(super) t: f64,
    x: SVector<f64, NX>,
    pose: [f64; 3],
    z: f64,
    steps_used: usize,
    // What is recorded.
    readings: Vec<Reading>,
    last_estimate: Option<Estimate>,
    pub(super) samples: Vec<Sample>,
    fall_time: Option<f64>,
    step_times: Vec<f64>,
    estimator_times: Vec<f64>,
    solver: Option<SolverStats>,
    clamps: Clamps,
}

impl<'a, 'k, P: Bike, C: Controller + ?Sized> Loop<'a, 'k, P, C> {
    /// The plant's turn, the sensors, the controller's belief and period, the
    /// controller and the estimator reset, the integrator's settings.
    pub(super) fn prepare(
        scenario: &'a Scenario,
        (kind, plant): (ModelKind, &'a P),
        (truth, nominal): (&'a Params, &'a Params),
        controller: &'a mut C,
        mut knowledge: Knowledge<'k>,
    ) -> Result<Self> {
        let started = Instant::now();
        let suite = match &scenario.sensors {
            Some(s) => s.resolve(truth)?,
            None => None,
        };
        if suite.is_none() && matches!(knowledge, Knowledge::Estimated(_)) {
            return Err(ControlError::InvalidSetting {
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
        // (the warm-up), with the wheels' angles continuous at 0.
        let warm_up = match (&suite, &knowledge) {
            (Some(s), Knowledge::Estimated(_)) => s.warm_up,
            _ => 0.0,
        };
        // A controller with the full state that does not read the readings gets
        // none: the sensors are not simulated (`Controller::reads_sensors`).
        let simulated = match &knowledge {
            Knowledge::Estimated(_) => suite.as_ref(),
            Knowledge::FullState => suite.as_ref().filter(|_| controller.reads_sensors()),
        };
        let sensors = simulated.map(|s| {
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
            return Err(ControlError::ControllerReset {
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
            .map_err(|source| ControlError::ControllerReset {
                controller: name.clone(),
                source,
            })?;
        let information = knowledge.information();
        let estimator_name = knowledge.estimator();
        if let Knowledge::Estimated(e) = &mut knowledge {
            e.reset(&ctx).map_err(|source| ControlError::Estimator {
                estimator: estimator_name.clone(),
                t: 0.0,
                source,
            })?;
        }
        let act = ctx.actuators();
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
        let n_steps = (scenario.run.t_end / period).round() as usize;
        let law = PlantLaw {
            // The rider is part of the plant: it regulates about the plant's
            // own turn.
            rider: scenario.rider(trim.reference()),
            lock: ctx.lock(),
            brake: ctx.brake(),
            t0: 0.0,
            z0: 0.0,
            trw_cmd: None,
            tau_add: 0.0,
            wheels0: sensors.as_ref().map(|_| [0.0; 2]),
        };
        Ok(Self {
            scenario,
            plant,
            truth,
            controller,
            knowledge,
            started,
            s: State {
                name,
                estimator_name,
                information,
                nominal_given_dx,
                nominal_dx: nominal.magic_formula.dx,
                suite,
                sensors,
                x: trim.x,
                trim,
                warm_up_time: warm_up,
                period,
                n_steps,
                k: 0,
                limits: (act.tau_add_max, act.tau_add_rate_max * period),
                settings,
                law,
                t: 0.0,
                pose: [0.0; 3],
                z: 0.0,
                steps_used: 0,
                readings: Vec::new(),
                last_estimate: None,
                samples: Vec::new(),
                fall_time: None,
                step_times: Vec::with_capacity(n_steps),
                estimator_times: Vec::new(),
                solver: None,
                clamps: Clamps::default(),
            },
        })
    }

    /// A run resumed from `state`, a copy of another run's taken before a
    /// control step, with `controller` (whose reset the caller answers for)
    /// reading the full state. The copy's recorded samples and the steps' count
    /// go on; `compute_s` counts from here.
    pub(super) fn resume(
        scenario: &'a Scenario,
        plant: &'a P,
        truth: &'a Params,
        controller: &'a mut C,
        state: State,
    ) -> Self {
        Self {
            scenario,
            plant,
            truth,
            controller,
            knowledge: Knowledge::FullState,
            started: Instant::now(),
            s: state,
        }
    }

    /// The control steps from here to the run's end or a fall, and the verdict.
    pub(super) fn go(mut self) -> Result<ClosedLoopRun> {
        while self.s.k < self.s.n_steps {
            if self.step()? == Flow::Ended {
                break;
            }
        }
        Ok(self.finish())
    }

    /// The estimator's warm-up, when it reads sensors: see [`warm_up_estimator`].
    pub(super) fn warm_up(&mut self) -> Result<()> {
        if let (Some(sim), Knowledge::Estimated(e)) = (self.s.sensors.as_mut(), &mut self.knowledge)
        {
            let (plant, trim, rider) = (self.plant, &self.s.trim, &self.s.law.rider);
            warm_up_estimator(
                sim,
                &mut **e,
                plant,
                trim,
                rider,
                self.s.period,
                self.s.warm_up_time,
            )
            .map_err(|(t, source)| ControlError::Estimator {
                estimator: self.s.estimator_name.clone(),
                t,
                source,
            })?;
        }
        Ok(())
    }

    /// One control step at `self.s.t`: the readings released, the estimate, the
    /// controller's command checked and enforced, the sample recorded, the
    /// period ridden.
    pub(super) fn step(&mut self) -> Result<Flow> {
        let t = self.s.t;
        let demand = self.s.law.brake.demand(t);
        self.s.readings.clear();
        if let Some(s) = self.s.sensors.as_mut() {
            s.release(t, &mut self.s.readings);
        }
        let (estimate, tau_rider) = match &mut self.knowledge {
            Knowledge::FullState => (
                Estimate::exact(self.s.x, self.s.z),
                Some(self.s.law.rider.torque(&self.s.x, self.s.z)),
            ),
            Knowledge::Estimated(e) => {
                let fail = |source| ControlError::Estimator {
                    estimator: self.s.estimator_name.clone(),
                    t,
                    source,
                };
                let started = Instant::now();
                let est = e.update(t, &self.s.readings).map_err(fail)?;
                self.s.estimator_times.push(started.elapsed().as_secs_f64());
                check_estimate(&est).map_err(|m| fail(m.into()))?;
                (est, None)
            }
        };
        let recorded = matches!(self.knowledge, Knowledge::Estimated(_)).then_some(estimate);
        self.s.last_estimate = recorded;
        let obs = Observation {
            t,
            estimate,
            readings: &self.s.readings,
            brake_demand: demand,
            tau_rider,
        };
        let start = Instant::now();
        let cmd = self
            .controller
            .step(&obs)
            .map_err(|source| ControlError::ControllerStep {
                controller: self.s.name.clone(),
                t,
                source,
            })?;
        self.s.step_times.push(start.elapsed().as_secs_f64());
        for (what, value) in [("trw", cmd.trw.unwrap_or(0.0)), ("tau_add", cmd.tau_add)] {
            if !value.is_finite() {
                return Err(ControlError::BadCommand {
                    controller: self.s.name.clone(),
                    t,
                    what,
                    value,
                });
            }
        }
        if let Some(r) = cmd.solver {
            let s = self.s.solver.get_or_insert_with(SolverStats::default);
            s.solve_times.push(r.solve_time);
            s.iterations.push(r.iterations);
            *s.statuses.entry(r.status.to_string()).or_insert(0) += 1;
            s.fallbacks += usize::from(r.fallback);
        }
        let (trw_cmd, tau_add) = super::enforce(
            &cmd,
            demand,
            self.s.law.tau_add,
            self.s.limits,
            &mut self.s.clamps,
        );
        self.s.law.t0 = t;
        self.s.law.z0 = self.s.z;
        self.s.law.trw_cmd = trw_cmd;
        self.s.law.tau_add = tau_add;
        self.record(t, recorded);
        let flow = self.ride()?;
        self.s.t += self.s.period;
        self.s.k += 1;
        Ok(flow)
    }

    /// The plant over the period from `self.s.t`, in segments ending at the
    /// sensors' samples (one segment without sensors), each sample taken at
    /// its end. Offsets within the period, so that a period without samples is
    /// one segment of exactly `period` (the run is then bit for bit the one
    /// without sensors). A fall is recorded at its time and ends the run.
    fn ride(&mut self) -> Result<Flow> {
        let (t, period) = (self.s.t, self.s.period);
        let mut off = 0.0;
        loop {
            let due = self
                .s
                .sensors
                .as_ref()
                .and_then(SensorSim::next_sample)
                .filter(|(ts, _)| *ts - t <= period + 1e-9);
            let end = due.map_or(period, |(ts, _)| (ts - t).min(period));
            if end > off + 1e-12 {
                let tc = t + off;
                self.s.law.t0 = tc;
                self.s.law.z0 = self.s.z;
                // One step budget for the whole run, not one per segment.
                let seg = Settings {
                    t_end: end - off,
                    output_dt: end - off,
                    max_steps: self
                        .s
                        .settings
                        .max_steps
                        .saturating_sub(self.s.steps_used)
                        .max(1),
                    ..self.s.settings.clone()
                };
                let tr = simulate(self.plant, &self.s.x, self.s.pose, &self.s.law, &seg).map_err(
                    |e| {
                        // The run's time, and the run's whole step budget.
                        let source = match e.later_by(tc) {
                            ModelError::StepBudget {
                                model, time, state, ..
                            } => ModelError::StepBudget {
                                model,
                                time,
                                steps: self.s.settings.max_steps,
                                state,
                            },
                            other => other,
                        };
                        ControlError::Plant {
                            t,
                            roll_deg: self.s.x[PHI].abs().to_degrees(),
                            off_turn_deg: (self.s.x[PHI] - self.s.trim.roll).abs().to_degrees(),
                            source,
                        }
                    },
                )?;
                self.s.steps_used += tr.stats.accepted + tr.stats.rejected;
                let (Some(xe), Some(pe), Some(ze)) =
                    (tr.x.last(), tr.pose.last(), tr.internal.last())
                else {
                    return Ok(Flow::Ended);
                };
                self.s.x = *xe;
                self.s.pose = *pe;
                self.s.z = ze[0];
                if self.s.law.wheels0.is_some() {
                    self.s.law.wheels0 = Some([ze[1], ze[2]]);
                }
                if let Outcome::Fell { t: tf } = tr.outcome {
                    self.s.fall_time = Some(tc + tf);
                    self.record(tc + tf, self.s.last_estimate);
                    return Ok(Flow::Ended);
                }
                off = end;
            }
            match (due, self.s.sensors.as_mut()) {
                (Some((ts, which)), Some(sim)) => {
                    let u = self
                        .s
                        .law
                        .input(t + off - self.s.law.t0, &self.s.x, &[self.s.z]);
                    let at = AtSample {
                        x: self.s.x,
                        dx: self.plant.rhs(&self.s.x, &u),
                        wheel_angles: self.s.law.wheels0.unwrap_or([0.0; 2]),
                        trw: u[TRW],
                        tau_add: self.s.law.tau_add,
                    };
                    sim.sample(which, ts, &at);
                }
                _ => return Ok(Flow::Continue),
            }
        }
    }

    /// A sample of the plant as it is now, at time `t`, under the current law.
    fn record(&mut self, t: f64, estimate: Option<Estimate>) {
        let (x, law) = (&self.s.x, &self.s.law);
        let u = law.input(t - law.t0, x, &[self.s.z]);
        self.s.samples.push(Sample {
            t,
            x: *x,
            pose: self.s.pose,
            z: self.s.z,
            trw_demand: law.brake.demand(t),
            trw_applied: u[TRW],
            tau_add: law.tau_add,
            tau: u[TAU],
            signals: self.plant.signals(x, &u),
            estimate,
        });
    }

    /// The last sample (unless it fell) and the verdict: the roll's largest
    /// and final deviation from the turn's, a near fall.
    pub(super) fn finish(mut self) -> ClosedLoopRun {
        if self.s.fall_time.is_none() {
            self.record(self.s.t, self.s.last_estimate);
        }
        let roll = self.s.trim.roll;
        let off = |s: &Sample| (s.x[PHI] - roll).abs();
        let max_roll_deviation = self.s.samples.iter().map(off).fold(0.0, f64::max);
        let end_roll_deviation = self.s.samples.last().map_or(0.0, off);
        let near_fall = self.s.fall_time.is_none()
            && (max_roll_deviation > self.scenario.run.max_roll_deviation
                || end_roll_deviation > motodyn_model::scenario::NEAR_FALL_END_BAND);
        let front_peak = motodyn_model::tyre::Tyre::front(self.truth).peak_slip_y();
        let slide = (self.s.fall_time.is_none() && !near_fall)
            .then(|| Slide::first(&self.s.samples, self.scenario.run.max_sideslip, front_peak))
            .flatten();
        let peak_sideslip = super::outcome::peak_sideslip(&self.s.samples);
        ClosedLoopRun {
            rear_peak_slip: motodyn_model::tyre::Tyre::rear(self.truth).peak_slip_x(),
            max_roll_deviation,
            end_roll_deviation,
            near_fall,
            slide,
            peak_sideslip,
            plant: self.plant.name(),
            controller: self.s.name,
            trim: self.s.trim,
            nominal: self.scenario.nominal_label(),
            nominal_road_friction: self.scenario.nominal_road_friction()
                * (self.s.nominal_dx / self.s.nominal_given_dx),
            information: self.s.information,
            estimator: self.s.estimator_name,
            true_friction_scale: self.truth.magic_formula.dx / self.s.nominal_dx,
            sensors: self.s.suite,
            period: self.s.period,
            samples: self.s.samples,
            fall_time: self.s.fall_time,
            step_times: self.s.step_times,
            estimator_times: self.s.estimator_times,
            solver: self.s.solver,
            clamps: self.s.clamps,
            compute_s: self.started.elapsed().as_secs_f64(),
        }
    }
}

/// The warm-up: the sensors read the plant held in its steady turn from
/// `-warm_up` to 0 (the rider's torque at the trim, no added torque, no brake),
/// and the estimator is updated every control period until the run's first
/// step, its estimates checked and dropped.
fn warm_up_estimator<P: Bike>(
    sim: &mut SensorSim,
    estimator: &mut dyn Estimator,
    plant: &P,
    trim: &TurnTrim,
    rider: &RiderLaw,
    period: f64,
    warm_up: f64,
) -> std::result::Result<(), (f64, ControllerError)> {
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
