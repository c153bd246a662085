//! The plant's input law between two control steps.

use motodyn_model::laws::{BrakeProfile, RiderLaw, SteeringLock};
use motodyn_model::simulate::InputLaw;
use motodyn_model::state::*;
use nalgebra::SVector;

/// The plant's input law over one control period (also the scenario plant
/// FMU's, `crates/fmu`): the rider's torque, the steering lock and the added
/// torque steer; the brake is the command held, never more than the rider's
/// demand, through the wheel-lock guard. Time `t` is counted from `t0`.
#[derive(Debug, Clone)]
pub struct PlantLaw {
    /// The rider (about the plant's own turn).
    pub rider: RiderLaw,
    /// The steering lock.
    pub lock: SteeringLock,
    /// The rider's brake demand and the wheel-lock guard.
    pub brake: BrakeProfile,
    /// The period's start (s).
    pub t0: f64,
    /// The rider's integrator at `t0` (rad s).
    pub z0: f64,
    /// Brake command (N m, <= 0) or `None` for the rider's demand.
    pub trw_cmd: Option<f64>,
    /// Added steering torque (N m).
    pub tau_add: f64,
    /// The wheels' angles (rad) at `t0`, integrated beside the plant when wheel
    /// sensors count teeth; `None` otherwise (the integrated vector, and so the
    /// run, is then the same as without sensors).
    pub wheels0: Option<[f64; 2]>,
}

impl PlantLaw {
    /// The applied rear torque `t` after `t0` with the rear wheel's spin `thrd`.
    pub fn applied(&self, t: f64, thrd: f64) -> f64 {
        let demand = self.brake.demand(self.t0 + t);
        let cmd = match self.trw_cmd {
            Some(c) => c.max(demand).min(0.0_f64.max(demand)),
            None => demand,
        };
        cmd * self.brake.guard(thrd)
    }
}

impl InputLaw<NX, NU> for PlantLaw {
    fn internal_names(&self) -> Vec<String> {
        let mut v = vec!["rider_int_phi".to_string()];
        if self.wheels0.is_some() {
            v.extend(["theta_r".to_string(), "theta_f".to_string()]);
        }
        v
    }
    fn internal_initial(&self) -> Vec<f64> {
        match self.wheels0 {
            Some([r, f]) => vec![self.z0, r, f],
            None => vec![self.z0],
        }
    }
    fn input(&self, t: f64, x: &SVector<f64, NX>, z: &[f64]) -> SVector<f64, NU> {
        let tau = self.rider.torque(x, z[0]) + self.lock.torque(x[DELTA], x[DELTAD]) + self.tau_add;
        SVector::<f64, NU>::new(tau, self.applied(t, x[THRD]))
    }
    fn internal_rates(&self, _t: f64, x: &SVector<f64, NX>, _z: &[f64], dz: &mut [f64]) {
        dz[0] = self.rider.integral_rate(x);
        if self.wheels0.is_some() {
            dz[1] = x[THRD];
            dz[2] = x[THFD];
        }
    }
}
