//! The loop's verdict beyond the roll: a run that keeps its roll but slides
//! sideways off its path, or washes its front tyre out past its peak, is a
//! slide, not a hold ([`Slide::first`]).

use motodyn_control::closed_loop::{Sample, Slide, SlideKind};
use motodyn_model::models::SIGNAL_NAMES;
use motodyn_model::state::*;
use nalgebra::SVector;

fn sample(t: f64, y1: f64, alpha_f: f64) -> Sample {
    let mut x = SVector::<f64, NX>::zeros();
    x[X1] = 30.0;
    x[Y1] = y1;
    let mut signals = vec![0.0; SIGNAL_NAMES.len()];
    let af = SIGNAL_NAMES
        .iter()
        .position(|n| *n == "alpha_eq_f")
        .unwrap();
    signals[af] = alpha_f;
    Sample {
        t,
        x,
        pose: [0.0; 3],
        z: 0.0,
        trw_demand: 0.0,
        trw_applied: 0.0,
        tau_add: 0.0,
        tau: 0.0,
        signals,
        estimate: None,
    }
}

#[test]
fn a_slide_is_the_first_sample_past_either_rule_from_the_turns_own_sideslip() {
    let max = 5f64.to_radians();
    // The turn's own lateral speed (0.8 m/s) is not a slide; the rule is about
    // it: 30 m/s * tan(5 deg) = 2.62 m/s either way.
    let edge = 30.0 * max.tan();
    let peak = 0.3;
    let y0 = 0.8;
    let inside = [
        sample(0.0, y0, 0.1),
        sample(1.0, y0 + 0.99 * edge, 0.29),
        sample(2.0, y0 - 0.99 * edge, -0.29),
    ];
    assert_eq!(Slide::first(&inside, max, Some(peak)), None);
    let mut side = inside.to_vec();
    side.push(sample(3.0, y0 - 1.01 * edge, 0.0));
    side.push(sample(4.0, y0, 0.31));
    assert_eq!(
        Slide::first(&side, max, Some(peak)),
        Some(Slide {
            time: 3.0,
            kind: SlideKind::Sideslip
        })
    );
    let mut front = inside.to_vec();
    front.push(sample(2.5, y0, -0.301));
    front.push(sample(3.0, y0 + 1.01 * edge, 0.0));
    assert_eq!(
        Slide::first(&front, max, Some(peak)),
        Some(Slide {
            time: 2.5,
            kind: SlideKind::FrontPastPeak
        })
    );
    // A tyre without an interior peak has no front rule.
    assert_eq!(Slide::first(&front, max, None).map(|s| s.time), Some(3.0));
    assert_eq!(Slide::first(&[], max, Some(peak)), None);
    assert_eq!(SlideKind::FrontPastPeak.name(), "front_past_peak");
}
