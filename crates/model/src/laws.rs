//! The laws around the bike in a scenario: the rider's steering law with its roll
//! integrator, the rear brake demand with its wheel-lock guard, the steering lock,
//! and the three together as the open-loop input law of the lowside.
//!
//! They are part of the plant a controller acts on, not of any controller: the
//! closed loop (`motodyn-mpc`) runs them inside every control period, and a
//! prediction model (the MPC's, the LQR's) embeds them. They are built from a
//! [`crate::scenario::Scenario`] (`rider`, `brake_profile`, `steering_lock`, `law`).
//!
//! The steering lock acts between the front and rear frames about the steering
//! axis, exactly as the rider's steering torque does, so it enters as a part of the
//! input `tau`.

use crate::scenario::RiderGains;
use crate::simulate::InputLaw;
use crate::state::*;
use nalgebra::SVector;
use serde::Serialize;

/// Piecewise-linear rear torque demand with the wheel-lock guard.
#[derive(Debug, Clone, PartialEq)]
pub struct BrakeProfile {
    /// Knot times (s), strictly increasing.
    pub times: Vec<f64>,
    /// Demand at the knots (N m).
    pub torques: Vec<f64>,
    /// Guard rate (rad/s).
    pub lock_guard_rate: f64,
}

impl BrakeProfile {
    /// No braking at all.
    pub fn none() -> Self {
        Self {
            times: vec![0.0],
            torques: vec![0.0],
            lock_guard_rate: 1.0,
        }
    }

    /// The demanded rear torque at `t` (N m): linear between knots, held outside.
    pub fn demand(&self, t: f64) -> f64 {
        let (ts, vs) = (&self.times, &self.torques);
        if t <= ts[0] {
            return vs[0];
        }
        let n = ts.len();
        if t >= ts[n - 1] {
            return vs[n - 1];
        }
        let k = ts.partition_point(|&tk| tk <= t);
        let (t0, t1, v0, v1) = (ts[k - 1], ts[k], vs[k - 1], vs[k]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// The wheel-lock guard factor `tanh(thrd / rate)`.
    pub fn guard(&self, thrd: f64) -> f64 {
        (thrd / self.lock_guard_rate).tanh()
    }

    /// The applied rear torque at `t` with rear spin `thrd` (N m).
    pub fn applied(&self, t: f64, thrd: f64) -> f64 {
        self.demand(t) * self.guard(thrd)
    }
}

/// Spring and damper on delta beyond the lock angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringLock {
    /// Lock angle (rad).
    pub angle: f64,
    /// Spring (N m/rad).
    pub stiffness: f64,
    /// Damper (N m s/rad).
    pub damping: f64,
}

impl SteeringLock {
    /// The lock torque on delta (N m): zero within the lock.
    pub fn torque(&self, delta: f64, deltad: f64) -> f64 {
        let over = delta.abs() - self.angle;
        if over > 0.0 {
            -delta.signum() * self.stiffness * over - self.damping * deltad
        } else {
            0.0
        }
    }
}

/// The turn the rider regulates about.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TurnReference {
    /// Roll (rad).
    pub phi: f64,
    /// Steering angle (rad).
    pub delta: f64,
    /// Yaw rate (rad/s).
    pub psid: f64,
    /// Steering torque (N m).
    pub tau: f64,
}

/// The rider's steering law (docs/SCENARIOS.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiderLaw {
    /// Gains.
    pub gains: RiderGains,
    /// The turn.
    pub turn: TurnReference,
}

impl RiderLaw {
    /// Steering torque (N m) at state `x` with the integral of `phi - phi_t` equal to
    /// `integral` (rad s).
    pub fn torque(&self, x: &SVector<f64, NX>, integral: f64) -> f64 {
        let (g, r) = (&self.gains, &self.turn);
        r.tau
            + g.k_phi * (x[PHI] - r.phi)
            + g.k_delta * (x[DELTA] - r.delta)
            + g.k_psid * (x[PSID] - r.psid)
            + g.k_phid * x[PHID]
            + g.k_deltad * x[DELTAD]
            + g.k_int * integral
    }

    /// Rate of the integrator state.
    pub fn integral_rate(&self, x: &SVector<f64, NX>) -> f64 {
        x[PHI] - self.turn.phi
    }
}

/// Rider, brake and steering lock together.
#[derive(Debug, Clone, PartialEq)]
pub struct LowsideLaw {
    /// Rider.
    pub rider: RiderLaw,
    /// Brake.
    pub brake: BrakeProfile,
    /// Steering lock.
    pub lock: SteeringLock,
}

/// The parts of the inputs at one instant, for reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputParts {
    /// Rider's steering torque (N m).
    pub tau_rider: f64,
    /// Steering-lock torque (N m).
    pub tau_lock: f64,
    /// Demanded rear torque (N m).
    pub trw_demand: f64,
    /// Applied rear torque (N m).
    pub trw_applied: f64,
}

impl LowsideLaw {
    /// The parts of the inputs at `(t, x, integral)`.
    pub fn parts(&self, t: f64, x: &SVector<f64, NX>, integral: f64) -> InputParts {
        let demand = self.brake.demand(t);
        InputParts {
            tau_rider: self.rider.torque(x, integral),
            tau_lock: self.lock.torque(x[DELTA], x[DELTAD]),
            trw_demand: demand,
            trw_applied: demand * self.brake.guard(x[THRD]),
        }
    }
}

impl InputLaw<NX, NU> for LowsideLaw {
    fn internal_names(&self) -> Vec<String> {
        vec!["rider_int_phi".to_string()]
    }
    fn internal_initial(&self) -> Vec<f64> {
        vec![0.0]
    }
    fn input(&self, t: f64, x: &SVector<f64, NX>, z: &[f64]) -> SVector<f64, NU> {
        let p = self.parts(t, x, z[0]);
        SVector::<f64, NU>::new(p.tau_rider + p.tau_lock, p.trw_applied)
    }
    fn internal_rates(&self, _t: f64, x: &SVector<f64, NX>, _z: &[f64], dz: &mut [f64]) {
        dz[0] = self.rider.integral_rate(x);
    }
}
