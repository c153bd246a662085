//! Energies, generalized forces and the equations of motion (docs/MODEL.md sections 2-3).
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
use crate::kinematics::{Attitude, Geometry};
use crate::params::Params;
use crate::small::{combine5, dot, mtv3, mv3};
use crate::state::w;
use nalgebra::{Const, SMatrix, SVector, U1, Vector3};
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
        Self {
            tyres: true,
            front_load: true,
        }
    }
}

fn c<T: Scalar>(x: f64) -> T {
    T::from(x)
}

/// Mass matrix `M(phi, delta)`, `T = 1/2 w' M w` (eqs. 6-14).
pub fn mass_matrix<T: Scalar>(p: &Params, geo: &Geometry<T>) -> Mat7<T> {
    let m = &p.mass;
    let mut mm = Mat7::<T>::zeros();
    let (jv_r, jw_r) = geo.rear_jacobians();
    let (jv_f, jw_f) = geo.front_jacobians(&geo.gf);
    // Angular momenta of unit partial angular velocities: I1 col = R I R' col.
    let hr: [Vector3<T>; 5] = std::array::from_fn(|k| rear_inertia_times(m, geo, &jw_r[k]));
    let hf: [Vector3<T>; 5] = std::array::from_fn(|k| front_inertia_times(m, geo, &jw_f[k]));
    for i in 0..5 {
        for j in i..5 {
            let e = dot(&jv_r[i], &jv_r[j]) * m.mr
                + dot(&jw_r[i], &hr[j])
                + dot(&jv_f[i], &jv_f[j]) * m.mf
                + dot(&jw_f[i], &hf[j]);
            mm[(i, j)] = e;
            mm[(j, i)] = e;
        }
    }
    // Wheel spin, positive forward (about -y): extra energy
    // i (1/2 thd^2 - omega_y thd), omega_y the frame's rate about the axle.
    for k in 0..5 {
        let er = -(dot(&geo.y_rear, &jw_r[k]) * m.iry_wheel);
        let ef = -(dot(&geo.y_front, &jw_f[k]) * m.ify_wheel);
        mm[(w::THR, k)] = er;
        mm[(k, w::THR)] = er;
        mm[(w::THF, k)] = ef;
        mm[(k, w::THF)] = ef;
    }
    mm[(w::THR, w::THR)] = c(m.iry_wheel);
    mm[(w::THF, w::THF)] = c(m.ify_wheel);
    mm
}

/// Rear frame: the tensor of eq. (9) in Sigma2 (Irz as the last entry; the paper
/// prints Ifz) applied to an angular velocity given in Sigma1, result in Sigma1.
fn rear_inertia_times<T: Scalar>(
    m: &crate::params::Mass,
    geo: &Geometry<T>,
    om: &Vector3<T>,
) -> Vector3<T> {
    let o = mtv3(&geo.r_phi, om);
    let h = Vector3::new(
        o.x * m.irx - o.z * m.crxz,
        o.y * m.iry,
        o.z * m.irz - o.x * m.crxz,
    );
    mv3(&geo.r_phi, &h)
}

/// Front frame: diagonal tensor in Sigma4, in and out in Sigma1.
fn front_inertia_times<T: Scalar>(
    m: &crate::params::Mass,
    geo: &Geometry<T>,
    om: &Vector3<T>,
) -> Vector3<T> {
    let o = mtv3(&geo.r_front, om);
    mv3(
        &geo.r_front,
        &Vector3::new(o.x * m.ifx, o.y * m.ify, o.z * m.ifz),
    )
}

/// Generalized momentum `p = dT/dw = M w`, computed from the bodies' velocities
/// (cheaper than forming `M`; used on dual numbers for `d/dt(M) w` and `dT/dq`).
pub fn momentum<T: Scalar>(p: &Params, geo: &Geometry<T>, wv: &Vec7<T>) -> Vec7<T> {
    let m = &p.mass;
    let w5 = [wv[0], wv[1], wv[2], wv[3], wv[4]];
    let (jv_r, jw_r) = geo.rear_jacobians();
    let (jv_f, jw_f) = geo.front_jacobians(&geo.gf);
    let v_r = combine5(&jv_r, &w5) * c::<T>(m.mr);
    let v_f = combine5(&jv_f, &w5) * c::<T>(m.mf);
    let om_r = combine5(&jw_r, &w5);
    let om_f = combine5(&jw_f, &w5);
    let (thr, thf) = (wv[w::THR], wv[w::THF]);
    // Wheel spin adds -i thd about the axle to each frame's angular momentum.
    let h_r = rear_inertia_times(m, geo, &om_r) - geo.y_rear * (thr * m.iry_wheel);
    let h_f = front_inertia_times(m, geo, &om_f) - geo.y_front * (thf * m.ify_wheel);
    let mut out = Vec7::<T>::zeros();
    for k in 0..5 {
        out[k] =
            dot(&jv_r[k], &v_r) + dot(&jw_r[k], &h_r) + dot(&jv_f[k], &v_f) + dot(&jw_f[k], &h_f);
    }
    out[w::THR] = (thr - dot(&geo.y_rear, &om_r)) * m.iry_wheel;
    out[w::THF] = (thf - dot(&geo.y_front, &om_f)) * m.ify_wheel;
    out
}

/// Potential energy, eq. (16) with the typo fixed: height = -z of each mass centre.
pub fn potential<T: Scalar>(p: &Params, geo: &Geometry<T>) -> T {
    -(geo.gr.z * (p.mass.mr * p.loads.g) + geo.gf.z * (p.mass.mf * p.loads.g))
}

/// Tyre forces `[Xr, Xf, Yr, Yf]` (N) and inputs `[tau, Trw]` (N m), at the roll and
/// front-wheel heading of `att` ([`Geometry::attitude`]) -> generalized
/// forces `[Q_x1, Q_y1, Q_psi, Q_phi, Q_delta, Q_thr, Q_thf]` (eqs. 18-19, spin sign of
/// docs/MODEL.md section 2).
pub fn generalized_forces<T: Scalar>(
    p: &Params,
    att: &Attitude<T>,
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
    let (sphi, cphi) = (att.sphi, att.cphi);
    let (cgam, sgam) = (att.cgam, att.sgam);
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
/// `dM/dphi w`, `dM/ddelta w` and the gradient of `V` come from evaluating
/// [`momentum`] and [`potential`] on dual numbers in (phi, delta) ([`energy_terms`]).
pub fn equations<T: Scalar>(
    p: &Params,
    phi: T,
    delta: T,
    wv: &Vec7<T>,
    q: &Vec7<T>,
) -> (Mat7<T>, Vec7<T>) {
    let geo = Geometry::new(p, phi, delta);
    equations_at(p, &geo, phi, delta, wv, q)
}

/// What Lagrange's equations need of the energies at one `(phi, delta, w)`: the
/// momentum `p = dT/dw = M w`, its partial derivatives in phi and delta at fixed `w`
/// (`dp/dphi = dM/dphi w`, ...), and those of the potential.
#[derive(Debug, Clone, Copy)]
pub struct EnergyTerms<T> {
    /// `p = M w`.
    pub p: Vec7<T>,
    /// `dp/dphi` at fixed `w`.
    pub p_phi: Vec7<T>,
    /// `dp/ddelta` at fixed `w`.
    pub p_delta: Vec7<T>,
    /// `dV/dphi`.
    pub v_phi: T,
    /// `dV/ddelta`.
    pub v_delta: T,
}

/// [`EnergyTerms`] by automatic differentiation: [`momentum`] and [`potential`]
/// evaluated on dual numbers in (phi, delta).
pub fn energy_terms<T: Scalar>(p: &Params, phi: T, delta: T, wv: &Vec7<T>) -> EnergyTerms<T> {
    type D<T> = DualSVec<T, 2>;
    let geo_d = Geometry::new(
        p,
        D::<T>::from_re(phi).derivative(0),
        D::<T>::from_re(delta).derivative(1),
    );
    let pd = momentum(p, &geo_d, &wv.map(D::<T>::from_re));
    let vd = potential(p, &geo_d);
    let split = |x: &D<T>| -> (T, T, T) {
        let e = x.eps.unwrap_generic(Const::<2>, U1);
        (x.re, e[0], e[1])
    };
    let mut out = EnergyTerms {
        p: Vec7::<T>::zeros(),
        p_phi: Vec7::<T>::zeros(),
        p_delta: Vec7::<T>::zeros(),
        v_phi: T::zero(),
        v_delta: T::zero(),
    };
    for i in 0..7 {
        (out.p[i], out.p_phi[i], out.p_delta[i]) = split(&pd[i]);
    }
    (_, out.v_phi, out.v_delta) = split(&vd);
    out
}

/// The right-hand side `F` of `M wdot = F` from the energy terms, the
/// quasi-velocities and the generalized forces `q`:
///
/// - `d/dt(M) w = dp/dphi phid + dp/ddelta deltad` moves to the right;
/// - the quasi-coordinate terms `r dT/dv`, `-r dT/du`, `v dT/du - u dT/dv` for
///   (x1, y1, psid);
/// - `dT/dq = 1/2 w' dp/dq` and `-dV/dq` for q = phi, delta.
pub fn lagrange_rhs<T: Scalar>(wv: &Vec7<T>, e: &EnergyTerms<T>, q: &Vec7<T>) -> Vec7<T> {
    let (u, v, r) = (wv[w::U], wv[w::V], wv[w::R]);
    let (phid, deltad) = (wv[w::PHID], wv[w::DELTAD]);
    let mdot_w = e.p_phi * phid + e.p_delta * deltad; // d/dt(M) w
    let half = c::<T>(0.5);
    let dt_phi = wv.dot(&e.p_phi) * half;
    let dt_del = wv.dot(&e.p_delta) * half;
    let mut f = q - mdot_w;
    f[w::U] += r * e.p[w::V];
    f[w::V] -= r * e.p[w::U];
    f[w::R] += v * e.p[w::U] - u * e.p[w::V];
    f[w::PHID] += dt_phi - e.v_phi;
    f[w::DELTAD] += dt_del - e.v_delta;
    f
}

/// [`equations`] with the geometry at (phi, delta) already evaluated.
pub fn equations_at<T: Scalar>(
    p: &Params,
    geo: &Geometry<T>,
    phi: T,
    delta: T,
    wv: &Vec7<T>,
    q: &Vec7<T>,
) -> (Mat7<T>, Vec7<T>) {
    let m = mass_matrix(p, geo);
    let e = energy_terms(p, phi, delta, wv);
    (m, lagrange_rhs(wv, &e, q))
}

/// Solve `M x = f` for a symmetric positive definite `M` by an LDL' factorization,
/// generic over the scalar (so it runs on dual numbers).
pub fn solve_spd<T: Scalar, const N: usize>(
    m: &SMatrix<T, N, N>,
    f: &SVector<T, N>,
) -> SVector<T, N> {
    Ldl::new(m).solve(f)
}

/// The LDL' factorization of a symmetric positive definite matrix, generic over the
/// scalar: factor once, solve for as many right-hand sides as needed.
#[derive(Debug, Clone)]
pub struct Ldl<T, const N: usize> {
    l: SMatrix<T, N, N>,
    d: SVector<T, N>,
}

impl<T: Scalar, const N: usize> Ldl<T, N> {
    /// Factor `m` (its lower triangle is read).
    pub fn new(m: &SMatrix<T, N, N>) -> Self {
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
        Self { l, d }
    }

    /// `M^-1 f`.
    pub fn solve(&self, f: &SVector<T, N>) -> SVector<T, N> {
        let (l, d) = (&self.l, &self.d);
        let mut y = *f;
        for i in 0..N {
            for k in 0..i {
                let t = l[(i, k)] * y[k];
                y[i] -= t;
            }
        }
        for i in 0..N {
            y[i] /= d[i];
        }
        for i in (0..N).rev() {
            for k in (i + 1)..N {
                let t = l[(k, i)] * y[k];
                y[i] -= t;
            }
        }
        y
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn wv() -> Vec7<f64> {
        Vec7::from([21.0, -0.4, 0.3, 0.7, -1.1, 70.0, 69.0])
    }

    #[test]
    fn momentum_is_mass_matrix_times_w_and_m_is_spd() {
        let p = Params::default();
        for (phi, delta) in [(0.0, 0.0), (-0.7, 0.05), (1.2, -0.6)] {
            let geo = Geometry::new(&p, phi, delta);
            let m = mass_matrix(&p, &geo);
            let diff = (m * wv() - momentum(&p, &geo, &wv())).norm();
            assert!(diff < 1e-10 * (m * wv()).norm(), "{diff}");
            assert!((m - m.transpose()).norm() < 1e-12);
            let eig = m.symmetric_eigenvalues();
            assert!(
                eig.min() > 0.0,
                "M not positive definite at ({phi}, {delta}): {eig}"
            );
            let x = solve_spd(&m, &wv());
            assert!((m * x - wv()).norm() < 1e-9 * wv().norm());
        }
    }

    #[test]
    fn rear_kinetic_energy_is_the_papers_eq_12_with_the_half_restored() {
        // Only the rear frame: the front masses and inertias set to zero.
        let mut p = Params::default();
        p.mass.mf = 0.0;
        p.mass.ifx = 0.0;
        p.mass.ify = 0.0;
        p.mass.ifz = 0.0;
        p.mass.ify_wheel = 0.0;
        let (phi, delta): (f64, f64) = (0.4, 0.1);
        let w = wv();
        let geo = Geometry::new(&p, phi, delta);
        let t = 0.5 * w.dot(&(mass_matrix(&p, &geo) * w));
        let m = &p.mass;
        let h = p.geometry.h;
        let (s, c) = phi.sin_cos();
        let (x1, y1, psid, phid, thrd) = (w[0], w[1], w[2], w[3], w[5]);
        // eq. (12), dots restored, 1/2 on the Irz term, spin positive forward.
        let paper = 0.5
            * m.mr
            * ((x1 - h * s * psid).powi(2) + (y1 + h * c * phid).powi(2) + (h * s * phid).powi(2))
            + 0.5 * m.irx * phid.powi(2)
            + 0.5 * m.iry * (s * psid).powi(2)
            + 0.5 * m.irz * (c * psid).powi(2)
            - m.crxz * c * phid * psid
            + m.iry_wheel * (0.5 * thrd * thrd - s * psid * thrd);
        assert!((t - paper).abs() < 1e-9 * paper.abs(), "{t} vs {paper}");
    }

    #[test]
    fn potential_is_eq_16_with_the_typo_fixed() {
        let p = Params::default();
        let (phi, delta): (f64, f64) = (0.3, -0.2);
        let v = potential(&p, &Geometry::new(&p, phi, delta));
        let g = &p.geometry;
        let (se, ce) = g.eps.sin_cos();
        let paper = p.mass.mr * p.loads.g * g.h * phi.cos()
            + p.mass.mf
                * p.loads.g
                * (g.a * se * phi.cos() - g.e * phi.sin() * delta.sin()
                    + g.e * se * delta.cos() * phi.cos()
                    + g.f * ce * phi.cos());
        assert!((v - paper).abs() < 1e-9 * paper.abs());
    }
}
