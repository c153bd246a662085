//! Tyre model checks (docs/MODEL.md section 4, the paper's eqs. 22-31).

use motodyn_model::Params;
use motodyn_model::params::CombinedSlip;
use motodyn_model::tyre::{Slips, Tyre, magic};
use num_dual::Dual64;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn tyres(mode: CombinedSlip) -> [Tyre; 2] {
    let mut p = Params::default();
    p.magic_formula.combined = mode;
    [Tyre::rear(&p), Tyre::front(&p)]
}

fn slips(lambda: f64, alpha: f64, camber: f64, t: &Tyre) -> Slips<f64> {
    Slips {
        lambda,
        alpha,
        alpha_eq: alpha + t.camber_ratio * camber,
    }
}

#[test]
fn zero_slip_stiffnesses_are_the_linear_tyre_data() {
    let p = Params::default();
    for mode in [CombinedSlip::Paper, CombinedSlip::Pacejka] {
        for (t, lin) in tyres(mode).iter().zip([&p.rear_tyre, &p.front_tyre]) {
            // dY'/dalpha at zero slip = C_alpha; dY'/dcamber = C_phi (eq. 26).
            let a = Dual64::from_re(0.0).derivative();
            let s = Slips {
                lambda: Dual64::from_re(0.0),
                alpha: a,
                alpha_eq: a,
            };
            let (_, y) = t.forces(&s);
            assert!(
                (y.eps - lin.c_alpha).abs() < 1e-6 * lin.c_alpha,
                "{mode:?}: {} vs {}",
                y.eps,
                lin.c_alpha
            );
            let c = Dual64::from_re(0.0).derivative();
            let s = Slips {
                lambda: Dual64::from_re(0.0),
                alpha: Dual64::from_re(0.0),
                alpha_eq: c * t.camber_ratio,
            };
            let (_, y) = t.forces(&s);
            assert!((y.eps - lin.c_phi).abs() < 1e-6 * lin.c_phi);
            // dX'/dlambda = |Z| Bx Cx Dx; no cross terms at zero slip.
            let l = Dual64::from_re(0.0).derivative();
            let s = Slips {
                lambda: l,
                alpha: Dual64::from_re(0.0),
                alpha_eq: Dual64::from_re(0.0),
            };
            let (x, y) = t.forces(&s);
            let kx = t.z_abs * t.bx * t.cx * t.dx;
            assert!((x.eps - kx).abs() < 1e-6 * kx);
            assert!(y.eps.abs() < 1e-9);
        }
    }
}

#[test]
fn pure_slip_peak_is_load_times_d() {
    for t in tyres(CombinedSlip::Paper) {
        let peak_y = (0..200_000)
            .map(|i| t.y0(i as f64 * 1e-5))
            .fold(0.0, f64::max);
        let peak_x = (0..200_000)
            .map(|i| t.x0(i as f64 * 1e-5))
            .fold(0.0, f64::max);
        assert!(
            (peak_y - t.peak_y()).abs() < 1e-6 * t.peak_y(),
            "{peak_y} vs {}",
            t.peak_y()
        );
        assert!(
            (peak_x - t.peak_x()).abs() < 1e-6 * t.peak_x(),
            "{peak_x} vs {}",
            t.peak_x()
        );
    }
    // The formula itself: D sin(pi/2) at the peak.
    assert!((magic(0.2f64, 10.0, 1.9, 0.8, 0.0).abs() - 0.8).abs() < 0.2);
}

#[test]
fn slip_definitions() {
    let t = tyres(CombinedSlip::Paper)[0];
    // eq. (23): braking wheel spinning at 90 % of rolling: lambda = -0.1.
    let s = t.slips(20.0f64, 0.0, 0.9 * 20.0 / 0.3048, 0.3048, 0.0);
    assert!((s.lambda + 0.1).abs() < 1e-12);
    // eq. (24): sliding right at 1 m/s at 20 m/s: alpha = -atan(1/20).
    let s = t.slips(20.0f64, 1.0, 20.0 / 0.3048, 0.3048, 0.2);
    assert!((s.alpha + (1.0f64 / 20.0).atan()).abs() < 1e-12);
    assert!((s.alpha_eq - s.alpha - 0.2 * t.camber_ratio).abs() < 1e-12);
    // Regularized at rest: finite.
    let s = t.slips(0.0f64, 0.0, 0.0, 0.3048, 0.0);
    assert!(s.lambda.is_finite() && s.alpha.is_finite());
    let s = t.slips(0.3f64, -0.2, 2.0, 0.3048, 0.1);
    let (x, y) = t.forces(&s);
    assert!(x.is_finite() && y.is_finite());
}

#[test]
fn relaxation_drives_forces_to_steady_values() {
    let t = tyres(CombinedSlip::Paper)[1];
    let (dx, dy) = t.relaxation(30.0, (100.0, -50.0), (0.0, 0.0));
    assert!((dx - 30.0 * 100.0 / t.relax_x).abs() < 1e-9);
    assert!((dy + 30.0 * 50.0 / t.relax_y).abs() < 1e-9);
}

proptest! {
    #![proptest_config(Config { cases: 2000, rng_seed: RngSeed::Fixed(20171213), ..Config::default() })]

    #[test]
    fn forces_bounded_by_peak_and_odd(lambda in -0.95f64..2.0, alpha in -1.2f64..1.2, camber in -0.9f64..0.9, pacejka in any::<bool>()) {
        let mode = if pacejka { CombinedSlip::Pacejka } else { CombinedSlip::Paper };
        for t in tyres(mode) {
            let s = slips(lambda, alpha, camber, &t);
            let (x, y) = t.forces(&s);
            prop_assert!(x.is_finite() && y.is_finite());
            prop_assert!(x.abs() <= t.peak_x() * (1.0 + 1e-12), "|X'| = {} > {}", x.abs(), t.peak_x());
            prop_assert!(y.abs() <= t.peak_y() * (1.0 + 1e-12), "|Y'| = {} > {}", y.abs(), t.peak_y());
            // Lateral force odd in the equivalent sideslip, longitudinal unchanged.
            let m = slips(lambda, -alpha, -camber, &t);
            let (xm, ym) = t.forces(&m);
            prop_assert!((ym + y).abs() <= 1e-9 * t.peak_y());
            prop_assert!((xm - x).abs() <= 1e-9 * t.peak_x());
            // Pure slip forces odd.
            prop_assert!((t.x0(-lambda) + t.x0(lambda)).abs() <= 1e-9 * t.peak_x());
            prop_assert!((t.y0(-alpha) + t.y0(alpha)).abs() <= 1e-9 * t.peak_y());
            // Braking gives a braking force (eq. 30 keeps the sign of X0).
            if lambda < -1e-3 { prop_assert!(x < 0.0); }
        }
    }
}

#[test]
fn dual_and_real_evaluations_agree() {
    let t = tyres(CombinedSlip::Paper)[0];
    let s = slips(-0.04, 0.05, 0.6, &t);
    let (x, y) = t.forces(&s);
    let sd = Slips {
        lambda: Dual64::from_re(-0.04),
        alpha: Dual64::from_re(0.05),
        alpha_eq: Dual64::from_re(s.alpha_eq),
    };
    let (xd, yd) = t.forces(&sd);
    assert_eq!(x, xd.re);
    assert_eq!(y, yd.re);
}
