//! criterion: one MPC step (linearization of S3 with the rider, exact
//! discretization, QP update and Clarabel solve) at the default horizon, on the
//! sparse and the condensed QP; and the parts outside the QP alone: the
//! linearization (S3's block Jacobians and the chain rule, against one wide AD pass
//! through the whole prediction model) and the discretization. The states
//! are those of the closed-loop lowside from 4.5 to 7 s, on plant S3 and on plant
//! S, taken in turn, so the QPs are the ones the controller meets while the rider
//! brakes. Beside it, one update of the extended Kalman filter over a control
//! step's sensor readings.

use criterion::{Criterion, criterion_group, criterion_main};
use motodyn_control::closed_loop::{run, run_believing};
use motodyn_control::controller::{ControllerError, LoopContext};
use motodyn_control::ekf::Ekf;
use motodyn_control::estimator::{Estimate, Estimator, Knowledge};
use motodyn_control::prediction::{NV, NXA, Prediction, discretize_fixed};
use motodyn_control::sensing::Reading;
use motodyn_control::settings::MpcSettings;
use motodyn_control::settings::{EstimatorKind, EstimatorSettings};
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_model::sensors::{Preset, SensorsSection};
use motodyn_model::{Params, S3};
use motodyn_mpc::builtin::ControllerKind;
use motodyn_mpc::mpc::Mpc;
use motodyn_mpc::qp::QpForm;
use nalgebra::SVector;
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
        let brake = s.brake_profile();
        for form in [QpForm::Sparse, QpForm::Condensed] {
            let pred = Prediction::new(bike.clone(), &s, t.reference());
            let mut settings = MpcSettings::default();
            settings.solver.form = form;
            let mut mpc = Mpc::new(settings, pred);
            mpc.step(&window[0].x, window[0].z, brake.demand(window[0].t))
                .unwrap();
            let mut k = 0;
            g.bench_function(
                format!("one MPC step, {form:?} QP, plant {plant:?} lowside 4.5-7 s"),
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
        if plant == ModelKind::S {
            // The parts of a step outside the QP, on the same states.
            let pred = Prediction::new(bike.clone(), &s, t.reference());
            let mut k = 0;
            let v = SVector::<f64, NV>::new(-100.0, 1.0);
            let xas: Vec<_> = window
                .iter()
                .map(|x| SVector::<f64, NXA>::from_fn(|i, _| if i < 13 { x.x[i] } else { x.z }))
                .collect();
            g.bench_function(
                "linearize S3 with the rider, block Jacobians and the chain rule",
                |b| {
                    b.iter(|| {
                        k += 1;
                        pred.linearize(black_box(&xas[k % xas.len()]), &v)
                    })
                },
            );
            g.bench_function(
                "linearize S3 with the rider, one 16-direction AD pass",
                |b| {
                    b.iter(|| {
                        k += 1;
                        pred.linearize_one_pass(black_box(&xas[k % xas.len()]), &v)
                    })
                },
            );
            let xa = SVector::<f64, NXA>::from_fn(|i, _| if i < 13 { window[0].x[i] } else { 0.0 });
            let (f0, a, bm) = pred.linearize(&xa, &v);
            let c = f0 - a * xa - bm * v;
            g.bench_function("exact discretization (17 x 17 expm)", |b| {
                b.iter(|| discretize_fixed(black_box(&a), &bm, &c, 0.04))
            });
        }
    }
    // The filter's update over one control step's readings, beside the MPC
    // step: the reference lowside with production sensors, the MPC reading the
    // filter on plant S; the steps of 4.5-7 s replayed from the filter's state
    // at 4.5 s.
    let mut rec = Recorder {
        ekf: Ekf::new(EstimatorSettings {
            kind: EstimatorKind::Ekf,
            ..EstimatorSettings::default()
        }),
        steps: Vec::new(),
        snapshot: None,
    };
    let mut sensed = s.clone();
    sensed.sensors = Some(SensorsSection {
        preset: Preset::Production,
        seed: 1,
        ..SensorsSection::default()
    });
    let p = Params::default();
    run_believing(
        &sensed,
        &p,
        &p,
        ModelKind::S,
        &mut ControllerKind::Mpc(MpcSettings::default()).build(),
        Knowledge::Estimated(&mut rec),
    )
    .unwrap();
    let start = rec.snapshot.clone().unwrap();
    let mut ekf = start.clone();
    let mut k = 0;
    g.bench_function(
        "one EKF update (a control step's readings), plant S lowside 4.5-7 s",
        |b| {
            b.iter(|| {
                if k == rec.steps.len() {
                    k = 0;
                    ekf = start.clone();
                }
                let (t, r) = &rec.steps[k];
                k += 1;
                ekf.update(black_box(*t), black_box(r)).unwrap()
            })
        },
    );
    g.finish();
}

/// Runs the filter and keeps the readings of 4.5-7 s and its state at 4.5 s.
struct Recorder {
    ekf: Ekf,
    steps: Vec<(f64, Vec<Reading>)>,
    snapshot: Option<Ekf>,
}

impl Estimator for Recorder {
    fn name(&self) -> &str {
        "ekf"
    }
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        self.ekf.reset(ctx)
    }
    fn update(&mut self, t: f64, readings: &[Reading]) -> Result<Estimate, ControllerError> {
        if (4.5..=7.0).contains(&t) {
            if self.snapshot.is_none() {
                self.snapshot = Some(self.ekf.clone());
            }
            self.steps.push((t, readings.to_vec()));
        }
        self.ekf.update(t, readings)
    }
}

criterion_group!(mpc_benches, bench);
criterion_main!(mpc_benches);
