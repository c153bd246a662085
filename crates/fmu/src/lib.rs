//! motodyn as Functional Mock-up Units: FMI 2.0 Co-Simulation, the version
//! Simulink, OpenModelica, Dymola and FMPy all import.
//!
//! Three kinds of FMU share one binary (this crate's `cdylib`, copied into
//! each archive as `binaries/linux64/<modelIdentifier>.so`); what an FMU is,
//! is in its `resources/motodyn-fmu.toml` ([`config::FmuConfig`]), checked
//! against the GUID of its `modelDescription.xml` at instantiation:
//!
//! - **plant**: S or S3 with the steering torque `tau` and the rear torque
//!   `Trw` as inputs; out come the 13 states, the pose and the tyre signals
//!   under `motodyn simulate`'s CSV names, and `fallen`. Parameters: the
//!   initial state (`start_speed`, `start_roll`, `start_turn`), `rtol`,
//!   `atol`, `h_max`, `fall_angle` and `params_file` (a parameter file in
//!   `resources/`).
//! - **scenario**: the plant with a scenario's rider, brake demand, steering
//!   lock and wheel-lock guard inside, as in [`motodyn_control::closed_loop`];
//!   inputs a controller's `trw_cmd` (with `trw_cmd_active`) and `tau_add`,
//!   with the loop's rules applied and their clamps counted as outputs.
//! - **controller**: the MPC or the LQR, fed the states, the rider's
//!   integrator, brake demand and torque; out come its command, computed at
//!   every multiple of its period and held.
//!
//! `fmi2DoStep` integrates the communication step with the inputs held, by the
//! project's own integrator ([`motodyn_model::simulate::simulate`]) with its
//! fall event: a fall ends the step early with `fmi2Discard`, `fallen = true`
//! and `fmi2LastSuccessfulTime` at the fall. The plants support
//! `fmi2GetFMUstate` / `fmi2SetFMUstate` and state serialization, bit for bit.
//!
//! The crate is the C interface ([`ffi`], hand-written: the Rust FMI
//! exporters found were FMI 3.0 only), the instances in safe Rust
//! ([`instance`]), the variables ([`vars`]) and the model description
//! ([`description`]). `motodyn fmu` writes the archives.
#![warn(missing_docs)]

pub mod config;
pub mod description;
pub mod ffi;
pub mod instance;
pub mod package;
pub mod vars;

pub use config::{CONFIG_FILE, ControllerChoice, FmuConfig, FmuKind, guid_of};
pub use description::model_description;
pub use instance::{Fail, Instance, Saved, Status};
