//! What goes into an FMU's `resources/`, its configuration with the GUID of
//! those contents, and its model description, written from an instance made
//! from the very files (as the FMU makes one at `fmi2Instantiate`). `motodyn
//! fmu` zips the result with the binary; the tests stage it in a directory.

use crate::config::{CONFIG_FILE, ControllerChoice, FmuConfig, FmuKind, guid_of};
use crate::instance::{Fail, Instance, R};
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, Params};
use std::path::Path;

/// What an FMU is made of.
#[derive(Debug, Clone)]
pub struct Request {
    /// The model identifier.
    pub identifier: String,
    /// S or S3 (a controller: the plant class it is designed for).
    pub model: ModelKind,
    /// The scenario (scenario plant, controller), its parameter files already
    /// among `files` under the names it gives.
    pub scenario: Option<Scenario>,
    /// The controller's settings file (TOML text): a controller FMU.
    pub controller: Option<Vec<u8>>,
    /// Which controller.
    pub choice: ControllerChoice,
    /// The plant's default parameter file, by name (packed beside the shipped sets).
    pub params: Option<(String, Params)>,
    /// Further resource files (a scenario's parameter files).
    pub files: Vec<(String, Vec<u8>)>,
}

/// The contents of `resources/`, with the configuration.
#[derive(Debug, Clone)]
pub struct Contents {
    /// The configuration (with the GUID).
    pub config: FmuConfig,
    /// The files of `resources/`, `motodyn-fmu.toml` last.
    pub files: Vec<(String, Vec<u8>)>,
    /// The default experiment's stop time and step (s).
    pub experiment: (f64, f64),
}

/// Lay out an FMU's resources.
///
/// # Errors
/// The model is not S or S3; the controller settings do not load.
pub fn contents(req: Request) -> R<Contents> {
    if !matches!(req.model, ModelKind::S | ModelKind::S3) {
        return Err(Fail::error("the model must be s or s3"));
    }
    let model = if req.model == ModelKind::S { "s" } else { "s3" };
    let kind = match (&req.controller, &req.scenario) {
        (Some(_), _) => FmuKind::Controller,
        (None, Some(_)) => FmuKind::Scenario,
        (None, None) => FmuKind::Plant,
    };
    let mut files = req.files;
    let mut experiment = (10.0, 0.01);
    let mut params_file = None;
    let mut scenario_file = None;
    let mut controller_file = None;
    match kind {
        FmuKind::Plant => {
            files.push((
                "bonci2017.toml".into(),
                Params::default().to_toml_string().into_bytes(),
            ));
            files.push((
                "bonci2017-paper-load.toml".into(),
                Params::paper_load().to_toml_string().into_bytes(),
            ));
            if let Some((name, p)) = req.params {
                files.retain(|(n, _)| *n != name);
                files.push((name.clone(), p.to_toml_string().into_bytes()));
                params_file = Some(name);
            }
        }
        FmuKind::Scenario | FmuKind::Controller => {
            let scn = req.scenario.unwrap_or_else(Scenario::reference);
            if kind == FmuKind::Scenario && scn.sensors.as_ref().is_some_and(|s| !s.is_ideal()) {
                return Err(Fail::error(
                    "the scenario's [sensors] are not simulated inside the FMU: the scenario plant outputs the true states (a host's sensor models and estimator go between the two FMUs); remove the section or set preset = \"ideal\"",
                ));
            }
            experiment.0 = scn.run.t_end;
            files.push(("scenario.toml".into(), scn.to_toml_string().into_bytes()));
            scenario_file = Some("scenario.toml".to_string());
            if let Some(text) = req.controller {
                let s = motodyn_control::settings::MpcSettings::from_toml_str(
                    &String::from_utf8_lossy(&text),
                    "the controller settings",
                )
                .map_err(|e| Fail::error(e.to_string()))?;
                if s.estimator.kind != motodyn_control::settings::EstimatorKind::Truth {
                    return Err(Fail::error(
                        "the controller FMU reads the states its inputs give (the host's measurements or estimates): the settings' [estimator] is not run inside it; remove the section or set kind = \"truth\"",
                    ));
                }
                experiment.1 = s.period();
                files.push(("controller.toml".into(), text));
                controller_file = Some("controller.toml".to_string());
            }
        }
    }
    let mut config = FmuConfig {
        kind,
        model_identifier: req.identifier,
        guid: String::new(),
        model: model.into(),
        scenario: scenario_file,
        controller_file,
        controller: (kind == FmuKind::Controller).then_some(req.choice),
        params_file,
        version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let text = |c: &FmuConfig| toml::to_string(c).expect("the configuration serializes");
    let mut parts: Vec<Vec<u8>> = vec![text(&config).into_bytes()];
    for (n, b) in &files {
        parts.push(n.clone().into_bytes());
        parts.push(b.clone());
    }
    let refs: Vec<&[u8]> = parts.iter().map(Vec::as_slice).collect();
    config.guid = guid_of(&refs);
    files.push((CONFIG_FILE.into(), text(&config).into_bytes()));
    Ok(Contents {
        config,
        files,
        experiment,
    })
}

/// Write the resources into `dir` (created) and return the model
/// description, from an instance made from them.
///
/// # Errors
/// A file that cannot be written; a resource the FMU would refuse.
pub fn stage(contents: &Contents, dir: &Path) -> R<String> {
    let io = |e: std::io::Error| Fail::error(format!("{}: {e}", dir.display()));
    std::fs::create_dir_all(dir).map_err(io)?;
    for (n, b) in &contents.files {
        std::fs::write(dir.join(n), b).map_err(io)?;
    }
    let c = &contents.config;
    let inst = Instance::new(&c.model_identifier, &c.guid, dir)?;
    let m = c.model.to_uppercase();
    let (name, what) = match c.kind {
        FmuKind::Plant => (
            format!("motodyn {m}"),
            "the two-body motorcycle (Bonci et al. 2017), torques in".to_string(),
        ),
        FmuKind::Scenario => (
            format!("motodyn {m} scenario"),
            "the motorcycle with a scenario's rider, brake demand, steering lock and wheel-lock guard inside; a controller's command in".to_string(),
        ),
        FmuKind::Controller => (
            format!("motodyn {} controller", match c.controller {
                Some(ControllerChoice::Lqr) => "lqr",
                Some(ControllerChoice::LqrScheduled) => "scheduled lqr",
                _ => "mpc",
            }),
            format!("an active-safety controller designed on {m}: states and brake demand in; rear torque command and added steering torque out"),
        ),
    };
    let (stop, step) = contents.experiment;
    Ok(crate::description::model_description(
        &inst, &name, &what, stop, step,
    ))
}
