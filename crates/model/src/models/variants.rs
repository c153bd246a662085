//! S3 and S2 (section 5): first-order Taylor expansions of the solved mechanical
//! right-hand side `f = M^-1 F` of S, obtained by automatic differentiation.
//!
//! - S3: `f ~ f|delta=0 + delta df/ddelta|delta=0`, roll exact.
//! - S2: `f ~ f|(0,0) + phi df/dphi|(0,0) + delta df/ddelta|(0,0)`.
//!
//! The tyre-force states and the inputs enter `F` and stay as they are; the tyre
//! equations (kinematics, slips, magic formula, relaxation) stay exact. Expanding `M`
//! and `F` separately instead would make S2's mass matrix indefinite at large roll
//! (docs/MODEL.md section 5); expanding the solved `f` cannot.

use super::S;
use super::s::impl_13_state_model;
use crate::Scalar;
use crate::error::Result;
use crate::mechanics::{ForceSwitches, Vec7};
use crate::params::Params;
use nalgebra::{Const, U1};
use num_dual::{Dual, DualSVec};

/// Model S3: S to first order in delta about 0, roll exact.
#[derive(Debug, Clone)]
pub struct S3 {
    s: S,
}

/// Model S2: S to first order in (phi, delta) about (0, 0).
#[derive(Debug, Clone)]
pub struct S2 {
    s: S,
}

/// Constructors shared by the expanded variants: the S they expand, built and
/// validated the same way.
macro_rules! expanded_constructors {
    ($($ty:ident),*) => {$(
        impl $ty {
            #[doc = concat!(stringify!($ty), " with all forces on.")]
            ///
            /// # Errors
            /// The parameters do not validate.
            pub fn new(params: Params) -> Result<Self> {
                Ok(Self { s: S::new(params)? })
            }

            #[doc = concat!(stringify!($ty), " with chosen force switches.")]
            ///
            /// # Errors
            /// The parameters do not validate.
            pub fn with_switches(params: Params, switches: ForceSwitches) -> Result<Self> {
                Ok(Self {
                    s: S::with_switches(params, switches)?,
                })
            }

            pub(crate) fn base(&self) -> &S {
                &self.s
            }
        }
    )*};
}

expanded_constructors!(S3, S2);

impl S3 {
    /// The expanded mechanical right-hand side.
    pub fn mechanical<T: Scalar>(
        &self,
        phi: T,
        delta: T,
        wv: &Vec7<T>,
        forces: &[T; 4],
        input: &[T; 2],
    ) -> Vec7<T> {
        let lift = |v: T| Dual::from_re(v);
        let d0 = Dual::from_re(T::zero()).derivative();
        let out = self.s.mechanical(
            lift(phi),
            d0,
            &wv.map(lift),
            &forces.map(lift),
            &input.map(lift),
        );
        out.map(|o| o.re + o.eps * delta)
    }
}

impl S2 {
    /// The expanded mechanical right-hand side.
    pub fn mechanical<T: Scalar>(
        &self,
        phi: T,
        delta: T,
        wv: &Vec7<T>,
        forces: &[T; 4],
        input: &[T; 2],
    ) -> Vec7<T> {
        type D<T> = DualSVec<T, 2>;
        let lift = |v: T| D::<T>::from_re(v);
        let p0 = D::<T>::from_re(T::zero()).derivative(0);
        let d0 = D::<T>::from_re(T::zero()).derivative(1);
        let out = self
            .s
            .mechanical(p0, d0, &wv.map(lift), &forces.map(lift), &input.map(lift));
        out.map(|o| {
            let e = o.eps.unwrap_generic(Const::<2>, U1);
            o.re + e[0] * phi + e[1] * delta
        })
    }
}

impl_13_state_model!(
    S3,
    "S3",
    |m: &S3, x, u| m.s.rhs_with(x, u, |phi, delta, wv, f, i| m
        .mechanical(phi, delta, wv, f, i)),
    jacobians = |m: &S3, x, u| m.jacobians_by_blocks(x, u)
);
impl_13_state_model!(S2, "S2", |m: &S2, x, u| m.s.rhs_with(
    x,
    u,
    |phi, delta, wv, f, i| m.mechanical(phi, delta, wv, f, i)
));
