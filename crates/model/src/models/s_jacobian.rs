//! Exact Jacobians of S by blocks: the same derivatives as [`super::forward_ad`]
//! through `S::rhs`, in a fraction of the time.
//!
//! Forward-mode AD through the whole right-hand side carries 13 (then 2) directions
//! through every operation, and the mechanical part nests a second dual number inside
//! (the Lagrange equations need `dM/dphi w`, so their Jacobian needs second
//! derivatives of the momentum). Most of that work multiplies zeros: the geometry
//! depends on (phi, delta) only, the momentum is linear in `w`, the generalized forces
//! are linear in the tyre forces and the inputs. Here every block is still
//! differentiated automatically, each on the narrowest dual number that covers it,
//! and the blocks are joined by the chain rule:
//!
//! 1. **Geometry and energies** on hyper-dual numbers in (phi, delta): one pass gives
//!    the momentum `p = M w` with its first and mixed second derivatives and those of
//!    `V`; a second-order dual along each angle gives `d2p/dphi2`, `d2p/ddelta2`; `M`,
//!    `dM/dphi`, `dM/ddelta` come from `Dual64` passes on the first pass's geometry.
//! 2. **Tyres** ([`S::tyres_at`]) on 9-direction duals over (phi, delta, w).
//! 3. **Lagrange's equations** ([`mechanics::lagrange_rhs`]) on the same 9 directions,
//!    their inputs seeded with the derivatives of step 1: `dp/dw = M`,
//!    `d(dp/dphi)/dw = dM/dphi`, and so on; the generalized forces, linear in the tyre
//!    forces and the inputs, on 15-direction duals (13 states, 2 inputs).
//! 4. **The solve** `wdot = M^-1 F`: `d wdot = M^-1 (dF - dM wdot)`, one LDL'
//!    factorization ([`mechanics::Ldl`]) for all 15 columns.
//! 5. **Relaxation** on the 15-direction duals.
//!
//! Steps 1, 3 and 4 (the mechanical blocks) are generic over a base scalar: f64 for
//! S; for S3, whose mechanical part is `m0 + delta m1` (S's and its delta-derivative
//! at delta = 0), a `Dual64` in that delta, which gives `m0`, `m1` and the
//! derivatives of both in one run (`S3::jacobians_by_blocks`).
//!
//! Both are tested against [`super::forward_ad`] and against central differences at
//! random states (`crates/linearize/tests/jacobian.rs`).

use super::{Jacobians, S, S3};
use crate::Scalar;
use crate::kinematics::Geometry;
use crate::mechanics::{self, EnergyTerms, Mat7, Vec7};
use crate::state::*;
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Derivative, Dual, Dual2, Dual64, DualSVec, HyperDual};

/// Directions of the wide dual number: the 13 states, then the 2 inputs.
const NJ: usize = NX + NU;
/// The wide dual number on the base scalar `R` (f64 for S; a dual number in the
/// expansion's delta for S3).
type J<R> = DualSVec<R, NJ>;
/// Directions of the tyre block: (phi, delta) and the 7 quasi-velocities, which are
/// the first 9 states.
const NT: usize = 9;
type T9<R> = DualSVec<R, NT>;

/// A wide dual number with value `re` and derivative `eps`.
fn seeded<R: Scalar>(re: R, eps: SVector<R, NJ>) -> J<R> {
    J::new(re, Derivative::some(eps))
}

/// Direction `k` seeded with 1.
fn variable<R: Scalar>(re: R, k: usize) -> J<R> {
    J::from_re(re).derivative(k)
}

/// A 9-direction dual carried into the first 9 of the wide directions.
fn widen(d: T9<f64>) -> J<f64> {
    let e = d.eps.unwrap_generic(Const::<NT>, U1);
    seeded(
        d.re,
        SVector::<f64, NJ>::from_fn(|k, _| if k < NT { e[k] } else { 0.0 }),
    )
}

/// The first derivatives of a hyper-dual number in (phi, delta) (`eps1`, `eps2`) as
/// an `N`-direction dual over the states, which start with (phi, delta).
fn first_order<R: Scalar, const N: usize>(h: HyperDual<R>) -> DualSVec<R, N> {
    let mut e = SVector::<R, N>::zeros();
    e[PHI] = h.eps1;
    e[DELTA] = h.eps2;
    DualSVec::new(h.re, Derivative::some(e))
}

fn derivatives<R: Scalar>(d: &J<R>) -> SVector<R, NJ> {
    d.eps.unwrap_generic(Const::<NJ>, U1)
}

/// Momentum and potential at the state's (phi, delta) and `w`, on a dual number
/// whose phi and delta are `phi`, `delta` (seeded by the caller); the geometry too.
fn energies<D: Scalar>(
    p: &crate::Params,
    phi: D,
    delta: D,
    wv: &Vec7<f64>,
) -> (Vec7<D>, D, Geometry<D>) {
    let geo = Geometry::new(p, phi, delta);
    let mom = mechanics::momentum(p, &geo, &wv.map(D::from));
    let v = mechanics::potential(p, &geo);
    (mom, v, geo)
}

/// The mechanical part of S by blocks: `wdot = M^-1 F` at `(phi, delta)` (on the
/// base scalar `R`) and the state's `w`, tyre forces and inputs, with its
/// derivatives over the 13 states and 2 inputs (7 x 15; the columns of the tyre
/// forces and inputs through the generalized forces), and the geometry on
/// hyper-dual numbers in (phi, delta).
pub(super) struct MechanicalBlocks<R: Scalar> {
    pub wd: Vec7<R>,
    pub dwd: SMatrix<R, 7, NJ>,
    pub geo: Geometry<HyperDual<R>>,
}

impl S {
    /// Steps 1, 3 and 4 of the module docs at `(phi, delta)`, generic over the base
    /// scalar `R` so that S3 can run them on a dual number in its expansion's delta.
    /// The `phi` and `delta` of `x` are not used.
    pub(super) fn mechanical_blocks<R: Scalar>(
        &self,
        phi: R,
        delta: R,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> MechanicalBlocks<R> {
        let p = &self.params;
        let wv = Vec7::from([x[X1], x[Y1], x[PSID], x[PHID], x[DELTAD], x[THRD], x[THFD]]);

        // 1. Geometry and energies.
        // Hyper-dual in (phi, delta): first and mixed second derivatives; then a
        // second-order dual along each angle for d2/dphi2 and d2/ddelta2.
        let hd = |a: R| HyperDual::<R>::from_re(a);
        let (mom_pd, v_pd, geo_pd) =
            energies(p, hd(phi).derivative1(), hd(delta).derivative2(), &wv);
        let along = |a: R| Dual2::<R>::from_re(a).derivative();
        let d2 = |a: R| Dual2::<R>::from_re(a);
        let (mom_pp, v_pp, _) = energies(p, along(phi), d2(delta), &wv);
        let (mom_dd, v_dd, _) = energies(p, d2(phi), along(delta), &wv);
        // M and its first derivatives: one dual pass per angle on that geometry.
        let m_phi_pass = mechanics::mass_matrix(p, &geo_pd.map(|h| Dual::<R>::new(h.re, h.eps1)));
        let m_del_pass = mechanics::mass_matrix(p, &geo_pd.map(|h| Dual::<R>::new(h.re, h.eps2)));
        let m: Mat7<R> = m_phi_pass.map(|e| e.re);
        let m_phi: Mat7<R> = m_phi_pass.map(|e| e.eps);
        let m_del: Mat7<R> = m_del_pass.map(|e| e.eps);

        // Seeds over (phi, delta, w): value, d/dphi, d/ddelta, d/dw (a row of a 7x7
        // matrix).
        let seed = |re: R, d_phi: R, d_del: R, d_w: Option<(&Mat7<R>, usize)>| {
            let mut e = SVector::<R, NT>::zeros();
            e[PHI] = d_phi;
            e[DELTA] = d_del;
            if let Some((mat, i)) = d_w {
                for k in 0..7 {
                    e[X1 + k] = mat[(i, k)];
                }
            }
            T9::new(re, Derivative::some(e))
        };
        let energy = EnergyTerms {
            p: Vec7::from_fn(|i, _| {
                let h = &mom_pd[i];
                seed(h.re, h.eps1, h.eps2, Some((&m, i)))
            }),
            p_phi: Vec7::from_fn(|i, _| {
                seed(
                    mom_pd[i].eps1,
                    mom_pp[i].v2,
                    mom_pd[i].eps1eps2,
                    Some((&m_phi, i)),
                )
            }),
            p_delta: Vec7::from_fn(|i, _| {
                seed(
                    mom_pd[i].eps2,
                    mom_pd[i].eps1eps2,
                    mom_dd[i].v2,
                    Some((&m_del, i)),
                )
            }),
            v_phi: seed(v_pd.eps1, v_pp.v2, v_pd.eps1eps2, None),
            v_delta: seed(v_pd.eps2, v_pd.eps1eps2, v_dd.v2, None),
        };

        // 3. Lagrange's equations F = L(phi, delta, w) + Q: L over (phi, delta, w), the
        // generalized forces Q (linear in the tyre forces and inputs) over all 15
        // directions.
        let w9 = Vec7::from_fn(|k, _| T9::<R>::from_re(R::from(wv[k])).derivative(X1 + k));
        let l = mechanics::lagrange_rhs(&w9, &energy, &Vec7::from_element(T9::from_re(R::zero())));
        let xj = |i: usize, re: R| variable(re, i);
        let cj = |i: usize| variable(R::from(x[i]), i);
        let q = mechanics::generalized_forces(
            p,
            &geo_pd.attitude().map(first_order::<R, NJ>),
            xj(DELTA, delta),
            cj(DELTAD),
            &[cj(XR), cj(XF), cj(YR), cj(YF)],
            &[
                variable(R::from(u[TAU]), NX + TAU),
                variable(R::from(u[TRW]), NX + TRW),
            ],
            self.switches,
        );

        // 4. wdot = M^-1 F and d wdot = M^-1 (dF - dM wdot): one factorization, a
        // solve per column.
        let ldl = mechanics::Ldl::new(&m);
        let wd = ldl.solve(&Vec7::from_fn(|i, _| l[i].re + q[i].re));
        let mut df = SMatrix::<R, 7, NJ>::zeros();
        for i in 0..7 {
            let (dl, dq) = (l[i].eps.unwrap_generic(Const::<NT>, U1), derivatives(&q[i]));
            for j in 0..NJ {
                df[(i, j)] = dq[j] + if j < NT { dl[j] } else { R::zero() };
            }
        }
        let dm_phi = m_phi * wd;
        let dm_del = m_del * wd;
        for i in 0..7 {
            df[(i, PHI)] -= dm_phi[i];
            df[(i, DELTA)] -= dm_del[i];
        }
        let mut dwd = SMatrix::<R, 7, NJ>::zeros();
        for j in 0..NJ {
            let col = ldl.solve(&df.column(j).into_owned());
            dwd.set_column(j, &col);
        }
        MechanicalBlocks {
            wd,
            dwd,
            geo: geo_pd,
        }
    }

    /// Steps 2 and 5 of the module docs: the kinematic rows, and the tyre
    /// relaxation rows with their derivatives, on the geometry at the state's
    /// (phi, delta) with first derivatives over the first 9 states; the mechanical
    /// rows are left to the caller.
    pub(super) fn tyre_rows(
        &self,
        geo9: &Geometry<T9<f64>>,
        x: &SVector<f64, NX>,
    ) -> Jacobians<NX, NU> {
        let x9 = SVector::<T9<f64>, NX>::from_fn(|i, _| {
            let d = T9::from_re(x[i]);
            if i < NT { d.derivative(i) } else { d }
        });
        let ty = self.tyres_at(geo9, &x9);
        let steady = ty.steady.map(widen);
        let xj = SVector::<J<f64>, NX>::from_fn(|i, _| variable(x[i], i));
        let (dxr, dyr) = self
            .rear
            .relaxation(xj[X1], (steady[0], steady[2]), (xj[XR], xj[YR]));
        let (dxf, dyf) = self
            .front
            .relaxation(xj[X1], (steady[1], steady[3]), (xj[XF], xj[YF]));
        let relax = [dxr, dxf, dyr, dyf];
        let mut out = Jacobians {
            f: SVector::<f64, NX>::zeros(),
            a: SMatrix::<f64, NX, NX>::zeros(),
            b: SMatrix::<f64, NX, NU>::zeros(),
        };
        out.f[PHI] = x[PHID];
        out.f[DELTA] = x[DELTAD];
        out.a[(PHI, PHID)] = 1.0;
        out.a[(DELTA, DELTAD)] = 1.0;
        for (k, r) in relax.iter().enumerate() {
            out.f[XR + k] = r.re;
            let e = derivatives(r);
            for j in 0..NX {
                out.a[(XR + k, j)] = e[j];
            }
            for j in 0..NU {
                out.b[(XR + k, j)] = e[NX + j];
            }
        }
        out
    }

    /// `f`, `A`, `B` at `(x, u)`: the numbers of [`super::forward_ad`] (to rounding),
    /// computed block by block (see the module docs of `s_jacobian`). This is what
    /// `Model::jacobians` returns for S.
    pub fn jacobians_by_blocks(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Jacobians<NX, NU> {
        let mech = self.mechanical_blocks(x[PHI], x[DELTA], x, u);
        // The tyres on the same geometry, its first derivatives carried over.
        let mut out = self.tyre_rows(&mech.geo.map(first_order::<f64, NT>), x);
        for i in 0..7 {
            out.f[X1 + i] = mech.wd[i];
            for j in 0..NX {
                out.a[(X1 + i, j)] = mech.dwd[(i, j)];
            }
            for j in 0..NU {
                out.b[(X1 + i, j)] = mech.dwd[(i, NX + j)];
            }
        }
        out
    }
}

impl S3 {
    /// `f`, `A`, `B` of S3 at `(x, u)` by blocks: the numbers of
    /// [`super::forward_ad`] through S3's right-hand side, to rounding. This is what
    /// `Model::jacobians` returns for S3.
    ///
    /// S3's mechanical part is `m0 + delta m1` with `m0`, `m1` the value and the
    /// delta-derivative of S's at delta = 0. S's mechanical blocks run on a dual
    /// number in that delta ([`Dual64`] as the base scalar), which gives at once
    /// `m0`, `m1` and the derivatives of both over the other states and the inputs:
    /// `d/dy (m0 + delta m1) = dm0/dy + delta dm1/dy`, and `m1` is the column of
    /// delta. The tyres are exact in delta, as in S.
    pub fn jacobians_by_blocks(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Jacobians<NX, NU> {
        let s = self.base();
        let mech = s.mechanical_blocks(
            Dual64::from_re(x[PHI]),
            Dual64::from_re(0.0).derivative(),
            x,
            u,
        );
        let geo9 = Geometry::new(
            &s.params,
            T9::from_re(x[PHI]).derivative(PHI),
            T9::from_re(x[DELTA]).derivative(DELTA),
        );
        let mut out = s.tyre_rows(&geo9, x);
        let delta = x[DELTA];
        for i in 0..7 {
            let w = mech.wd[i];
            out.f[X1 + i] = w.re + delta * w.eps;
            for j in 0..NX {
                let d = mech.dwd[(i, j)];
                out.a[(X1 + i, j)] = if j == DELTA {
                    w.eps
                } else {
                    d.re + delta * d.eps
                };
            }
            for j in 0..NU {
                let d = mech.dwd[(i, NX + j)];
                out.b[(X1 + i, j)] = d.re + delta * d.eps;
            }
        }
        out
    }
}
