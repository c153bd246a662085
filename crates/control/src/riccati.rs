//! The discrete algebraic Riccati equation of the infinite-horizon LQR,
//!
//! `P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q`,
//!
//! by the structured doubling algorithm (SDA; Chu, Fan, Lin and Wang, "Structure-
//! preserving algorithms for periodic discrete-time algebraic Riccati equations",
//! Int. J. Control 77, 2004; E. K.-W. Chu et al., Linear Algebra Appl. 396, 2005).
//! With `G = B R^-1 B'`, `H = Q`, each pass
//!
//! `W = I + G H`, `A <- A W^-1 A`, `G <- G + A W^-1 G A'`, `H <- H + A' H W^-1 A`
//!
//! doubles the number of steps of the finite-horizon recursion that `H` covers,
//! so `H -> P` quadratically when the closed loop is stable. It needs no inverse
//! of `A` (a discretized model may have near-zero eigenvalues).
//!
//! No crate on crates.io solves the DARE on nalgebra matrices (those found work on
//! ndarray or their own matrix types), so it is written here; tests in
//! `tests/riccati.rs`: the residual, the limit of the finite-horizon recursion,
//! the closed-loop spectrum and the DAREX example 1 with its closed-form solution.

use crate::error::{ControlError, Result};
use nalgebra::DMatrix;

/// A solution of the DARE.
#[derive(Debug, Clone, PartialEq)]
pub struct Dare {
    /// The stabilizing solution `P` (symmetric, positive semi-definite).
    pub p: DMatrix<f64>,
    /// The gain `K = (R + B'PB)^-1 B'PA` of `u = -K x`.
    pub k: DMatrix<f64>,
    /// Doubling passes.
    pub iterations: usize,
    /// Relative residual `|A'PA - P - A'PB K + Q|_F / max(|P|_F, |Q|_F)`.
    pub residual: f64,
}

fn fail(reason: String) -> ControlError {
    ControlError::Riccati { reason }
}

fn symmetrize(m: &mut DMatrix<f64>) {
    let t = m.transpose();
    *m += t;
    *m *= 0.5;
}

/// The relative residual of `p` in the DARE of `(a, b, q, r)`.
pub fn residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let pa = p * a;
    let pb = p * b;
    let s = r + b.transpose() * &pb;
    let k = s
        .clone()
        .lu()
        .solve(&(b.transpose() * &pa))
        .unwrap_or_else(|| DMatrix::from_element(b.ncols(), a.ncols(), f64::NAN));
    let res = a.transpose() * &pa - p - (a.transpose() * &pb) * k + q;
    res.norm() / p.norm().max(q.norm()).max(f64::MIN_POSITIVE)
}

/// Solve the DARE of `x+ = A x + B u` with cost `sum x'Qx + u'Ru`.
///
/// # Errors
/// [`ControlError::Dimension`] for sizes that do not fit, [`ControlError::Riccati`] when
/// `R` is not positive definite, a doubling pass is singular, the passes do not
/// converge (no stabilizing solution: `(A, B)` not stabilizable or `(A, Q)` not
/// detectable), or the entries are not finite.
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Dare> {
    let (n, m) = (a.nrows(), b.ncols());
    for (what, got, expected) in [
        ("A columns", a.ncols(), n),
        ("B rows", b.nrows(), n),
        ("Q rows", q.nrows(), n),
        ("Q columns", q.ncols(), n),
        ("R rows", r.nrows(), m),
        ("R columns", r.ncols(), m),
    ] {
        if got != expected {
            return Err(ControlError::Dimension {
                what,
                expected,
                got,
            });
        }
    }
    if [a, b, q, r]
        .iter()
        .any(|x| x.iter().any(|v| !v.is_finite()))
    {
        return Err(fail("A, B, Q or R has an entry that is not finite".into()));
    }
    let r_chol = r
        .clone()
        .cholesky()
        .ok_or_else(|| fail("R is not symmetric positive definite".into()))?;
    let mut ak = a.clone();
    let mut gk = b * r_chol.solve(&b.transpose());
    symmetrize(&mut gk);
    let mut hk = q.clone();
    symmetrize(&mut hk);
    let eye = DMatrix::<f64>::identity(n, n);
    const MAX_PASSES: usize = 100;
    for pass in 1..=MAX_PASSES {
        let w = (&eye + &gk * &hk).lu();
        let (Some(wa), Some(wg)) = (w.solve(&ak), w.solve(&gk)) else {
            return Err(fail(format!("I + G H is singular at doubling pass {pass}")));
        };
        let mut g_next = &gk + &ak * wg * ak.transpose();
        let mut h_next = &hk + ak.transpose() * &hk * &wa;
        symmetrize(&mut g_next);
        symmetrize(&mut h_next);
        ak = &ak * wa;
        let change = (&h_next - &hk).norm();
        hk = h_next;
        gk = g_next;
        if !hk.norm().is_finite() {
            return Err(fail(format!(
                "the doubling diverged at pass {pass}: no stabilizing solution"
            )));
        }
        if change <= 1e-13 * hk.norm() || ak.norm() <= 1e-300 {
            let p = hk;
            let s = r + b.transpose() * &p * b;
            let k = s
                .lu()
                .solve(&(b.transpose() * &p * a))
                .ok_or_else(|| fail("R + B'PB is singular".into()))?;
            let residual = residual(a, b, q, r, &p);
            let rho = (a - b * &k)
                .complex_eigenvalues()
                .iter()
                .map(|l| l.norm())
                .fold(0.0, f64::max);
            if !(residual <= 1e-8 && rho < 1.0) {
                return Err(fail(format!(
                    "the doubling ended with residual {residual:e} and closed-loop spectral \
                     radius {rho}: no stabilizing solution ((A, B) not stabilizable or \
                     (A, Q) not detectable)"
                )));
            }
            return Ok(Dare {
                p,
                k,
                iterations: pass,
                residual,
            });
        }
    }
    Err(fail(format!(
        "no convergence in {MAX_PASSES} doubling passes: no stabilizing solution \
         ((A, B) not stabilizable or (A, Q) not detectable)"
    )))
}

/// `n` steps of the finite-horizon Riccati recursion from `P_0 = Q`:
/// `P_{k+1} = A'P_kA - A'P_kB (R + B'P_kB)^-1 B'P_kA + Q`.
/// Returns `None` if `R + B'P_kB` is singular.
pub fn recursion(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: usize,
) -> Option<DMatrix<f64>> {
    let mut p = q.clone();
    for _ in 0..n {
        let s = r + b.transpose() * &p * b;
        let k = s.lu().solve(&(b.transpose() * &p * a))?;
        let mut next = a.transpose() * &p * a - a.transpose() * &p * b * k + q;
        symmetrize(&mut next);
        p = next;
    }
    Some(p)
}
