//! One FMU instance: its variables, its phase (instantiated, initialization,
//! stepping, terminated) and its body: the free plant, the scenario plant or a
//! controller. Everything here is safe Rust; `crate::ffi` turns it into the C
//! interface.

use crate::config::{CONFIG_FILE, ControllerChoice, FmuConfig, FmuKind};
use crate::vars::{Causality, Param, Slot, Start, Ty, Var, variables};
use motodyn_control::closed_loop::{Clamps, PlantLaw, enforce, nominal_trim};
use motodyn_control::controller::{Command, Controller, DEFAULT_PERIOD, LoopContext, Observation};
use motodyn_control::estimator::Estimate;
use motodyn_control::lqr::Schedule;
use motodyn_control::settings::MpcSettings;
use motodyn_linearize::trim::{TrimOptions, TurnTrim, steady_turn};
use motodyn_model::scenario::Scenario;
use motodyn_model::simulate::{ConstantInput, InputLaw, Integrator, Outcome, Settings, simulate};
use motodyn_model::state::{NU, NX, straight_running};
use motodyn_model::{Bike, Model, ModelKind, Params, S, S3};
use motodyn_mpc::builtin::ControllerKind;
use nalgebra::SVector;
use std::path::{Path, PathBuf};

/// An FMI 2.0 status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(i32)]
pub enum Status {
    /// fmi2OK.
    Ok = 0,
    /// fmi2Warning.
    Warning = 1,
    /// fmi2Discard.
    Discard = 2,
    /// fmi2Error.
    Error = 3,
    /// fmi2Fatal.
    Fatal = 4,
}

/// A call that did not succeed: its status and what to log.
#[derive(Debug, Clone, PartialEq)]
pub struct Fail {
    /// Discard, Error or Fatal.
    pub status: Status,
    /// The message for the logger.
    pub message: String,
}

impl Fail {
    /// An `fmi2Error`.
    pub fn error(message: impl Into<String>) -> Self {
        Self {
            status: Status::Error,
            message: message.into(),
        }
    }
}

/// The result of a call.
pub type R<T> = Result<T, Fail>;

/// Where an instance is in its life (FMI 2.0, section 4.2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    Initialization,
    /// Stepping.
    Stepping,
    /// After `fmi2Terminate`.
    Terminated,
}

/// The 13-state plant, S or S3.
#[derive(Debug, Clone)]
pub enum Plant13 {
    /// The full model.
    S(S),
    /// Steer linearized.
    S3(S3),
}

macro_rules! on_plant {
    ($m:expr, $p:ident => $e:expr) => {
        match $m {
            Plant13::S($p) => $e,
            Plant13::S3($p) => $e,
        }
    };
}

impl Plant13 {
    fn new(kind: ModelKind, p: Params) -> R<Self> {
        let err = |e: motodyn_model::ModelError| Fail::error(format!("the parameters: {e}"));
        match kind {
            ModelKind::S => Ok(Self::S(S::new(p).map_err(err)?)),
            ModelKind::S3 => Ok(Self::S3(S3::new(p).map_err(err)?)),
            other => Err(Fail::error(format!(
                "the FMU's plant must be s or s3, not {other:?}"
            ))),
        }
    }
    fn turn(&self, speed: f64, roll: f64) -> R<TurnTrim> {
        on_plant!(self, m => steady_turn(m, speed, roll, &TrimOptions::default())).map_err(|e| {
            Fail::error(format!(
                "the steady turn at {speed} m/s and {roll} rad: {e}"
            ))
        })
    }
    fn params(&self) -> &Params {
        on_plant!(self, m => m.bike().params())
    }
    fn signals(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Vec<f64> {
        on_plant!(self, m => m.signals(x, u))
    }
}

fn parse_model(name: &str) -> R<ModelKind> {
    let kind: ModelKind = name
        .parse()
        .map_err(|e| Fail::error(format!("{CONFIG_FILE}: model: {e}")))?;
    match kind {
        ModelKind::S | ModelKind::S3 => Ok(kind),
        _ => Err(Fail::error(format!(
            "{CONFIG_FILE}: model must be s or s3, got `{name}`"
        ))),
    }
}

/// The integration settings of one communication step of `h` seconds.
fn step_settings(
    rtol: f64,
    atol: f64,
    h_max: f64,
    h: f64,
    fall_angle: f64,
    max_steps: usize,
    min_step: f64,
) -> Settings {
    Settings {
        integrator: Integrator::Dopri5 {
            rtol,
            atol,
            h_max: h_max.min(h),
        },
        t_end: h,
        output_dt: h,
        fall_angle: Some(fall_angle),
        max_steps,
        min_step,
        ..Settings::default()
    }
}

/// The end of one communication step.
struct StepEnd {
    x: SVector<f64, NX>,
    pose: [f64; 3],
    /// The input law's internal states.
    z: Vec<f64>,
    /// Integrator steps (accepted and rejected).
    steps: usize,
    /// The fall's time within the step.
    fell: Option<f64>,
}

/// One communication step of the plant from `(x, pose)` at `t0` under `law`.
fn integrate<L: InputLaw<NX, NU>>(
    model: &Plant13,
    (x, pose): (&SVector<f64, NX>, [f64; 3]),
    law: &L,
    settings: &Settings,
    t0: f64,
) -> R<StepEnd> {
    let tr = on_plant!(model, m => simulate(m, x, pose, law, settings))
        .map_err(|e| Fail::error(format!("the step from t = {t0} s: {}", e.later_by(t0))))?;
    let (Some(x), Some(pose), Some(z)) = (tr.x.last(), tr.pose.last(), tr.internal.last()) else {
        return Err(Fail::error("the integrator returned no state"));
    };
    let fell = match tr.outcome {
        Outcome::Fell { t } => Some(t),
        _ => None,
    };
    Ok(StepEnd {
        x: *x,
        pose: *pose,
        z: z.clone(),
        steps: tr.stats.accepted + tr.stats.rejected,
        fell,
    })
}

/// The time after a step from `t0` over `h`: its end, or the fall's time
/// with `fallen` set and the step's `fmi2Discard`.
fn end_step((t, fallen): (&mut f64, &mut bool), t0: f64, h: f64, fell: Option<f64>) -> R<()> {
    let Some(tf) = fell else {
        *t = t0 + h;
        return Ok(());
    };
    *t = t0 + tf;
    *fallen = true;
    Err(Fail {
        status: Status::Discard,
        message: format!(
            "the bike fell (|phi| reached the fall angle) at t = {} s; the step ends there (fmi2LastSuccessfulTime)",
            *t
        ),
    })
}

/// Everything of the free plant that changes as it runs (the FMU state).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantState {
    /// Time (s).
    pub t: f64,
    /// The 13 states.
    pub x: SVector<f64, NX>,
    /// Pose `[psi, X, Y]`.
    pub pose: [f64; 3],
    /// Inputs `[tau, Trw]`.
    pub u: [f64; 2],
    /// It fell (at `t`).
    pub fallen: bool,
}

/// The free plant: torques in, states out.
#[derive(Debug, Clone)]
pub struct PlantFmu {
    kind: ModelKind,
    reals: [f64; 6],
    start_turn: bool,
    params_file: String,
    model: Option<Plant13>,
    /// The state.
    pub st: PlantState,
}

const PLANT_REALS: [Param; 6] = [
    Param::StartSpeed,
    Param::StartRoll,
    Param::Rtol,
    Param::Atol,
    Param::HMax,
    Param::FallAngle,
];

/// Everything of the scenario plant that changes as it runs (the FMU state).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioState {
    /// Time (s).
    pub t: f64,
    /// The 13 states.
    pub x: SVector<f64, NX>,
    /// Pose.
    pub pose: [f64; 3],
    /// The rider's integrator (rad s).
    pub z: f64,
    /// The added torque of the last step (N m), the rate rule's reference.
    pub tau_prev: f64,
    /// The last communication step (s): the rate rule's period for outputs
    /// read before the next step.
    pub last_h: f64,
    /// Clamps counted.
    pub clamps: Clamps,
    /// Integrator steps used (one budget for the run, as the closed loop's).
    pub steps_used: usize,
    /// Inputs `[trw_cmd, tau_add]`.
    pub inputs: [f64; 2],
    /// `trw_cmd_active`.
    pub active: bool,
    /// The command held over the last step (`trw`, `tau_add`), for the
    /// outputs after a fall.
    pub held: (Option<f64>, f64),
    /// It fell (at `t`).
    pub fallen: bool,
}

/// The scenario plant.
#[derive(Debug, Clone)]
pub struct ScenarioFmu {
    scenario: Scenario,
    kind: ModelKind,
    rtol: f64,
    atol: f64,
    model: Option<Plant13>,
    law: Option<PlantLaw>,
    /// The state.
    pub st: ScenarioState,
}

/// A controller.
pub struct ControllerFmu {
    scenario: Scenario,
    kind: ModelKind,
    choice: ControllerChoice,
    settings: MpcSettings,
    nominal: Params,
    believed: TurnTrim,
    controller: Option<Box<dyn Controller + Send>>,
    period: f64,
    t: f64,
    samples: u64,
    /// States, rider_int_phi, trw_demand, tau_rider.
    inputs: [f64; NX + 3],
    command: Command,
}

/// What an instance runs.
pub enum Body {
    /// Free plant.
    Plant(Box<PlantFmu>),
    /// Scenario plant.
    Scenario(Box<ScenarioFmu>),
    /// Controller.
    Controller(Box<ControllerFmu>),
}

/// A saved FMU state (`fmi2GetFMUstate`).
#[derive(Debug, Clone, PartialEq)]
pub enum Saved {
    /// Of the free plant.
    Plant(PlantState),
    /// Of the scenario plant.
    Scenario(ScenarioState),
}

/// One instance.
pub struct Instance {
    /// The instance name given at instantiation.
    pub name: String,
    /// What the FMU is.
    pub config: FmuConfig,
    /// The resources directory.
    pub resources: PathBuf,
    /// The variables (value reference = index).
    pub vars: Vec<Var>,
    /// The phase.
    pub phase: Phase,
    /// The body.
    pub body: Body,
    start_time: f64,
}

fn read_resource(dir: &Path, file: &str) -> R<String> {
    let path = dir.join(file);
    std::fs::read_to_string(&path).map_err(|e| {
        Fail::error(format!(
            "resource file {} could not be read: {e}",
            path.display()
        ))
    })
}

/// The controller's nominal parameters and believed turn, as the closed loop
/// tells them ([`LoopContext`]): the scenario's plant class and parameters,
/// the belief of its `[controller]` section.
pub fn controller_belief(scenario: &Scenario, kind: ModelKind) -> R<(Params, TurnTrim)> {
    let e = |what: &str, m: String| Fail::error(format!("the scenario's {what}: {m}"));
    let truth = scenario
        .load_params()
        .map_err(|x| e("parameters", x.to_string()))?;
    let nominal = scenario
        .nominal_params(&truth)
        .map_err(|x| e("nominal parameters", x.to_string()))?;
    let plant = Plant13::new(kind, truth)?;
    let trim = plant.turn(scenario.turn.speed, scenario.turn.roll)?;
    let (believed, raised) =
        on_plant!(&plant, m => nominal_trim((kind, m), &nominal, scenario, &trim))
            .map_err(|x| e("believed turn", x.to_string()))?;
    Ok((raised.unwrap_or(nominal), believed))
}

/// Load a scenario file from the resources.
fn load_scenario(dir: &Path, file: &str) -> R<Scenario> {
    let text = read_resource(dir, file)?;
    Scenario::from_toml_str(&text, &dir.join(file).display().to_string(), Some(dir))
        .map_err(|e| Fail::error(e.to_string()))
}

/// The variable `vr` of `vars`, of type `ty`.
fn var_of<'a>(vars: &'a [Var], identifier: &str, vr: u32, ty: Ty) -> R<&'a Var> {
    match vars.get(vr as usize) {
        Some(v) if v.ty == ty => Ok(v),
        Some(v) => Err(Fail::error(format!(
            "value reference {vr} is `{}`, a {} variable, not a {}",
            v.name,
            v.ty.xml(),
            ty.xml()
        ))),
        None => Err(Fail::error(format!(
            "value reference {vr} is not a variable of {identifier} (it has 0..{})",
            vars.len().saturating_sub(1)
        ))),
    }
}

/// `v` may be set in `phase`.
fn check_settable(phase: Phase, v: &Var) -> R<()> {
    match v.causality {
        Causality::Input => Ok(()),
        Causality::Parameter if matches!(phase, Phase::Instantiated | Phase::Initialization) => {
            Ok(())
        }
        Causality::Parameter => Err(Fail::error(format!(
            "parameter `{}` is fixed: set it before fmi2ExitInitializationMode",
            v.name
        ))),
        _ => Err(Fail::error(format!(
            "`{}` is an {}: it cannot be set",
            v.name,
            v.causality.xml()
        ))),
    }
}

/// `v`'s value is known in `phase` (outputs and calculated parameters after
/// initialization).
fn require_values(phase: Phase, v: &Var) -> R<()> {
    let is_output = matches!(
        v.causality,
        Causality::Output | Causality::CalculatedParameter
    );
    if is_output && matches!(phase, Phase::Instantiated | Phase::Initialization) {
        return Err(Fail::error(format!(
            "`{}` is known after fmi2ExitInitializationMode",
            v.name
        )));
    }
    Ok(())
}

impl Instance {
    /// Read the configuration in `resources`, check the GUID, and make the
    /// instance with every variable at its start value.
    ///
    /// # Errors
    /// A missing or bad resource file, a GUID that is not this FMU's.
    pub fn new(name: &str, guid: &str, resources: &Path) -> R<Self> {
        let text = read_resource(resources, CONFIG_FILE)?;
        let config: FmuConfig = toml::from_str(&text)
            .map_err(|e| Fail::error(format!("{}: {e}", resources.join(CONFIG_FILE).display())))?;
        if config.guid != guid {
            return Err(Fail::error(format!(
                "GUID {guid} is not this FMU's: {} has {} (the modelDescription.xml and the binary's resources are from different FMUs)",
                config.model_identifier, config.guid
            )));
        }
        let kind = parse_model(&config.model)?;
        let (body, vars) = match config.kind {
            FmuKind::Plant => {
                let params_file = config
                    .params_file
                    .clone()
                    .unwrap_or_else(|| "bonci2017.toml".into());
                let vars = variables(FmuKind::Plant, (0.0, 0.0), None, &params_file);
                let mut reals = [0.0; 6];
                for (slot, p) in reals.iter_mut().zip(PLANT_REALS) {
                    if let Some(Start::Real(v)) = vars
                        .iter()
                        .find(|v| v.slot == Slot::Param(p))
                        .and_then(|v| v.start.clone())
                    {
                        *slot = v;
                    }
                }
                let body = Body::Plant(Box::new(PlantFmu {
                    kind,
                    reals,
                    start_turn: false,
                    params_file,
                    model: None,
                    st: PlantState {
                        t: 0.0,
                        x: SVector::zeros(),
                        pose: [0.0; 3],
                        u: [0.0; 2],
                        fallen: false,
                    },
                }));
                (body, vars)
            }
            FmuKind::Scenario => {
                let file = config
                    .scenario
                    .as_deref()
                    .ok_or_else(|| Fail::error(format!("{CONFIG_FILE}: no scenario file")))?;
                let scenario = load_scenario(resources, file)?;
                let (rtol, atol) = (scenario.run.rtol, scenario.run.atol);
                let vars = variables(FmuKind::Scenario, (rtol, atol), None, "");
                let body = Body::Scenario(Box::new(ScenarioFmu {
                    scenario,
                    kind,
                    rtol,
                    atol,
                    model: None,
                    law: None,
                    st: ScenarioState {
                        t: 0.0,
                        x: SVector::zeros(),
                        pose: [0.0; 3],
                        z: 0.0,
                        tau_prev: 0.0,
                        last_h: DEFAULT_PERIOD,
                        clamps: Clamps::default(),
                        steps_used: 0,
                        inputs: [0.0; 2],
                        active: false,
                        held: (None, 0.0),
                        fallen: false,
                    },
                }));
                (body, vars)
            }
            FmuKind::Controller => {
                let file = config
                    .scenario
                    .as_deref()
                    .ok_or_else(|| Fail::error(format!("{CONFIG_FILE}: no scenario file")))?;
                let scenario = load_scenario(resources, file)?;
                let cfile = config
                    .controller_file
                    .as_deref()
                    .ok_or_else(|| Fail::error(format!("{CONFIG_FILE}: no controller file")))?;
                let ctext = read_resource(resources, cfile)?;
                let settings = MpcSettings::from_toml_str(
                    &ctext,
                    &resources.join(cfile).display().to_string(),
                )
                .map_err(|e| Fail::error(e.to_string()))?;
                let (nominal, believed) = controller_belief(&scenario, kind)?;
                let x: [f64; NX] = believed.x.into();
                let vars = variables(FmuKind::Controller, (0.0, 0.0), Some(&x), "");
                let mut inputs = [0.0; NX + 3];
                inputs[..NX].copy_from_slice(&x);
                let body = Body::Controller(Box::new(ControllerFmu {
                    scenario,
                    kind,
                    choice: config.controller.unwrap_or(ControllerChoice::Mpc),
                    settings,
                    nominal,
                    believed,
                    controller: None,
                    period: DEFAULT_PERIOD,
                    t: 0.0,
                    samples: 0,
                    inputs,
                    command: Command::PASS,
                }));
                (body, vars)
            }
        };
        Ok(Self {
            name: name.to_string(),
            config,
            resources: resources.to_path_buf(),
            vars,
            phase: Phase::Instantiated,
            body,
            start_time: 0.0,
        })
    }

    fn var(&self, vr: u32, ty: Ty) -> R<&Var> {
        var_of(&self.vars, &self.config.model_identifier, vr, ty)
    }

    /// `fmi2SetupExperiment`: the start time.
    pub fn setup(&mut self, start_time: f64) -> R<()> {
        if self.phase != Phase::Instantiated {
            return Err(Fail::error(
                "fmi2SetupExperiment is allowed only after fmi2Instantiate or fmi2Reset",
            ));
        }
        if !start_time.is_finite() {
            return Err(Fail::error(format!(
                "start time {start_time} is not finite"
            )));
        }
        self.start_time = start_time;
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_init(&mut self) -> R<()> {
        if self.phase != Phase::Instantiated {
            return Err(Fail::error(
                "fmi2EnterInitializationMode is allowed only after fmi2Instantiate or fmi2Reset",
            ));
        }
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: build the model, solve the initial state.
    ///
    /// # Errors
    /// A parameter file that is missing or wrong, a steady turn that does not
    /// exist.
    pub fn exit_init(&mut self) -> R<()> {
        if self.phase != Phase::Initialization {
            return Err(Fail::error(
                "fmi2ExitInitializationMode is allowed only in initialization mode",
            ));
        }
        let t0 = self.start_time;
        match &mut self.body {
            Body::Plant(p) => {
                let text = read_resource(&self.resources, &p.params_file)?;
                let params = Params::from_toml_str(
                    &text,
                    &self.resources.join(&p.params_file).display().to_string(),
                )
                .map_err(|e| Fail::error(e.to_string()))?;
                let [v, phi, rtol, atol, h_max, fall] = p.reals;
                for (name, value) in [
                    ("rtol", rtol),
                    ("atol", atol),
                    ("h_max", h_max),
                    ("fall_angle", fall),
                ] {
                    if !(value.is_finite() && value > 0.0) {
                        return Err(Fail::error(format!(
                            "parameter `{name}` = {value} must be finite and positive"
                        )));
                    }
                }
                let model = Plant13::new(p.kind, params)?;
                let x = if p.start_turn {
                    model.turn(v, phi)?.x
                } else {
                    straight_running(model.params(), v, phi)
                };
                p.st.x = x;
                p.st.t = t0;
                p.st.pose = [0.0; 3];
                p.st.fallen = false;
                p.model = Some(model);
            }
            Body::Scenario(s) => {
                for (name, value) in [("rtol", s.rtol), ("atol", s.atol)] {
                    if !(value.is_finite() && value > 0.0) {
                        return Err(Fail::error(format!(
                            "parameter `{name}` = {value} must be finite and positive"
                        )));
                    }
                }
                let params = s
                    .scenario
                    .load_params()
                    .map_err(|e| Fail::error(e.to_string()))?;
                let model = Plant13::new(s.kind, params)?;
                let trim = model.turn(s.scenario.turn.speed, s.scenario.turn.roll)?;
                s.law = Some(PlantLaw {
                    rider: s.scenario.rider(trim.reference()),
                    lock: s.scenario.steering_lock(),
                    brake: s.scenario.brake_profile(),
                    t0,
                    z0: 0.0,
                    trw_cmd: None,
                    tau_add: 0.0,
                    wheels0: None,
                });
                s.st.t = t0;
                s.st.x = trim.x;
                s.st.pose = [0.0; 3];
                s.st.z = 0.0;
                s.st.fallen = false;
                s.model = Some(model);
            }
            Body::Controller(c) => {
                let kind = match c.choice {
                    ControllerChoice::Mpc => ControllerKind::Mpc(c.settings.clone()),
                    ControllerChoice::Lqr => {
                        ControllerKind::Lqr(c.settings.clone(), Schedule::Fixed)
                    }
                    ControllerChoice::LqrScheduled => {
                        ControllerKind::Lqr(c.settings.clone(), Schedule::EveryStep)
                    }
                };
                let mut ctrl = kind.build();
                let period = ctrl.period().unwrap_or(DEFAULT_PERIOD);
                if !(period.is_finite() && period >= 1e-4) {
                    return Err(Fail::error(format!(
                        "control period must be at least 1e-4 s, got {period:e} s"
                    )));
                }
                let ctx = LoopContext {
                    plant: c.kind,
                    params: &c.nominal,
                    trim: &c.believed,
                    scenario: &c.scenario,
                    period,
                    sensors: None,
                    gyro_calibration: None,
                    readings_from: 0.0,
                };
                ctrl.reset(&ctx)
                    .map_err(|e| Fail::error(format!("controller {}: reset: {e}", ctrl.name())))?;
                c.controller = Some(ctrl);
                c.period = period;
                c.t = t0;
                c.samples = 0;
                c.command = Command::PASS;
            }
        }
        self.phase = Phase::Stepping;
        Ok(())
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> R<()> {
        if !matches!(self.phase, Phase::Stepping) {
            return Err(Fail::error(
                "fmi2Terminate is allowed only after initialization",
            ));
        }
        self.phase = Phase::Terminated;
        Ok(())
    }

    /// Set a Real.
    pub fn set_real(&mut self, vr: u32, value: f64) -> R<()> {
        let Self {
            vars,
            config,
            body,
            phase,
            ..
        } = self;
        let v = var_of(vars, &config.model_identifier, vr, Ty::Real)?;
        check_settable(*phase, v)?;
        if !value.is_finite() {
            return Err(Fail::error(format!(
                "`{}` = {value}: not a finite number (value not set)",
                v.name
            )));
        }
        if let Some((lo, hi)) = v.range
            && !(lo..=hi).contains(&value)
        {
            return Err(Fail::error(format!(
                "`{}` = {value:e} is outside [{lo:e}, {hi:e}] (value not set)",
                v.name
            )));
        }
        match (body, v.slot) {
            (Body::Plant(p), Slot::Input(i)) => p.st.u[i] = value,
            (Body::Plant(p), Slot::Param(q)) => {
                let i = PLANT_REALS
                    .iter()
                    .position(|x| *x == q)
                    .expect("a plant parameter");
                p.reals[i] = value;
            }
            (Body::Scenario(s), Slot::Input(i)) => s.st.inputs[i] = value,
            (Body::Scenario(s), Slot::Param(Param::Rtol)) => s.rtol = value,
            (Body::Scenario(s), Slot::Param(Param::Atol)) => s.atol = value,
            (Body::Controller(c), Slot::State(i)) => c.inputs[i] = value,
            (Body::Controller(c), Slot::RiderIntegrator) => c.inputs[NX] = value,
            (Body::Controller(c), Slot::BrakeDemand) => c.inputs[NX + 1] = value,
            (Body::Controller(c), Slot::TauRider) => c.inputs[NX + 2] = value,
            _ => return Err(Fail::error(format!("`{}` cannot be set", v.name))),
        }
        Ok(())
    }

    /// Set an Integer (there are no Integer inputs or parameters).
    pub fn set_integer(&mut self, vr: u32, _value: i32) -> R<()> {
        let v = self.var(vr, Ty::Integer)?;
        check_settable(self.phase, v)?;
        Err(Fail::error(format!("`{}` cannot be set", v.name)))
    }

    /// Set a Boolean.
    pub fn set_boolean(&mut self, vr: u32, value: bool) -> R<()> {
        let Self {
            vars,
            config,
            body,
            phase,
            ..
        } = self;
        let v = var_of(vars, &config.model_identifier, vr, Ty::Boolean)?;
        check_settable(*phase, v)?;
        match (body, v.slot) {
            (Body::Plant(p), Slot::Param(Param::StartTurn)) => p.start_turn = value,
            (Body::Scenario(s), Slot::BoolInput(0)) => s.st.active = value,
            _ => return Err(Fail::error(format!("`{}` cannot be set", v.name))),
        }
        Ok(())
    }

    /// Set a String.
    pub fn set_string(&mut self, vr: u32, value: &str) -> R<()> {
        let Self {
            vars,
            config,
            body,
            phase,
            ..
        } = self;
        let v = var_of(vars, &config.model_identifier, vr, Ty::String)?;
        check_settable(*phase, v)?;
        match (body, v.slot) {
            (Body::Plant(p), Slot::Param(Param::ParamsFile)) => {
                if value.is_empty() || value.contains("..") || value.starts_with('/') {
                    return Err(Fail::error(format!(
                        "params_file `{value}` must name a file in the FMU's resources/"
                    )));
                }
                p.params_file = value.to_string();
            }
            _ => return Err(Fail::error(format!("`{}` cannot be set", v.name))),
        }
        Ok(())
    }

    /// Check the value references `vrs` of type `ty` before a get: each
    /// known in this phase; a controller's command computed if an output is
    /// read at a sample instant (not a parameter: `period` is read before the
    /// inputs are set). Whether a signal or an applied input is among them.
    fn before_get(&mut self, vrs: &[u32], ty: Ty) -> R<bool> {
        let (mut output, mut derived) = (false, false);
        for &vr in vrs {
            let v = self.var(vr, ty)?;
            require_values(self.phase, v)?;
            output |= v.causality == Causality::Output;
            derived |= matches!(v.slot, Slot::Signal(_) | Slot::Applied(_));
        }
        if let Body::Controller(c) = &mut self.body
            && output
        {
            c.sample_if_due()?;
        }
        Ok(derived)
    }

    /// Get Reals.
    pub fn get_reals(&mut self, vrs: &[u32], out: &mut [f64]) -> R<()> {
        // The signals (and the scenario's applied inputs) only when read.
        let cache = if self.before_get(vrs, Ty::Real)? {
            self.outputs()
        } else {
            None
        };
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = self.real_of(&self.vars[vr as usize], cache.as_ref());
        }
        Ok(())
    }

    /// Get Integers.
    pub fn get_integers(&mut self, vrs: &[u32], out: &mut [i32]) -> R<()> {
        self.before_get(vrs, Ty::Integer)?;
        let n = |k: usize| i32::try_from(k).unwrap_or(i32::MAX);
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = match (&self.body, self.vars[vr as usize].slot) {
                (Body::Scenario(s), Slot::Clamp(0)) => n(s.st.clamps.brake),
                (Body::Scenario(s), Slot::Clamp(1)) => n(s.st.clamps.tau_add),
                (Body::Scenario(s), Slot::Clamp(2)) => n(s.st.clamps.tau_add_rate),
                (Body::Controller(c), Slot::Iterations) => c
                    .command
                    .solver
                    .map_or(0, |r| i32::try_from(r.iterations).unwrap_or(i32::MAX)),
                _ => 0,
            };
        }
        Ok(())
    }

    /// Get Booleans.
    pub fn get_booleans(&mut self, vrs: &[u32], out: &mut [bool]) -> R<()> {
        self.before_get(vrs, Ty::Boolean)?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = match (&self.body, self.vars[vr as usize].slot) {
                (Body::Plant(p), Slot::Fallen) => p.st.fallen,
                (Body::Plant(p), Slot::Param(Param::StartTurn)) => p.start_turn,
                (Body::Scenario(s), Slot::Fallen) => s.st.fallen,
                (Body::Scenario(s), Slot::BoolInput(0)) => s.st.active,
                (Body::Controller(c), Slot::CommandActive) => c.command.trw.is_some(),
                (Body::Controller(c), Slot::Fallback) => {
                    c.command.solver.is_some_and(|r| r.fallback)
                }
                _ => false,
            };
        }
        Ok(())
    }

    /// Get a String.
    pub fn get_string(&mut self, vr: u32) -> R<String> {
        let v = self.var(vr, Ty::String)?;
        match (&self.body, v.slot) {
            (Body::Plant(p), Slot::Param(Param::ParamsFile)) => Ok(p.params_file.clone()),
            _ => Ok(String::new()),
        }
    }

    /// The applied inputs and the signals at the current state (plants).
    fn outputs(&mut self) -> Option<(SVector<f64, NU>, Vec<f64>)> {
        match &mut self.body {
            Body::Plant(p) => {
                let m = p.model.as_ref()?;
                let u = SVector::<f64, NU>::from(p.st.u);
                Some((u, m.signals(&p.st.x, &u)))
            }
            Body::Scenario(s) => {
                let u = s.applied()?;
                let m = s.model.as_ref()?;
                Some((u, m.signals(&s.st.x, &u)))
            }
            Body::Controller(_) => None,
        }
    }

    fn real_of(&self, v: &Var, cache: Option<&(SVector<f64, NU>, Vec<f64>)>) -> f64 {
        let sig = |i: usize| cache.map_or(f64::NAN, |c| c.1[i]);
        match (&self.body, v.slot) {
            (Body::Plant(p), Slot::State(i)) => p.st.x[i],
            (Body::Plant(p), Slot::Pose(i)) => p.st.pose[i],
            (Body::Plant(_), Slot::Signal(i)) => sig(i),
            (Body::Plant(p), Slot::Input(i)) => p.st.u[i],
            (Body::Plant(p), Slot::Param(q)) => {
                let i = PLANT_REALS.iter().position(|x| *x == q).unwrap_or(0);
                p.reals[i]
            }
            (Body::Scenario(s), Slot::State(i)) => s.st.x[i],
            (Body::Scenario(s), Slot::Pose(i)) => s.st.pose[i],
            (Body::Scenario(_), Slot::Signal(i)) => sig(i),
            (Body::Scenario(_), Slot::Applied(i)) => cache.map_or(f64::NAN, |c| c.0[i]),
            (Body::Scenario(s), Slot::Input(i)) => s.st.inputs[i],
            (Body::Scenario(s), Slot::Param(Param::Rtol)) => s.rtol,
            (Body::Scenario(s), Slot::Param(Param::Atol)) => s.atol,
            (Body::Scenario(s), Slot::RiderIntegrator) => s.st.z,
            (Body::Scenario(s), Slot::BrakeDemand) => {
                s.law.as_ref().map_or(0.0, |l| l.brake.demand(s.st.t))
            }
            (Body::Scenario(s), Slot::TauRider) => s
                .law
                .as_ref()
                .map_or(0.0, |l| l.rider.torque(&s.st.x, s.st.z)),
            (Body::Controller(c), Slot::State(i)) => c.inputs[i],
            (Body::Controller(c), Slot::RiderIntegrator) => c.inputs[NX],
            (Body::Controller(c), Slot::BrakeDemand) => c.inputs[NX + 1],
            (Body::Controller(c), Slot::TauRider) => c.inputs[NX + 2],
            (Body::Controller(c), Slot::Command(0)) => c.command.trw.unwrap_or(0.0),
            (Body::Controller(c), Slot::Command(1)) => c.command.tau_add,
            (Body::Controller(c), Slot::Param(Param::Period)) => c.period,
            _ => f64::NAN,
        }
    }

    /// The bike fell (plants; never for a controller).
    pub fn fallen(&self) -> bool {
        match &self.body {
            Body::Plant(p) => p.st.fallen,
            Body::Scenario(s) => s.st.fallen,
            Body::Controller(_) => false,
        }
    }

    /// The time the instance is at (s).
    pub fn time(&self) -> f64 {
        match &self.body {
            Body::Plant(p) => p.st.t,
            Body::Scenario(s) => s.st.t,
            Body::Controller(c) => c.t,
        }
    }

    /// `fmi2DoStep` from `t` over `h`. A fall ends the step early with
    /// `fmi2Discard`; the time is then the fall's.
    ///
    /// # Errors
    /// Not stepping, `t` is not the instance's time, `h` not positive, a step
    /// after a fall, an integration that fails.
    pub fn do_step(&mut self, t: f64, h: f64) -> R<()> {
        if self.phase != Phase::Stepping {
            return Err(Fail::error(
                "fmi2DoStep is allowed only after fmi2ExitInitializationMode and before fmi2Terminate",
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(Fail::error(format!(
                "communication step size {h} must be finite and positive"
            )));
        }
        if self.fallen() {
            return Err(Fail::error(format!(
                "the bike fell at t = {} s: no step after a fall (restore a saved FMU state, or reset)",
                self.time()
            )));
        }
        // The host's time, if it is the instance's to a thousandth of a step
        // (a host that counts k h rather than adding h drifts by rounding).
        let now = self.time();
        if !(t.is_finite() && (t - now).abs() <= 1e-3 * h) {
            return Err(Fail::error(format!(
                "communication point {t} is not the FMU's time {now} (restore a saved FMU state to go back)"
            )));
        }
        match &mut self.body {
            Body::Plant(p) => p.st.t = t,
            Body::Scenario(s) => s.st.t = t,
            Body::Controller(c) => c.t = t,
        }
        match &mut self.body {
            Body::Plant(p) => p.step(h),
            Body::Scenario(s) => s.step(h),
            Body::Controller(c) => c.step(h),
        }
    }

    /// `fmi2Reset`: back to the instantiated state with start values.
    pub fn reset(&mut self) -> R<()> {
        let fresh = Instance::new(
            &self.name,
            &self.config.guid.clone(),
            &self.resources.clone(),
        )?;
        *self = fresh;
        Ok(())
    }

    /// `fmi2GetFMUstate`.
    pub fn save(&self) -> R<Saved> {
        match &self.body {
            Body::Plant(p) => Ok(Saved::Plant(p.st.clone())),
            Body::Scenario(s) => Ok(Saved::Scenario(s.st.clone())),
            Body::Controller(_) => Err(Fail::error(
                "the controller FMU cannot get or set its state (canGetAndSetFMUstate = false)",
            )),
        }
    }

    /// `fmi2SetFMUstate`.
    pub fn restore(&mut self, saved: &Saved) -> R<()> {
        if self.phase != Phase::Stepping {
            return Err(Fail::error(
                "fmi2SetFMUstate is allowed only while stepping",
            ));
        }
        match (&mut self.body, saved) {
            (Body::Plant(p), Saved::Plant(s)) => p.st = s.clone(),
            (Body::Scenario(p), Saved::Scenario(s)) => p.st = s.clone(),
            _ => return Err(Fail::error("the FMU state is of another kind of FMU")),
        }
        Ok(())
    }
}

impl PlantFmu {
    fn step(&mut self, h: f64) -> R<()> {
        let model = self
            .model
            .as_ref()
            .ok_or_else(|| Fail::error("not initialized"))?;
        let [_, _, rtol, atol, h_max, fall] = self.reals;
        let settings = step_settings(rtol, atol, h_max, h, fall, 500_000, 1e-9);
        let u = ConstantInput(SVector::<f64, NU>::from(self.st.u));
        let t0 = self.st.t;
        let end = integrate(model, (&self.st.x, self.st.pose), &u, &settings, t0)?;
        self.st.x = end.x;
        self.st.pose = end.pose;
        end_step((&mut self.st.t, &mut self.st.fallen), t0, h, end.fell)
    }
}

impl ScenarioFmu {
    /// Set the law to the command of the next step with the inputs as they
    /// are now (the loop's rules applied, the clamps counted into `clamps`);
    /// after a fall, the command held over the step that fell. The law's
    /// command and start are derived from the state: not part of it.
    fn prepare_law(&mut self, h: f64, clamps: &mut Clamps) -> R<()> {
        let law = self
            .law
            .as_mut()
            .ok_or_else(|| Fail::error("not initialized"))?;
        let (trw, tau) = if self.st.fallen {
            self.st.held
        } else {
            let cmd = Command {
                trw: self.st.active.then_some(self.st.inputs[0]),
                tau_add: self.st.inputs[1],
                solver: None,
            };
            let act = self.scenario.actuators;
            let demand = law.brake.demand(self.st.t);
            enforce(
                &cmd,
                demand,
                self.st.tau_prev,
                (act.tau_add_max, act.tau_add_rate_max * h),
                clamps,
            )
        };
        law.trw_cmd = trw;
        law.tau_add = tau;
        law.t0 = self.st.t;
        law.z0 = self.st.z;
        Ok(())
    }

    /// The plant's inputs now (what the next step starts with).
    fn applied(&mut self) -> Option<SVector<f64, NU>> {
        self.prepare_law(self.st.last_h, &mut Clamps::default())
            .ok()?;
        let law = self.law.as_ref()?;
        Some(law.input(0.0, &self.st.x, &[self.st.z]))
    }

    fn step(&mut self, h: f64) -> R<()> {
        let mut clamps = self.st.clamps;
        self.prepare_law(h, &mut clamps)?;
        let (Some(model), Some(law)) = (self.model.as_ref(), self.law.as_ref()) else {
            return Err(Fail::error("not initialized"));
        };
        let run = &self.scenario.run;
        let settings = step_settings(
            self.rtol,
            self.atol,
            run.h_max,
            h,
            run.fall_angle,
            run.max_steps.saturating_sub(self.st.steps_used).max(1),
            run.min_step,
        );
        let t0 = self.st.t;
        let end = integrate(model, (&self.st.x, self.st.pose), law, &settings, t0)?;
        self.st.steps_used += end.steps;
        self.st.clamps = clamps;
        self.st.tau_prev = law.tau_add;
        self.st.held = (law.trw_cmd, law.tau_add);
        self.st.last_h = h;
        self.st.x = end.x;
        self.st.pose = end.pose;
        self.st.z = end.z[0];
        // After a fall, the outputs are those of the command held over this
        // step, at the fall (the closed loop's last sample).
        end_step((&mut self.st.t, &mut self.st.fallen), t0, h, end.fell)
    }
}

impl ControllerFmu {
    fn due(&self) -> bool {
        let next = self.samples as f64 * self.period;
        self.t >= next - 1e-6 * self.period
    }

    /// Compute the command if a sample is due now, from the inputs as they are.
    fn sample_if_due(&mut self) -> R<()> {
        if self.controller.is_none() || !self.due() {
            return Ok(());
        }
        let x = SVector::<f64, NX>::from_column_slice(&self.inputs[..NX]);
        let obs = Observation {
            t: self.t,
            estimate: Estimate::exact(x, self.inputs[NX]),
            readings: &[],
            brake_demand: self.inputs[NX + 1],
            tau_rider: Some(self.inputs[NX + 2]),
        };
        let ctrl = self.controller.as_mut().expect("checked");
        let cmd = ctrl.step(&obs).map_err(|e| {
            Fail::error(format!(
                "controller {} at t = {} s: {e}",
                ctrl.name(),
                self.t
            ))
        })?;
        for (what, value) in [("trw", cmd.trw.unwrap_or(0.0)), ("tau_add", cmd.tau_add)] {
            if !value.is_finite() {
                return Err(Fail::error(format!(
                    "controller {} at t = {} s: {what} = {value}",
                    ctrl.name(),
                    self.t
                )));
            }
        }
        self.command = cmd;
        self.samples += 1;
        Ok(())
    }

    fn step(&mut self, h: f64) -> R<()> {
        let end = self.t + h;
        // Every sample instant in [t, t + h), with the inputs held.
        loop {
            self.sample_if_due()?;
            let next = self.samples as f64 * self.period;
            if next >= end - 1e-6 * self.period {
                break;
            }
            self.t = next;
        }
        self.t = end;
        Ok(())
    }
}

impl Saved {
    const MAGIC: &'static [u8; 8] = b"MDYNFMU1";

    /// The state as bytes: every number by its bits (restored bit for bit).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w: Vec<u64> = Vec::new();
        let f = |w: &mut Vec<u64>, v: f64| w.push(v.to_bits());
        let (tag, st_x, pose) = match self {
            Saved::Plant(s) => (1u8, s.x, s.pose),
            Saved::Scenario(s) => (2u8, s.x, s.pose),
        };
        st_x.iter().for_each(|v| f(&mut w, *v));
        pose.iter().for_each(|v| f(&mut w, *v));
        match self {
            Saved::Plant(s) => {
                f(&mut w, s.t);
                s.u.iter().for_each(|v| f(&mut w, *v));
                w.push(u64::from(s.fallen));
            }
            Saved::Scenario(s) => {
                for v in [
                    s.t,
                    s.z,
                    s.tau_prev,
                    s.last_h,
                    s.inputs[0],
                    s.inputs[1],
                    s.held.0.unwrap_or(0.0),
                    s.held.1,
                ] {
                    f(&mut w, v);
                }
                for k in [
                    s.clamps.brake,
                    s.clamps.tau_add,
                    s.clamps.tau_add_rate,
                    s.steps_used,
                ] {
                    w.push(k as u64);
                }
                w.push(u64::from(s.active));
                w.push(u64::from(s.held.0.is_some()));
                w.push(u64::from(s.fallen));
            }
        }
        let mut out = Self::MAGIC.to_vec();
        out.push(tag);
        for v in w {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Read [`Saved::to_bytes`].
    ///
    /// # Errors
    /// Bytes that are not a saved state of this FMU kind.
    pub fn from_bytes(b: &[u8]) -> R<Self> {
        let bad = || {
            Fail::error("the serialized FMU state is not one of this FMU (wrong header or size)")
        };
        if b.len() < 9 || &b[..8] != Self::MAGIC || !(b.len() - 9).is_multiple_of(8) {
            return Err(bad());
        }
        let w: Vec<u64> = b[9..]
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        let r = |i: usize| f64::from_bits(w[i]);
        let need = match b[8] {
            1 => NX + 3 + 1 + 2 + 1,
            2 => NX + 3 + 8 + 4 + 3,
            _ => return Err(bad()),
        };
        if w.len() != need {
            return Err(bad());
        }
        let x = SVector::<f64, NX>::from_fn(|i, _| r(i));
        let pose = [r(NX), r(NX + 1), r(NX + 2)];
        let k = NX + 3;
        Ok(match b[8] {
            1 => Saved::Plant(PlantState {
                t: r(k),
                x,
                pose,
                u: [r(k + 1), r(k + 2)],
                fallen: w[k + 3] != 0,
            }),
            _ => {
                let n = |i: usize| w[k + 8 + i] as usize;
                let flag = |i: usize| w[k + 12 + i] != 0;
                Saved::Scenario(ScenarioState {
                    t: r(k),
                    x,
                    pose,
                    z: r(k + 1),
                    tau_prev: r(k + 2),
                    last_h: r(k + 3),
                    inputs: [r(k + 4), r(k + 5)],
                    held: (flag(1).then(|| r(k + 6)), r(k + 7)),
                    clamps: Clamps {
                        brake: n(0),
                        tau_add: n(1),
                        tau_add_rate: n(2),
                    },
                    steps_used: n(3),
                    active: flag(0),
                    fallen: flag(2),
                })
            }
        })
    }
}
