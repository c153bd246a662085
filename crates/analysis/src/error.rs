//! Errors of the analysis crate.

use thiserror::Error;

/// What can go wrong writing a report or a plot.
#[derive(Debug, Error)]
pub enum AnalysisError {
    /// A file or directory could not be written.
    #[error("writing {path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The CSV writer failed.
    #[error("writing CSV {path}: {message}")]
    Csv {
        /// Path.
        path: String,
        /// What failed.
        message: String,
    },
    /// Drawing a plot failed.
    #[error("drawing plot {path}: {message}")]
    Plot {
        /// Path.
        path: String,
        /// What failed.
        message: String,
    },
    /// Inconsistent data handed to a table or a plot.
    #[error("{what}: {message}")]
    Data {
        /// Which table or plot.
        what: String,
        /// What is wrong.
        message: String,
    },
}

/// Result alias.
pub type Result<T, E = AnalysisError> = std::result::Result<T, E>;

/// Create the parent directory of `path` if needed.
pub(crate) fn ensure_parent(path: &std::path::Path) -> Result<()> {
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).map_err(|source| AnalysisError::Io {
            path: dir.display().to_string(),
            source,
        })?;
    }
    Ok(())
}
