//! The sparse QP against known answers: the unconstrained finite-horizon LQ
//! solution, KKT conditions with active bounds, feasibility through slacks, and
//! typed errors for mismatched dimensions.

use motodyn_control::ControlError;
use motodyn_mpc::qp::{MpcQp, OutputCost, QpData, QpForm, QpShape, SoftRow};
use nalgebra::{DMatrix, DVector};

/// Every test runs on both forms of the QP.
const FORMS: [QpForm; 2] = [QpForm::Sparse, QpForm::Condensed];

/// A discretized double integrator with a lightly damped pole, h = 0.1.
fn plant() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, -0.05, 0.98]);
    let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
    (a, b)
}

fn shape(n: usize, n_soft: usize, tol: f64, form: QpForm) -> QpShape {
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
        form,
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
    for (n, form) in [1, 5, 20].into_iter().flat_map(|n| FORMS.map(|f| (n, f))) {
        let x0 = [1.0, -0.5];
        let d = data(x0, 1e3, vec![]);
        let mut qp = MpcQp::new(shape(n, 0, 1e-10, form), &d).unwrap();
        let sol = qp.solve(&d).unwrap().clone();
        assert!(sol.ok(), "{:?}", sol.status);
        let lq = riccati_u0(n, x0);
        println!(
            "N = {n}, {form:?}: QP u0 = {:.12}, Riccati u0 = {lq:.12}",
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
    for form in FORMS {
        active_bounds_hold(form);
    }
}

fn active_bounds_hold(form: QpForm) {
    // From far away the LQ input would be about -40: the bound of 2 is active.
    let x0 = [5.0, 0.0];
    let d = data(x0, 2.0, vec![]);
    let mut qp = MpcQp::new(shape(10, 0, 1e-9, form), &d).unwrap();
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
    // (rows after the 2 N dynamics equalities of the sparse form).
    let n_eq = qp.equality_rows();
    assert_eq!(n_eq, if form == QpForm::Sparse { 20 } else { 0 });
    let y = qp.duals().unwrap();
    assert!(y[n_eq..].iter().all(|v| *v >= -1e-9));
    // The active lower bound of u_0 carries a positive multiplier.
    let y1 = y[n_eq + 1];
    assert!(y1 > 1e-6, "{form:?}: multiplier of -u_0 <= 2: {y1}");
}

#[test]
fn an_unreachable_soft_bound_stays_feasible_through_its_slack() {
    for form in FORMS {
        unreachable_soft_bound(form);
    }
}

fn unreachable_soft_bound(form: QpForm) {
    // x_1 <= -10 at every step, from x0 = 5 with |u| <= 1: impossible as a hard bound.
    let soft = vec![SoftRow {
        g: vec![1.0, 0.0],
        lo: -1e3,
        hi: -10.0,
        scale: 1.0,
    }];
    let d = data([5.0, 0.0], 1.0, soft);
    let mut qp = MpcQp::new(shape(10, 1, 1e-8, form), &d).unwrap();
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
    for form in FORMS {
        mismatched_dimensions(form);
    }
}

fn mismatched_dimensions(form: QpForm) {
    let d = data([1.0, 0.0], 1.0, vec![]);
    let mut bad = d.clone();
    bad.ad = DMatrix::zeros(3, 3);
    match MpcQp::new(shape(5, 0, 1e-8, form), &bad) {
        Err(ControlError::Dimension {
            what,
            expected,
            got,
        }) => {
            assert_eq!((what, expected, got), ("Ad rows", 2, 3));
        }
        other => panic!("{other:?}"),
    }
    let mut qp = MpcQp::new(shape(5, 0, 1e-8, form), &d).unwrap();
    let mut bad = d.clone();
    bad.u_lo = vec![];
    assert!(matches!(
        qp.solve(&bad),
        Err(ControlError::Dimension {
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
        Err(ControlError::Dimension {
            what: "soft rows",
            ..
        })
    ));
    assert!(matches!(
        MpcQp::new(shape(0, 0, 1e-8, form), &data([1.0, 0.0], 1.0, vec![])),
        Err(ControlError::Dimension {
            what: "horizon",
            ..
        })
    ));
}

/// The two forms pose the same problem: on the lowside MPC's own QPs (14 states,
/// 2 inputs, rate limit, an output cost, two-sided and one-sided soft rows, affine
/// dynamics) they give the same plan, states and slacks, at the trim and at states
/// off it where the soft rows bind.
#[test]
fn the_sparse_and_condensed_forms_give_the_same_solution() {
    use motodyn_control::prediction::Prediction;
    use motodyn_control::settings::MpcSettings;
    use motodyn_linearize::trim::{TrimOptions, steady_turn};
    use motodyn_model::scenario::Scenario;
    use motodyn_model::state::{DELTAD, PHI, PHID, THRD, X1};
    use motodyn_model::{Params, S3};
    use motodyn_mpc::mpc::Mpc;

    let s = Scenario::reference();
    let bike = S3::new(Params::default()).unwrap();
    let t = steady_turn(&bike, 40.0, s.turn.roll, &TrimOptions::default()).unwrap();
    let mpc = |form| {
        let mut m = MpcSettings::default();
        m.solver.form = form;
        m.solver.tol = 1e-9;
        m.solver.iterative_refinement = true;
        // Unrelated states step after step: no model error to estimate.
        m.mpc.disturbance_time_constant = 0.0;
        Mpc::new(m, Prediction::new(bike.clone(), &s, t.reference()))
    };
    let (mut sparse, mut condensed) = (mpc(QpForm::Sparse), mpc(QpForm::Condensed));
    let mut off = t.x;
    off[PHI] += 0.15;
    off[PHID] -= 0.3;
    off[DELTAD] += 0.5;
    let mut locking = t.x;
    locking[THRD] = 0.8 * locking[X1] / 0.3;
    let mut worst_slack = 0.0f64;
    for (x, z, demand) in [
        (t.x, 0.0, -300.0),
        (t.x, 0.0, 0.0),
        (off, 0.02, -500.0),
        (locking, -0.01, -800.0),
    ] {
        let a = sparse.step(&x, z, demand).unwrap();
        let b = condensed.step(&x, z, demand).unwrap();
        let (pa, pb) = (
            sparse.qp().unwrap().solution().clone(),
            condensed.qp().unwrap().solution().clone(),
        );
        assert!(pa.ok() && pb.ok(), "{:?} {:?}", pa.status, pb.status);
        // Both solutions evaluated in the sparse problem: the same cost, both
        // feasible.
        let m = sparse.qp().unwrap().matrices();
        let (ca, fa) = sparse_cost(&m, &pa);
        let (cb, fb) = sparse_cost(&m, &pb);
        println!("cost {ca} / {cb}, infeasibility {fa:e} / {fb:e}");
        assert!(
            (ca - cb).abs() < 1e-9 * ca.abs().max(1.0),
            "cost {ca} vs {cb}"
        );
        assert!(fa < 1e-7 && fb < 1e-7, "infeasibility {fa} / {fb}");

        println!(
            "demand {demand}: Trw {} / {}, tau {} / {}, iterations {} / {}",
            a.trw_cmd, b.trw_cmd, a.tau_add, b.tau_add, a.iterations, b.iterations
        );
        for k in 0..pa.u.len() {
            // The cost is flat to 1e-11 along some input directions: the plans agree
            // to 1e-4 of the inputs' scales (0.01 N m of brake, 0.001 N m of steer).
            for i in 0..2 {
                let scale = motodyn_control::prediction::V_SCALE[i];
                let (ua, ub) = (pa.u[k][i], pb.u[k][i]);
                assert!(
                    (ua - ub).abs() < 1e-4 * scale,
                    "input {i} step {k}: {ua} vs {ub}"
                );
            }
            for i in 0..pa.x[k].len() {
                let scale = motodyn_control::prediction::XA_SCALE[i];
                assert!(
                    (pa.x[k][i] - pb.x[k][i]).abs() < 1e-4 * scale,
                    "state {i} step {k}: {} vs {}",
                    pa.x[k][i],
                    pb.x[k][i]
                );
            }
            for j in 0..pa.slack[k].len() {
                worst_slack = worst_slack.max(pa.slack[k][j]);
                assert!((pa.slack[k][j] - pb.slack[k][j]).abs() < 1e-4);
            }
        }
    }
    // Some soft row binds on these states, so the slacks are compared where they
    // matter.
    assert!(worst_slack > 1e-3, "no soft row bound: {worst_slack}");
}

/// The cost of a solution in the sparse problem `m`, and its largest constraint
/// violation (equalities either way, inequalities `A z <= b`), in scaled units.
fn sparse_cost(m: &motodyn_mpc::qp::QpMatrices, p: &motodyn_mpc::qp::QpSolution) -> (f64, f64) {
    use motodyn_control::prediction::{V_SCALE, XA_SCALE};
    let mut z = vec![];
    for k in 0..p.u.len() {
        z.extend((0..2).map(|i| p.u[k][i] / V_SCALE[i]));
        z.extend((0..14).map(|i| p.x[k][i] / XA_SCALE[i]));
        z.extend(&p.slack[k]);
    }
    let mut cost: f64 = m.q.iter().zip(&z).map(|(q, z)| q * z).sum();
    let mut az = vec![0.0; m.b.len()];
    for c in 0..z.len() {
        for k in m.p.colptr[c]..m.p.colptr[c + 1] {
            let (r, v) = (m.p.rowval[k], m.p.nzval[k]);
            cost += if r == c { 0.5 } else { 1.0 } * v * z[r] * z[c];
        }
        for k in m.a.colptr[c]..m.a.colptr[c + 1] {
            az[m.a.rowval[k]] += m.a.nzval[k] * z[c];
        }
    }
    let violation = (0..m.b.len())
        .map(|r| {
            let v = az[r] - m.b[r];
            if r < m.n_eq { v.abs() } else { v.max(0.0) }
        })
        .fold(0.0, f64::max);
    (cost, violation)
}
