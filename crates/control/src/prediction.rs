//! The prediction model of the model-based controllers (MPC, LQR): the bike (S3,
//! S2 or S) with the rider's law, its integrator, the steering lock and the
//! wheel-lock guard inside, so that what the controller predicts is what the
//! rider and the bike will do with its inputs:
//!
//! `tau = rider(x, z) + lock(delta, deltad) + tau_add`,
//! `Trw = Trw_cmd tanh(thrd / rate)` (the wheel-lock guard), `dz/dt = phi - phi_t`.
//!
//! Prediction state `xa = [x (13 states), z]` with `z` the rider's integral of
//! `phi - phi_t`; decision inputs `v = [Trw_cmd, tau_add]`. Linearized by one
//! forward AD pass, discretized exactly (zero-order hold with the affine term).

use motodyn_model::laws::{RiderLaw, SteeringLock, TurnReference};
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use motodyn_model::{Bike, Scalar};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::DualSVec64;

/// Prediction states: the 13 of the model and the rider's integrator.
pub const NXA: usize = NX + 1;
/// Index of the rider's integrator in the prediction state.
pub const Z: usize = NX;
/// Decision inputs.
pub const NV: usize = 2;
/// Input: rear torque command (N m), before the wheel-lock guard.
pub const V_TRW: usize = 0;
/// Input: added steering torque (N m).
pub const V_TAU: usize = 1;

/// Typical sizes of the prediction states (QP scaling).
pub const XA_SCALE: [f64; NXA] = [
    0.1, 0.1, 10.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 1000.0, 1000.0, 1000.0, 1000.0, 0.1,
];
/// Typical sizes of the inputs.
pub const V_SCALE: [f64; NV] = [100.0, 10.0];

/// A linearization `(f(xa0, v0), A, B)` of the prediction model.
pub type Linearized = (
    SVector<f64, NXA>,
    SMatrix<f64, NXA, NXA>,
    SMatrix<f64, NXA, NV>,
);

/// The prediction model with the rider.
#[derive(Debug, Clone)]
pub struct Prediction<B> {
    /// The bike model (S3, S2 or S).
    pub bike: B,
    /// The rider's steering law.
    pub rider: RiderLaw,
    /// The steering lock.
    pub lock: SteeringLock,
    /// The wheel-lock guard rate (rad/s).
    pub guard_rate: f64,
}

impl<B: Bike> Prediction<B> {
    /// The prediction model of `bike` with the rider, lock and guard of `scenario`,
    /// the rider regulating about `turn`.
    pub fn new(bike: B, scenario: &Scenario, turn: TurnReference) -> Self {
        Self {
            bike,
            rider: scenario.rider(turn),
            lock: scenario.steering_lock(),
            guard_rate: scenario.brake.lock_guard_rate,
        }
    }

    /// The bike's inputs `[tau, Trw]` from the prediction state and the decision
    /// inputs: the rider's torque, the lock's and the added torque; the guarded
    /// brake command.
    pub fn inputs<T: Scalar>(&self, xa: &SVector<T, NXA>, v: &SVector<T, NV>) -> SVector<T, NU> {
        let guard = (xa[THRD] * (1.0 / self.guard_rate)).tanh();
        SVector::<T, NU>::new(self.steering_torque(xa) + v[V_TAU], v[V_TRW] * guard)
    }

    /// The rider's steering torque and the lock's at prediction state `xa` (the
    /// steering torque without the controller's).
    pub fn steering_torque<T: Scalar>(&self, xa: &SVector<T, NXA>) -> T {
        let (g, r) = (&self.rider.gains, &self.rider.turn);
        let tau_rider = (xa[PHI] - r.phi) * g.k_phi
            + (xa[DELTA] - r.delta) * g.k_delta
            + (xa[PSID] - r.psid) * g.k_psid
            + xa[PHID] * g.k_phid
            + xa[DELTAD] * g.k_deltad
            + xa[Z] * g.k_int
            + r.tau;
        let over = xa[DELTA].re().abs() - self.lock.angle;
        let tau_lock = if over > 0.0 {
            let s = xa[DELTA].re().signum();
            -(xa[DELTA] * s - self.lock.angle) * (s * self.lock.stiffness)
                - xa[DELTAD] * self.lock.damping
        } else {
            T::zero()
        };
        tau_rider + tau_lock
    }

    /// `d xa / dt` on any scalar.
    pub fn rhs<T: Scalar>(&self, xa: &SVector<T, NXA>, v: &SVector<T, NV>) -> SVector<T, NXA> {
        let x = SVector::<T, NX>::from_fn(|i, _| xa[i]);
        let u = self.inputs(xa, v);
        let dx = self.bike.rhs(&x, &u);
        let phi_t = self.rider.turn.phi;
        SVector::<T, NXA>::from_fn(|i, _| if i < NX { dx[i] } else { x[PHI] - phi_t })
    }

    /// `f(xa0, v0)`, `A`, `B`, exact: the bike's Jacobians
    /// ([`motodyn_model::Model::jacobians`], by blocks for S and S3) joined by the
    /// chain rule to those of its inputs, which [`Prediction::inputs`] gives by one
    /// forward AD pass (a few operations: the rider's law, the lock, the guard):
    /// `A = [df/dx 0] + df/du du/dxa`, `B = df/du du/dv`, and the integrator's row
    /// `d(phi - phi_t)`.
    ///
    /// The numbers are those of one AD pass through the whole prediction model
    /// ([`Prediction::linearize_one_pass`]), to rounding; for S3 in about a tenth of
    /// the time (`cargo bench -p motodyn-mpc -- linearize`).
    pub fn linearize(&self, xa: &SVector<f64, NXA>, v: &SVector<f64, NV>) -> Linearized {
        let (xd, vd) = seeded(xa, v);
        let ud = self.inputs(&xd, &vd);
        let u = ud.map(|d| d.re);
        let du = SMatrix::<f64, NU, ND>::from_fn(|i, j| ud[i].eps.0.as_ref().map_or(0.0, |e| e[j]));
        let x = SVector::<f64, NX>::from_fn(|i, _| xa[i]);
        let j = self.bike.jacobians(&x, &u);
        // [df/dx 0 0] + df/du du/d[xa v].
        let chain = j.b * du;
        let mut a = SMatrix::<f64, NXA, NXA>::zeros();
        let mut b = SMatrix::<f64, NXA, NV>::zeros();
        let mut f = SVector::<f64, NXA>::zeros();
        for i in 0..NX {
            f[i] = j.f[i];
            for k in 0..NXA {
                a[(i, k)] = chain[(i, k)] + if k < NX { j.a[(i, k)] } else { 0.0 };
            }
            for k in 0..NV {
                b[(i, k)] = chain[(i, NXA + k)];
            }
        }
        f[Z] = xa[PHI] - self.rider.turn.phi;
        a[(Z, PHI)] = 1.0;
        (f, a, b)
    }

    /// The same numbers as [`Prediction::linearize`] by one forward pass with all
    /// 14 states and 2 inputs as directions (fixed-size, on the stack): the
    /// reference the chained linearization is tested against.
    pub fn linearize_one_pass(&self, xa: &SVector<f64, NXA>, v: &SVector<f64, NV>) -> Linearized {
        let (xd, vd) = seeded(xa, v);
        let fx = self.rhs(&xd, &vd);
        let eps =
            SMatrix::<f64, NXA, ND>::from_fn(|i, j| fx[i].eps.unwrap_generic(Const::<ND>, U1)[j]);
        let a = eps.fixed_view::<NXA, NXA>(0, 0).into_owned();
        let b = eps.fixed_view::<NXA, NV>(0, NXA).into_owned();
        (fx.map(|d| d.re), a, b)
    }

    /// Value and gradient (over the prediction states) of the rear slip lambda_r and
    /// of the front equivalent slip angle alpha_eq,f.
    pub fn slip_gradients(&self, x: &SVector<f64, NX>) -> ([f64; 2], [[f64; NXA]; 2]) {
        let xd =
            SVector::<DualSVec64<NX>, NX>::from_fn(|i, _| DualSVec64::from_re(x[i]).derivative(i));
        let ty = self.bike.bike().tyres(&xd);
        let grad = |d: &DualSVec64<NX>| {
            let e = d.eps.unwrap_generic(Const::<NX>, U1);
            std::array::from_fn(|i| if i < NX { e[i] } else { 0.0 })
        };
        (
            [ty.rear.lambda.re, ty.front.alpha_eq.re],
            [grad(&ty.rear.lambda), grad(&ty.front.alpha_eq)],
        )
    }
}

/// The prediction state and the inputs as 16-direction duals, each seeded in its
/// own direction (states first).
fn seeded(
    xa: &SVector<f64, NXA>,
    v: &SVector<f64, NV>,
) -> (SVector<DualSVec64<ND>, NXA>, SVector<DualSVec64<ND>, NV>) {
    (
        SVector::from_fn(|i, _| DualSVec64::from_re(xa[i]).derivative(i)),
        SVector::from_fn(|i, _| DualSVec64::from_re(v[i]).derivative(NXA + i)),
    )
}

/// Directions of the linearization: states and inputs.
pub const ND: usize = NXA + NV;
/// Size of the augmented matrix of the exact discretization, `[[A, B, c], 0]`.
pub const NAUG: usize = NXA + NV + 1;

/// Exact zero-order-hold discretization on fixed-size matrices (no heap):
/// `exp([[A, B, c], [0, 0, 0]] h)`, as `motodyn_linearize::jacobian::discretize`.
pub fn discretize_fixed(
    a: &SMatrix<f64, NXA, NXA>,
    b: &SMatrix<f64, NXA, NV>,
    c: &SVector<f64, NXA>,
    h: f64,
) -> SMatrix<f64, NAUG, NAUG> {
    let mut m = SMatrix::<f64, NAUG, NAUG>::zeros();
    m.fixed_view_mut::<NXA, NXA>(0, 0).copy_from(&(a * h));
    m.fixed_view_mut::<NXA, NV>(0, NXA).copy_from(&(b * h));
    m.fixed_view_mut::<NXA, 1>(0, ND).copy_from(&(c * h));
    m.exp()
}
