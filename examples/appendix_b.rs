//! Hold S1 against the paper's Appendix B: the largest relative deviation of B1, of
//! A1 rows 7-8 (tyres) and of A1 rows 3-6 (mechanics, with the paper's (y1, y1) mass
//! slip reproduced), at 10, 20 and 40 m/s, over entries printed at 1e-3 or more.
//!
//! `cargo run --release --example appendix_b`

use anyhow::Result;
use motodyn_model::models::S1Parts;
use motodyn_model::reference::AppendixB;
use motodyn_model::{Params, S1};

fn run() -> Result<()> {
    let paper = AppendixB::paper();
    let p = Params::default();
    let s1 = S1::new(&p, 20.0)?;
    let rel = |o: f64, r: f64| (o - r).abs() / r.abs();
    let b = paper
        .b1
        .iter()
        .enumerate()
        .filter(|(_, r)| r.abs() >= 1e-3)
        .map(|(i, r)| rel(s1.b1()[i], *r))
        .fold(0.0, f64::max);
    println!("B1: largest relative deviation {b:.2e}");
    println!(
        "{:>6} {:>16} {:>26}",
        "x1", "A1 rows 7-8", "A1 rows 3-6 (mass slip)"
    );
    for x1 in [10.0, 20.0, 40.0] {
        let a = S1::new(&p, x1)?;
        let mut parts = S1Parts::new(&p, x1)?;
        parts.mass[(0, 0)] = 0.0;
        let (a_slip, _) = parts.assemble()?;
        let (mut t, mut m) = (0.0f64, 0.0f64);
        for i in 2..8 {
            for j in 0..8 {
                let r = paper.a1(i, j, x1);
                if r.abs() < 1e-3 {
                    continue;
                }
                if i >= 6 {
                    t = t.max(rel(a.a1()[(i, j)], r));
                } else {
                    m = m.max(rel(a_slip[(i, j)], r));
                }
            }
        }
        println!("{x1:>6} {t:>16.2e} {m:>26.2e}");
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
