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
    Mpc(#[from] motodyn_control::ControlError),
    /// From the reports and plots.
    #[error(transparent)]
    Analysis(#[from] motodyn_analysis::AnalysisError),
    /// A campaign file is not valid TOML for a campaign (unknown or missing key).
    #[error("campaign file {path}: {message}")]
    CampaignParse {
        /// Path.
        path: String,
        /// Parser message.
        message: String,
    },
    /// A campaign breaks a rule.
    #[error("campaign {path}: `{field}`: {message}")]
    Campaign {
        /// Path of the campaign file.
        path: String,
        /// The field, e.g. `axes[2].range`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// An output directory that cannot be used.
    #[error("output directory {path}: {message}")]
    OutDir {
        /// Path.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A results directory that a report cannot be built from.
    #[error("{path}: {message}")]
    Report {
        /// The file or directory.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A campaign stopped by a signal (Ctrl-C) before its end; the rows so far
    /// are in `results.jsonl`.
    #[error(
        "interrupted: {done} of {total} runs are in {path}; run the same command with --resume to finish"
    )]
    Interrupted {
        /// Runs in the log.
        done: usize,
        /// Runs of the campaign.
        total: usize,
        /// The log.
        path: String,
    },
    /// The optimal-control limit of a case could not be found: no steady turn,
    /// nothing to brake, no solver, or no start solved (the solver's status).
    #[error("the limit of {case}: {message}")]
    Limit {
        /// The scenario (and plant) it was posed for.
        case: String,
        /// The solver's status where a solve ended without a solution.
        status: Option<String>,
        /// What went wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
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
