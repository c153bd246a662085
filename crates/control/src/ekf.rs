//! The extended Kalman filter: model S with the rider's law (about the believed
//! turn) and the steering lock, on the controller's nominal parameters, with the
//! road's friction scale and the IMU's six biases as augmented states.
//!
//! State (21): `[x (13), z (the rider's integrator), mu (friction scale on the
//! nominal dx and dy), b_gyro (3), b_accel (3)]`. Inputs between readings: the
//! added steering torque and the applied rear torque of the last reading (known
//! exactly; held until the next). The gyro biases start at the standstill
//! calibration's offsets when the sensors had one
//! ([`LoopContext::gyro_calibration`], docs/SENSORS.md), as sure as it was; the
//! accelerometers' at zero, with their datasheet offsets' spread.
//!
//! - Prediction from one reading's time to the next: the model linearized once
//!   per control step, at the filter's state where the step's readings begin
//!   (S's exact Jacobians by blocks, chained through the rider's law and the
//!   lock by a forward AD pass; the friction column by a forward difference in
//!   `mu`, since the parameters are numbers, not duals), its right-hand side
//!   carried to the filter's later states and inputs to first order; then the
//!   exact zero-order-hold step of that affine model (`exp([[F, f], [0, 0]]
//!   h)`): stable across the tyres' and wheels' millisecond modes. The IMU's
//!   biases have no dynamics and drive none, so the exponential is taken of the
//!   15 dynamic states' block only, with three affine columns (the right-hand
//!   side and the two inputs' columns), once per interval length met in the
//!   step: the readings come 5 ms apart, so one exponential serves the step.
//!   `P+ = Phi (P + Qc h/2) Phi' + Qc h/2`, the trapezoidal integral of the
//!   process noise.
//! - Correction per reading: the IMU through [`imu_signal`] (differentiated
//!   exactly, its dependence on the state rates chained through the step's
//!   Jacobian), the wheel speeds and the steering angle as states; the Joseph
//!   form keeps `P` symmetric positive definite, which is checked (Cholesky)
//!   after every correction.
//! - The estimate at a control step: the filter's state predicted from its last
//!   reading to the step's time (the readings arrive late by the sensors'
//!   latency).
//!
//! Measurement noise from the sensors' specifications ([`LoopContext::sensors`]):
//! white noise at the sample rate, and the wheel speeds' tooth counting as a
//! uniform quantization at both ends of a sample (`dtheta / (T sqrt(6))`).
//!
//! Cost (`cargo bench -p motodyn-mpc -- "one MPC step, Condensed QP, plant S |one
//! EKF update"`, medians of one run): 71 us per control step against 304 us for the
//! MPC's step (the MPC with the filter 1.23 times the MPC alone). Before, 122 us
//! against 276 us in another run, with a linearization and an exponential per
//! reading (three per step) and the Joseph form as two N x N triple products; the
//! estimates agree (`tests/ekf.rs` on the reference lowside, plant friction 1,
//! both with the gyros' calibration and without the warm-up: roll error RMS 0.125
//! against 0.123 deg, max 2.36 against 2.32 deg, friction at 5.75 s 1.003 both), and `tests` below holds the reused transition to
//! a fresh exponential at the moved point.

use crate::controller::{ControllerError, LoopContext};
use crate::estimator::{Estimate, Estimator, Friction};
use crate::prediction::{NXA, Prediction};
use crate::sensing::{Reading, Value};
use crate::settings::EstimatorSettings;
use motodyn_model::sensors::{SensorSuite, imu_signal};
use motodyn_model::state::*;
use motodyn_model::{Model, Params, S};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::DualSVec64;

/// Filter states.
pub const NE: usize = 21;
/// Index of the rider's integrator.
pub const EZ: usize = 13;
/// Index of the friction scale.
pub const EMU: usize = 14;
/// First gyro bias.
pub const EBG: usize = 15;
/// First accelerometer bias.
pub const EBA: usize = 18;
/// The states with dynamics: the 13, the rider's integrator and the friction
/// scale. The IMU's biases (random walks) enter the measurements only, so the
/// transition matrix is `[[exp(A_d h), 0], [0, I]]` and the exponential is taken
/// of the dynamic block alone (16 x 16 with the affine column, not 22 x 22).
const NDYN: usize = EBG;
const NAUG: usize = NDYN + 3;

type Mat = SMatrix<f64, NE, NE>;
type Vec21 = SVector<f64, NE>;

/// One Kalman prediction: `P <- Phi P Phi' + Qd`, symmetrized.
pub fn kalman_predict<const N: usize>(
    p: &mut SMatrix<f64, N, N>,
    phi: &SMatrix<f64, N, N>,
    qd: &SMatrix<f64, N, N>,
) {
    let next = phi * *p * phi.transpose() + qd;
    *p = (next + next.transpose()) * 0.5;
}

/// One Kalman correction with measurement `y`, its prediction `h`, Jacobian
/// `hm` and noise covariance `r`, in Joseph form: `(I - K H) P (I - K H)' + K R
/// K'`, evaluated as `P - K H P - (K H P)' + K S K'` (`S = H P H' + R`), the
/// same function of the gain (so as insensitive to rounding in `K`, to first
/// order) at `O(N^2 M)` instead of `O(N^3)`.
///
/// # Errors
/// The innovation covariance or the updated `P` is not positive definite.
pub fn kalman_correct<const N: usize, const M: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    y: &SVector<f64, M>,
    h: &SVector<f64, M>,
    hm: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<(), String> {
    let pht = *p * hm.transpose();
    let s = hm * pht + r;
    let chol = s
        .cholesky()
        .ok_or("the innovation covariance is not positive definite")?;
    let k = chol.solve(&pht.transpose()).transpose();
    *x += k * (y - h);
    let khp = k * pht.transpose();
    let next = *p - khp - khp.transpose() + (k * s) * k.transpose();
    *p = (next + next.transpose()) * 0.5;
    if p.cholesky().is_none() {
        return Err("the covariance lost positive definiteness".into());
    }
    Ok(())
}

/// The filter.
#[derive(Clone)]
pub struct Ekf {
    settings: EstimatorSettings,
    /// Nominal parameters (friction scale 1).
    params: Params,
    /// The rider's law and the lock about the believed turn (its bike unused
    /// but for the parameters).
    prediction: Option<Prediction<S>>,
    suite: Option<SensorSuite>,
    x: Vec21,
    p: Mat,
    t: f64,
    /// The inputs held since the last reading: (tau_add, trw).
    held: (f64, f64),
}

impl std::fmt::Debug for Ekf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ekf")
            .field("t", &self.t)
            .field("x", &self.x)
            .finish_non_exhaustive()
    }
}

/// The model's right-hand side and its Jacobian over the filter state at one
/// point `(x0, u0)`. S is affine in its inputs, and the filter carries `f` to
/// nearby points to first order in the state: `f(x, u) = f0 + A (x - x0) +
/// B (u - u0)` (see [`Linear::f_at`]).
#[derive(Clone)]
struct Linear {
    x0: Vec21,
    /// `(tau_add, trw)` at the point.
    u0: (f64, f64),
    f0: Vec21,
    /// `d f / d xi`.
    a: Mat,
    /// `d f / d tau`: the steering torque's column (also for the torque noise).
    b_tau: Vec21,
    /// `d f / d Trw`.
    b_trw: Vec21,
}

impl Linear {
    /// The right-hand side at `(x, u)`, to first order about the point.
    fn f_at(&self, x: &Vec21, u: (f64, f64)) -> Vec21 {
        self.f0
            + self.a * (x - self.x0)
            + self.b_tau * (u.0 - self.u0.0)
            + self.b_trw * (u.1 - self.u0.1)
    }
}

/// The exact zero-order-hold step of a [`Linear`] model over `h`: the
/// transition `Phi = exp(A h)` and `G = Gamma [f0, b_tau, b_trw]`, `Gamma =
/// int_0^h exp(A s) ds`, from one exponential of the dynamic block with three
/// affine columns. The step from `(x, u)` is then `Gamma f(x, u) = G_f0 + (Phi -
/// I)(x - x0) + G_tau (u - u0) + G_trw (u - u0)` (as `Gamma A = Phi - I`),
/// with no further exponential.
#[derive(Clone)]
struct Transition {
    h: f64,
    phi: Mat,
    g: SMatrix<f64, NE, 3>,
}

impl Transition {
    fn of(lin: &Linear, h: f64) -> Self {
        let mut m = SMatrix::<f64, NAUG, NAUG>::zeros();
        m.fixed_view_mut::<NDYN, NDYN>(0, 0)
            .copy_from(&(lin.a.fixed_view::<NDYN, NDYN>(0, 0) * h));
        for (c, v) in [&lin.f0, &lin.b_tau, &lin.b_trw].into_iter().enumerate() {
            m.fixed_view_mut::<NDYN, 1>(0, NDYN + c)
                .copy_from(&(v.fixed_rows::<NDYN>(0) * h));
        }
        let e = m.exp();
        let mut phi = Mat::identity();
        phi.fixed_view_mut::<NDYN, NDYN>(0, 0)
            .copy_from(&e.fixed_view::<NDYN, NDYN>(0, 0));
        let mut g = SMatrix::<f64, NE, 3>::zeros();
        g.fixed_view_mut::<NDYN, 3>(0, 0)
            .copy_from(&e.fixed_view::<NDYN, 3>(0, NDYN));
        Self { h, phi, g }
    }

    /// The state's increment over the step from `(x, u)`.
    fn increment(&self, lin: &Linear, x: &Vec21, u: (f64, f64)) -> Vec21 {
        let dx = x - lin.x0;
        self.g.column(0)
            + (self.phi * dx - dx)
            + self.g.column(1) * (u.0 - lin.u0.0)
            + self.g.column(2) * (u.1 - lin.u0.1)
    }
}

/// One control step's model: the linearization at the filter's state when the
/// step's readings begin, and the transitions over the intervals met (the
/// readings come at a few fixed intervals, so one or two exponentials serve a
/// step).
struct StepModel {
    lin: Linear,
    /// The continuous process noise: `Qc h / 2` is added on both sides of the
    /// transition (the trapezoidal `Qd`).
    qc: Mat,
    transitions: [Option<Transition>; 3],
}

impl StepModel {
    fn new(lin: Linear, qc: Mat) -> Self {
        Self {
            lin,
            qc,
            transitions: [None, None, None],
        }
    }

    /// The slot of the transition over `h`, computed once per step.
    fn slot(&mut self, h: f64) -> usize {
        let same = |t: &Option<Transition>| t.as_ref().is_some_and(|t| (t.h - h).abs() <= 1e-9 * h);
        if let Some(i) = self.transitions.iter().position(same) {
            return i;
        }
        let i = self
            .transitions
            .iter()
            .position(Option::is_none)
            .unwrap_or(self.transitions.len() - 1);
        self.transitions[i] = Some(Transition::of(&self.lin, h));
        i
    }

    /// `(xi, P)` advanced by `h` with the inputs `u`; only the diagonal of `P`
    /// when `full` is false (an output prediction needs no more).
    fn advance(&mut self, xi: &mut Vec21, p: &mut Mat, h: f64, u: (f64, f64), full: bool) {
        if h <= 0.0 {
            return;
        }
        let i = self.slot(h);
        let Some(t) = &self.transitions[i] else {
            return;
        };
        let qh = self.qc * (0.5 * h);
        *xi += t.increment(&self.lin, xi, u);
        let mut m = *p + qh;
        if full {
            kalman_predict(&mut m, &t.phi, &qh);
            *p = m;
        } else {
            let tm = t.phi * m;
            for i in 0..NE {
                p[(i, i)] = tm.row(i).dot(&t.phi.row(i)) + qh[(i, i)];
            }
        }
    }
}

impl Ekf {
    /// A filter with this tuning (built on `reset`).
    pub fn new(settings: EstimatorSettings) -> Self {
        Self {
            settings,
            params: Params::default(),
            prediction: None,
            suite: None,
            x: Vec21::zeros(),
            p: Mat::zeros(),
            t: 0.0,
            held: (0.0, 0.0),
        }
    }

    fn bike(&self, mu: f64) -> Result<S, ControllerError> {
        let mut p = self.params.clone();
        p.scale_friction(mu.clamp(0.2, 3.0));
        Ok(S::new(p)?)
    }

    /// `f(xi)` and `d f / d xi` with the inputs `held`.
    fn linear(&self, xi: &Vec21, held: (f64, f64)) -> Result<Linear, ControllerError> {
        let pred = self.prediction.as_ref().ok_or("the filter was not reset")?;
        let mu = xi[EMU];
        let bike = self.bike(mu)?;
        let xs = SVector::<f64, NX>::from_fn(|i, _| xi[i]);
        // The steering torque and its gradient over [x, z].
        let xa = SVector::<DualSVec64<NXA>, NXA>::from_fn(|i, _| {
            DualSVec64::from_re(xi[i]).derivative(i)
        });
        let tau = pred.steering_torque(&xa);
        let g = tau.eps.unwrap_generic(Const::<NXA>, U1);
        let u = SVector::<f64, NU>::new(tau.re + held.0, held.1);
        let j = bike.jacobians(&xs, &u);
        // Friction column by a forward difference (relative step 1e-6: the
        // error, of order 1e-6 of the column's curvature, is far below what the
        // filter resolves).
        let e = 1e-6;
        let fp = self.bike(mu + e)?.rhs(&xs, &u);
        let mut f = Vec21::zeros();
        let mut a = Mat::zeros();
        let mut b_tau = Vec21::zeros();
        let mut b_trw = Vec21::zeros();
        for i in 0..NX {
            f[i] = j.f[i];
            for k in 0..NXA {
                a[(i, k)] = j.b[(i, TAU)] * g[k] + if k < NX { j.a[(i, k)] } else { 0.0 };
            }
            a[(i, EMU)] = (fp[i] - j.f[i]) / e;
            b_tau[i] = j.b[(i, TAU)];
            b_trw[i] = j.b[(i, TRW)];
        }
        f[EZ] = xi[PHI] - pred.rider.turn.phi;
        a[(EZ, PHI)] = 1.0;
        Ok(Linear {
            x0: *xi,
            u0: held,
            f0: f,
            a,
            b_tau,
            b_trw,
        })
    }

    /// Continuous process noise (diagonal, plus the steering torque's column).
    fn process_noise(&self, lin_b_tau: &SVector<f64, NE>) -> Mat {
        let s = &self.settings;
        let mut q = Mat::zeros();
        for (i, v) in [
            (X1, s.velocity_noise),
            (Y1, s.velocity_noise),
            (PSID, s.rate_noise),
            (PHID, s.rate_noise),
            (DELTAD, s.rate_noise),
            (THRD, s.spin_noise),
            (THFD, s.spin_noise),
            (XR, s.force_noise),
            (XF, s.force_noise),
            (YR, s.force_noise),
            (YF, s.force_noise),
            (EMU, s.friction_walk),
        ] {
            q[(i, i)] = v * v;
        }
        q += lin_b_tau * lin_b_tau.transpose() * (s.torque_noise * s.torque_noise);
        if let Some(suite) = &self.suite {
            for k in 0..3 {
                q[(EBG + k, EBG + k)] = suite.imu.gyro.bias_walk.powi(2).max(1e-14);
                q[(EBA + k, EBA + k)] = suite.imu.accel.bias_walk.powi(2).max(1e-14);
            }
        }
        q
    }

    /// Correct with one reading; `lin` the step's linearization (the state
    /// rates at the filter's state from it, to first order).
    fn correct(&mut self, r: &Reading, lin: &Linear) -> Result<(), ControllerError> {
        let suite = self.suite.as_ref().ok_or("the filter has no sensors")?;
        match r.value {
            Value::Imu { gyro, accel } => {
                let imu = suite.imu;
                let rates = lin.f_at(&self.x, self.held);
                // h(xi) = imu(x, f(xi)) + biases: d h = h_x + h_dx A.
                const ND: usize = 2 * NX;
                let xd = SVector::<DualSVec64<ND>, NX>::from_fn(|i, _| {
                    DualSVec64::from_re(self.x[i]).derivative(i)
                });
                let dxd = SVector::<DualSVec64<ND>, NX>::from_fn(|i, _| {
                    DualSVec64::from_re(rates[i]).derivative(NX + i)
                });
                let (w, f) = imu_signal(&xd, &dxd, imu.position, self.params.loads.g);
                let mut h = SVector::<f64, 6>::zeros();
                let mut hm = SMatrix::<f64, 6, NE>::zeros();
                for (k, d) in w.iter().chain(f.iter()).enumerate() {
                    let e = d.eps.unwrap_generic(Const::<ND>, U1);
                    h[k] = d.re;
                    for j in 0..NE {
                        let mut v = if j < NX { e[j] } else { 0.0 };
                        for i in 0..NX {
                            v += e[NX + i] * lin.a[(i, j)];
                        }
                        hm[(k, j)] = v;
                    }
                }
                for k in 0..3 {
                    h[k] += self.x[EBG + k];
                    hm[(k, EBG + k)] = 1.0;
                    h[3 + k] += self.x[EBA + k];
                    hm[(3 + k, EBA + k)] = 1.0;
                }
                let (gs, as_) = (
                    imu.gyro.sample_sd(imu.rate_hz),
                    imu.accel.sample_sd(imu.rate_hz),
                );
                let rm = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::new(
                    gs * gs,
                    gs * gs,
                    gs * gs,
                    as_ * as_,
                    as_ * as_,
                    as_ * as_,
                ));
                let y =
                    SVector::<f64, 6>::new(gyro[0], gyro[1], gyro[2], accel[0], accel[1], accel[2]);
                kalman_correct(&mut self.x, &mut self.p, &y, &h, &hm, &rm)?;
            }
            Value::Wheels { rear, front } => {
                let ws = suite.wheel_speed;
                let dt = 1.0 / ws.rate_hz;
                let tooth = std::f64::consts::TAU / f64::from(ws.teeth);
                let var = (tooth / dt).powi(2) / 6.0
                    + ws.noise.sample_sd(ws.rate_hz).powi(2)
                    + ws.noise.bias.powi(2) / 3.0;
                let mut hm = SMatrix::<f64, 2, NE>::zeros();
                hm[(0, THRD)] = 1.0;
                hm[(1, THFD)] = 1.0;
                let h = SVector::<f64, 2>::new(self.x[THRD], self.x[THFD]);
                let rm = SMatrix::<f64, 2, 2>::identity() * var;
                kalman_correct(
                    &mut self.x,
                    &mut self.p,
                    &SVector::<f64, 2>::new(rear, front),
                    &h,
                    &hm,
                    &rm,
                )?;
            }
            Value::Steer { delta } => {
                let st = suite
                    .steer_angle
                    .ok_or("a steer reading without the sensor")?;
                let var = st.noise.sample_sd(st.rate_hz).powi(2) + st.noise.bias.powi(2) / 3.0;
                let mut hm = SMatrix::<f64, 1, NE>::zeros();
                hm[(0, DELTA)] = 1.0;
                let h = SVector::<f64, 1>::new(self.x[DELTA]);
                kalman_correct(
                    &mut self.x,
                    &mut self.p,
                    &SVector::<f64, 1>::new(delta),
                    &h,
                    &hm,
                    &SMatrix::<f64, 1, 1>::new(var),
                )?;
            }
        }
        Ok(())
    }

    fn estimate_of(xi: &Vec21, p: &Mat) -> Estimate {
        Estimate {
            x: SVector::<f64, NX>::from_fn(|i, _| xi[i]),
            rider_integrator: xi[EZ],
            sd: SVector::<f64, NX>::from_fn(|i, _| p[(i, i)].max(0.0).sqrt()),
            friction: Some(Friction {
                scale: xi[EMU],
                sd: p[(EMU, EMU)].max(0.0).sqrt(),
            }),
        }
    }
}

impl Estimator for Ekf {
    fn name(&self) -> &str {
        "ekf"
    }

    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        let suite = ctx
            .sensors
            .ok_or("the ekf needs sensors: [sensors] preset = \"production\"")?;
        self.params = ctx.params.clone();
        self.prediction = Some(Prediction::new(
            S::new(ctx.params.clone())?,
            ctx.scenario,
            ctx.turn(),
        ));
        self.suite = Some(suite.clone());
        self.x = Vec21::zeros();
        for i in 0..NX {
            self.x[i] = ctx.trim.x[i];
        }
        self.x[EMU] = 1.0;
        let deg = 1f64.to_radians();
        let mut sd = Vec21::zeros();
        for (i, v) in [
            (PHI, 2.0 * deg),
            (DELTA, 0.5 * deg),
            (X1, 0.5),
            (Y1, 0.1),
            (PSID, 0.02),
            (PHID, 0.02),
            (DELTAD, 0.05),
            (THRD, 1.0),
            (THFD, 1.0),
            (XR, 100.0),
            (XF, 100.0),
            (YR, 100.0),
            (YF, 100.0),
            (EZ, 0.01),
            (EMU, self.settings.initial_friction_sd),
        ] {
            sd[i] = v;
        }
        for k in 0..3 {
            sd[EBG + k] = suite.imu.gyro.bias.max(1e-6) / 3f64.sqrt();
            sd[EBA + k] = suite.imu.accel.bias.max(1e-6) / 3f64.sqrt();
        }
        // The standstill calibration, when there is one, starts the gyro biases
        // at the measured offsets, as sure as the measurement was.
        if let Some(cal) = ctx.gyro_calibration {
            for k in 0..3 {
                self.x[EBG + k] = cal.offset[k];
                sd[EBG + k] = cal.sd.max(1e-6);
            }
        }
        self.p = Mat::from_diagonal(&sd.component_mul(&sd));
        self.t = ctx.readings_from;
        self.held = (0.0, 0.0);
        Ok(())
    }

    fn update(&mut self, t: f64, readings: &[Reading]) -> Result<Estimate, ControllerError> {
        // One linearization per control step, at the state where its readings
        // begin; every interval of the step runs on it (f carried to first
        // order), and the step's few interval lengths each take one exponential.
        let lin = self.linear(&self.x, self.held)?;
        let qc = self.process_noise(&lin.b_tau);
        let mut step = StepModel::new(lin, qc);
        for r in readings {
            let h = r.t - self.t;
            step.advance(&mut self.x, &mut self.p, h, self.held, true);
            self.t = self.t.max(r.t);
            self.correct(r, &step.lin)?;
            self.held = (r.tau_add, r.trw);
        }
        let (mut x, mut p) = (self.x, self.p);
        step.advance(&mut x, &mut p, t - self.t, self.held, false);
        Ok(Self::estimate_of(&x, &p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear model with the filter's structure (biases drive nothing) and
    /// a spread of time scales, from a fixed pseudo-random sequence.
    fn model() -> Linear {
        let mut seed = 12345u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut a = Mat::zeros();
        for i in 0..NDYN {
            for j in 0..NDYN {
                a[(i, j)] = 20.0 * next();
            }
            a[(i, i)] -= 10f64.powf(1.0 + 2.0 * (i as f64) / NDYN as f64);
        }
        let v = |next: &mut dyn FnMut() -> f64| {
            let mut v = Vec21::zeros();
            for i in 0..NDYN {
                v[i] = 10.0 * next();
            }
            v
        };
        let (f0, b_tau, b_trw) = (v(&mut next), v(&mut next), v(&mut next));
        let x0 = Vec21::from_fn(|_, _| next());
        Linear {
            x0,
            u0: (0.3, -20.0),
            f0,
            a,
            b_tau,
            b_trw,
        }
    }

    #[test]
    fn a_transition_reused_at_a_moved_point_is_the_exact_step_there() {
        // Gamma f(x, u) from the transition at (x0, u0) against a fresh
        // exponential with the point moved to (x, u): equal for an affine model.
        let lin = model();
        let h = 0.005;
        let t = Transition::of(&lin, h);
        let x = lin.x0 + Vec21::from_fn(|i, _| 0.01 * (i as f64 - 10.0));
        let u = (1.1, -150.0);
        let moved = Linear {
            x0: x,
            u0: u,
            f0: lin.f_at(&x, u),
            ..lin.clone()
        };
        let fresh = Transition::of(&moved, h);
        let reused = t.increment(&lin, &x, u);
        let err = (reused - fresh.g.column(0)).norm() / fresh.g.column(0).norm();
        println!("relative difference {err:.2e}");
        assert!(err < 1e-10, "{err}");
        assert!((t.phi - fresh.phi).norm() < 1e-14);
        // The biases neither move nor drive.
        for k in EBG..NE {
            assert_eq!(reused[k], 0.0);
            assert_eq!(t.phi[(k, k)], 1.0);
        }
    }
}
