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
//! 4. **The solve** `wdot = M^-1 F` in `f64`: `d wdot = M^-1 (dF - dM wdot)`, one
//!    Cholesky factorization for all 15 columns.
//! 5. **Relaxation** on the 15-direction duals.
//!
//! `S::jacobians_by_blocks` is tested against [`super::forward_ad`] and against
//! central differences at random states (`crates/linearize/tests/jacobian.rs`).

use super::{Jacobians, S, forward_ad};
use crate::Scalar;
use crate::kinematics::Geometry;
use crate::mechanics::{self, EnergyTerms, Mat7, Vec7};
use crate::state::*;
use nalgebra::{Cholesky, Const, SMatrix, SVector, U1};
use num_dual::{Derivative, Dual2_64, Dual64, DualSVec64, HyperDual64};

/// Directions of the wide dual number: the 13 states, then the 2 inputs.
const NJ: usize = NX + NU;
type J = DualSVec64<NJ>;
/// Directions of the tyre block: (phi, delta) and the 7 quasi-velocities, which are
/// the first 9 states.
const NT: usize = 9;
type T9 = DualSVec64<NT>;

/// A wide dual number with value `re` and derivative `eps`.
fn seeded(re: f64, eps: SVector<f64, NJ>) -> J {
    J::new(re, Derivative::some(eps))
}

/// Direction `k` seeded with 1.
fn variable(re: f64, k: usize) -> J {
    J::from_re(re).derivative(k)
}

/// A 9-direction dual carried into the first 9 of the wide directions.
fn widen(d: T9) -> J {
    let e = d.eps.unwrap_generic(Const::<NT>, U1);
    seeded(
        d.re,
        SVector::<f64, NJ>::from_fn(|k, _| if k < NT { e[k] } else { 0.0 }),
    )
}

/// The first derivatives of a hyper-dual number in (phi, delta) (`eps1`, `eps2`) as
/// an `N`-direction dual over the states, which start with (phi, delta).
fn first_order<const N: usize>(h: HyperDual64) -> DualSVec64<N> {
    let mut e = SVector::<f64, N>::zeros();
    e[PHI] = h.eps1;
    e[DELTA] = h.eps2;
    DualSVec64::new(h.re, Derivative::some(e))
}

fn derivatives(d: &J) -> SVector<f64, NJ> {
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

impl S {
    /// `f`, `A`, `B` at `(x, u)`: the numbers of [`super::forward_ad`] (to rounding),
    /// computed block by block (see the module docs of `s_jacobian`). This is what
    /// `Model::jacobians` returns for S.
    pub fn jacobians_by_blocks(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Jacobians<NX, NU> {
        let p = &self.params;
        let wv = Vec7::from([x[X1], x[Y1], x[PSID], x[PHID], x[DELTAD], x[THRD], x[THFD]]);

        // 1. Geometry and energies.
        // Hyper-dual in (phi, delta): first and mixed second derivatives; then a
        // second-order dual along each angle for d2/dphi2 and d2/ddelta2.
        let (phi, delta) = (x[PHI], x[DELTA]);
        let (mom_pd, v_pd, geo_pd) = energies(
            p,
            HyperDual64::from_re(phi).derivative1(),
            HyperDual64::from_re(delta).derivative2(),
            &wv,
        );
        let along = |a: f64| Dual2_64::from_re(a).derivative();
        let (mom_pp, v_pp, _) = energies(p, along(phi), Dual2_64::from_re(delta), &wv);
        let (mom_dd, v_dd, _) = energies(p, Dual2_64::from_re(phi), along(delta), &wv);
        // M and its first derivatives: one dual pass per angle on that geometry.
        let m_phi_pass = mechanics::mass_matrix(p, &geo_pd.map(|h| Dual64::new(h.re, h.eps1)));
        let m_del_pass = mechanics::mass_matrix(p, &geo_pd.map(|h| Dual64::new(h.re, h.eps2)));
        let m: Mat7<f64> = m_phi_pass.map(|e| e.re);
        let m_phi: Mat7<f64> = m_phi_pass.map(|e| e.eps);
        let m_del: Mat7<f64> = m_del_pass.map(|e| e.eps);

        // Seeds over (phi, delta, w): value, d/dphi, d/ddelta, d/dw (a row of a 7x7
        // matrix).
        let seed = |re: f64, d_phi: f64, d_del: f64, d_w: Option<(&Mat7<f64>, usize)>| {
            let mut e = SVector::<f64, NT>::zeros();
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

        // 2. Tyres over (phi, delta, w).
        let x9 = SVector::<T9, NX>::from_fn(|i, _| {
            let d = T9::from_re(x[i]);
            if i < NT { d.derivative(i) } else { d }
        });
        // The geometry is that of step 1, its first derivatives carried over.
        let geo9 = geo_pd.map(first_order::<NT>);
        let ty = self.tyres_at(&geo9, &x9);
        let steady = ty.steady.map(widen);

        // 3. Lagrange's equations F = L(phi, delta, w) + Q: L over (phi, delta, w), the
        // generalized forces Q (linear in the tyre forces and inputs) over all 15
        // directions.
        let w9 = Vec7::from_fn(|k, _| x9[X1 + k]);
        let l = mechanics::lagrange_rhs(&w9, &energy, &Vec7::from_element(T9::from_re(0.0)));
        let xj = SVector::<J, NX>::from_fn(|i, _| variable(x[i], i));
        let uj = SVector::<J, NU>::from_fn(|i, _| variable(u[i], NX + i));
        let q = mechanics::generalized_forces(
            p,
            &geo_pd.attitude().map(first_order::<NJ>),
            xj[DELTA],
            xj[DELTAD],
            &[xj[XR], xj[XF], xj[YR], xj[YF]],
            &[uj[TAU], uj[TRW]],
            self.switches,
        );

        // 4. wdot = M^-1 F and d wdot = M^-1 (dF - dM wdot).
        let Some(chol) = Cholesky::new(m) else {
            // M is positive definite for any physical parameter set (it is a kinetic
            // energy); should rounding ever say otherwise, take the plain AD path.
            return forward_ad(self, x, u);
        };
        let wd = chol.solve(&Vec7::from_fn(|i, _| l[i].re + q[i].re));
        let mut df = SMatrix::<f64, 7, NJ>::zeros();
        for i in 0..7 {
            let (dl, dq) = (l[i].eps.unwrap_generic(Const::<NT>, U1), derivatives(&q[i]));
            for j in 0..NJ {
                df[(i, j)] = dq[j] + if j < NT { dl[j] } else { 0.0 };
            }
        }
        let dm_phi = m_phi * wd;
        let dm_del = m_del * wd;
        for i in 0..7 {
            df[(i, PHI)] -= dm_phi[i];
            df[(i, DELTA)] -= dm_del[i];
        }
        let dwd = chol.solve(&df);

        // 5. Relaxation.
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
        for i in 0..7 {
            out.f[X1 + i] = wd[i];
            for j in 0..NX {
                out.a[(X1 + i, j)] = dwd[(i, j)];
            }
            for j in 0..NU {
                out.b[(X1 + i, j)] = dwd[(i, NX + j)];
            }
        }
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
}
