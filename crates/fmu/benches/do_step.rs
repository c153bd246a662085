//! The cost of one `fmi2DoStep` of 0.01 s of the plant FMU through the C
//! interface (set the two torques, step, get the 32 outputs), against the same
//! step in Rust (`simulate` over 0.01 s with the FMU's settings, and the
//! signals). Both start from the same state every iteration (the FMU by
//! `fmi2SetFMUstate`), straight running at 30 m/s with 0.02 rad of roll.
//!
//! `cargo bench -p motodyn-fmu`

use criterion::{Criterion, criterion_group, criterion_main};
use motodyn_fmu::ffi::*;
use motodyn_fmu::package::{Request, contents, stage};
use motodyn_fmu::{ControllerChoice, Instance};
use motodyn_model::simulate::{ConstantInput, Integrator, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Model, ModelKind, Params, S};
use nalgebra::SVector;
use std::ffi::CString;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let req = Request {
        identifier: "motodyn_bench".into(),
        model: ModelKind::S,
        scenario: None,
        controller: None,
        choice: ControllerChoice::Mpc,
        params: None,
        files: Vec::new(),
    };
    let contents = contents(req).unwrap();
    let dir = std::env::temp_dir().join(format!("motodyn-fmu-bench-{}", std::process::id()));
    stage(&contents, &dir).unwrap();
    let inst = Instance::new("probe", &contents.config.guid, &dir).unwrap();
    let vr = |n: &str| inst.vars.iter().position(|v| v.name == n).unwrap() as u32;
    let outputs: Vec<u32> = STATE_NAMES
        .iter()
        .chain(&POSE_NAMES)
        .chain(&motodyn_model::models::SIGNAL_NAMES)
        .map(|n| vr(n))
        .collect();
    let (inputs, speed, roll) = (
        [vr("tau"), vr("Trw")],
        [vr("start_speed"), vr("start_roll")],
        0.02,
    );
    let guid = CString::new(contents.config.guid.clone()).unwrap();
    let uri = CString::new(format!("file://{}", dir.display())).unwrap();
    let comp = unsafe {
        fmi2Instantiate(
            c"bench".as_ptr(),
            1,
            guid.as_ptr(),
            uri.as_ptr(),
            std::ptr::null(),
            0,
            0,
        )
    };
    assert!(!comp.is_null());
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    unsafe {
        assert_eq!(fmi2SetupExperiment(comp, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(comp), 0);
        assert_eq!(
            fmi2SetReal(comp, speed.as_ptr(), 2, [30.0, roll].as_ptr()),
            0
        );
        assert_eq!(fmi2ExitInitializationMode(comp), 0);
        assert_eq!(fmi2GetFMUstate(comp, &mut state), 0);
    }
    let mut out = vec![0.0; outputs.len()];
    let mut g = c.benchmark_group("plant_step_0.01s");
    g.bench_function("fmu_do_step", |b| {
        b.iter(|| unsafe {
            assert_eq!(fmi2SetFMUstate(comp, state), 0);
            assert_eq!(
                fmi2SetReal(comp, inputs.as_ptr(), 2, [0.0, -50.0].as_ptr()),
                0
            );
            assert_eq!(fmi2DoStep(comp, 0.0, 0.01, 1), 0);
            assert_eq!(
                fmi2GetReal(comp, outputs.as_ptr(), outputs.len(), out.as_mut_ptr()),
                0
            );
            black_box(&out);
        })
    });
    let m = S::new(Params::default()).unwrap();
    let x0 = straight_running(m.params(), 30.0, roll);
    let settings = Settings {
        integrator: Integrator::Dopri5 {
            rtol: 1e-8,
            atol: 1e-8,
            h_max: 0.01,
        },
        t_end: 0.01,
        output_dt: 0.01,
        ..Settings::default()
    };
    let u = SVector::<f64, NU>::new(0.0, -50.0);
    g.bench_function("rust_simulate", |b| {
        b.iter(|| {
            let tr = simulate(&m, &x0, [0.0; 3], &ConstantInput(u), &settings).unwrap();
            let x = tr.x.last().unwrap();
            black_box((tr.pose.last(), m.signals(x, &u)));
        })
    });
    g.finish();
    unsafe {
        fmi2FreeFMUstate(comp, &mut state);
        fmi2FreeInstance(comp);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
