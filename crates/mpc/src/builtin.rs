//! The built-in controllers by name, for controller files, campaigns and the
//! command line. The closed loop does not use this: it runs any [`Controller`].

use crate::mpc::MpcController;
use motodyn_control::baselines::{FixedCap, Rider};
use motodyn_control::closed_loop::{ClosedLoopRun, run_believing};
use motodyn_control::controller::Controller;
use motodyn_control::ekf::Ekf;
use motodyn_control::estimator::{Estimator, Knowledge};
use motodyn_control::lqr::{LqrController, Schedule};
use motodyn_control::settings::EstimatorKind;
use motodyn_control::settings::MpcSettings;
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, Params};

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
    /// The controller, ready for [`motodyn_control::closed_loop::run`].
    pub fn build(&self) -> Box<dyn Controller + Send> {
        match self {
            Self::Rider => Box::new(Rider),
            Self::FixedCap(cap) => Box::new(FixedCap { cap: *cap }),
            Self::Mpc(s) => Box::new(MpcController::new(s.clone())),
            Self::Lqr(s, schedule) => Box::new(LqrController::new(s.clone(), *schedule)),
        }
    }

    /// The estimator its settings name (`[estimator]`): `None` for the full
    /// state (the rider and the caps read nothing).
    pub fn estimator(&self) -> Option<Box<dyn Estimator + Send>> {
        match self {
            Self::Mpc(s) | Self::Lqr(s, _) => match s.estimator.kind {
                EstimatorKind::Truth => None,
                EstimatorKind::Ekf => Some(Box::new(Ekf::new(s.estimator.clone()))),
            },
            Self::Rider | Self::FixedCap(_) => None,
        }
    }

    /// Run this controller, with its estimator, on `plant` (true parameters
    /// `truth`; the controller designed from `nominal`).
    ///
    /// # Errors
    /// As [`run_believing`].
    pub fn run(
        &self,
        scenario: &Scenario,
        truth: &Params,
        nominal: &Params,
        plant: ModelKind,
    ) -> crate::Result<ClosedLoopRun> {
        let mut c = self.build();
        let mut est = self.estimator();
        let knowledge = match est.as_mut() {
            Some(e) => Knowledge::Estimated(e),
            None => Knowledge::FullState,
        };
        run_believing(scenario, truth, nominal, plant, &mut c, knowledge)
    }
}
