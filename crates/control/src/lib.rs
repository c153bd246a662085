//! # motodyn-control
//!
//! The closed loop of the lowside and everything a controller meets in it,
//! except the MPC (`motodyn-mpc`). The controller problem: take brake away
//! from the rider and add steering torque so that the bike stays up; the rules
//! are in [`closed_loop`].
//!
//! - [`controller`]: the [`Controller`] trait, what the loop tells a controller
//!   ([`LoopContext`]), what it sees each step ([`Observation`]) and returns
//!   ([`Command`]);
//! - [`closed_loop`]: the plant (S3, S or S2) with the rider, the steering lock
//!   and the wheel-lock guard, any controller, the rules every controller obeys;
//! - [`baselines`]: the rider alone and a constant brake cap;
//! - [`sensing`]: the sensors of a run (noise, biases, latency, tooth counting);
//! - [`estimator`]: the [`Estimator`] trait and what a controller knows
//!   ([`Knowledge`]);
//! - [`ekf`]: the extended Kalman filter that estimates the states and the
//!   road's friction from the sensors;
//! - [`prediction`]: the prediction model with the rider inside, its
//!   linearization and exact discretization (the MPC's, the LQR's and the
//!   filter's);
//! - [`lqr`]: the infinite-horizon discrete LQR, with the Riccati solver in
//!   [`riccati`];
//! - [`settings`]: the settings file of the model-based controllers and the
//!   filter (`scenarios/mpc.toml`);
//! - [`error`]: [`ControlError`].
//!
//! ```
//! use motodyn_control::{Rider, run};
//! use motodyn_model::{ModelKind, scenario::Scenario};
//!
//! let mut scenario = Scenario::reference();
//! scenario.run.t_end = 0.5;
//! let result = run(&scenario, ModelKind::S3, &mut Rider).unwrap();
//! assert!(result.fall_time.is_none());
//! ```
#![warn(missing_docs)]

pub mod baselines;
pub mod closed_loop;
pub mod controller;
pub mod ekf;
pub mod error;
pub mod estimator;
pub mod lqr;
pub mod prediction;
pub mod riccati;
pub mod sensing;
pub mod settings;

pub use baselines::{FixedCap, Rider};
pub use closed_loop::{CapRuns, ClosedLoopRun, run, run_believing, run_with};
pub use controller::{Command, Controller, ControllerError, LoopContext, Observation};
pub use ekf::Ekf;
pub use error::{ControlError, Result};
pub use estimator::{Estimate, Estimator, Knowledge};
pub use lqr::{LqrController, Schedule};
pub use settings::MpcSettings;

/// README.md's code blocks, compiled as doctests so that the front page's
/// example cannot drift from the API.
#[doc = include_str!("../../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
