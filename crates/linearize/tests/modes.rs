//! Modes of the motorcycle: S1 and S, named and tracked across speed.

use motodyn_linearize::LinearizeError;
use motodyn_linearize::jacobian::linearize;
use motodyn_linearize::modes::Label;
use motodyn_linearize::sweep::{Subject, Sweep, sweep};
use motodyn_linearize::trim::straight;
use motodyn_model::state::*;
use motodyn_model::{ModelKind, Params, S, S1};

fn speeds(from: f64, to: f64, step: f64) -> Vec<f64> {
    let n = ((to - from) / step).round() as usize;
    (0..=n).map(|k| from + step * k as f64).collect()
}

fn one(s: &Sweep, label: Label) -> usize {
    let t = s.tracks_named(label);
    assert_eq!(t.len(), 1, "{label}: tracks {t:?} of {:?}", s.labels);
    t[0]
}

#[test]
fn s1_from_the_jacobian_of_s_equals_the_model_crates_s1() {
    let p = Params::default();
    let s = S::new(p.clone()).unwrap();
    for v in [5.0, 12.0, 25.0, 40.0, 60.0] {
        let t = straight(&s, v).unwrap();
        let l = linearize(&s, &t.x, &t.u);
        let m1 = S1::new(&p, v).unwrap();
        let (a1, b1) = (m1.a1(), m1.b1());
        let mut worst: f64 = 0.0;
        for (i, &si) in S1_IN_S.iter().enumerate() {
            let row_scale = (0..NX1).map(|j| a1[(i, j)].abs()).fold(1e-12, f64::max);
            for (j, &sj) in S1_IN_S.iter().enumerate() {
                worst = worst.max((l.a[(si, sj)] - a1[(i, j)]).abs() / row_scale);
            }
            worst = worst.max((l.b[(si, TAU)] - b1[i]).abs() / b1.amax());
        }
        assert!(worst < 1e-8, "v = {v}: {worst:e}");
        // At straight running the lateral block decouples from the longitudinal one.
        for &si in &S1_IN_S {
            for j in [X1, THRD, THFD, XR, XF] {
                assert!(l.a[(si, j)].abs() < 1e-9, "A[{si}][{j}] = {}", l.a[(si, j)]);
            }
        }
    }
}

#[test]
fn s1_wobble_weave_and_capsize_across_10_to_60_mps() {
    let subject = Subject::new(ModelKind::S1, Params::default()).unwrap();
    let vs = speeds(10.0, 60.0, 0.5);
    let s = sweep(&subject, &vs, 0.0, |_, _| {}).unwrap();
    let wobble = one(&s, Label::Wobble);
    let weave = one(&s, Label::Weave);
    let capsize = one(&s, Label::Capsize);
    let mut last_weave = 0.0;
    for p in &s.points {
        let f = p.modes[wobble].freq_hz;
        assert!(
            (5.0..=12.0).contains(&f),
            "wobble {f} Hz at {} m/s",
            p.speed
        );
        let fw = p.modes[weave].freq_hz;
        assert!(
            fw > last_weave,
            "weave {fw} Hz at {} m/s after {last_weave}",
            p.speed
        );
        last_weave = fw;
        assert!(p.modes[capsize].im == 0.0);
        // Labels stable: every point of the named tracks gets the track's name.
        for (k, name) in [
            (wobble, Label::Wobble),
            (weave, Label::Weave),
            (capsize, Label::Capsize),
        ] {
            assert_eq!(p.point_labels[k], name, "track {k} at {} m/s", p.speed);
        }
    }
    let (w10, w60) = (
        s.points[0].modes[weave].freq_hz,
        s.points.last().unwrap().modes[weave].freq_hz,
    );
    println!(
        "weave {w10:.3} Hz at 10 m/s -> {w60:.3} Hz at 60 m/s; critical: {:?}",
        s.critical
    );
}

#[test]
fn s_straight_running_sweep_trims_everywhere_and_matches_s1() {
    let p = Params::default();
    let vs = speeds(10.0, 60.0, 2.5);
    let s = sweep(
        &Subject::new(ModelKind::S, p.clone()).unwrap(),
        &vs,
        0.0,
        |_, _| {},
    )
    .unwrap();
    let s1 = sweep(
        &Subject::new(ModelKind::S1, p).unwrap(),
        &vs,
        0.0,
        |_, _| {},
    )
    .unwrap();
    for label in [Label::Wobble, Label::Weave, Label::Capsize] {
        let (k, k1) = (one(&s, label), one(&s1, label));
        for (a, b) in s.points.iter().zip(&s1.points) {
            let (la, lb) = (a.modes[k].lambda(), b.modes[k1].lambda());
            assert!(
                (la - lb).norm() < 1e-8 * lb.norm().max(1.0),
                "{label} at {}: {la} vs {lb}",
                a.speed
            );
            assert!(a.trim.as_ref().unwrap().residual < 1e-9);
        }
    }
    // The 13-state model adds the wheel-spin and forward-speed modes.
    assert!(s.labels.contains(&Label::WheelSpin), "{:?}", s.labels);
}

#[test]
fn cornering_sweep_trims_along_the_speed_and_names_the_modes() {
    let subject = Subject::new(ModelKind::S, Params::default()).unwrap();
    let vs = speeds(15.0, 60.0, 2.5);
    let s = sweep(&subject, &vs, (-30f64).to_radians(), |_, _| {}).unwrap();
    for p in &s.points {
        let t = p.trim.as_ref().unwrap();
        assert!(t.residual < 1e-9 && (t.roll + 30f64.to_radians()).abs() < 1e-15);
    }
    let wobble = one(&s, Label::Wobble);
    let weave = one(&s, Label::Weave);
    for p in &s.points {
        assert!(
            (4.5..=12.0).contains(&p.modes[wobble].freq_hz),
            "{}",
            p.modes[wobble].freq_hz
        );
        assert!(p.modes[weave].freq_hz < 4.5);
    }
}

#[test]
fn a_sweep_into_an_impossible_turn_returns_the_typed_error() {
    // The paper's loads carry no 40 deg turn at 40 m/s: the sweep stops there.
    let subject = Subject::new(ModelKind::S, Params::paper_load()).unwrap();
    match sweep(&subject, &[20.0, 40.0], (-40f64).to_radians(), |_, _| {}) {
        Err(LinearizeError::NoSuchTurn { speed, .. }) => assert_eq!(speed, 20.0),
        other => panic!(
            "expected NoSuchTurn, got {:?}",
            other.map(|s| s.points.len())
        ),
    }
    // S1 has no roll.
    let s1 = Subject::new(ModelKind::S1, Params::default()).unwrap();
    assert!(matches!(
        sweep(&s1, &[20.0], 0.3, |_, _| {}),
        Err(LinearizeError::InvalidInput { .. })
    ));
}
