//! S's block Jacobians (`S::jacobians_by_blocks`, what `Model::jacobians` returns for
//! S) against plain forward-mode AD through `S::rhs` (`models::forward_ad`): the same
//! derivatives, so they must agree to rounding, at random states and inputs, with
//! both combined-slip rules, with the force switches off, and at low speed where the
//! slip regularization is active.

use motodyn_model::mechanics::ForceSwitches;
use motodyn_model::models::{Jacobians, forward_ad};
use motodyn_model::params::CombinedSlip;
use motodyn_model::state::*;
use motodyn_model::{Model, Params, S};
use nalgebra::SVector;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// Typical size of each state and input (for the comparison's scale).
const SCALE: [f64; NX] = [
    0.1, 0.1, 10.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 1e3, 1e3, 1e3, 1e3,
];
const U_SCALE: f64 = 100.0;

/// Every entry agrees to 1e-12 of its row's largest typical contribution, and `f` to
/// 1e-13 of its size. Returns the largest relative difference seen.
fn agree(
    s: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> std::result::Result<f64, TestCaseError> {
    let got: Jacobians<NX, NU> = s.jacobians(x, u);
    let want = forward_ad(s, x, u);
    let mut worst = 0.0f64;
    for i in 0..NX {
        let row = (0..NX)
            .map(|k| want.a[(i, k)].abs() * SCALE[k])
            .chain((0..NU).map(|k| want.b[(i, k)].abs() * U_SCALE))
            .fold(0.0, f64::max)
            .max(1e-9);
        let fi = (got.f[i] - want.f[i]).abs() / (want.f[i].abs().max(row) + 1e-9);
        prop_assert!(
            fi < 1e-13,
            "f[{}]: blocks {} AD {}",
            STATE_NAMES[i],
            got.f[i],
            want.f[i]
        );
        for j in 0..NX {
            let d = (got.a[(i, j)] - want.a[(i, j)]).abs() * SCALE[j] / row;
            worst = worst.max(d);
            prop_assert!(
                d < 1e-12,
                "A[{}][{}]: blocks {} AD {}",
                STATE_NAMES[i],
                STATE_NAMES[j],
                got.a[(i, j)],
                want.a[(i, j)]
            );
        }
        for j in 0..NU {
            let d = (got.b[(i, j)] - want.b[(i, j)]).abs() * U_SCALE / row;
            worst = worst.max(d);
            prop_assert!(
                d < 1e-12,
                "B[{}][{}]: blocks {} AD {}",
                STATE_NAMES[i],
                INPUT_NAMES[j],
                got.b[(i, j)],
                want.b[(i, j)]
            );
        }
    }
    Ok(worst)
}

/// Random states over the model's range: roll to 0.9 rad, steer to 0.4 rad, speeds
/// 0.3-60 m/s (below 1 m/s the slips' low-speed regularization acts), slips to 30 %,
/// tyre forces to 1.5 kN.
fn state() -> impl Strategy<Value = (SVector<f64, NX>, SVector<f64, NU>)> {
    (
        (
            -0.9..0.9f64,
            -0.4..0.4f64,
            prop_oneof![0.3..1.0f64, 5.0..60.0f64],
            -2.0..2.0f64,
            -1.0..1.0f64,
            -2.0..2.0f64,
        ),
        (-3.0..3.0f64, -0.3..0.3f64, -0.3..0.3f64),
        prop::array::uniform4(-1500.0..1500.0f64),
        (-20.0..20.0f64, -500.0..300.0f64),
    )
        .prop_map(
            |((phi, delta, x1, y1, psid, phid), (deltad, lr, lf), forces, (tau, trw))| {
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
                x[THRD] = r * (1.0 + lr);
                x[THFD] = f * (1.0 + lf);
                for (k, v) in forces.iter().enumerate() {
                    x[XR + k] = *v;
                }
                (x, SVector::<f64, NU>::new(tau, trw))
            },
        )
}

fn models() -> Vec<S> {
    let p = Params::default();
    let mut pacejka = p.clone();
    pacejka.magic_formula.combined = CombinedSlip::Pacejka;
    let free = ForceSwitches {
        tyres: false,
        front_load: false,
    };
    vec![
        S::new(p.clone()).unwrap(),
        S::new(pacejka).unwrap(),
        S::with_switches(p, free).unwrap(),
    ]
}

proptest! {
    #![proptest_config(Config { cases: 200, rng_seed: RngSeed::Fixed(20261213), ..Config::default() })]

    #[test]
    fn block_jacobians_of_s_equal_forward_ad((x, u) in state()) {
        for s in models() {
            agree(&s, &x, &u)?;
        }
    }
}
