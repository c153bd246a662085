//! The variables of each FMU: names, types, causality, units, start values, and
//! where each value lives in an instance ([`Slot`]). The value reference of a
//! variable is its index in the list of its FMU kind, one numbering across the
//! four types; `modelDescription.xml` is written from the same list.

use crate::config::FmuKind;
use motodyn_model::models::SIGNAL_NAMES;
use motodyn_model::state::{INPUT_NAMES, NX, POSE_NAMES, POSE_UNITS, STATE_NAMES, STATE_UNITS};

/// An FMI 2.0 base type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer`.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`.
    String,
}

impl Ty {
    /// The element name in `modelDescription.xml`.
    pub fn xml(self) -> &'static str {
        match self {
            Ty::Real => "Real",
            Ty::Integer => "Integer",
            Ty::Boolean => "Boolean",
            Ty::String => "String",
        }
    }
}

/// What a variable is to the importing tool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set before initialization (`variability = "fixed"`, `initial = "exact"`).
    Parameter,
    /// Computed at initialization (`variability = "fixed"`, `initial = "calculated"`).
    CalculatedParameter,
    /// Set by the host between steps.
    Input,
    /// Read by the host.
    Output,
}

impl Causality {
    /// The attribute value.
    pub fn xml(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// A start value.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// Real.
    Real(f64),
    /// Integer.
    Integer(i32),
    /// Boolean.
    Boolean(bool),
    /// String.
    String(String),
}

/// The parameters an FMU may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Param {
    /// Initial forward speed (m/s).
    StartSpeed,
    /// Initial roll (rad).
    StartRoll,
    /// Start in the steady turn at that speed and roll (else straight running).
    StartTurn,
    /// Integrator relative tolerance.
    Rtol,
    /// Integrator absolute tolerance.
    Atol,
    /// Largest integrator step (s).
    HMax,
    /// The fall angle (rad).
    FallAngle,
    /// The parameter file in `resources/`.
    ParamsFile,
    /// The control period (s, calculated).
    Period,
}

/// Where a variable's value is in an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// Plant state `i` (or, for the controller, its input `i`).
    State(usize),
    /// Pose `i` (`psi`, `X`, `Y`).
    Pose(usize),
    /// Derived signal `i` ([`SIGNAL_NAMES`]).
    Signal(usize),
    /// The input applied to the plant, `tau` or `Trw` (scenario form).
    Applied(usize),
    /// The bike fell.
    Fallen,
    /// Real input `i` of the FMU.
    Input(usize),
    /// Boolean input `i`.
    BoolInput(usize),
    /// A parameter.
    Param(Param),
    /// The rider's integral of the roll error (rad s).
    RiderIntegrator,
    /// The rider's brake demand (N m).
    BrakeDemand,
    /// The rider's steering torque (N m).
    TauRider,
    /// Clamp counter `i` (brake, tau_add, tau_add rate).
    Clamp(usize),
    /// Controller output `i`: trw_cmd, tau_add (Real).
    Command(usize),
    /// The controller's brake command is active (else the rider's demand passes).
    CommandActive,
    /// The solver's iterations at the last step.
    Iterations,
    /// The controller used its fallback at the last step.
    Fallback,
}

/// One variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    /// Name (the CSV column name of `motodyn simulate` where there is one).
    pub name: String,
    /// Type.
    pub ty: Ty,
    /// Causality.
    pub causality: Causality,
    /// Unit (FMI unit name), if any.
    pub unit: Option<&'static str>,
    /// Start value (parameters and inputs).
    pub start: Option<Start>,
    /// Smallest and largest allowed value (inputs).
    pub range: Option<(f64, f64)>,
    /// One line.
    pub description: String,
    /// Where the value lives.
    pub slot: Slot,
    /// The output changes at once with an input (direct feedthrough).
    pub feedthrough: bool,
}

/// The FMI unit name of a motodyn unit.
pub fn fmi_unit(unit: &str) -> Option<&'static str> {
    match unit {
        "rad" => Some("rad"),
        "rad/s" => Some("rad/s"),
        "m/s" => Some("m/s"),
        "m" => Some("m"),
        "N" => Some("N"),
        "N m" => Some("N.m"),
        "s" => Some("s"),
        "rad s" => Some("rad.s"),
        _ => None,
    }
}

/// Every unit used, with its SI base-unit exponents (kg, m, s, rad).
pub const UNITS: [(&str, [i32; 4]); 8] = [
    ("rad", [0, 0, 0, 1]),
    ("rad/s", [0, 0, -1, 1]),
    ("rad.s", [0, 0, 1, 1]),
    ("m/s", [0, 1, -1, 0]),
    ("m", [0, 1, 0, 0]),
    ("N", [1, 1, -2, 0]),
    ("N.m", [1, 2, -2, 0]),
    ("s", [0, 0, 1, 0]),
];

/// The unit of a derived signal (as `motodyn simulate`'s CSV header).
fn signal_unit(name: &str) -> Option<&'static str> {
    if name.starts_with("lambda") || name.starts_with("sigma") || name.starts_with("util") {
        None
    } else if name.starts_with("x_contact") {
        Some("m/s")
    } else {
        Some("rad")
    }
}

/// The largest |torque| an input accepts (N m): far beyond any actuator, so
/// that only a value that is certainly wrong is refused.
pub const TORQUE_LIMIT: f64 = 1e5;

struct Builder(Vec<Var>);

impl Builder {
    fn push(
        &mut self,
        name: &str,
        ty: Ty,
        causality: Causality,
        slot: Slot,
        description: &str,
    ) -> &mut Var {
        self.0.push(Var {
            name: name.to_string(),
            ty,
            causality,
            unit: None,
            start: None,
            range: None,
            description: description.to_string(),
            slot,
            feedthrough: false,
        });
        self.0.last_mut().expect("just pushed")
    }

    fn real_param(
        &mut self,
        name: &str,
        p: Param,
        start: f64,
        unit: Option<&'static str>,
        description: &str,
    ) {
        let v = self.push(
            name,
            Ty::Real,
            Causality::Parameter,
            Slot::Param(p),
            description,
        );
        v.start = Some(Start::Real(start));
        v.unit = unit;
    }

    fn torque_input(&mut self, name: &str, i: usize, description: &str) {
        let v = self.push(
            name,
            Ty::Real,
            Causality::Input,
            Slot::Input(i),
            description,
        );
        v.start = Some(Start::Real(0.0));
        v.unit = Some("N.m");
        v.range = Some((-TORQUE_LIMIT, TORQUE_LIMIT));
    }

    fn plant_outputs(&mut self) {
        for (i, (n, u)) in STATE_NAMES.iter().zip(STATE_UNITS).enumerate() {
            let v = self.push(
                n,
                Ty::Real,
                Causality::Output,
                Slot::State(i),
                &format!("state {n}"),
            );
            v.unit = fmi_unit(u);
        }
        for (i, (n, u)) in POSE_NAMES.iter().zip(POSE_UNITS).enumerate() {
            let v = self.push(
                n,
                Ty::Real,
                Causality::Output,
                Slot::Pose(i),
                &format!("pose {n} (yaw, position of A)"),
            );
            v.unit = fmi_unit(u);
        }
    }

    fn signals(&mut self) {
        for (i, n) in SIGNAL_NAMES.iter().enumerate() {
            let v = self.push(
                n,
                Ty::Real,
                Causality::Output,
                Slot::Signal(i),
                &format!("tyre signal {n}"),
            );
            v.unit = signal_unit(n);
        }
    }

    fn fallen(&mut self) {
        self.push(
            "fallen",
            Ty::Boolean,
            Causality::Output,
            Slot::Fallen,
            "|phi| reached the fall angle (the step that found it returned fmi2Discard)",
        );
    }
}

/// The variables of an FMU kind, in value-reference order. `scenario_rtol_atol`
/// are the scenario's tolerances (the start values of the scenario form's
/// `rtol`, `atol`); `trim` the controller's believed steady turn (the start
/// values of its state inputs); `params_file` the plant form's default
/// parameter file.
pub fn variables(
    kind: FmuKind,
    scenario_rtol_atol: (f64, f64),
    trim: Option<&[f64; NX]>,
    params_file: &str,
) -> Vec<Var> {
    let mut b = Builder(Vec::new());
    match kind {
        FmuKind::Plant => {
            b.torque_input(INPUT_NAMES[0], 0, "steering torque (N m)");
            b.torque_input(INPUT_NAMES[1], 1, "rear wheel torque (N m), < 0 brakes");
            b.real_param(
                "start_speed",
                Param::StartSpeed,
                30.0,
                Some("m/s"),
                "initial forward speed x1",
            );
            b.real_param(
                "start_roll",
                Param::StartRoll,
                0.0,
                Some("rad"),
                "initial roll phi",
            );
            let v = b.push(
                "start_turn",
                Ty::Boolean,
                Causality::Parameter,
                Slot::Param(Param::StartTurn),
                "start in the steady turn at start_speed and start_roll (solved at initialization); else straight running with the wheels rolling",
            );
            v.start = Some(Start::Boolean(false));
            b.real_param(
                "rtol",
                Param::Rtol,
                1e-8,
                None,
                "Dormand-Prince relative tolerance",
            );
            b.real_param(
                "atol",
                Param::Atol,
                1e-8,
                None,
                "Dormand-Prince absolute tolerance",
            );
            b.real_param(
                "h_max",
                Param::HMax,
                0.02,
                Some("s"),
                "largest integrator step (also at most the communication step)",
            );
            b.real_param(
                "fall_angle",
                Param::FallAngle,
                89f64.to_radians(),
                Some("rad"),
                "|phi| at which the bike has fallen",
            );
            let v = b.push(
                "params_file",
                Ty::String,
                Causality::Parameter,
                Slot::Param(Param::ParamsFile),
                "the parameter file (TOML) in the FMU's resources/",
            );
            v.start = Some(Start::String(params_file.into()));
            b.plant_outputs();
            b.signals();
            b.fallen();
        }
        FmuKind::Scenario => {
            b.torque_input(
                "trw_cmd",
                0,
                "the controller's rear torque command (N m, <= 0), used when trw_cmd_active",
            );
            let v = b.push(
                "trw_cmd_active",
                Ty::Boolean,
                Causality::Input,
                Slot::BoolInput(0),
                "the brake command is used; false: the rider's demand passes unchanged",
            );
            v.start = Some(Start::Boolean(false));
            b.torque_input("tau_add", 1, "the controller's added steering torque (N m)");
            b.real_param(
                "rtol",
                Param::Rtol,
                scenario_rtol_atol.0,
                None,
                "Dormand-Prince relative tolerance",
            );
            b.real_param(
                "atol",
                Param::Atol,
                scenario_rtol_atol.1,
                None,
                "Dormand-Prince absolute tolerance",
            );
            b.plant_outputs();
            for (i, n) in INPUT_NAMES.iter().enumerate() {
                let v = b.push(n, Ty::Real, Causality::Output, Slot::Applied(i), &format!("{n} applied to the plant now (the loop's rules and the wheel-lock guard applied)"));
                v.unit = Some("N.m");
                v.feedthrough = true;
            }
            b.signals();
            b.fallen();
            let v = b.push(
                "rider_int_phi",
                Ty::Real,
                Causality::Output,
                Slot::RiderIntegrator,
                "the rider's integral of the roll error",
            );
            v.unit = Some("rad.s");
            let v = b.push(
                "trw_demand",
                Ty::Real,
                Causality::Output,
                Slot::BrakeDemand,
                "the rider's rear brake demand now, before the guard",
            );
            v.unit = Some("N.m");
            let v = b.push(
                "tau_rider",
                Ty::Real,
                Causality::Output,
                Slot::TauRider,
                "the rider's steering torque now (without the lock and tau_add)",
            );
            v.unit = Some("N.m");
            for (i, n) in ["clamps_brake", "clamps_tau_add", "clamps_tau_add_rate"]
                .iter()
                .enumerate()
            {
                b.push(
                    n,
                    Ty::Integer,
                    Causality::Output,
                    Slot::Clamp(i),
                    "commands the loop's rules clamped so far",
                );
            }
        }
        FmuKind::Controller => {
            for (i, (n, u)) in STATE_NAMES.iter().zip(STATE_UNITS).enumerate() {
                let v = b.push(
                    n,
                    Ty::Real,
                    Causality::Input,
                    Slot::State(i),
                    &format!("measured or estimated state {n}"),
                );
                v.unit = fmi_unit(u);
                v.start = Some(Start::Real(trim.map_or(0.0, |x| x[i])));
                v.range = Some((-1e9, 1e9));
            }
            let v = b.push(
                "rider_int_phi",
                Ty::Real,
                Causality::Input,
                Slot::RiderIntegrator,
                "the rider's integral of the roll error",
            );
            v.unit = Some("rad.s");
            v.start = Some(Start::Real(0.0));
            v.range = Some((-1e9, 1e9));
            let v = b.push(
                "trw_demand",
                Ty::Real,
                Causality::Input,
                Slot::BrakeDemand,
                "the rider's rear brake demand (N m, <= 0)",
            );
            v.unit = Some("N.m");
            v.start = Some(Start::Real(0.0));
            v.range = Some((-TORQUE_LIMIT, TORQUE_LIMIT));
            let v = b.push(
                "tau_rider",
                Ty::Real,
                Causality::Input,
                Slot::TauRider,
                "the rider's steering torque",
            );
            v.unit = Some("N.m");
            v.start = Some(Start::Real(0.0));
            v.range = Some((-TORQUE_LIMIT, TORQUE_LIMIT));
            for (i, n) in ["trw_cmd", "tau_add"].iter().enumerate() {
                let v = b.push(
                    n,
                    Ty::Real,
                    Causality::Output,
                    Slot::Command(i),
                    if i == 0 {
                        "rear torque command (N m, <= 0), held over the period"
                    } else {
                        "added steering torque (N m), held over the period"
                    },
                );
                v.unit = Some("N.m");
                v.feedthrough = true;
            }
            let v = b.push(
                "trw_cmd_active",
                Ty::Boolean,
                Causality::Output,
                Slot::CommandActive,
                "the brake command is used (false: the rider's demand passes)",
            );
            v.feedthrough = true;
            let v = b.push(
                "iterations",
                Ty::Integer,
                Causality::Output,
                Slot::Iterations,
                "solver iterations of the last step",
            );
            v.feedthrough = true;
            let v = b.push(
                "fallback",
                Ty::Boolean,
                Causality::Output,
                Slot::Fallback,
                "the last step used the fallback command",
            );
            v.feedthrough = true;
            let v = b.push(
                "period",
                Ty::Real,
                Causality::CalculatedParameter,
                Slot::Param(Param::Period),
                "the control period: the command is computed at every multiple of it and held",
            );
            v.unit = Some("s");
        }
    }
    b.0
}
