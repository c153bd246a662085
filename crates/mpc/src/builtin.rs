//! The built-in controllers by name, for controller files, campaigns and the
//! command line. The closed loop does not use this: it runs any [`Controller`].

use crate::baselines::{FixedCap, Rider};
use crate::controller::Controller;
use crate::lqr::{LqrController, Schedule};
use crate::mpc::MpcController;
use crate::settings::MpcSettings;

/// A built-in controller and its settings.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerKind {
    /// The rider alone.
    Rider,
    /// The rear brake clipped to this torque (N m, positive).
    FixedCap(f64),
    /// The MPC with these settings.
    Mpc(MpcSettings),
    /// The LQR with the weights of these settings.
    Lqr(MpcSettings, Schedule),
}

impl ControllerKind {
    /// The controller, ready for [`crate::closed_loop::run`].
    pub fn build(&self) -> Box<dyn Controller + Send> {
        match self {
            Self::Rider => Box::new(Rider),
            Self::FixedCap(cap) => Box::new(FixedCap { cap: *cap }),
            Self::Mpc(s) => Box::new(MpcController::new(s.clone())),
            Self::Lqr(s, schedule) => Box::new(LqrController::new(s.clone(), *schedule)),
        }
    }
}
