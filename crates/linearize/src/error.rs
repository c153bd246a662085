//! Errors of the linearize crate.

use motodyn_model::ModelError;
use thiserror::Error;

/// Everything that can go wrong in `motodyn-linearize`.
#[derive(Debug, Error)]
pub enum LinearizeError {
    /// The asked-for steady turn does not exist: continuation in roll from straight
    /// running stops before the asked-for roll (the branch folds back where the tyres
    /// saturate).
    #[error(
        "model {model}: no steady turn at {speed} m/s with {roll_deg:.2} deg of roll; at this speed the turn exists up to about {max_roll_deg:.2} deg of roll (beyond it the tyres cannot carry the lateral force)",
        roll_deg = roll.to_degrees(),
        max_roll_deg = max_roll.to_degrees()
    )]
    NoSuchTurn {
        /// Model name.
        model: &'static str,
        /// Speed x1 (m/s).
        speed: f64,
        /// Asked-for roll (rad).
        roll: f64,
        /// Largest roll of the same sign at which the trim converged (rad).
        max_roll: f64,
    },
    /// Newton's method did not reach the tolerance.
    #[error(
        "model {model}: trim at {speed} m/s, roll {roll} rad did not converge in {iterations} iterations: largest residual {residual:e} in {residual_name}; largest last step in unknown {unknown}"
    )]
    NotConverged {
        /// Model name.
        model: &'static str,
        /// Speed (m/s).
        speed: f64,
        /// Roll (rad).
        roll: f64,
        /// Iterations done.
        iterations: usize,
        /// Largest |residual| at the end (SI units of that residual).
        residual: f64,
        /// Which residual.
        residual_name: &'static str,
        /// The unknown that moved most (scaled) in the last step.
        unknown: &'static str,
    },
    /// An argument out of range.
    #[error("{what} = {value}: {rule}")]
    InvalidInput {
        /// Which argument.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// An error from the model crate.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Result alias of this crate.
pub type Result<T, E = LinearizeError> = std::result::Result<T, E>;
