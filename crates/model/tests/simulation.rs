//! The integrators and the event location against a problem with a known solution,
//! and the fall of the real model.

use motodyn_model::simulate::{
    ConstantInput, EventSignal, Integrator, Outcome, Settings, Threshold, simulate,
};
use motodyn_model::state::*;
use motodyn_model::{Model, Params, S, Scalar};
use nalgebra::SVector;

/// A harmonic oscillator in "phi": phi(t) = A sin(w t) for phi(0) = 0, phid(0) = A w.
struct Oscillator {
    w: f64,
}

impl Model<2, 1> for Oscillator {
    fn name(&self) -> &'static str {
        "oscillator"
    }
    fn state_names(&self) -> &'static [&'static str; 2] {
        &["phi", "phid"]
    }
    fn state_units(&self) -> &'static [&'static str; 2] {
        &["rad", "rad/s"]
    }
    fn input_names(&self) -> &'static [&'static str; 1] {
        &["none"]
    }
    fn input_units(&self) -> &'static [&'static str; 1] {
        &["-"]
    }
    fn rhs<T: Scalar>(&self, x: &SVector<T, 2>, _u: &SVector<T, 1>) -> SVector<T, 2> {
        SVector::<T, 2>::new(x[1], -(x[0] * (self.w * self.w)))
    }
}

fn run(integrator: Integrator) -> (motodyn_model::simulate::Trajectory<2, 1>, f64, f64) {
    let (a, w) = (2.0f64, 3.0f64);
    let m = Oscillator { w };
    let level = 1.2f64;
    let settings = Settings {
        integrator,
        t_end: 2.0,
        output_dt: 0.01,
        fall_angle: Some(1.9),
        thresholds: vec![Threshold {
            name: "phi 1.2".into(),
            signal: EventSignal::AbsState(0),
            level,
            terminal: false,
        }],
        ..Settings::default()
    };
    let tr = simulate(
        &m,
        &SVector::<f64, 2>::new(0.0, a * w),
        [0.0; 3],
        &ConstantInput(SVector::<f64, 1>::zeros()),
        &settings,
    )
    .unwrap();
    let t_level = (level / a).asin() / w;
    let t_fall = (1.9 / a).asin() / w;
    (tr, t_level, t_fall)
}

#[test]
fn events_are_located_to_a_microsecond() {
    for integ in [
        Integrator::Dopri5 {
            rtol: 1e-10,
            atol: 1e-10,
            h_max: 0.1,
        },
        Integrator::Rk4 { h: 1e-3 },
    ] {
        let (tr, t_level, t_fall) = run(integ);
        let hit = tr.event_time("phi 1.2").unwrap();
        assert!(
            (hit - t_level).abs() < 1e-6,
            "{integ:?}: {hit} vs {t_level}"
        );
        match tr.outcome {
            Outcome::Fell { t } => {
                assert!((t - t_fall).abs() < 1e-6, "{integ:?}: fall {t} vs {t_fall}")
            }
            ref o => panic!("{o:?}"),
        }
        // The last sample is the fall itself; earlier samples are on the output grid.
        assert_eq!(*tr.t.last().unwrap(), tr.event_time("fall").unwrap());
        assert!((tr.x.last().unwrap()[0].abs() - 1.9).abs() < 1e-6);
        for (k, t) in tr.t.iter().enumerate().take(tr.t.len() - 1) {
            assert!((t - k as f64 * 0.01).abs() < 1e-12);
        }
        // The dense output is accurate between steps.
        for (t, x) in tr.t.iter().zip(&tr.x) {
            assert!(
                (x[0] - 2.0 * (3.0 * t).sin()).abs() < 1e-6,
                "{integ:?} at {t}"
            );
        }
    }
}

#[test]
fn completed_run_ends_at_t_end_on_the_grid() {
    let m = Oscillator { w: 1.0 };
    let settings = Settings {
        t_end: 1.005,
        output_dt: 0.1,
        fall_angle: None,
        ..Settings::default()
    };
    let tr = simulate(
        &m,
        &SVector::<f64, 2>::new(0.0, 0.1),
        [0.0; 3],
        &ConstantInput(SVector::<f64, 1>::zeros()),
        &settings,
    )
    .unwrap();
    assert_eq!(tr.outcome, Outcome::Completed);
    assert_eq!(tr.t.len(), 12);
    assert_eq!(*tr.t.last().unwrap(), 1.005);
}

#[test]
fn the_motorcycle_without_rider_falls_and_the_fall_time_converges() {
    // Straight running at 5 m/s, below the weave speed: capsizes/falls.
    let s = S::new(Params::default()).unwrap();
    let mut x0 = SVector::<f64, NX>::zeros();
    x0[PHI] = 0.05;
    x0[X1] = 5.0;
    x0[THRD] = 5.0 / 0.3048;
    x0[THFD] = 5.0 / 0.3048;
    let fall = |integrator: Integrator| {
        let st = Settings {
            integrator,
            t_end: 10.0,
            ..Settings::default()
        };
        match simulate(
            &s,
            &x0,
            [0.0; 3],
            &ConstantInput(SVector::<f64, NU>::zeros()),
            &st,
        )
        .unwrap()
        .outcome
        {
            Outcome::Fell { t } => t,
            o => panic!("{o:?}"),
        }
    };
    let dopri = |rtol: f64| {
        fall(Integrator::Dopri5 {
            rtol,
            atol: rtol,
            h_max: 0.01,
        })
    };
    let (a, b) = (dopri(1e-7), dopri(1e-9));
    assert!(a > 0.3 && a < 10.0);
    assert!((a - b).abs() < 1e-4, "{a} vs {b}");
    let t = fall(Integrator::Rk4 { h: 5e-4 });
    assert!((t - b).abs() < 1e-4, "RK4 {t} vs DOPRI5 {b}");
}

/// The samples are `k * output_dt` up to `t_end` and `t_end` itself, however
/// small the spacing: a sample slack of an absolute 1e-12 s once made an
/// `output_dt` of 4.8e-152 s write samples until memory ran out (found by
/// `python/tests/test_fuzz.py`).
#[test]
fn tiny_output_steps_write_the_samples_asked_for_and_no_more() {
    let m = Oscillator { w: 3.0 };
    for (t_end, dt, want) in [
        (4.8e-152, 4.8e-152, 2),
        (1e-20, 1e-21, 11),
        (1e-12, 1e-13, 11),
        (2.0, 0.01, 201),
        (1.0, 0.3, 5),
    ] {
        let settings = Settings {
            integrator: Integrator::Dopri5 {
                rtol: 1e-9,
                atol: 1e-9,
                h_max: 0.01,
            },
            t_end,
            output_dt: dt,
            ..Settings::default()
        };
        let tr = simulate(
            &m,
            &SVector::<f64, 2>::new(0.0, 1.0),
            [0.0; 3],
            &ConstantInput(SVector::<f64, 1>::zeros()),
            &settings,
        )
        .unwrap();
        assert_eq!(
            tr.t.len(),
            want,
            "t_end {t_end}, output_dt {dt}: {:?}",
            &tr.t[..tr.t.len().min(5)]
        );
        assert_eq!(tr.t.last().copied(), Some(t_end));
        assert!(tr.t.windows(2).all(|w| w[1] > w[0]), "{t_end} {dt}");
    }
}
