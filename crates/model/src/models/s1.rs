//! Model S1 (eq. 35): the linear lateral model at constant speed x1 about straight
//! running, with linear tyres `xi_y/x1 dY + Y = C_alpha alpha + C_phi camber`.
//!
//! A1(x1) and B1 are not typed in: they are assembled from the mechanics of S at
//! upright. At straight running `F = 0`, so the Jacobian of `M^-1 F` is `M^-1 dF/dx`;
//! [`S1Parts`] keeps the lateral mass matrix (rows and columns y1, psid, phid,
//! deltad), `dF/dx` (by automatic differentiation of the generic `F`) and the tyre
//! rows apart, so that a study can change one of them (the Appendix B test sets the
//! (y1, y1) mass entry to zero, as the paper's derivation did) and reassemble.

use super::Model;
use crate::Scalar;
use crate::error::{ModelError, Result};
use crate::kinematics::{Geometry, contact_speeds};
use crate::mechanics::{self, ForceSwitches, Vec7};
use crate::params::Params;
use crate::state::{NX1, S1_INPUT_NAMES, S1_INPUT_UNITS, S1_STATE_NAMES, S1_STATE_UNITS, w};
use nalgebra::{Const, Matrix4, SMatrix, SVector, U1, Vector4};
use num_dual::DualSVec64;

/// The pieces A1 and B1 are assembled from, at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct S1Parts {
    /// Speed x1 (m/s).
    pub x1: f64,
    /// Lateral block of M(0, 0), order [y1, psid, phid, deltad].
    pub mass: Matrix4<f64>,
    /// dF/dx of the lateral equations with respect to the 8 S1 states.
    pub force_jacobian: SMatrix<f64, 4, NX1>,
    /// dF/dtau of the lateral equations.
    pub input: Vector4<f64>,
    /// Rows of the linear relaxation equations for Yr, Yf.
    pub tyre_rows: SMatrix<f64, 2, NX1>,
}

impl S1Parts {
    /// Linearize the mechanics of S and the linear tyres at straight running, speed `x1`.
    ///
    /// # Errors
    /// Invalid parameters, or a speed that is not finite and positive.
    pub fn new(params: &Params, x1: f64) -> Result<Self> {
        params.validate()?;
        if !(x1.is_finite() && x1 > 0.0) {
            return Err(ModelError::InvalidSetting {
                field: "x1",
                value: x1,
                rule: "S1 needs a finite positive speed (m/s)",
            });
        }
        type D = DualSVec64<NX1>;
        let z: [D; NX1] = std::array::from_fn(|i| D::from_re(0.0).derivative(i));
        let (f_lat, tyre) = lateral(params, x1, &z);
        let eps = |d: &D| d.eps.unwrap_generic(Const::<NX1>, U1);
        let mut force_jacobian = SMatrix::<f64, 4, NX1>::zeros();
        for (r, f) in f_lat.iter().enumerate() {
            force_jacobian.set_row(r, &eps(f).transpose());
        }
        let mut tyre_rows = SMatrix::<f64, 2, NX1>::zeros();
        for (r, t) in tyre.iter().enumerate() {
            tyre_rows.set_row(r, &eps(t).transpose());
        }
        let geo = Geometry::new(params, 0.0, 0.0);
        let m = mechanics::mass_matrix(params, &geo);
        let idx = [w::V, w::R, w::PHID, w::DELTAD];
        let mass = Matrix4::from_fn(|i, j| m[(idx[i], idx[j])]);
        // Q_delta has + tau (eq. 19).
        let input = Vector4::new(0.0, 0.0, 0.0, 1.0);
        Ok(Self {
            x1,
            mass,
            force_jacobian,
            input,
            tyre_rows,
        })
    }

    /// A1 and B1 from the parts.
    ///
    /// # Errors
    /// [`ModelError::Singular`] if the mass block is singular.
    pub fn assemble(&self) -> Result<(SMatrix<f64, NX1, NX1>, SVector<f64, NX1>)> {
        let lu = self.mass.lu();
        let mech = lu.solve(&self.force_jacobian).ok_or(ModelError::Singular {
            what: "S1 lateral mass matrix",
        })?;
        let bm = lu.solve(&self.input).ok_or(ModelError::Singular {
            what: "S1 lateral mass matrix",
        })?;
        let mut a = SMatrix::<f64, NX1, NX1>::zeros();
        a[(0, 4)] = 1.0; // dphi = phid
        a[(1, 5)] = 1.0; // ddelta = deltad
        for r in 0..4 {
            a.set_row(2 + r, &mech.row(r));
        }
        for r in 0..2 {
            a.set_row(6 + r, &self.tyre_rows.row(r));
        }
        let mut b = SVector::<f64, NX1>::zeros();
        for r in 0..4 {
            b[2 + r] = bm[r];
        }
        Ok((a, b))
    }
}

/// The lateral equations of S at straight running with linear tyres, as functions of
/// the 8 S1 states: (F rows y1, psid, phid, deltad; dYr/dt, dYf/dt).
fn lateral<T: Scalar>(p: &Params, x1: f64, z: &[T; NX1]) -> ([T; 4], [T; 2]) {
    let [phi, delta, y1, psid, phid, deltad, yr, yf] = *z;
    let u = T::from(x1);
    let wv = Vec7::from([
        u,
        y1,
        psid,
        phid,
        deltad,
        T::from(x1 / p.geometry.rr),
        T::from(x1 / p.geometry.rf),
    ]);
    let geo = Geometry::new(p, phi, delta);
    let zero = T::zero();
    let forces = [zero, zero, yr, yf];
    let q = mechanics::generalized_forces(
        p,
        &geo.attitude(),
        delta,
        deltad,
        &forces,
        &[zero, zero],
        ForceSwitches::default(),
    );
    let (_, f) = mechanics::equations(p, phi, delta, &wv, &q);
    let [x_r, y_r, x_f, y_f] = contact_speeds(p, &geo, &[u, y1, psid, phid, deltad]);
    let (rt, ft) = (&p.rear_tyre, &p.front_tyre);
    let yr_ss = -(y_r / x_r) * rt.c_alpha + phi * rt.c_phi;
    let yf_ss = -(y_f / x_f) * ft.c_alpha + geo.front_camber() * ft.c_phi;
    let dyr = (yr_ss - yr) * (x1 / rt.relax_y);
    let dyf = (yf_ss - yf) * (x1 / ft.relax_y);
    ([f[w::V], f[w::R], f[w::PHID], f[w::DELTAD]], [dyr, dyf])
}

/// Model S1 at one speed: `dx/dt = A1(x1) x + B1 tau`.
#[derive(Debug, Clone, PartialEq)]
pub struct S1 {
    x1: f64,
    a: SMatrix<f64, NX1, NX1>,
    b: SVector<f64, NX1>,
}

impl S1 {
    /// S1 at speed `x1` (m/s).
    ///
    /// # Errors
    /// Invalid parameters or speed.
    pub fn new(params: &Params, x1: f64) -> Result<Self> {
        let (a, b) = S1Parts::new(params, x1)?.assemble()?;
        Ok(Self { x1, a, b })
    }

    /// The speed this S1 is taken at (m/s).
    pub fn x1(&self) -> f64 {
        self.x1
    }

    /// A1(x1), state order of [`crate::state::S1_STATE_NAMES`].
    pub fn a1(&self) -> &SMatrix<f64, NX1, NX1> {
        &self.a
    }

    /// B1, the column of tau.
    pub fn b1(&self) -> &SVector<f64, NX1> {
        &self.b
    }
}

impl Model<NX1, 1> for S1 {
    fn name(&self) -> &'static str {
        "S1"
    }
    fn state_names(&self) -> &'static [&'static str; NX1] {
        &S1_STATE_NAMES
    }
    fn state_units(&self) -> &'static [&'static str; NX1] {
        &S1_STATE_UNITS
    }
    fn input_names(&self) -> &'static [&'static str; 1] {
        &S1_INPUT_NAMES
    }
    fn input_units(&self) -> &'static [&'static str; 1] {
        &S1_INPUT_UNITS
    }
    fn rhs<T: Scalar>(&self, x: &SVector<T, NX1>, u: &SVector<T, 1>) -> SVector<T, NX1> {
        SVector::<T, NX1>::from_fn(|i, _| {
            let mut s = u[0] * self.b[i];
            for j in 0..NX1 {
                if self.a[(i, j)] != 0.0 {
                    s += x[j] * self.a[(i, j)];
                }
            }
            s
        })
    }
}
