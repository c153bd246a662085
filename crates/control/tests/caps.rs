//! Constant caps run together ([`CapRuns`]), each resumed from the others' common
//! part, are the caps' own runs from scratch bit for bit, whatever order the
//! caps come in, falls included.

use motodyn_control::closed_loop::{CapRuns, ClosedLoopRun, run_with};
use motodyn_control::{ControlError, FixedCap};
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;

fn same(a: &ClosedLoopRun, b: &ClosedLoopRun, cap: f64) {
    assert_eq!(a.samples, b.samples, "cap {cap}: samples");
    assert_eq!(
        (
            a.fall_time,
            a.near_fall,
            a.max_roll_deviation,
            a.end_roll_deviation,
            a.slide,
            a.peak_sideslip
        ),
        (
            b.fall_time,
            b.near_fall,
            b.max_roll_deviation,
            b.end_roll_deviation,
            b.slide,
            b.peak_sideslip
        ),
        "cap {cap}: verdict"
    );
    assert_eq!(a.clamps, b.clamps, "cap {cap}: clamps");
    assert_eq!(a.step_times.len(), b.step_times.len(), "cap {cap}: steps");
    assert_eq!((&a.controller, a.period), (&b.controller, b.period));
}

#[test]
fn caps_run_together_are_their_runs_from_scratch() {
    let mut s = Scenario::reference();
    s.run.t_end = 7.0;
    let params = s.load_params().unwrap();
    for plant in [ModelKind::S3, ModelKind::S] {
        let mut runs = CapRuns::new(&s, &params, plant).unwrap();
        // The top first (on the demand all the way), then down and up: a cap
        // resumes from a copy another cap left, and leaves its own; 500 lets
        // the whole demand through, 10 clips at its first step of braking, 300
        // falls on S3.
        let mut falls = 0;
        for cap in [500.0, 10.0, 70.0, 40.0, 300.0, 69.0, 500.0, 10.0] {
            let together = runs.run(cap).unwrap();
            let alone = run_with(&s, &params, plant, &mut FixedCap { cap }).unwrap();
            same(&together, &alone, cap);
            falls += usize::from(alone.fall_time.is_some());
        }
        assert!(falls > 0, "{plant:?}: some cap falls");
        // A copy at the first step and one per new low of the demand up to the
        // peak: 5 to 6 s at 0.01 s.
        assert!(
            (90..=110).contains(&runs.forks()),
            "{plant:?}: {} copies",
            runs.forks()
        );
    }
}

#[test]
fn a_cap_that_is_not_a_number_is_refused_as_alone() {
    let s = Scenario::reference();
    let params = s.load_params().unwrap();
    let mut runs = CapRuns::new(&s, &params, ModelKind::S3).unwrap();
    runs.run(70.0).unwrap();
    for cap in [f64::NAN, f64::INFINITY] {
        let e = runs.run(cap).unwrap_err();
        assert!(
            matches!(&e, ControlError::ControllerReset { controller, .. } if controller == "fixed_cap"),
            "{cap}: {e}"
        );
    }
    assert!(CapRuns::new(&s, &params, ModelKind::S1).is_err());
}
