//! Numbers far outside the envelope, on purpose: random states and inputs from
//! physical to absurd (speeds 0 to 200 m/s, roll to 90 deg, wheels spinning
//! backwards, tyre forces of 1e6 N, torques of 1e6 N m, now and then a NaN or an
//! infinity) for S, S3, S2 and S1. The right-hand side and the Jacobians are
//! finite or a typed error, never a panic; a simulation from such a point ends
//! as a result or a typed error naming the state and the time, within its step
//! budget.
//!
//! 10 000 points per model for the right-hand side and the Jacobians (the
//! `FAR_OUTSIDE_CASES` environment variable sets another number), and 40 of
//! them per model simulated for 1 s with a budget of 20 000 steps.

use motodyn_model::models::Model;
use motodyn_model::simulate::{ConstantInput, Settings, simulate};
use motodyn_model::{ModelError, Params, S, S1, S2, S3};
use nalgebra::SVector;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// A value for a state of this name: mostly within a wide physical range,
/// sometimes absurd (x 1e3), rarely NaN or infinite.
fn value(name: &'static str) -> impl Strategy<Value = f64> {
    let (lo, hi) = match name {
        "phi" => (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2),
        "delta" => (-1.5, 1.5),
        "x1" => (0.0, 200.0),
        "y1" => (-60.0, 60.0),
        "psid" | "phid" => (-20.0, 20.0),
        "deltad" => (-100.0, 100.0),
        "thrd" | "thfd" => (-300.0, 700.0),
        _ => (-1e6, 1e6), // tyre forces (N)
    };
    prop_oneof![
        20 => lo..=hi,
        3 => (lo * 1e3)..=(hi * 1e3),
        1 => Just(0.0),
        1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ]
}

fn input() -> impl Strategy<Value = f64> {
    prop_oneof![
        20 => -1e3..1e3f64,
        3 => -1e6..1e6f64,
        1 => Just(f64::NAN),
    ]
}

/// The same cases every run (`FAR_OUTSIDE_SEED`, a number, picks other ones).
fn rng() -> TestRng {
    let seed: u64 = std::env::var("FAR_OUTSIDE_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2026);
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    TestRng::from_seed(RngAlgorithm::ChaCha, &bytes)
}

fn cases() -> u32 {
    std::env::var("FAR_OUTSIDE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000)
}

/// What a model's outputs may be: a result, or one of these typed errors.
fn typed(e: &ModelError) -> bool {
    matches!(
        e,
        ModelError::NonFiniteState { .. }
            | ModelError::NonFiniteInput { .. }
            | ModelError::NonFiniteJacobian { .. }
            | ModelError::StepSizeTooSmall { .. }
            | ModelError::StepBudget { .. }
    )
}

#[derive(Default, Debug)]
struct Tally {
    points: usize,
    rhs_ok: usize,
    jac_ok: usize,
    sims: usize,
    sims_ok: usize,
    errors: std::collections::BTreeMap<String, usize>,
}

fn kind(e: &ModelError) -> String {
    format!("{e:?}")
        .split([' ', '{', '('])
        .next()
        .unwrap_or("")
        .to_string()
}

fn far_outside<M, const NX: usize, const NU: usize>(model: &M) -> Tally
where
    M: Model<NX, NU> + std::panic::RefUnwindSafe,
{
    let names = model.state_names();
    let states: Vec<_> = names.iter().map(|n| value(n).boxed()).collect();
    let strategy = (states, proptest::collection::vec(input(), NU));
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(config, rng());
    let mut tally = Tally::default();
    let settings = Settings {
        t_end: 1.0,
        output_dt: 0.1,
        max_steps: 20_000,
        ..Settings::default()
    };
    let tally_cell = std::cell::RefCell::new(&mut tally);
    runner
        .run(&strategy, |(x, u)| {
            let mut t = tally_cell.borrow_mut();
            t.points += 1;
            let xs = SVector::<f64, NX>::from_column_slice(&x);
            let us = SVector::<f64, NU>::from_column_slice(&u);
            let rhs = catch_unwind(AssertUnwindSafe(|| model.rhs_checked(&x, &u)));
            let rhs =
                rhs.map_err(|_| TestCaseError::fail(format!("rhs panicked at {x:?} {u:?}")))?;
            match &rhs {
                Ok(dx) => {
                    prop_assert!(dx.iter().all(|v| v.is_finite()));
                    t.rhs_ok += 1;
                }
                Err(e) => {
                    prop_assert!(typed(e), "rhs: {e}");
                    *t.errors.entry(format!("rhs {}", kind(e))).or_default() += 1;
                }
            }
            let jac = catch_unwind(AssertUnwindSafe(|| model.jacobians_checked(&xs, &us)))
                .map_err(|_| TestCaseError::fail(format!("Jacobians panicked at {x:?} {u:?}")))?;
            match &jac {
                Ok(j) => {
                    prop_assert!(j.a.iter().chain(j.b.iter()).all(|v| v.is_finite()));
                    t.jac_ok += 1;
                }
                Err(e) => {
                    prop_assert!(typed(e), "Jacobians: {e}");
                    *t.errors
                        .entry(format!("jacobians {}", kind(e)))
                        .or_default() += 1;
                }
            }
            // Every 250th point (40 of 10 000), simulated.
            if t.points % 250 == 0 {
                t.sims += 1;
                let run = catch_unwind(AssertUnwindSafe(|| {
                    simulate(model, &xs, [0.0; 3], &ConstantInput(us), &settings)
                }))
                .map_err(|_| TestCaseError::fail(format!("simulate panicked at {x:?} {u:?}")))?;
                match run {
                    Ok(tr) => {
                        prop_assert!(tr.stats.accepted + tr.stats.rejected <= settings.max_steps);
                        t.sims_ok += 1;
                    }
                    Err(e) => {
                        prop_assert!(typed(&e), "simulate: {e}");
                        // The error names the time, and the state where it can.
                        let msg = e.to_string();
                        prop_assert!(
                            msg.contains(model.name())
                                && (msg.contains("t = ") || msg.contains("input")),
                            "{msg}"
                        );
                        *t.errors
                            .entry(format!("simulate {}", kind(&e)))
                            .or_default() += 1;
                    }
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{}: {e}", model.name()));
    println!("{}: {tally:?}", model.name());
    tally
}

fn check(t: &Tally) {
    assert_eq!(t.points as u32, cases());
    // Most points are finite and give finite results: the property is not
    // passed by rejecting everything.
    assert!(t.rhs_ok * 10 > t.points * 5, "{t:?}");
    assert!(t.jac_ok * 10 > t.points * 5, "{t:?}");
}

#[test]
fn s_far_outside_the_envelope() {
    check(&far_outside(&S::new(Params::default()).unwrap()));
}

#[test]
fn s3_far_outside_the_envelope() {
    check(&far_outside(&S3::new(Params::default()).unwrap()));
}

#[test]
fn s2_far_outside_the_envelope() {
    check(&far_outside(&S2::new(Params::default()).unwrap()));
}

#[test]
fn s1_far_outside_the_envelope() {
    check(&far_outside(&S1::new(&Params::default(), 30.0).unwrap()));
}
