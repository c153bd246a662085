//! The prediction model's linearization: the bike's Jacobians (by blocks for S and
//! S3, plain AD for S2) joined by the chain rule to the rider's, the lock's and the
//! guard's give the numbers of one AD pass over all 16 directions through the whole
//! prediction model, and both agree with central
//! differences, on S3, S2 and S, at states off the trim, past the steering lock
//! and near a locked rear wheel (where the guard's tanh bends).

use motodyn_control::prediction::{NV, NXA, Prediction, Z};
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::scenario::Scenario;
use motodyn_model::state::*;
use motodyn_model::{Bike, Params, S, S2, S3};
use nalgebra::SVector;

/// A deterministic spread of numbers in [-1, 1] (splitmix64).
struct Spread(u64);

impl Spread {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// States about the 40 m/s, 40 deg trim: perturbed, past the lock, near wheel lock.
fn states(pred_x: &SVector<f64, NX>, lock: f64) -> Vec<(SVector<f64, NXA>, SVector<f64, NV>)> {
    let scale = [
        0.2, 0.02, 2.0, 0.5, 0.1, 0.5, 1.0, 5.0, 5.0, 300.0, 300.0, 300.0, 300.0,
    ];
    let mut r = Spread(7);
    let mut out = Vec::new();
    for case in 0..12 {
        let mut xa = SVector::<f64, NXA>::from_fn(|i, _| {
            if i < NX {
                pred_x[i] + scale[i] * r.next()
            } else {
                0.05 * r.next()
            }
        });
        if case % 4 == 1 {
            xa[DELTA] = (lock + 0.01 + 0.02 * r.next().abs()) * r.next().signum();
        }
        if case % 4 == 2 {
            xa[THRD] = 0.3 * r.next();
        }
        let v = SVector::<f64, NV>::new(-400.0 * r.next().abs(), 10.0 * r.next());
        out.push((xa, v));
    }
    out
}

fn check<B: Bike>(bike: B, name: &str) {
    let s = Scenario::reference();
    let s3 = S3::new(Params::default()).unwrap();
    let t = steady_turn(&s3, 40.0, s.turn.roll, &TrimOptions::default()).unwrap();
    let pred = Prediction::new(bike, &s, t.reference());
    let mut lock_cases = 0;
    for (xa, v) in states(&t.x, pred.lock.angle) {
        if xa[DELTA].abs() > pred.lock.angle {
            lock_cases += 1;
        }
        let (f, a, b) = pred.linearize(&xa, &v);
        let (f1, a1, b1) = pred.linearize_one_pass(&xa, &v);
        let f64v = pred.rhs(&xa, &v);
        for i in 0..NXA {
            for other in [f1[i], f64v[i]] {
                assert!(
                    (f[i] - other).abs() <= 1e-12 * f[i].abs().max(1.0),
                    "{name}: f[{i}] {} vs {other}",
                    f[i]
                );
            }
        }
        // Chained blocks against one wide pass: the same derivatives to rounding.
        for (g, o, what) in [
            (a.as_slice(), a1.as_slice(), "A"),
            (b.as_slice(), b1.as_slice(), "B"),
        ] {
            let big = o.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            for (k, (x, y)) in g.iter().zip(o).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-12 * big,
                    "{name}: {what}[{k}] chained {x} one wide pass {y}"
                );
            }
        }
        // Against central differences, column by column.
        for j in 0..NXA + NV {
            let h = 1e-6
                * if j < NXA {
                    xa[j].abs().max(1e-2)
                } else {
                    v[j - NXA].abs().max(1.0)
                };
            let (mut xp, mut xm, mut vp, mut vm) = (xa, xa, v, v);
            if j < NXA {
                xp[j] += h;
                xm[j] -= h;
            } else {
                vp[j - NXA] += h;
                vm[j - NXA] -= h;
            }
            let fd = (pred.rhs(&xp, &vp) - pred.rhs(&xm, &vm)) / (2.0 * h);
            for i in 0..NXA {
                let ad = if j < NXA { a[(i, j)] } else { b[(i, j - NXA)] };
                let tol =
                    1e-5 * (1.0 + ad.abs().max(fd[i].abs())) + 1e-7 * f[i].abs() / h.max(1e-3);
                assert!(
                    (ad - fd[i]).abs() <= tol,
                    "{name}: d f[{i}] / d [{j}]: AD {ad} differences {}",
                    fd[i]
                );
            }
        }
        // The rider's integrator enters through the rider's torque only.
        assert_eq!(a[(Z, PHI)], 1.0);
    }
    assert!(lock_cases >= 2, "{name}: {lock_cases} states past the lock");
}

#[test]
fn the_chained_block_linearization_equals_one_wide_pass_and_differences() {
    check(S3::new(Params::default()).unwrap(), "S3");
    check(S2::new(Params::default()).unwrap(), "S2");
    check(S::new(Params::default()).unwrap(), "S");
}
