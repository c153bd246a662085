//! # motodyn
//!
//! The command line and the end-to-end runs of the motodyn toolkit. The physics lives
//! in `motodyn-model`, the trims in `motodyn-linearize`, the plots and reports in
//! `motodyn-analysis`; this crate wires them together:
//!
//! - [`lowside`]: the lowside scenario (docs/SCENARIOS.md) for S, S3, S2: trim, rider,
//!   brake, steering lock, the run, its summary, CSV and plots;
//! - [`modes`]: weave / wobble / capsize sweeps in speed: JSON, CSV, report, plots;
//! - [`mpc`]: the controller study (rider, fixed cap, MPC, LQR on plants S3 and S);
//! - [`sharp1971`]: Sharp's 1971 motorcycle beside the paper's, the tables of
//!   docs/MODEL.md section 8;
//! - [`sim`]: the settings of a constant-input simulation;
//! - [`fmu`]: FMI 2.0 Co-Simulation archives of the plant and the controllers;
//! - [`record`]: what every study records (`summary.json`'s run record) and the
//!   pieces of a report page they share; [`report`]: `report.html` by the kind of
//!   study;
//! - [`results`]: the tables of measured results in README.md and `docs/`, written
//!   between markers by `examples/results.rs` and checked against a fresh run;
//! - [`campaign`]: envelope campaigns over speed, roll, friction, braking, any
//!   field: cases in parallel, `results.csv`, `summary.json`, maps.
#![warn(missing_docs)]

pub mod campaign;
pub mod error;
pub mod fmu;
pub mod lowside;
pub mod modes;
pub mod mpc;
pub mod optimal;
pub mod record;
pub mod report;
pub mod results;
pub mod sharp1971;
pub mod sim;

pub use error::{Error, Result};
