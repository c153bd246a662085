//! Errors of the end-to-end runs.

use thiserror::Error;

/// What can go wrong in a run of the toolkit.
#[derive(Debug, Error)]
pub enum Error {
    /// From the model crate (parameters, scenario, simulation).
    #[error(transparent)]
    Model(#[from] motodyn_model::ModelError),
    /// From the trim / linearization.
    #[error(transparent)]
    Linearize(#[from] motodyn_linearize::LinearizeError),
    /// From the controller.
    #[error(transparent)]
    Mpc(#[from] motodyn_mpc::MpcError),
    /// From the reports and plots.
    #[error(transparent)]
    Analysis(#[from] motodyn_analysis::AnalysisError),
    /// A file could not be written.
    #[error("writing {path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// Result alias.
pub type Result<T, E = Error> = std::result::Result<T, E>;
