//! The linear benchmark bicycle against its published values: Meijaard, Papadopoulos,
//! Ruina and Schwab (2007), "Linearized dynamics equations for the balance and steer
//! of a bicycle: a benchmark and review", Proc. R. Soc. A 463, 1955-1982, Table 2
//! (eigenvalues at 0-10 m/s, 14 decimals) and section 5 (weave speed
//! 4.29238253634111 m/s, capsize speed 6.02426201538837 m/s). The same digits are
//! used by the BicycleParameters / DynamicistToolKit test suites.

// The digits are copied as published (14 decimals, trailing zeros included).
#![allow(clippy::excessive_precision)]

use faer::c64;
use motodyn_linearize::eigen::eigenvalues;
use motodyn_linearize::modes::Label;
use motodyn_linearize::sweep::{Subject, sweep};
use motodyn_model::{ModelKind, Params};

/// Table 2: per speed 0..=10 m/s, the four eigenvalues (re, im).
fn table2() -> Vec<Vec<c64>> {
    let capsize = [
        -3.13164324790656,
        -3.13423125066578,
        -3.07158645641514,
        -2.63366137253667,
        -1.42944427361326,
        -0.32286642900409,
        -0.00406690076970,
        0.10268170574766,
        0.14327879765713,
        0.15790184030917,
        0.16105338653172,
    ];
    let weave = [
        (3.52696170990070, 0.8077402751993),
        (2.68234517512745, 1.68066296590675),
        (1.70675605663975, 2.31582447384325),
        (0.41325331521125, 3.07910818603206),
        (-0.77534188219585, 4.46486771378823),
        (-1.52644486584142, 5.87673060598709),
        (-2.13875644258362, 7.19525913329805),
        (-2.69348683581097, 8.46037971396931),
        (-3.21675402252485, 9.69377351531791),
        (-3.72016840437287, 10.90681139476287),
    ];
    let castering = [
        -7.11008014637442,
        -8.67387984831735,
        -10.35101467245920,
        -12.15861426576450,
        -14.07838969279820,
        -16.08537123098030,
        -18.15788466125262,
        -20.27940894394569,
        -22.43788559040858,
        -24.62459635017404,
    ];
    let mut t = vec![vec![
        c64::new(-3.13164324790656, 0.0),
        c64::new(3.13164324790656, 0.0),
        c64::new(-5.53094371765393, 0.0),
        c64::new(5.53094371765393, 0.0),
    ]];
    for v in 1..=10 {
        let (wr, wi) = weave[v - 1];
        t.push(vec![
            c64::new(capsize[v], 0.0),
            c64::new(wr, wi),
            c64::new(wr, -wi),
            c64::new(castering[v - 1], 0.0),
        ]);
    }
    t
}

#[test]
fn eigenvalues_match_table_2_to_1e_10() {
    let subject = Subject::new(ModelKind::Benchmark, Params::default()).unwrap();
    let mut worst: f64 = 0.0;
    for (v, want) in table2().iter().enumerate() {
        let op = subject.point(v as f64, 0.0, None).unwrap();
        let got = eigenvalues(&op.a).unwrap();
        assert_eq!(got.len(), 4);
        for w in want {
            let d = got
                .iter()
                .map(|g| (g - w).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(d);
            assert!(
                d < 1e-10,
                "v = {v}: {w} not found, nearest at {d:e}: {got:?}"
            );
        }
    }
    println!("largest deviation from Table 2: {worst:e}");
}

#[test]
fn weave_and_capsize_speeds_match_the_published_values_to_1e_10() {
    let subject = Subject::new(ModelKind::Benchmark, Params::default()).unwrap();
    let speeds: Vec<f64> = (0..=40).map(|k| 0.25 * k as f64).collect();
    let s = sweep(&subject, &speeds, 0.0, |_, _| {}).unwrap();
    // Its three modes: weave (the pair), capsize, castering.
    let mut names = s.labels.clone();
    names.sort();
    names.dedup();
    assert_eq!(
        names,
        vec![Label::Weave, Label::Capsize, Label::Castering],
        "{:?}",
        s.labels
    );
    let weave: Vec<_> = s
        .critical
        .iter()
        .filter(|c| c.mode == Label::Weave)
        .collect();
    let capsize: Vec<_> = s
        .critical
        .iter()
        .filter(|c| c.mode == Label::Capsize)
        .collect();
    println!("critical speeds: {:?}", s.critical);
    assert_eq!(weave.len(), 1, "{:?}", s.critical);
    assert_eq!(capsize.len(), 1, "{:?}", s.critical);
    // Weave stabilizes at v_w, capsize destabilizes at v_c.
    assert!(!weave[0].destabilizing && capsize[0].destabilizing);
    assert!(
        (weave[0].speed - 4.29238253634111).abs() < 1e-10,
        "{}",
        weave[0].speed
    );
    assert!(
        (capsize[0].speed - 6.02426201538837).abs() < 1e-10,
        "{}",
        capsize[0].speed
    );
    // At the weave speed the weave is a pure oscillation of 3.43503384866144 rad/s.
    assert!(
        (weave[0].im - 3.43503384866144).abs() < 1e-8,
        "{}",
        weave[0].im
    );
}
