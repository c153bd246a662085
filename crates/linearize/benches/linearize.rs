//! criterion: one (A, B) of S by AD, one balanced 13x13 eigen-decomposition with
//! vectors, a 200-speed sweep of S with trims and tracking.

use criterion::{Criterion, criterion_group, criterion_main};
use motodyn_linearize::eigen::{default_scales, modes};
use motodyn_linearize::jacobian::linearize;
use motodyn_linearize::sweep::{Subject, sweep};
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::state::*;
use motodyn_model::{ModelKind, Params, S};
use nalgebra::DMatrix;
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let s = S::new(Params::default()).unwrap();
    let t = steady_turn(&s, 40.0, -0.6981317007977318, &TrimOptions::default()).unwrap();
    c.bench_function("(A, B) of S by AD at the 40 deg turn", |b| {
        b.iter(|| linearize(black_box(&s), black_box(&t.x), black_box(&t.u)))
    });
    let l = linearize(&s, &t.x, &t.u);
    let a = DMatrix::from_column_slice(NX, NX, l.a.as_slice());
    let scales = default_scales(&STATE_UNITS);
    c.bench_function("balanced 13x13 eigen-decomposition with vectors", |b| {
        b.iter(|| modes(black_box(&a), black_box(&scales)).unwrap())
    });
    let subject = Subject::new(ModelKind::S, Params::default()).unwrap();
    let speeds: Vec<f64> = (0..200).map(|k| 5.0 + 55.0 * k as f64 / 199.0).collect();
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    g.bench_function(
        "200 speeds of S at 30 deg roll, trims + tracking + critical speeds",
        |b| {
            b.iter(|| {
                sweep(
                    black_box(&subject),
                    black_box(&speeds),
                    -0.5235987755982988,
                    |_, _| {},
                )
                .unwrap()
            })
        },
    );
    g.finish();
}

criterion_group!(linearize_benches, benches);
criterion_main!(linearize_benches);
