//! Linearizations: exact Jacobians by automatic differentiation, and their exact
//! discretization.
//!
//! `A = df/dx`, `B = df/du` come from the model's `Model::jacobians`: forward-mode AD
//! through its generic right-hand side (`motodyn_model::models::forward_ad`), or for S
//! the same derivatives taken block by block (`S::jacobians_by_blocks`), so they are
//! exact to rounding at any state, trimmed or not. Around a state that is not an equilibrium the
//! linearization is affine: `dx/dt ~ A x + B u + c` with `c = f(x0, u0) - A x0 - B u0`.
//!
//! Discretization for a step `h` is exact for inputs held over the step (zero-order
//! hold): the matrix exponential of the augmented matrix
//! `[[A, B, c], [0, 0, 0]] h` gives `Ad = e^(A h)`, `Bd = int_0^h e^(A s) ds B`,
//! `cd = int_0^h e^(A s) ds c` in one call (nalgebra's Pade scaling-and-squaring
//! `exp`). The tyre-relaxation and wheel-spin modes of S are fast (a few ms at 40 m/s),
//! so an explicit step of the controller's length would be unstable; the exponential
//! has no such limit.

use motodyn_model::Model;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// An affine linearization `dx/dt ~ f0 + A (x - x0) + B (u - u0)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization<const NX: usize, const NU: usize> {
    /// The state it is taken at.
    pub x0: SVector<f64, NX>,
    /// The input it is taken at.
    pub u0: SVector<f64, NU>,
    /// `f(x0, u0)`.
    pub f0: SVector<f64, NX>,
    /// `df/dx`.
    pub a: SMatrix<f64, NX, NX>,
    /// `df/du`.
    pub b: SMatrix<f64, NX, NU>,
}

impl<const NX: usize, const NU: usize> Linearization<NX, NU> {
    /// The affine term `c = f0 - A x0 - B u0`, so that `dx/dt ~ A x + B u + c`.
    pub fn affine(&self) -> SVector<f64, NX> {
        self.f0 - self.a * self.x0 - self.b * self.u0
    }

    /// Discretize for a step `h` (s), zero-order hold on `u`, exact.
    pub fn discretize(&self, h: f64) -> Discrete {
        let a = DMatrix::from_column_slice(NX, NX, self.a.as_slice());
        let b = DMatrix::from_column_slice(NX, NU, self.b.as_slice());
        let c = DVector::from_column_slice(self.affine().as_slice());
        discretize(&a, &b, Some(&c), h)
    }
}

/// Exact Jacobians and `f(x0, u0)` of a model at `(x0, u0)`.
pub fn linearize<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    x0: &SVector<f64, NX>,
    u0: &SVector<f64, NU>,
) -> Linearization<NX, NU> {
    let j = model.jacobians(x0, u0);
    Linearization {
        x0: *x0,
        u0: *u0,
        f0: j.f,
        a: j.a,
        b: j.b,
    }
}

/// A discrete-time affine system `x+ = Ad x + Bd u + cd`.
#[derive(Debug, Clone, PartialEq)]
pub struct Discrete {
    /// `e^(A h)`.
    pub ad: DMatrix<f64>,
    /// `int_0^h e^(A s) ds B`.
    pub bd: DMatrix<f64>,
    /// `int_0^h e^(A s) ds c` (zero without an affine term).
    pub cd: DVector<f64>,
    /// The step (s).
    pub h: f64,
}

/// Exact zero-order-hold discretization of `dx/dt = A x + B u + c` for a step `h`.
pub fn discretize(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: Option<&DVector<f64>>,
    h: f64,
) -> Discrete {
    let n = a.nrows();
    let m = b.ncols();
    let mut big = DMatrix::<f64>::zeros(n + m + 1, n + m + 1);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * h));
    big.view_mut((0, n), (n, m)).copy_from(&(b * h));
    if let Some(c) = c {
        big.view_mut((0, n + m), (n, 1)).copy_from(&(c * h));
    }
    let e = big.exp();
    Discrete {
        ad: e.view((0, 0), (n, n)).into_owned(),
        bd: e.view((0, n), (n, m)).into_owned(),
        cd: e.view((0, n + m), (n, 1)).column(0).into_owned(),
        h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discretization_of_a_scalar_system_is_exact() {
        // dx/dt = -2 x + 3 u + 1: x(h) = e^-2h x0 + (1 - e^-2h)/2 (3 u + 1).
        let a = DMatrix::from_element(1, 1, -2.0);
        let b = DMatrix::from_element(1, 1, 3.0);
        let c = DVector::from_element(1, 1.0);
        let d = discretize(&a, &b, Some(&c), 0.1);
        let e = (-0.2f64).exp();
        assert!((d.ad[(0, 0)] - e).abs() < 1e-15);
        assert!((d.bd[(0, 0)] - 3.0 * (1.0 - e) / 2.0).abs() < 1e-15);
        assert!((d.cd[0] - (1.0 - e) / 2.0).abs() < 1e-15);
    }

    #[test]
    fn discretization_of_an_oscillator_matches_its_solution() {
        // x'' = -w^2 x + u: with u held, x(h) from the closed form.
        let w = 7.0;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let h = 0.05;
        let d = discretize(&a, &b, None, h);
        let (s, c) = (w * h).sin_cos();
        let want_a = [c, s / w, -w * s, c];
        for (k, v) in want_a.iter().enumerate() {
            assert!((d.ad[(k / 2, k % 2)] - v).abs() < 1e-14);
        }
        assert!((d.bd[(0, 0)] - (1.0 - c) / (w * w)).abs() < 1e-14);
        assert!((d.bd[(1, 0)] - s / w).abs() < 1e-14);
    }
}
