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
use num_dual::{Dual64, DualSVec64};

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

    /// `d xa / dt` on any scalar.
    pub fn rhs<T: Scalar>(&self, xa: &SVector<T, NXA>, v: &SVector<T, NV>) -> SVector<T, NXA> {
        let x = SVector::<T, NX>::from_fn(|i, _| xa[i]);
        let (g, r) = (&self.rider.gains, &self.rider.turn);
        let tau_rider = (x[PHI] - r.phi) * g.k_phi
            + (x[DELTA] - r.delta) * g.k_delta
            + (x[PSID] - r.psid) * g.k_psid
            + x[PHID] * g.k_phid
            + x[DELTAD] * g.k_deltad
            + xa[Z] * g.k_int
            + r.tau;
        let over = x[DELTA].re().abs() - self.lock.angle;
        let tau_lock = if over > 0.0 {
            let s = x[DELTA].re().signum();
            -(x[DELTA] * s - self.lock.angle) * (s * self.lock.stiffness)
                - x[DELTAD] * self.lock.damping
        } else {
            T::zero()
        };
        let guard = (x[THRD] * (1.0 / self.guard_rate)).tanh();
        let u = SVector::<T, NU>::new(tau_rider + tau_lock + v[V_TAU], v[V_TRW] * guard);
        let dx = self.bike.rhs(&x, &u);
        SVector::<T, NXA>::from_fn(|i, _| if i < NX { dx[i] } else { x[PHI] - r.phi })
    }

    /// `f(xa0, v0)`, `A`, `B` by automatic differentiation: one forward pass per
    /// direction on `Dual64` (a value and one derivative, no heap, no `Option`).
    ///
    /// The numbers are those of one pass over all 16 directions
    /// ([`Prediction::linearize_one_pass`]), to rounding, in about half the time:
    /// the model's right-hand side nests dual numbers of its own (S3's expansion in
    /// delta, the Lagrange terms), and a 16-direction dual carried through them
    /// costs more than 16 single-direction passes, mostly in copying the wide
    /// numbers (`cargo bench -p motodyn-mpc -- linearize`). The rider's integrator
    /// needs no pass: it enters only through the rider's torque, as the added
    /// torque does, so its column is `k_int` times the added torque's (and 0 in the
    /// integrator's own row).
    pub fn linearize(
        &self,
        xa: &SVector<f64, NXA>,
        v: &SVector<f64, NV>,
    ) -> (
        SVector<f64, NXA>,
        SMatrix<f64, NXA, NXA>,
        SMatrix<f64, NXA, NV>,
    ) {
        let mut a = SMatrix::<f64, NXA, NXA>::zeros();
        let mut b = SMatrix::<f64, NXA, NV>::zeros();
        let mut f0 = SVector::<f64, NXA>::zeros();
        for d in (0..ND).filter(|&d| d != Z) {
            let seed = |i: usize, re: f64| {
                let x = Dual64::from_re(re);
                if i == d { x.derivative() } else { x }
            };
            let xd = SVector::<Dual64, NXA>::from_fn(|i, _| seed(i, xa[i]));
            let vd = SVector::<Dual64, NV>::from_fn(|i, _| seed(NXA + i, v[i]));
            let fx = self.rhs(&xd, &vd);
            for i in 0..NXA {
                if d < NXA {
                    a[(i, d)] = fx[i].eps;
                } else {
                    b[(i, d - NXA)] = fx[i].eps;
                }
            }
            f0 = fx.map(|x| x.re);
        }
        let k_int = self.rider.gains.k_int;
        for i in 0..NX {
            a[(i, Z)] = k_int * b[(i, V_TAU)];
        }
        (f0, a, b)
    }

    /// The same numbers as [`Prediction::linearize`] by one forward pass with all
    /// 14 states and 2 inputs as directions (fixed-size, on the stack): the
    /// reference the grouped passes are tested against.
    pub fn linearize_one_pass(
        &self,
        xa: &SVector<f64, NXA>,
        v: &SVector<f64, NV>,
    ) -> (
        SVector<f64, NXA>,
        SMatrix<f64, NXA, NXA>,
        SMatrix<f64, NXA, NV>,
    ) {
        let xd = SVector::<DualSVec64<ND>, NXA>::from_fn(|i, _| {
            DualSVec64::from_re(xa[i]).derivative(i)
        });
        let vd = SVector::<DualSVec64<ND>, NV>::from_fn(|i, _| {
            DualSVec64::from_re(v[i]).derivative(NXA + i)
        });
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
