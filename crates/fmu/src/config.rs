//! What an FMU is: `resources/motodyn-fmu.toml`, written by `motodyn fmu` beside
//! the files it names, read at `fmi2Instantiate`.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The file in `resources/` that says what the FMU is.
pub const CONFIG_FILE: &str = "motodyn-fmu.toml";

/// The kind of FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FmuKind {
    /// The plant with the torques as inputs.
    Plant,
    /// The plant with a scenario's rider, brake demand, steering lock and
    /// wheel-lock guard inside; a controller's command as inputs.
    Scenario,
    /// A controller (MPC or LQR).
    Controller,
}

/// Which controller a controller FMU runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerChoice {
    /// The shipped MPC.
    Mpc,
    /// The LQR, its gain designed once at the trim.
    Lqr,
    /// The LQR, its gain designed every step.
    LqrScheduled,
}

/// `resources/motodyn-fmu.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuConfig {
    /// The kind.
    pub kind: FmuKind,
    /// The model identifier (the binary's name).
    pub model_identifier: String,
    /// The GUID, also in `modelDescription.xml`: checked at instantiation.
    pub guid: String,
    /// The plant model (`s` or `s3`; for a controller, the plant class it is
    /// designed for).
    pub model: String,
    /// The scenario file in `resources/` (scenario and controller forms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// The controller's settings file in `resources/`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_file: Option<String>,
    /// Which controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerChoice>,
    /// The plant form's default parameter file in `resources/` (the start value
    /// of `params_file`; `bonci2017.toml` if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params_file: Option<String>,
    /// motodyn's version that wrote it.
    pub version: String,
}

/// A GUID from the contents of an FMU (its configuration and resource files):
/// the same files give the same GUID, any change another.
pub fn guid_of(parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    for p in parts {
        h.update((p.len() as u64).to_le_bytes());
        h.update(p);
    }
    let d = h.finalize();
    let hex: String = d.iter().take(16).map(|b| format!("{b:02x}")).collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}
