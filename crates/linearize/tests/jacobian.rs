//! The AD Jacobians against central finite differences at random states; S's block
//! Jacobians (`Model::jacobians` of S and S3) against plain forward AD through
//! their right-hand sides;
//! and the exact discretization against a tightly integrated nonlinear step.

use motodyn_linearize::jacobian::linearize;
use motodyn_model::mechanics::ForceSwitches;
use motodyn_model::models::forward_ad;
use motodyn_model::params::CombinedSlip;
use motodyn_model::simulate::{ConstantInput, Integrator, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Model, Params, S, S2, S3};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// Typical size of each state, for the step and the comparison.
const SCALE: [f64; NX] = [
    0.1, 0.1, 10.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 1e3, 1e3, 1e3, 1e3,
];

/// Central differences, step 1e-6 of the state's typical size (truncation ~1e-12,
/// rounding ~1e-10 of the row).
fn fd<M: Model<NX, NU>>(
    m: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    for j in 0..NX {
        let h = 1e-6 * SCALE[j];
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += h;
        xm[j] -= h;
        a.set_column(j, &((m.rhs(&xp, u) - m.rhs(&xm, u)) / (2.0 * h)));
    }
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for j in 0..NU {
        let h = 1e-6 * 100.0;
        let (mut up, mut um) = (*u, *u);
        up[j] += h;
        um[j] -= h;
        b.set_column(j, &((m.rhs(x, &up) - m.rhs(x, &um)) / (2.0 * h)));
    }
    (a, b)
}

/// Entry (i, j) agrees to 1e-6 of the row's largest typical contribution
/// `max_k |A_ik| scale_k` (in the units of the row), measured per unit of state j.
fn check<M: Model<NX, NU>>(
    m: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> std::result::Result<(), TestCaseError> {
    let l = linearize(m, x, u);
    let (a, b) = fd(m, x, u);
    for i in 0..NX {
        let row = (0..NX)
            .map(|k| l.a[(i, k)].abs() * SCALE[k])
            .chain((0..NU).map(|k| l.b[(i, k)].abs() * 100.0))
            .fold(0.0, f64::max)
            .max(1e-9);
        for j in 0..NX {
            let d = (l.a[(i, j)] - a[(i, j)]).abs() * SCALE[j];
            prop_assert!(
                d <= 1e-6 * row,
                "{} A[{}][{}]: AD {} FD {} (row {row})",
                m.name(),
                STATE_NAMES[i],
                STATE_NAMES[j],
                l.a[(i, j)],
                a[(i, j)]
            );
        }
        for j in 0..NU {
            let d = (l.b[(i, j)] - b[(i, j)]).abs() * 100.0;
            prop_assert!(
                d <= 1e-6 * row,
                "{} B[{}][{}]: AD {} FD {}",
                m.name(),
                STATE_NAMES[i],
                j,
                l.b[(i, j)],
                b[(i, j)]
            );
        }
    }
    Ok(())
}

/// Random states over the model's range (roll to 0.9 rad, steer to 0.4 rad, slips to
/// 30 %, tyre forces to 1.5 kN) with forward speeds from `speed`, and inputs.
fn state_with(
    speed: impl Strategy<Value = f64>,
) -> impl Strategy<Value = (SVector<f64, NX>, SVector<f64, NU>)> {
    (
        (
            -0.9..0.9f64,
            -0.4..0.4f64,
            speed,
            -2.0..2.0f64,
            -1.0..1.0f64,
            -2.0..2.0f64,
        ),
        (-3.0..3.0f64, -0.3..0.3f64, -0.3..0.3f64),
        (
            -1500.0..1500.0f64,
            -1500.0..1500.0f64,
            -1500.0..1500.0f64,
            -1500.0..1500.0f64,
        ),
        (-20.0..20.0f64, -500.0..300.0f64),
    )
        .prop_map(
            |((phi, delta, x1, y1, psid, phid), (deltad, lr, lf), (xr, xf, yr, yf), (tau, trw))| {
                let s = S::new(Params::default()).unwrap();
                let mut x = SVector::<f64, NX>::zeros();
                x[PHI] = phi;
                x[DELTA] = delta;
                x[X1] = x1;
                x[Y1] = y1;
                x[PSID] = psid;
                x[PHID] = phid;
                x[DELTAD] = deltad;
                let [r, f] = s.rolling_spins(&x);
                // Spins with longitudinal slips lr, lf around rolling.
                x[THRD] = r * (1.0 + lr);
                x[THFD] = f * (1.0 + lf);
                x[XR] = xr;
                x[XF] = xf;
                x[YR] = yr;
                x[YF] = yf;
                (x, SVector::<f64, NU>::new(tau, trw))
            },
        )
}

fn state() -> impl Strategy<Value = (SVector<f64, NX>, SVector<f64, NU>)> {
    state_with(5.0..60.0f64)
}

/// The block Jacobians (S's, S3's) equal forward AD: every entry of `[A B]` to 1e-12 of its row's
/// largest typical contribution, `f` to 1e-13.
#[allow(clippy::needless_range_loop)] // i indexes the matrices' rows and the names
fn blocks_agree<M: Model<NX, NU>>(
    s: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> std::result::Result<(), TestCaseError> {
    let got = s.jacobians(x, u);
    let want = forward_ad(s, x, u);
    let scale = |j: usize| if j < NX { SCALE[j] } else { 100.0 };
    let entry = |m: &motodyn_model::models::Jacobians<NX, NU>, i: usize, j: usize| {
        if j < NX {
            m.a[(i, j)]
        } else {
            m.b[(i, j - NX)]
        }
    };
    for i in 0..NX {
        let row = (0..NX + NU)
            .map(|k| entry(&want, i, k).abs() * scale(k))
            .fold(0.0, f64::max)
            .max(1e-9);
        prop_assert!(
            (got.f[i] - want.f[i]).abs() < 1e-13 * (want.f[i].abs().max(row) + 1e-9),
            "f[{}]: blocks {} AD {}",
            STATE_NAMES[i],
            got.f[i],
            want.f[i]
        );
        for j in 0..NX + NU {
            let (g, w) = (entry(&got, i, j), entry(&want, i, j));
            prop_assert!(
                (g - w).abs() * scale(j) < 1e-12 * row,
                "d f[{}] / d {}: blocks {g} AD {w}",
                STATE_NAMES[i],
                if j < NX {
                    STATE_NAMES[j]
                } else {
                    INPUT_NAMES[j - NX]
                },
            );
        }
    }
    Ok(())
}

/// A model with the paper's combined slip, with Pacejka's, and with the tyre and
/// front-load forces off (`make` builds it from parameters and switches).
fn variants<M>(make: impl Fn(Params, ForceSwitches) -> M) -> Vec<M> {
    let p = Params::default();
    let mut pacejka = p.clone();
    pacejka.magic_formula.combined = CombinedSlip::Pacejka;
    let free = ForceSwitches {
        tyres: false,
        front_load: false,
    };
    vec![
        make(p.clone(), ForceSwitches::default()),
        make(pacejka, ForceSwitches::default()),
        make(p, free),
    ]
}

proptest! {
    #![proptest_config(Config { cases: 200, rng_seed: RngSeed::Fixed(20261213), ..Config::default() })]

    /// Down to 0.3 m/s, where the slips' low-speed regularization acts.
    #[test]
    fn block_jacobians_of_s_equal_forward_ad((x, u) in state_with(prop_oneof![0.3..1.0f64, 5.0..60.0f64])) {
        for s in variants(|p, f| S::with_switches(p, f).unwrap()) {
            blocks_agree(&s, &x, &u)?;
        }
    }

    /// S3's blocks: S's mechanical blocks on a dual number in the expansion's delta.
    #[test]
    fn block_jacobians_of_s3_equal_forward_ad((x, u) in state_with(prop_oneof![0.3..1.0f64, 5.0..60.0f64])) {
        for s in variants(|p, f| S3::with_switches(p, f).unwrap()) {
            blocks_agree(&s, &x, &u)?;
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 300, rng_seed: RngSeed::Fixed(20171213), ..Config::default() })]

    #[test]
    fn ad_jacobians_match_central_differences((x, u) in state()) {
        let p = Params::default();
        check(&S::new(p.clone()).unwrap(), &x, &u)?;
        check(&S3::new(p.clone()).unwrap(), &x, &u)?;
        check(&S2::new(p).unwrap(), &x, &u)?;
    }
}

/// The discrete affine model predicts a short nonlinear step: the affine model
/// matches f and its Jacobian at the start, so over a step h its error is the
/// integral of the second-order remainder, O(h^3): doubling h multiplies it by 8.
#[test]
fn discrete_affine_model_predicts_a_short_step_to_third_order() {
    let s = S::new(Params::default()).unwrap();
    let mut x = SVector::<f64, NX>::zeros();
    x[PHI] = -0.6;
    x[DELTA] = -0.01;
    x[X1] = 35.0;
    x[Y1] = 0.8;
    x[PSID] = -0.2;
    x[PHID] = -0.1;
    let [r, f] = s.rolling_spins(&x);
    x[THRD] = r * 0.97;
    x[THFD] = f;
    x[XR] = -600.0;
    x[YR] = -1000.0;
    x[YF] = -700.0;
    let u = SVector::<f64, NU>::new(-4.0, -300.0);
    let l = linearize(&s, &x, &u);
    let mut errs = Vec::new();
    for h in [1e-3, 2e-3] {
        let d = l.discretize(h);
        let xs = nalgebra::DVector::from_column_slice(x.as_slice());
        let us = nalgebra::DVector::from_column_slice(u.as_slice());
        let pred = &d.ad * &xs + &d.bd * &us + &d.cd;
        let settings = Settings {
            integrator: Integrator::Dopri5 {
                rtol: 1e-13,
                atol: 1e-13,
                h_max: 1e-5,
            },
            t_end: h,
            output_dt: h,
            fall_angle: None,
            ..Settings::default()
        };
        let tr = simulate(&s, &x, [0.0; 3], &ConstantInput(u), &settings).unwrap();
        let truth = tr.x.last().unwrap();
        let err = (0..NX)
            .map(|i| (pred[i] - truth[i]).abs() / SCALE[i])
            .fold(0.0, f64::max);
        let change = (0..NX)
            .map(|i| (truth[i] - x[i]).abs() / SCALE[i])
            .fold(0.0, f64::max);
        println!("h = {h}: scaled error {err:e}, scaled change {change:e}");
        assert!(err < 3e-3 * change, "h {h}: {err:e} vs change {change:e}");
        errs.push(err);
    }
    let ratio = errs[1] / errs[0];
    assert!(
        (6.0..10.0).contains(&ratio),
        "error ratio {ratio} for a doubled step"
    );
}
