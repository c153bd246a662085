//! criterion: one MPC step (linearization of S3 with the rider by AD, exact
//! discretization, QP update and Clarabel solve) at the default horizon, at the
//! 40 deg turn with the rider braking at -300 N m.

use criterion::{Criterion, criterion_group, criterion_main};
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::scenario::{Scenario, TurnReference};
use motodyn_model::{Params, S3};
use motodyn_mpc::controller::{Mpc, Prediction};
use motodyn_mpc::settings::MpcSettings;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let s = Scenario::reference();
    let bike = S3::new(Params::default()).unwrap();
    let t = steady_turn(&bike, 40.0, s.turn.roll, &TrimOptions::default()).unwrap();
    let turn = TurnReference {
        phi: t.roll,
        delta: t.delta,
        psid: t.psid,
        tau: t.tau,
    };
    let pred = Prediction {
        bike: &bike,
        rider: s.rider(turn),
        lock: s.steering_lock(),
        guard_rate: 1.0,
    };
    let mut mpc = Mpc::new(MpcSettings::default(), pred);
    mpc.step(&t.x, 0.0, -300.0).unwrap();
    let mut g = c.benchmark_group("mpc");
    g.sample_size(50);
    g.bench_function("one MPC step, S3 prediction, N = 10 x 0.04 s", |b| {
        b.iter(|| mpc.step(black_box(&t.x), 0.0, black_box(-300.0)).unwrap())
    });
    g.finish();
}

criterion_group!(mpc_benches, bench);
criterion_main!(mpc_benches);
