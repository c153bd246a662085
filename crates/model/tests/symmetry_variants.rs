//! Mirror symmetry of S, S3, S2 and agreement of the variants with S where their
//! assumptions hold (docs/MODEL.md sections 5 and 7).

use motodyn_model::models::forward_ad;
use motodyn_model::simulate::{FnInput, Integrator, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Model, Params, S, S1, S2, S3};
use nalgebra::SVector;

fn generic_state() -> SVector<f64, NX> {
    let mut x = SVector::<f64, NX>::zeros();
    x[PHI] = 0.3;
    x[DELTA] = 0.04;
    x[X1] = 20.0;
    x[Y1] = 0.3;
    x[PSID] = 0.25;
    x[PHID] = 0.1;
    x[DELTAD] = -0.2;
    x[THRD] = 20.0 / 0.3048 * 0.99;
    x[THFD] = 20.0 / 0.3048 * 1.002;
    x[XR] = -150.0;
    x[XF] = 20.0;
    x[YR] = 500.0;
    x[YF] = 350.0;
    x
}

fn mirror(x: &SVector<f64, NX>) -> SVector<f64, NX> {
    let a: [f64; NX] = x.as_slice().try_into().unwrap();
    SVector::from(mirror_state(&a))
}

fn check_mirror<M: Model<NX, NU>>(m: &M) {
    let x0 = generic_state();
    let law = FnInput(|t: f64, _x: &SVector<f64, NX>| {
        SVector::<f64, NU>::new(3.0 * (5.0 * t).sin(), -40.0 * t)
    });
    let law_m = FnInput(|t: f64, _x: &SVector<f64, NX>| {
        let u = [3.0 * (5.0 * t).sin(), -40.0 * t];
        SVector::<f64, NU>::from(mirror_input(&u))
    });
    let settings = Settings {
        integrator: Integrator::Dopri5 {
            rtol: 1e-10,
            atol: 1e-10,
            h_max: 0.01,
        },
        t_end: 1.0,
        output_dt: 0.1,
        ..Settings::default()
    };
    let a = simulate(m, &x0, [0.0; 3], &law, &settings).unwrap();
    let b = simulate(m, &mirror(&x0), [0.0; 3], &law_m, &settings).unwrap();
    assert_eq!(a.t.len(), b.t.len());
    let scale = [
        1.0, 1.0, 20.0, 1.0, 1.0, 1.0, 1.0, 60.0, 60.0, 1e3, 1e3, 1e3, 1e3,
    ];
    for (xa, xb) in a.x.iter().zip(&b.x) {
        let xm = mirror(xb);
        for i in 0..NX {
            assert!(
                (xa[i] - xm[i]).abs() < 1e-9 * scale[i],
                "{}: {} vs mirrored {}",
                m.name(),
                xa[i],
                xm[i]
            );
        }
        // and the motion is not trivially symmetric
    }
    for (pa, pb) in a.pose.iter().zip(&b.pose) {
        assert!(
            (pa[0] + pb[0]).abs() < 1e-9
                && (pa[1] - pb[1]).abs() < 1e-8
                && (pa[2] + pb[2]).abs() < 1e-8
        );
    }
    assert!(a.x.last().unwrap()[PHI].abs() > 1e-3);
}

#[test]
fn mirrored_state_and_inputs_give_mirrored_trajectory() {
    let p = Params::default();
    check_mirror(&S::new(p.clone()).unwrap());
    check_mirror(&S3::new(p.clone()).unwrap());
    check_mirror(&S2::new(p).unwrap());
}

#[test]
fn s3_equals_s_with_equal_delta_derivative_at_zero_steer() {
    let p = Params::default();
    let (s, s3) = (S::new(p.clone()).unwrap(), S3::new(p).unwrap());
    let u = SVector::<f64, NU>::new(4.0, -80.0);
    for phi in [-0.7, -0.3, 0.0, 0.5] {
        let mut x = generic_state();
        x[PHI] = phi;
        x[DELTA] = 0.0;
        let (fs, f3) = (s.rhs(&x, &u), s3.rhs(&x, &u));
        let js = forward_ad(&s, &x, &u).a;
        let j3 = forward_ad(&s3, &x, &u).a;
        for i in 0..NX {
            let sc = fs[i].abs().max(1.0);
            assert!((fs[i] - f3[i]).abs() < 1e-10 * sc, "f[{i}] at phi {phi}");
            let d = js[(i, DELTA)];
            assert!(
                (d - j3[(i, DELTA)]).abs() < 1e-8 * d.abs().max(1.0),
                "df[{i}]/ddelta at phi {phi}: {d} vs {}",
                j3[(i, DELTA)]
            );
        }
        // Away from delta = 0 they differ at second order: the test can tell them apart.
        x[DELTA] = 0.2;
        let diff = (s.rhs(&x, &u) - s3.rhs(&x, &u)).norm();
        assert!(diff > 1e-6, "S3 equals S at delta = 0.2");
    }
}

#[test]
fn s2_equals_s_with_equal_roll_and_steer_derivatives_at_upright() {
    let p = Params::default();
    let (s, s2) = (S::new(p.clone()).unwrap(), S2::new(p).unwrap());
    let u = SVector::<f64, NU>::new(4.0, -80.0);
    let mut x = generic_state();
    x[PHI] = 0.0;
    x[DELTA] = 0.0;
    let (fs, f2) = (s.rhs(&x, &u), s2.rhs(&x, &u));
    let js = forward_ad(&s, &x, &u).a;
    let j2 = forward_ad(&s2, &x, &u).a;
    for i in 0..NX {
        assert!(
            (fs[i] - f2[i]).abs() < 1e-10 * fs[i].abs().max(1.0),
            "f[{i}]"
        );
        for j in [PHI, DELTA] {
            let d = js[(i, j)];
            assert!(
                (d - j2[(i, j)]).abs() < 1e-8 * d.abs().max(1.0),
                "df[{i}]/dx[{j}]: {d} vs {}",
                j2[(i, j)]
            );
        }
    }
    x[PHI] = 0.5;
    assert!(
        (s.rhs(&x, &u) - s2.rhs(&x, &u)).norm() > 1e-4,
        "S2 equals S at 0.5 rad roll"
    );
}

#[test]
fn s1_is_the_jacobian_of_s_at_straight_running() {
    let p = Params::default();
    let s = S::new(p.clone()).unwrap();
    for v in [5.0, 10.0, 25.0, 40.0, 60.0] {
        let mut x = SVector::<f64, NX>::zeros();
        x[X1] = v;
        x[THRD] = v / p.geometry.rr;
        x[THFD] = v / p.geometry.rf;
        let j = s.jacobians(&x, &SVector::<f64, NU>::zeros());
        let (a, b) = (j.a, j.b);
        assert!(
            a.iter().all(|e| e.is_finite()),
            "Jacobian of S at straight running is not finite"
        );
        let s1 = S1::new(&p, v).unwrap();
        for (i, &si) in S1_IN_S.iter().enumerate() {
            for (j, &sj) in S1_IN_S.iter().enumerate() {
                let (ours, lin) = (a[(si, sj)], s1.a1()[(i, j)]);
                assert!(
                    (ours - lin).abs() < 1e-8 * lin.abs().max(1.0),
                    "A1[{i}][{j}] at {v}: S {ours}, S1 {lin}"
                );
            }
            assert!((b[(si, TAU)] - s1.b1()[i]).abs() < 1e-10);
        }
        // The lateral block decouples from x1, the spins and the longitudinal forces.
        for &si in &S1_IN_S {
            for sj in [X1, THRD, THFD, XR, XF] {
                assert!(
                    a[(si, sj)].abs() < 1e-9 * v.max(1.0) * 1e3,
                    "coupling ({si}, {sj}) = {}",
                    a[(si, sj)]
                );
            }
        }
    }
}

#[test]
fn s1_weave_and_wobble_are_stable_at_moderate_speed() {
    // docs/MODEL.md section 7: the correct S1 has a stable weave and wobble (the paper's
    // printed A1 is unstable at every speed). Check the eigenvalues at 20 m/s via the
    // characteristic behaviour: a free response decays.
    let s1 = S1::new(&Params::default(), 20.0).unwrap();
    let mut x = SVector::<f64, NX1>::zeros();
    x[1] = 0.01;
    let settings = Settings {
        t_end: 4.0,
        fall_angle: None,
        ..Settings::default()
    };
    let tr = simulate(
        &s1,
        &x,
        [0.0; 3],
        &FnInput(|_t, _x: &SVector<f64, NX1>| SVector::<f64, 1>::zeros()),
        &settings,
    )
    .unwrap();
    let late =
        tr.x.iter()
            .rev()
            .take(50)
            .map(|x| x[1].abs())
            .fold(0.0, f64::max);
    assert!(tr.pose.is_empty());
    assert!(late < 0.01, "steer response did not decay: {late}");
}
