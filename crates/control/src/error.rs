//! Errors of the closed loop and the controllers (this crate's and `motodyn-mpc`'s).

use thiserror::Error;

/// What can go wrong building or running the controller.
#[derive(Debug, Error)]
pub enum ControlError {
    /// A vector or matrix of the wrong size.
    #[error("{what}: expected {expected}, got {got}")]
    Dimension {
        /// What.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
    /// Clarabel refused the problem or an update.
    #[error("QP solver: {0}")]
    Solver(String),
    /// A controller setting out of range.
    #[error("controller setting `{field}` = {}: {rule}", motodyn_model::error::short(.value))]
    InvalidSetting {
        /// Dotted field name.
        field: &'static str,
        /// Value.
        value: f64,
        /// Rule.
        rule: &'static str,
    },
    /// An error in a controller file: the file, then the error.
    #[error("controller file {path}: {source}")]
    InFile {
        /// The file (or the origin given for a string).
        path: String,
        /// The error.
        #[source]
        source: Box<ControlError>,
    },
    /// A controller file could not be read.
    #[error("cannot read controller file {path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A controller file is not valid TOML for the settings.
    #[error("controller file {path}: {message}")]
    Parse {
        /// Path.
        path: String,
        /// Parser message.
        message: String,
    },
    /// The Riccati equation has no usable solution.
    #[error("Riccati equation: {reason}")]
    Riccati {
        /// Why.
        reason: String,
    },
    /// A controller could not prepare for the run.
    #[error("controller `{controller}` failed to reset: {source}")]
    ControllerReset {
        /// The controller's name.
        controller: String,
        /// What it said.
        source: crate::controller::ControllerError,
    },
    /// A controller failed at a step.
    #[error("controller `{controller}` failed at t = {t} s: {source}")]
    ControllerStep {
        /// The controller's name.
        controller: String,
        /// Time (s).
        t: f64,
        /// What it said.
        source: crate::controller::ControllerError,
    },
    /// An estimator failed at a step, or its estimate stopped being a number or
    /// its covariance positive definite.
    #[error("estimator `{estimator}` failed at t = {t} s: {source}")]
    Estimator {
        /// The estimator's name.
        estimator: String,
        /// Time (s).
        t: f64,
        /// What went wrong.
        source: crate::controller::ControllerError,
    },
    /// A controller returned a command that is not a number.
    #[error("controller `{controller}` returned {what} = {value} at t = {t} s")]
    BadCommand {
        /// The controller's name.
        controller: String,
        /// Time (s).
        t: f64,
        /// Which part of the command.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The plant's simulation failed between two control steps (the step size
    /// collapsed, the step budget ran out, a state stopped being a number):
    /// the error, and where the bike was at the last control step, so that a
    /// failure in a fall already under way is told from one in a ride.
    #[error(
        "the plant's simulation failed (last control step t = {t} s, |phi| = {roll_deg:.1} deg, {off_turn_deg:.1} deg off the turn's): {source}"
    )]
    Plant {
        /// Time of the last control step (s).
        t: f64,
        /// |phi| there (deg).
        roll_deg: f64,
        /// |phi - the turn's roll| there (deg).
        off_turn_deg: f64,
        /// The simulation's error, its time that of the run.
        source: motodyn_model::ModelError,
    },
    /// From the model crate.
    #[error(transparent)]
    Model(#[from] motodyn_model::ModelError),
    /// From the linearize crate.
    #[error(transparent)]
    Linearize(#[from] motodyn_linearize::LinearizeError),
}

/// Result alias.
pub type Result<T, E = ControlError> = std::result::Result<T, E>;
