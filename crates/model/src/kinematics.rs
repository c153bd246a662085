//! Geometry and rigid-body kinematics of the two frames (docs/MODEL.md section 2, eqs. 2, 7-9, 20-21).
//!
//! Everything is expressed in the yaw frame Sigma1 (x forward, y right, z down) with
//! origin A, the ground point under Gr. Positions depend on (phi, delta) only; the
//! velocities are linear in the quasi-velocities `w5 = [x1, y1, psid, phid, deltad]`,
//! and their columns (partial velocities) are built here from the rotations, not by
//! hand expansion: a point fixed in the rear frame moves with
//! `v_A + omega_r x r`, a point fixed in the front frame with
//! `v_A + omega_r x r_B + omega_f x (r - r_B)`.

use crate::Scalar;
use crate::params::Params;
use crate::small::{combine5, cross, mm3, mv3};
use nalgebra::{Matrix3, Vector3};

/// Partial velocities over `[x1, y1, psid, phid, deltad]`: one 3-vector per column.
pub type Jac35<T> = [Vector3<T>; 5];

/// Positions and directions at one (phi, delta), in Sigma1.
#[derive(Debug, Clone, Copy)]
pub struct Geometry<T: Scalar> {
    /// sin(phi), cos(phi).
    pub sphi: T,
    /// cos(phi).
    pub cphi: T,
    /// Rotation Sigma2 -> Sigma1 (roll), eq. (2).
    pub r_phi: Matrix3<T>,
    /// Rotation Sigma4 -> Sigma1 (roll, caster, steer).
    pub r_front: Matrix3<T>,
    /// Rear mass centre Gr.
    pub gr: Vector3<T>,
    /// B, the foot of the perpendicular from A to the steering axis.
    pub b: Vector3<T>,
    /// Front mass centre Gf.
    pub gf: Vector3<T>,
    /// Front contact point S (docs/MODEL.md section 4).
    pub s: Vector3<T>,
    /// Unit vector of the steering axis (z4 = z3).
    pub axis: Vector3<T>,
    /// Rear wheel axle, y2.
    pub y_rear: Vector3<T>,
    /// Front wheel axle, y4: the vector i of eq. (20).
    pub y_front: Vector3<T>,
    /// cos(gamma), sin(gamma): heading of the front wheel in the ground plane, eq. (21).
    pub cgam: T,
    /// sin(gamma).
    pub sgam: T,
}

fn c<T: Scalar>(x: f64) -> T {
    T::from(x)
}

fn v3<T: Scalar>(x: f64, y: f64, z: f64) -> Vector3<T> {
    Vector3::new(c(x), c(y), c(z))
}

/// The angles the generalized forces need: roll and the front wheel's heading.
#[derive(Debug, Clone, Copy)]
pub struct Attitude<T> {
    /// sin(phi).
    pub sphi: T,
    /// cos(phi).
    pub cphi: T,
    /// cos(gamma).
    pub cgam: T,
    /// sin(gamma).
    pub sgam: T,
}

impl<T: Scalar> Attitude<T> {
    /// The same angles on another scalar.
    pub fn map<U: Scalar>(&self, f: impl Fn(T) -> U) -> Attitude<U> {
        Attitude {
            sphi: f(self.sphi),
            cphi: f(self.cphi),
            cgam: f(self.cgam),
            sgam: f(self.sgam),
        }
    }
}

impl<T: Scalar> Geometry<T> {
    /// Evaluate the geometry at roll `phi` and steer `delta`.
    pub fn new(p: &Params, phi: T, delta: T) -> Self {
        let g = &p.geometry;
        let (sphi, cphi) = phi.sin_cos();
        let (sdel, cdel) = delta.sin_cos();
        let (se, ce) = g.eps.sin_cos();
        let (zero, one) = (T::zero(), T::one());
        // eq. (2)
        let r_phi = Matrix3::new(one, zero, zero, zero, cphi, -sphi, zero, sphi, cphi);
        let r_eps: Matrix3<T> = Matrix3::new(ce, 0.0, se, 0.0, 1.0, 0.0, -se, 0.0, ce).map(c);
        let r_del = Matrix3::new(cdel, -sdel, zero, sdel, cdel, zero, zero, zero, one);
        let r_pe = mm3(&r_phi, &r_eps);
        let r_front = mm3(&r_pe, &r_del);
        let gr = mv3(&r_phi, &v3(0.0, 0.0, -g.h));
        let b = mv3(&r_pe, &v3(g.a, 0.0, 0.0));
        // Gf = B + R_eps [R_delta (e,0,0) - (0,0,f)] in Sigma2.
        let gf = b + mv3(&r_front, &v3(g.e, 0.0, 0.0)) + mv3(&r_pe, &v3(0.0, 0.0, -g.f));
        // S = R_phi [p0 + R_eps R_delta (-t,0,0)], p0 = (l + t cos eps, 0, -t sin eps).
        let p0 = v3(g.l + g.t * ce, 0.0, -g.t * se);
        let s = mv3(&r_phi, &p0) + mv3(&r_front, &v3(-g.t, 0.0, 0.0));
        let axis = r_pe.column(2).into_owned();
        let y_rear = r_phi.column(1).into_owned();
        let y_front = r_front.column(1).into_owned();
        // tan(gamma) = -i_x / i_y, eq. (21): the heading is normal to the axle's ground projection.
        // The floor (1e-24 on a squared unit length: far below rounding) keeps gamma defined when the
        // axle is vertical (|phi| = 90 deg with delta = 0) instead of 0/0.
        let rho = (y_front.x * y_front.x + y_front.y * y_front.y + 1e-24).sqrt();
        let cgam = y_front.y / rho;
        let sgam = -y_front.x / rho;
        Self {
            sphi,
            cphi,
            r_phi,
            r_front,
            gr,
            b,
            gf,
            s,
            axis,
            y_rear,
            y_front,
            cgam,
            sgam,
        }
    }

    /// The same geometry on another scalar, entry by entry (used to carry
    /// derivatives taken in a few directions into a wider dual number).
    pub fn map<U: Scalar>(&self, f: impl Fn(T) -> U) -> Geometry<U> {
        let v = |x: &Vector3<T>| x.map(&f);
        Geometry {
            sphi: f(self.sphi),
            cphi: f(self.cphi),
            r_phi: self.r_phi.map(&f),
            r_front: self.r_front.map(&f),
            gr: v(&self.gr),
            b: v(&self.b),
            gf: v(&self.gf),
            s: v(&self.s),
            axis: v(&self.axis),
            y_rear: v(&self.y_rear),
            y_front: v(&self.y_front),
            cgam: f(self.cgam),
            sgam: f(self.sgam),
        }
    }

    /// Roll and front-wheel heading ([`Attitude`]).
    pub fn attitude(&self) -> Attitude<T> {
        Attitude {
            sphi: self.sphi,
            cphi: self.cphi,
            cgam: self.cgam,
            sgam: self.sgam,
        }
    }

    /// Partial velocities of the rear frame: (velocity of Gr, angular velocity).
    pub fn rear_jacobians(&self) -> (Jac35<T>, Jac35<T>) {
        let (ex, ey, ez) = (v3::<T>(1.0, 0.0, 0.0), v3(0.0, 1.0, 0.0), v3(0.0, 0.0, 1.0));
        let zero = Vector3::zeros();
        let jv = [ex, ey, cross(&ez, &self.gr), cross(&ex, &self.gr), zero];
        let jw = [zero, zero, ez, ex, zero];
        (jv, jw)
    }

    /// Partial velocities of a point fixed in the front frame at `r`, and of the
    /// front frame's angular velocity.
    pub fn front_jacobians(&self, r: &Vector3<T>) -> (Jac35<T>, Jac35<T>) {
        let (ex, ey, ez) = (v3::<T>(1.0, 0.0, 0.0), v3(0.0, 1.0, 0.0), v3(0.0, 0.0, 1.0));
        let zero = Vector3::zeros();
        let jv = [
            ex,
            ey,
            cross(&ez, r),
            cross(&ex, r),
            cross(&self.axis, &(r - self.b)),
        ];
        let jw = [zero, zero, ez, ex, self.axis];
        (jv, jw)
    }

    /// Camber of the front wheel, asin(i_z) (docs/MODEL.md section 4).
    pub fn front_camber(&self) -> T {
        self.y_front.z.asin()
    }

    /// Angle gamma of eq. (21).
    pub fn gamma(&self) -> T {
        self.sgam.atan2(self.cgam)
    }
}

/// Forward and lateral speed of both contact points, along and across each
/// wheel's heading in the ground plane: `(x_r, y_r, x_f, y_f)`.
///
/// Rear contact P = (-b, 0, 0) in Sigma1: x_r = x1, y_r = y1 - b psid. Front: the
/// velocity of the front-frame point at S (including the yaw term psid x r_S),
/// projected on the heading gamma.
pub fn contact_speeds<T: Scalar>(p: &Params, geo: &Geometry<T>, w5: &[T; 5]) -> [T; 4] {
    let [u, v, r, _, _] = *w5;
    let x_r = u;
    let y_r = v - r * p.geometry.b;
    let (jv, _) = geo.front_jacobians(&geo.s);
    let vs = combine5(&jv, w5);
    let x_f = vs.x * geo.cgam + vs.y * geo.sgam;
    let y_f = vs.y * geo.cgam - vs.x * geo.sgam;
    [x_r, y_r, x_f, y_f]
}
