//! Energies, generalized forces and the equations of motion (MODEL.md sections 2-3).
//!
//! The kinetic energy is `T = 1/2 w' M(phi, delta) w` with the quasi-velocities
//! `w = [x1, y1, psid, phid, deltad, thrd, thfd]`. `M` is assembled from the bodies'
//! partial velocities ([`crate::kinematics`]), so `T` equals the paper's eqs. (10)-(14)
//! with the 1/2 on the Irz term restored and the wheel spin positive forward.
//! Its derivatives with respect to phi and delta (needed for `d/dt dT/dw` and
//! `dT/dq`) are taken by automatic differentiation: the same generic code runs on
//! `DualSVec<T, 2>`. The equations are Lagrange's in quasi-coordinates for
//! `(u, v, r) = (x1, y1, psid)` and ordinary ones for phi, delta, theta_r, theta_f:
//!
//! ```text
//! d/dt(dT/du) - r dT/dv           = Q_x1
//! d/dt(dT/dv) + r dT/du           = Q_y1
//! d/dt(dT/dr) - v dT/du + u dT/dv = Q_psi
//! d/dt(dT/dqd) - dT/dq + dV/dq    = Q_q,   q = phi, delta, theta_r, theta_f
//! ```
//!
//! collected as `M wdot = F`.

use crate::Scalar;
use crate::kinematics::Geometry;
use crate::params::Params;
use crate::state::w;
use nalgebra::{Const, Matrix3, SMatrix, SVector, U1};
use num_dual::DualSVec;

/// 7 x 7 matrix of the quasi-velocity equations.
pub type Mat7<T> = SMatrix<T, 7, 7>;
/// 7-vector of the quasi-velocity equations.
pub type Vec7<T> = SVector<T, 7>;

/// Which generalized forces act. All on for the models; the conservation tests
/// switch the non-conservative ones off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForceSwitches {
    /// Tyre forces Xr, Xf, Yr, Yf enter Q.
    pub tyres: bool,
    /// The front vertical-load terms (Zf in Q_phi and Q_delta), which do not come
    /// from a potential.
    pub front_load: bool,
}

impl Default for ForceSwitches {
    fn default() -> Self {
        Self { tyres: true, front_load: true }
    }
}

fn c<T: Scalar>(x: f64) -> T {
    T::from(x)
}

/// Mass matrix `M(phi, delta)`, `T = 1/2 w' M w` (eqs. 6-14).
pub fn mass_matrix<T: Scalar>(p: &Params, geo: &Geometry<T>) -> Mat7<T> {
    let m = &p.mass;
    let mut mm = Mat7::<T>::zeros();
    // Rear frame: translation of Gr, rotation with the tensor of eq. (9) (Irz as the
    // last entry; the paper prints Ifz), rotated from Sigma2 to Sigma1.
    let (jv_r, jw_r) = geo.rear_jacobians();
    let i_r2: Matrix3<T> =
        Matrix3::new(m.irx, 0.0, -m.crxz, 0.0, m.iry, 0.0, -m.crxz, 0.0, m.irz).map(c);
    let i_r1 = geo.r_phi * i_r2 * geo.r_phi.transpose();
    // Front frame: diagonal tensor in Sigma4.
    let (jv_f, jw_f) = geo.front_jacobians(&geo.gf);
    let i_f4: Matrix3<T> = Matrix3::from_diagonal(&nalgebra::Vector3::new(m.ifx, m.ify, m.ifz).map(c));
    let i_f1 = geo.r_front * i_f4 * geo.r_front.transpose();
    let body = jv_r.transpose() * jv_r * c::<T>(m.mr)
        + jw_r.transpose() * i_r1 * jw_r
        + jv_f.transpose() * jv_f * c::<T>(m.mf)
        + jw_f.transpose() * i_f1 * jw_f;
    mm.fixed_view_mut::<5, 5>(0, 0).copy_from(&body);
    // Wheel spin, positive forward (about -y): extra energy
    // i (1/2 thd^2 - omega_y thd), omega_y the frame's rate about the axle.
    let c_r = geo.y_rear.transpose() * jw_r;
    let c_f = geo.y_front.transpose() * jw_f;
    for k in 0..5 {
        let er = -(c_r[k] * m.iry_wheel);
        let ef = -(c_f[k] * m.ify_wheel);
        mm[(w::THR, k)] = er;
        mm[(k, w::THR)] = er;
        mm[(w::THF, k)] = ef;
        mm[(k, w::THF)] = ef;
    }
    mm[(w::THR, w::THR)] = c(m.iry_wheel);
    mm[(w::THF, w::THF)] = c(m.ify_wheel);
    mm
}

/// Potential energy, eq. (16) with the typo fixed: height = -z of each mass centre.
pub fn potential<T: Scalar>(p: &Params, geo: &Geometry<T>) -> T {
    -(geo.gr.z * (p.mass.mr * p.loads.g) + geo.gf.z * (p.mass.mf * p.loads.g))
}

/// Tyre forces `[Xr, Xf, Yr, Yf]` (N) and inputs `[tau, Trw]` (N m) -> generalized
/// forces `[Q_x1, Q_y1, Q_psi, Q_phi, Q_delta, Q_thr, Q_thf]` (eqs. 18-19, spin sign of
/// MODEL.md section 2).
pub fn generalized_forces<T: Scalar>(
    p: &Params,
    geo: &Geometry<T>,
    delta: T,
    deltad: T,
    tyre: &[T; 4],
    input: &[T; 2],
    sw: ForceSwitches,
) -> Vec7<T> {
    let g = &p.geometry;
    let zero = T::zero();
    let [xr, xf, yr, yf] = if sw.tyres { *tyre } else { [zero; 4] };
    let [tau, trw] = *input;
    let zf: T = if sw.front_load { c(p.loads.zf) } else { zero };
    let (sphi, cphi) = (geo.sphi, geo.cphi);
    let (cgam, sgam) = (geo.cgam, geo.sgam);
    let sdel = delta.sin();
    let (se, ce) = g.eps.sin_cos();
    // eq. (18)
    let q_x = xr + xf * cgam - yf * sgam;
    let q_y = yr + yf * cgam + xf * sgam;
    // eq. (19)
    let q_psi = yf * g.l - yr * g.b;
    let q_phi = -(sdel * g.t) * (zf * cphi - yf * sphi);
    let q_delta = -(deltad * p.steering.damper)
        + (((xf * cgam - yf * sgam) * ce + (yf * sphi - zf * cphi) * se) * sdel
            - (yf * cphi + zf * sphi))
            * g.t
        + tau;
    let q_thr = trw - xr * g.rr;
    let q_thf = -(xf * g.rf);
    Vec7::from([q_x, q_y, q_psi, q_phi, q_delta, q_thr, q_thf])
}

/// Mass matrix and right-hand side, `M wdot = F`, at (phi, delta, w) with the
/// generalized forces `q` (from [`generalized_forces`]).
///
/// `dM/dphi` and `dM/ddelta` come from evaluating [`mass_matrix`] and [`potential`] on
/// dual numbers in (phi, delta).
pub fn equations<T: Scalar>(p: &Params, phi: T, delta: T, wv: &Vec7<T>, q: &Vec7<T>) -> (Mat7<T>, Vec7<T>) {
    type D<T> = DualSVec<T, 2>;
    let phi_d = D::<T>::from_re(phi).derivative(0);
    let delta_d = D::<T>::from_re(delta).derivative(1);
    let geo = Geometry::new(p, phi_d, delta_d);
    let md = mass_matrix(p, &geo);
    let vd = potential(p, &geo);
    let split = |x: &D<T>| -> (T, T, T) {
        let e = x.eps.clone().unwrap_generic(Const::<2>, U1);
        (x.re, e[0], e[1])
    };
    let mut m = Mat7::<T>::zeros();
    let mut m_phi = Mat7::<T>::zeros();
    let mut m_del = Mat7::<T>::zeros();
    for j in 0..7 {
        for i in 0..7 {
            let (a, b, cc) = split(&md[(i, j)]);
            m[(i, j)] = a;
            m_phi[(i, j)] = b;
            m_del[(i, j)] = cc;
        }
    }
    let (_, dv_phi, dv_del) = split(&vd);
    let (u, v, r) = (wv[w::U], wv[w::V], wv[w::R]);
    let (phid, deltad) = (wv[w::PHID], wv[w::DELTAD]);
    let mom = m * wv; // dT/dw
    let mdot_w = (m_phi * phid + m_del * deltad) * wv; // d/dt(M) w
    let half = c::<T>(0.5);
    let dt_phi = (wv.transpose() * m_phi * wv)[0] * half;
    let dt_del = (wv.transpose() * m_del * wv)[0] * half;
    let mut f = q - mdot_w;
    f[w::U] += r * mom[w::V];
    f[w::V] -= r * mom[w::U];
    f[w::R] += v * mom[w::U] - u * mom[w::V];
    f[w::PHID] += dt_phi - dv_phi;
    f[w::DELTAD] += dt_del - dv_del;
    (m, f)
}

/// Solve `M x = f` for a symmetric positive definite `M` by an LDL' factorization,
/// generic over the scalar (so it runs on dual numbers).
pub fn solve_spd<T: Scalar, const N: usize>(m: &SMatrix<T, N, N>, f: &SVector<T, N>) -> SVector<T, N> {
    let mut l = SMatrix::<T, N, N>::zeros();
    let mut d = SVector::<T, N>::zeros();
    for j in 0..N {
        let mut dj = m[(j, j)];
        for k in 0..j {
            dj -= l[(j, k)] * l[(j, k)] * d[k];
        }
        d[j] = dj;
        for i in (j + 1)..N {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)] * d[k];
            }
            l[(i, j)] = s / dj;
        }
    }
    let mut y = *f;
    for i in 0..N {
        for k in 0..i {
            let t = l[(i, k)] * y[k];
            y[i] -= t;
        }
    }
    for i in 0..N {
        y[i] = y[i] / d[i];
    }
    for i in (0..N).rev() {
        for k in (i + 1)..N {
            let t = l[(k, i)] * y[k];
            y[i] -= t;
        }
    }
    y
}

/// Conserved quantities of the free motion, for the invariant tests and for users
/// checking their own integrations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Invariants {
    /// Kinetic energy T (J).
    pub kinetic: f64,
    /// Potential energy V (J).
    pub potential: f64,
    /// Horizontal linear momentum in the ground frame, (Px, Py) (kg m/s).
    pub momentum: [f64; 2],
    /// Angular momentum about the ground frame's vertical axis through its origin (kg m^2/s).
    pub angular_momentum_z: f64,
}

/// T, V, the horizontal momentum and the vertical angular momentum at a state
/// `(phi, delta, w)` and pose `(psi, X, Y)` of A.
pub fn invariants(p: &Params, phi: f64, delta: f64, wv: &Vec7<f64>, pose: [f64; 3]) -> Invariants {
    let geo = Geometry::new(p, phi, delta);
    let m = mass_matrix(p, &geo);
    let mom = m * wv;
    let [psi, x, y] = pose;
    let (s, cpsi) = psi.sin_cos();
    // dT/du, dT/dv are the linear momentum in Sigma1; dT/dr is the angular momentum
    // about the vertical through A.
    let px = mom[w::U] * cpsi - mom[w::V] * s;
    let py = mom[w::U] * s + mom[w::V] * cpsi;
    Invariants {
        kinetic: 0.5 * wv.dot(&mom),
        potential: potential(p, &geo),
        momentum: [px, py],
        angular_momentum_z: mom[w::R] + x * py - y * px,
    }
}
