//! Model S: the full nonlinear two-body motorcycle, `wdot = M^-1 F` (eq. 34).

use crate::Scalar;
use crate::error::Result;
use crate::kinematics::{Geometry, contact_speeds};
use crate::mechanics::{self, ForceSwitches, Vec7};
use crate::params::Params;
use crate::state::*;
use crate::tyre::{Slips, Tyre};
use nalgebra::SVector;

/// Model S (see the crate docs). Holds the parameters, the two tyres and the force
/// switches.
#[derive(Debug, Clone)]
pub struct S {
    pub(crate) params: Params,
    pub(crate) rear: Tyre,
    pub(crate) front: Tyre,
    pub(crate) switches: ForceSwitches,
}

/// Names of the derived signals of S, S3, S2 ([`crate::Model::signals`]).
pub const SIGNAL_NAMES: [&str; 16] = [
    "lambda_r",
    "alpha_r",
    "alpha_eq_r",
    "sigma_x_r",
    "sigma_y_r",
    "lambda_f",
    "alpha_f",
    "alpha_eq_f",
    "sigma_x_f",
    "sigma_y_f",
    "camber_f",
    "gamma",
    "util_r",
    "util_f",
    "x_contact_r",
    "x_contact_f",
];

/// What the tyres see at one state: slips of both wheels and the steady forces.
#[derive(Debug, Clone, Copy)]
pub struct TyreState<T> {
    /// Rear slips.
    pub rear: Slips<T>,
    /// Front slips.
    pub front: Slips<T>,
    /// Steady forces `[X'r, X'f, Y'r, Y'f]` (eq. 30).
    pub steady: [T; 4],
    /// Forward speeds of the contacts along the wheel headings `[x_r, x_f]`.
    pub contact_x: [T; 2],
    /// Front camber (rad).
    pub camber_f: T,
    /// gamma of eq. (21) (rad).
    pub gamma: T,
}

impl S {
    /// Model S with all forces on.
    ///
    /// # Errors
    /// The parameters do not validate.
    pub fn new(params: Params) -> Result<Self> {
        Self::with_switches(params, ForceSwitches::default())
    }

    /// Model S with chosen force switches (the conservation tests switch off the
    /// tyre forces and the front-load torques).
    ///
    /// # Errors
    /// The parameters do not validate.
    pub fn with_switches(params: Params, switches: ForceSwitches) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            rear: Tyre::rear(&params),
            front: Tyre::front(&params),
            params,
            switches,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The rear tyre.
    pub fn rear_tyre(&self) -> &Tyre {
        &self.rear
    }

    /// The front tyre.
    pub fn front_tyre(&self) -> &Tyre {
        &self.front
    }

    /// Slips and steady tyre forces at a state (exact kinematics, section 4).
    pub fn tyres<T: Scalar>(&self, x: &SVector<T, NX>) -> TyreState<T> {
        self.tyres_at(&Geometry::new(&self.params, x[PHI], x[DELTA]), x)
    }

    /// [`S::tyres`] with the geometry at the state's (phi, delta) already evaluated.
    pub fn tyres_at<T: Scalar>(&self, geo: &Geometry<T>, x: &SVector<T, NX>) -> TyreState<T> {
        let p = &self.params;
        let w5 = [x[X1], x[Y1], x[PSID], x[PHID], x[DELTAD]];
        let [x_r, y_r, x_f, y_f] = contact_speeds(p, geo, &w5);
        let camber_f = geo.front_camber();
        let rear = self.rear.slips(x_r, y_r, x[THRD], p.geometry.rr, x[PHI]);
        let front = self.front.slips(x_f, y_f, x[THFD], p.geometry.rf, camber_f);
        let (xr, yr) = self.rear.forces(&rear);
        let (xf, yf) = self.front.forces(&front);
        TyreState {
            rear,
            front,
            steady: [xr, xf, yr, yf],
            contact_x: [x_r, x_f],
            camber_f,
            gamma: geo.gamma(),
        }
    }

    /// The mechanical right-hand side `wdot = M^-1 F` at (phi, delta) with the
    /// quasi-velocities `w`, the tyre-force states `[Xr, Xf, Yr, Yf]` and the inputs.
    /// S3 and S2 expand this function.
    pub fn mechanical<T: Scalar>(
        &self,
        phi: T,
        delta: T,
        wv: &Vec7<T>,
        forces: &[T; 4],
        input: &[T; 2],
    ) -> Vec7<T> {
        let p = &self.params;
        let geo = Geometry::new(p, phi, delta);
        let q = mechanics::generalized_forces(
            p,
            &geo.attitude(),
            delta,
            wv[crate::state::w::DELTAD],
            forces,
            input,
            self.switches,
        );
        let (m, f) = mechanics::equations_at(p, &geo, phi, delta, wv, &q);
        mechanics::solve_spd(&m, &f)
    }

    /// The full right-hand side with a given mechanical part (S: exact; S3, S2: expanded).
    pub(crate) fn rhs_with<T: Scalar>(
        &self,
        x: &SVector<T, NX>,
        u: &SVector<T, NU>,
        mech: impl Fn(T, T, &Vec7<T>, &[T; 4], &[T; 2]) -> Vec7<T>,
    ) -> SVector<T, NX> {
        let ty = self.tyres(x);
        let wv = Vec7::from([x[X1], x[Y1], x[PSID], x[PHID], x[DELTAD], x[THRD], x[THFD]]);
        let forces = [x[XR], x[XF], x[YR], x[YF]];
        let wd = mech(x[PHI], x[DELTA], &wv, &forces, &[u[TAU], u[TRW]]);
        let (dxr, dyr) = self
            .rear
            .relaxation(x[X1], (ty.steady[0], ty.steady[2]), (x[XR], x[YR]));
        let (dxf, dyf) = self
            .front
            .relaxation(x[X1], (ty.steady[1], ty.steady[3]), (x[XF], x[YF]));
        SVector::<T, NX>::from([
            x[PHID], x[DELTAD], wd[0], wd[1], wd[2], wd[3], wd[4], wd[5], wd[6], dxr, dxf, dyr, dyf,
        ])
    }

    /// Spin rates `[thrd, thfd]` at which both wheels roll without slip (lambda = 0)
    /// at the velocities of `x`: `x_w / R` with the contact's forward speed `x_w`.
    /// The spins and tyre forces in `x` are not used.
    pub fn rolling_spins<T: Scalar>(&self, x: &SVector<T, NX>) -> [T; 2] {
        let p = &self.params;
        let geo = Geometry::new(p, x[PHI], x[DELTA]);
        let w5 = [x[X1], x[Y1], x[PSID], x[PHID], x[DELTAD]];
        let [x_r, _, x_f, _] = contact_speeds(p, &geo, &w5);
        [x_r * (1.0 / p.geometry.rr), x_f * (1.0 / p.geometry.rf)]
    }

    /// How much of its grip each tyre uses, `[rear, front]`: the force states'
    /// resultant over the tyre's peak force (`util_r`, `util_f` of the tables).
    pub fn utilization(&self, x: &SVector<f64, NX>) -> [f64; 2] {
        [
            x[XR].hypot(x[YR]) / self.rear.peak_x().max(self.rear.peak_y()),
            x[XF].hypot(x[YF]) / self.front.peak_x().max(self.front.peak_y()),
        ]
    }

    pub(crate) fn signals_of(&self, x: &SVector<f64, NX>) -> Vec<f64> {
        let ty = self.tyres(x);
        let (sxr, syr) = ty.rear.theoretical();
        let (sxf, syf) = ty.front.theoretical();
        let [util_r, util_f] = self.utilization(x);
        vec![
            ty.rear.lambda,
            ty.rear.alpha,
            ty.rear.alpha_eq,
            sxr,
            syr,
            ty.front.lambda,
            ty.front.alpha,
            ty.front.alpha_eq,
            sxf,
            syf,
            ty.camber_f,
            ty.gamma,
            util_r,
            util_f,
            ty.contact_x[0],
            ty.contact_x[1],
        ]
    }
}

/// The pose rates of A: psi' = psid, X' = x1 cos psi - y1 sin psi, Y' = x1 sin psi + y1 cos psi.
pub(crate) fn pose_rates_of(x: &SVector<f64, NX>, psi: f64) -> [f64; 3] {
    let (s, c) = psi.sin_cos();
    [x[PSID], x[X1] * c - x[Y1] * s, x[X1] * s + x[Y1] * c]
}

macro_rules! impl_13_state_model {
    ($ty:ty, $name:expr, $rhs:expr $(, jacobians = $jac:expr)?) => {
        impl $crate::models::Model<{ $crate::state::NX }, { $crate::state::NU }> for $ty {
            fn name(&self) -> &'static str {
                $name
            }
            fn state_names(&self) -> &'static [&'static str; $crate::state::NX] {
                &$crate::state::STATE_NAMES
            }
            fn state_units(&self) -> &'static [&'static str; $crate::state::NX] {
                &$crate::state::STATE_UNITS
            }
            fn input_names(&self) -> &'static [&'static str; $crate::state::NU] {
                &$crate::state::INPUT_NAMES
            }
            fn input_units(&self) -> &'static [&'static str; $crate::state::NU] {
                &$crate::state::INPUT_UNITS
            }
            fn rhs<T: $crate::Scalar>(
                &self,
                x: &nalgebra::SVector<T, { $crate::state::NX }>,
                u: &nalgebra::SVector<T, { $crate::state::NU }>,
            ) -> nalgebra::SVector<T, { $crate::state::NX }> {
                #[allow(clippy::redundant_closure_call)]
                ($rhs)(self, x, u)
            }
            $(
                fn jacobians(
                    &self,
                    x: &nalgebra::SVector<f64, { $crate::state::NX }>,
                    u: &nalgebra::SVector<f64, { $crate::state::NU }>,
                ) -> $crate::models::Jacobians<{ $crate::state::NX }, { $crate::state::NU }> {
                    #[allow(clippy::redundant_closure_call)]
                    ($jac)(self, x, u)
                }
            )?
            fn pose_rates(
                &self,
                x: &nalgebra::SVector<f64, { $crate::state::NX }>,
                psi: f64,
            ) -> Option<[f64; 3]> {
                Some($crate::models::s::pose_rates_of(x, psi))
            }
            fn signal_names(&self) -> &'static [&'static str] {
                &$crate::models::s::SIGNAL_NAMES
            }
            fn signals(
                &self,
                x: &nalgebra::SVector<f64, { $crate::state::NX }>,
                _u: &nalgebra::SVector<f64, { $crate::state::NU }>,
            ) -> Vec<f64> {
                self.base().signals_of(x)
            }
        }
        impl $crate::models::Bike for $ty {
            fn bike(&self) -> &$crate::models::S {
                self.base()
            }
            fn with_params(&self, params: $crate::Params) -> $crate::Result<Self> {
                <$ty>::with_switches(params, self.base().switches)
            }
        }
    };
}
pub(crate) use impl_13_state_model;

impl S {
    pub(crate) fn base(&self) -> &S {
        self
    }
}

impl_13_state_model!(
    S,
    "S",
    |m: &S, x, u| m.rhs_with(x, u, |phi, delta, wv, f, i| m
        .mechanical(phi, delta, wv, f, i)),
    jacobians = |m: &S, x, u| m.jacobians_by_blocks(x, u)
);
