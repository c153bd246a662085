//! # motodyn-mpc
//!
//! The linear time-varying model-predictive controller of the lowside and its
//! QP. The closed loop it runs in, the traits it implements, the prediction
//! model it linearizes and its settings file are in `motodyn-control`.
//!
//! - [`mpc`]: the MPC ([`mpc::Mpc`], and [`MpcController`], the
//!   `motodyn_control::Controller`), one linearization and one QP per step;
//! - [`qp`]: its QP for Clarabel, condensed (the shipped form) or sparse;
//! - [`builtin`]: every built-in controller by name (rider, fixed cap, MPC,
//!   LQR) for files and the command line; here because this crate sees them all;
//! - `osqp_backend` (feature `osqp`): the same QP posed to OSQP, for comparison.
#![warn(missing_docs)]

pub mod builtin;
pub mod mpc;
#[cfg(feature = "osqp")]
pub mod osqp_backend;
pub mod qp;

pub use builtin::ControllerKind;
pub use motodyn_control::{ControlError, Result};
pub use mpc::MpcController;
