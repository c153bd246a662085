//! Reference values: the paper's Appendix B (Bonci et al. 2017), transcribed in
//! `data/bonci2017_appendixB.json` (`motodyn_model::reference`). A1(x1) =
//! c0 + c1 x1, state order [phi, delta, y1, psid, phid, deltad, Yr, Yf].
//!
//! docs/MODEL.md section 7: B1 and A1 rows 7-8 are reproduced by the correct model; rows
//! 3-6 only with the (y1, y1) mass entry Mr + Mf set to zero, a derivation slip in the
//! paper. That change is made here, in this test alone.

use motodyn_model::models::S1Parts;
use motodyn_model::reference::AppendixB;
use motodyn_model::{Params, S1};

#[test]
fn b1_matches_appendix_to_1e3_relative() {
    let b1 = AppendixB::paper().b1;
    let s1 = S1::new(&Params::default(), 20.0).unwrap();
    for (i, &bp) in b1.iter().enumerate() {
        let ours = s1.b1()[i];
        if bp == 0.0 {
            assert!(ours.abs() < 1e-12, "B1[{i}] = {ours}, paper 0");
        } else {
            let rel = (ours - bp).abs() / bp.abs();
            assert!(
                rel < 1e-3,
                "B1[{i}]: ours {ours}, paper {bp}, rel {rel:.2e}"
            );
        }
    }
}

#[test]
fn a1_tyre_rows_match_appendix_to_1e3() {
    let paper = AppendixB::paper();
    for x1 in [10.0, 20.0, 40.0] {
        let s1 = S1::new(&Params::default(), x1).unwrap();
        for i in 6..8 {
            for j in 0..8 {
                let p = paper.a1(i, j, x1);
                let o = s1.a1()[(i, j)];
                if p.abs() >= 1e-3 {
                    let rel = (o - p).abs() / p.abs();
                    assert!(
                        rel < 1e-3,
                        "A1[{i}][{j}] at {x1} m/s: ours {o}, paper {p}, rel {rel:.2e}"
                    );
                } else {
                    assert!(
                        o.abs() < 1e-3,
                        "A1[{i}][{j}] at {x1} m/s: ours {o}, paper {p}"
                    );
                }
            }
        }
    }
}

#[test]
fn a1_mechanical_rows_match_appendix_with_the_papers_mass_slip() {
    let paper = AppendixB::paper();
    for x1 in [10.0, 20.0, 40.0] {
        let mut parts = S1Parts::new(&Params::default(), x1).unwrap();
        // The paper's slip: the (y1, y1) entry Mr + Mf of the mass matrix dropped.
        parts.mass[(0, 0)] = 0.0;
        let (a, _) = parts.assemble().unwrap();
        for i in 2..6 {
            for j in 0..8 {
                let p = paper.a1(i, j, x1);
                if p.abs() >= 1e-3 {
                    let o = a[(i, j)];
                    let rel = (o - p).abs() / p.abs();
                    assert!(
                        rel < 2e-3,
                        "A1[{i}][{j}] at {x1} m/s: ours {o}, paper {p}, rel {rel:.2e}"
                    );
                }
            }
        }
    }
}
