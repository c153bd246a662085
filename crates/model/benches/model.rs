//! Speed of the model: one right-hand side of S, S3, S2; S's exact Jacobians by
//! blocks against plain forward-mode AD; a 10 s simulation of S from straight running
//! at 30 m/s with a small roll perturbation.

use criterion::{Criterion, criterion_group, criterion_main};
use motodyn_model::models::forward_ad;
use motodyn_model::simulate::{ConstantInput, Integrator, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Model, Params, S, S2, S3};
use nalgebra::SVector;
use std::hint::black_box;

fn state() -> SVector<f64, NX> {
    let mut x = SVector::<f64, NX>::zeros();
    x[PHI] = -0.6;
    x[DELTA] = -0.01;
    x[X1] = 40.0;
    x[Y1] = 0.1;
    x[PSID] = -0.2;
    x[PHID] = 0.01;
    x[DELTAD] = 0.02;
    x[THRD] = 40.0 / 0.3048 * 0.98;
    x[THFD] = 40.0 / 0.3048;
    x[XR] = -300.0;
    x[YR] = -900.0;
    x[YF] = -700.0;
    x
}

fn rhs(c: &mut Criterion) {
    let p = Params::default();
    let (s, s3, s2) = (
        S::new(p.clone()).unwrap(),
        S3::new(p.clone()).unwrap(),
        S2::new(p).unwrap(),
    );
    let x = state();
    let u = SVector::<f64, NU>::new(5.0, -200.0);
    c.bench_function("rhs S", |b| b.iter(|| s.rhs(black_box(&x), black_box(&u))));
    c.bench_function("rhs S3", |b| {
        b.iter(|| s3.rhs(black_box(&x), black_box(&u)))
    });
    c.bench_function("rhs S2", |b| {
        b.iter(|| s2.rhs(black_box(&x), black_box(&u)))
    });
    c.bench_function("f, A, B of S by blocks (Model::jacobians)", |b| {
        b.iter(|| s.jacobians(black_box(&x), black_box(&u)))
    });
    c.bench_function(
        "f, A, B of S by plain forward AD (models::forward_ad)",
        |b| b.iter(|| forward_ad(&s, black_box(&x), black_box(&u))),
    );
    c.bench_function("f, A, B of S3 by blocks (Model::jacobians)", |b| {
        b.iter(|| s3.jacobians(black_box(&x), black_box(&u)))
    });
    c.bench_function(
        "f, A, B of S3 by plain forward AD (models::forward_ad)",
        |b| b.iter(|| forward_ad(&s3, black_box(&x), black_box(&u))),
    );
}

fn sim(c: &mut Criterion) {
    let p = Params::default();
    let s = S::new(p.clone()).unwrap();
    let mut x0 = SVector::<f64, NX>::zeros();
    x0[PHI] = 0.02;
    x0[X1] = 30.0;
    x0[THRD] = 30.0 / p.geometry.rr;
    x0[THFD] = 30.0 / p.geometry.rf;
    let settings = Settings {
        integrator: Integrator::Dopri5 {
            rtol: 1e-6,
            atol: 1e-6,
            h_max: 0.02,
        },
        t_end: 10.0,
        output_dt: 0.01,
        ..Settings::default()
    };
    let law = ConstantInput(SVector::<f64, NU>::zeros());
    let mut g = c.benchmark_group("simulate");
    g.sample_size(20);
    g.bench_function("S 10 s straight 30 m/s dopri5 1e-6", |b| {
        b.iter(|| simulate(&s, black_box(&x0), [0.0; 3], &law, &settings).unwrap())
    });
    g.finish();
}

criterion_group!(benches, rhs, sim);
criterion_main!(benches);
