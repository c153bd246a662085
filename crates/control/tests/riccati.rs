//! The discrete algebraic Riccati equation: a published example with its closed
//! form, random systems against the finite-horizon recursion, the LQR of the
//! lowside, and the errors.

use motodyn_control::ControlError;
use motodyn_control::lqr::design;
use motodyn_control::prediction::{NXA, Prediction};
use motodyn_control::riccati::{recursion, residual, solve_dare};
use motodyn_control::settings::MpcSettings;
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::scenario::Scenario;
use motodyn_model::state::NX;
use motodyn_model::{Params, S3};
use nalgebra::{DMatrix, SVector};

fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

/// Benner, Laub and Mehrmann, "A collection of benchmark examples for the numerical
/// solution of algebraic Riccati equations II: discrete-time case" (TU
/// Chemnitz-Zwickau, SPC 95-23, 1995), DAREX example 1 (from Jonckheere 1981):
/// `X = (1 + sqrt 5)/2 [[9, 6], [6, 4]]`.
#[test]
fn darex_example_1_has_its_closed_form_solution() {
    let a = DMatrix::from_row_slice(2, 2, &[4.0, 3.0, -4.5, -3.5]);
    let b = DMatrix::from_row_slice(2, 1, &[1.0, -1.0]);
    let q = DMatrix::from_row_slice(2, 2, &[9.0, 6.0, 6.0, 4.0]);
    let r = DMatrix::from_element(1, 1, 1.0);
    let exact = &q * ((1.0 + 5f64.sqrt()) / 2.0);
    assert!(residual(&a, &b, &q, &r, &exact) < 1e-14);
    let d = solve_dare(&a, &b, &q, &r).unwrap();
    let err = (&d.p - &exact).norm() / exact.norm();
    println!(
        "DAREX 1: {} passes, residual {:e}, error {err:e}",
        d.iterations, d.residual
    );
    assert!(err < 1e-12, "{err}");
    assert!(d.residual <= 1e-10);
    assert!(spectral_radius(&(&a - &b * &d.k)) < 1.0);
}

/// A small deterministic generator (no dependency) for random test systems.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn matrix(&mut self, r: usize, c: usize, scale: f64) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.next() * scale)
    }
}

#[test]
fn random_systems_residual_recursion_limit_and_stable_closed_loop() {
    let mut g = Lcg(7);
    for case in 0..40 {
        let n = 2 + case % 9;
        let m = 1 + case % 3;
        // Open loops with eigenvalues up to about 1.4: some unstable.
        let a = g.matrix(n, n, 1.4 / (n as f64).sqrt());
        let b = g.matrix(n, m, 1.0);
        let c = g.matrix(n, n, 1.0);
        let q = c.transpose() * &c + DMatrix::identity(n, n) * 1e-3;
        let l = g.matrix(m, m, 1.0);
        let r = l.transpose() * &l + DMatrix::identity(m, m) * 0.1;
        let d = solve_dare(&a, &b, &q, &r).unwrap();
        assert!(
            d.residual <= 1e-10,
            "case {case}: residual {:e}",
            d.residual
        );
        let rho = spectral_radius(&(&a - &b * &d.k));
        assert!(rho < 1.0, "case {case}: closed-loop spectral radius {rho}");
        // The finite-horizon recursion converges at the rate rho^2 per step.
        let steps = ((1e-15f64).ln() / (2.0 * rho.max(0.5).ln())).ceil() as usize + 50;
        let pn = recursion(&a, &b, &q, &r, steps.min(20_000)).unwrap();
        let diff = (&pn - &d.p).norm() / d.p.norm();
        assert!(
            diff < 1e-9,
            "case {case}: |P_N - P| = {diff:e} after {steps} steps"
        );
        // P is symmetric and positive definite here (Q > 0).
        assert!((&d.p - d.p.transpose()).norm() <= 1e-12 * d.p.norm());
        assert!(d.p.clone().cholesky().is_some(), "case {case}");
    }
}

#[test]
fn the_lowside_lqr_has_a_stable_closed_loop_and_a_small_residual() {
    let s = Scenario::reference();
    let bike = S3::new(Params::default()).unwrap();
    let t = steady_turn(&bike, 40.0, s.turn.roll, &TrimOptions::default()).unwrap();
    let pred = Prediction::new(bike, &s, t.reference());
    let xa = SVector::<f64, NXA>::from_fn(|i, _| if i < NX { t.x[i] } else { 0.0 });
    let d = design(&pred, &MpcSettings::default(), &xa, &SVector::zeros(), 0.01).unwrap();
    println!(
        "lowside LQR: {} passes, residual {:e}, spectral radius {}",
        d.dare.iterations, d.dare.residual, d.spectral_radius
    );
    assert!(d.dare.residual <= 1e-10);
    assert!(d.spectral_radius < 1.0);
    assert!(d.k.iter().all(|v| v.is_finite()));
}

#[test]
fn riccati_errors_say_why() {
    let a = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.5]);
    let q = DMatrix::identity(2, 2);
    let r = DMatrix::from_element(1, 1, 1.0);
    // The unstable mode cannot be reached by the input: no stabilizing solution.
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    match solve_dare(&a, &b, &q, &r) {
        Err(ControlError::Riccati { reason }) => assert!(reason.contains("stabiliz"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let b = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    let r_bad = DMatrix::from_element(1, 1, -1.0);
    match solve_dare(&a, &b, &q, &r_bad) {
        Err(ControlError::Riccati { reason }) => assert!(reason.contains("R is not"), "{reason}"),
        other => panic!("{other:?}"),
    }
    match solve_dare(&a, &b, &DMatrix::identity(3, 3), &r) {
        Err(ControlError::Dimension { what, .. }) => assert_eq!(what, "Q rows"),
        other => panic!("{other:?}"),
    }
    let mut a_nan = a.clone();
    a_nan[(0, 1)] = f64::NAN;
    assert!(matches!(
        solve_dare(&a_nan, &b, &q, &r),
        Err(ControlError::Riccati { .. })
    ));
}
