//! # motodyn-mpc
//!
//! A linear time-varying model-predictive controller for the lowside
//! (`../shared/spec/SCENARIOS.md`, "The controller problem").
//!
//! - [`qp`]: the sparse QP (states and inputs as variables, dynamics as equalities,
//!   soft constraints with slacks), built once for Clarabel and updated in place;
//! - [`settings`]: the controller file (`scenarios/mpc.toml`);
//! - [`controller`]: the prediction model with the rider inside, its linearization
//!   and exact discretization, the QP data of a step, the fallback;
//! - [`closed_loop`]: plant (S3 or S) and controller (rider, fixed cap, MPC).
#![warn(missing_docs)]

pub mod closed_loop;
pub mod controller;
pub mod error;
#[cfg(feature = "osqp")]
pub mod osqp_backend;
pub mod qp;
pub mod settings;

pub use error::{MpcError, Result};
