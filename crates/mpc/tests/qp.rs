//! The sparse QP against known answers: the unconstrained finite-horizon LQ
//! solution, KKT conditions with active bounds, feasibility through slacks, and
//! typed errors for mismatched dimensions.

use motodyn_mpc::MpcError;
use motodyn_mpc::qp::{MpcQp, OutputCost, QpData, QpShape, SoftRow};
use nalgebra::{DMatrix, DVector};

/// A discretized double integrator with a lightly damped pole, h = 0.1.
fn plant() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, -0.05, 0.98]);
    let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
    (a, b)
}

fn shape(n: usize, n_soft: usize, tol: f64) -> QpShape {
    QpShape {
        nx: 2,
        nu: 1,
        n,
        n_soft,
        n_out: 0,
        rate_limited: vec![false],
        soft_masks: vec![vec![true, true]; n_soft],
        soft_sides: vec![(true, true); n_soft],
        output_masks: vec![],
        weighted: vec![true, true],
        x_scale: vec![1.0, 1.0],
        u_scale: vec![1.0],
        tol,
        refine: true,
    }
}

fn data(x0: [f64; 2], u_max: f64, soft: Vec<SoftRow>) -> QpData {
    let (a, b) = plant();
    QpData {
        ad: a,
        bd: b,
        cd: DVector::zeros(2),
        x0: DVector::from_row_slice(&x0),
        q: vec![1.0, 0.1],
        x_ref: vec![0.0, 0.0],
        outputs: Vec::<OutputCost>::new(),
        r: vec![0.01],
        u_ref: vec![0.0],
        rd: vec![0.0],
        u_prev: vec![0.0],
        u_lo: vec![-u_max],
        u_hi: vec![u_max],
        rate: vec![],
        soft,
        rho1: 100.0,
        rho2: 100.0,
    }
}

/// Backward Riccati recursion of sum_{k=1..N} x'Qx + sum_{k=0..N-1} u'Ru:
/// P_N = Q, K_k = (R + B'P B)^-1 B'P A, P_k = Q + A'P(A - B K_k); u_0 = -K_0 x_0.
fn riccati_u0(n: usize, x0: [f64; 2]) -> f64 {
    let (a, b) = plant();
    let q = DMatrix::from_diagonal(&DVector::from_row_slice(&[1.0, 0.1]));
    let r = DMatrix::from_element(1, 1, 0.01);
    let mut p = q.clone();
    let mut k0 = DMatrix::zeros(1, 2);
    for _ in 0..n {
        let s = &r + b.transpose() * &p * &b;
        let k = s.try_inverse().unwrap() * b.transpose() * &p * &a;
        p = &q + a.transpose() * &p * (&a - &b * &k);
        k0 = k;
    }
    -(k0 * DVector::from_row_slice(&x0))[0]
}

#[test]
fn unconstrained_first_input_equals_the_lq_solution() {
    for n in [1, 5, 20] {
        let x0 = [1.0, -0.5];
        let d = data(x0, 1e3, vec![]);
        let mut qp = MpcQp::new(shape(n, 0, 1e-10), &d).unwrap();
        let sol = qp.solve(&d).unwrap().clone();
        assert!(sol.ok(), "{:?}", sol.status);
        let lq = riccati_u0(n, x0);
        println!(
            "N = {n}: QP u0 = {:.12}, Riccati u0 = {lq:.12}",
            sol.u[0][0]
        );
        assert!(
            (sol.u[0][0] - lq).abs() < 1e-6 * lq.abs().max(1.0),
            "N {n}: {} vs {lq}",
            sol.u[0][0]
        );
        // The predicted states follow the model exactly (equality constraints).
        let (a, b) = plant();
        let mut x = DVector::from_row_slice(&x0);
        for k in 0..n {
            x = &a * &x + &b * sol.u[k][0];
            for i in 0..2 {
                assert!((x[i] - sol.x[k][i]).abs() < 1e-8);
            }
        }
    }
}

#[test]
fn active_bounds_hold_with_the_kkt_conditions() {
    // From far away the LQ input would be about -40: the bound of 2 is active.
    let x0 = [5.0, 0.0];
    let d = data(x0, 2.0, vec![]);
    let mut qp = MpcQp::new(shape(10, 0, 1e-9), &d).unwrap();
    let sol = qp.solve(&d).unwrap().clone();
    assert!(sol.ok());
    assert!(riccati_u0(10, x0) < -2.0);
    for u in &sol.u {
        assert!(u[0] >= -2.0 - 1e-7 && u[0] <= 2.0 + 1e-7, "{u:?}");
    }
    assert!(
        (sol.u[0][0] + 2.0).abs() < 1e-6,
        "the bound is active: {}",
        sol.u[0][0]
    );
    let (stat, prim, comp) = qp.kkt_residuals().unwrap();
    println!("KKT: stationarity {stat:e}, primal {prim:e}, complementarity {comp:e}");
    assert!(stat < 1e-6 && prim < 1e-6 && comp.abs() < 1e-6);
    // Dual feasibility: the multipliers of the inequality rows are non-negative
    // (rows after the 2 N dynamics equalities).
    let y = qp.duals().unwrap();
    assert!(y[20..].iter().all(|v| *v >= -1e-9));
    // The active lower bound of u_0 carries a positive multiplier.
    assert!(y[20 + 1] > 1e-6, "multiplier of -u_0 <= 2: {}", y[21]);
}

#[test]
fn an_unreachable_soft_bound_stays_feasible_through_its_slack() {
    // x_1 <= -10 at every step, from x0 = 5 with |u| <= 1: impossible as a hard bound.
    let soft = vec![SoftRow {
        g: vec![1.0, 0.0],
        lo: -1e3,
        hi: -10.0,
        scale: 1.0,
    }];
    let d = data([5.0, 0.0], 1.0, soft);
    let mut qp = MpcQp::new(shape(10, 1, 1e-8), &d).unwrap();
    let sol = qp.solve(&d).unwrap().clone();
    assert!(sol.ok(), "{:?}", sol.status);
    for (k, s) in sol.slack.iter().enumerate() {
        // The slack covers exactly the violation.
        let violation = sol.x[k][0] + 10.0;
        assert!(
            violation > 0.0 && (s[0] - violation).abs() < 1e-5,
            "step {k}: slack {} violation {violation}",
            s[0]
        );
    }
    // It pushes as hard as it can toward the bound.
    assert!((sol.u[0][0] + 1.0).abs() < 1e-5);
}

#[test]
fn mismatched_dimensions_are_typed_errors() {
    let d = data([1.0, 0.0], 1.0, vec![]);
    let mut bad = d.clone();
    bad.ad = DMatrix::zeros(3, 3);
    match MpcQp::new(shape(5, 0, 1e-8), &bad) {
        Err(MpcError::Dimension {
            what,
            expected,
            got,
        }) => {
            assert_eq!((what, expected, got), ("Ad rows", 2, 3));
        }
        other => panic!("{other:?}"),
    }
    let mut qp = MpcQp::new(shape(5, 0, 1e-8), &d).unwrap();
    let mut bad = d.clone();
    bad.u_lo = vec![];
    assert!(matches!(
        qp.solve(&bad),
        Err(MpcError::Dimension {
            what: "input lower bounds",
            ..
        })
    ));
    let mut bad = d;
    bad.soft = vec![SoftRow {
        g: vec![1.0, 0.0],
        lo: 0.0,
        hi: 1.0,
        scale: 1.0,
    }];
    assert!(matches!(
        qp.solve(&bad),
        Err(MpcError::Dimension {
            what: "soft rows",
            ..
        })
    ));
    assert!(matches!(
        MpcQp::new(shape(0, 0, 1e-8), &data([1.0, 0.0], 1.0, vec![])),
        Err(MpcError::Dimension {
            what: "horizon",
            ..
        })
    ));
}
