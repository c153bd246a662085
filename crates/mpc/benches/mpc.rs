//! criterion: one MPC step (linearization of S3 with the rider by AD, exact
//! discretization, QP update and Clarabel solve) at the default horizon. The states
//! are those of the closed-loop lowside from 4.5 to 7 s, on plant S3 and on plant
//! S, taken in turn, so the QPs are the ones the controller meets while the rider
//! brakes.

use criterion::{Criterion, criterion_group, criterion_main};
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_model::{Params, S3};
use motodyn_mpc::builtin::ControllerKind;
use motodyn_mpc::closed_loop::run;
use motodyn_mpc::mpc::Mpc;
use motodyn_mpc::prediction::Prediction;
use motodyn_mpc::settings::MpcSettings;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let s = Scenario::reference();
    let mut g = c.benchmark_group("mpc");
    g.sample_size(50);
    for plant in [ModelKind::S3, ModelKind::S] {
        // The states the controller meets while the rider brakes, on this plant.
        let closed = run(
            &s,
            plant,
            &mut ControllerKind::Mpc(MpcSettings::default()).build(),
        )
        .unwrap();
        let window: Vec<_> = closed
            .samples
            .iter()
            .filter(|x| x.t >= 4.5 && x.t <= 7.0)
            .cloned()
            .collect();
        let bike = S3::new(Params::default()).unwrap();
        let t = steady_turn(&bike, 40.0, s.turn.roll, &TrimOptions::default()).unwrap();
        let pred = Prediction::new(bike, &s, t.reference());
        let mut mpc = Mpc::new(MpcSettings::default(), pred);
        let brake = s.brake_profile();
        mpc.step(&window[0].x, window[0].z, brake.demand(window[0].t))
            .unwrap();
        let mut k = 0;
        g.bench_function(
            format!(
                "one MPC step, S3 prediction, N = 10 x 0.04 s, plant {plant:?} lowside 4.5-7 s"
            ),
            |b| {
                b.iter(|| {
                    let x = &window[k % window.len()];
                    k += 1;
                    mpc.step(black_box(&x.x), x.z, black_box(brake.demand(x.t)))
                        .unwrap()
                })
            },
        );
    }
    g.finish();
}

criterion_group!(mpc_benches, bench);
criterion_main!(mpc_benches);
