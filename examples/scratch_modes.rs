use motodyn_linearize::eigen::{default_scales, modes};
use motodyn_linearize::jacobian::linearize;
use motodyn_linearize::trim::{steady_turn, TrimOptions};
use motodyn_model::{Model, Params, S, S1, Benchmark};
use motodyn_model::state::*;
use nalgebra::DMatrix;
fn show(names: &[&str], units: &[&str], a: DMatrix<f64>) {
    let sc = default_scales(units);
    for m in modes(&a, &sc).unwrap() {
        let p = m.participation(&sc);
        let mut top: Vec<(usize, f64)> = p.iter().copied().enumerate().collect();
        top.sort_by(|a, b| b.1.total_cmp(&a.1));
        let t: Vec<String> = top.iter().take(3).map(|(i, v)| format!("{}:{:.2}", names[*i], v)).collect();
        println!("  {:>10.4} {:>+10.4}i  f {:>7.3} Hz  z {:>6.3}   {}", m.re, m.im, m.freq_hz, m.damping_ratio, t.join(" "));
    }
}
fn main() {
    let p = Params::default();
    for v in [5.0, 20.0, 40.0, 60.0] {
        let s1 = S1::new(&p, v).unwrap();
        let a = s1.a1();
        println!("S1 v={v}");
        show(&S1_STATE_NAMES, &S1_STATE_UNITS, DMatrix::from_column_slice(8, 8, a.as_slice()));
    }
    let s = S::new(p.clone()).unwrap();
    for (v, r) in [(20.0, 0.0), (40.0, 0.0), (40.0, -0.5236)] {
        let t = steady_turn(&s, v, r, &TrimOptions::default()).unwrap();
        let l = linearize(&s, &t.x, &t.u);
        println!("S v={v} roll={r}");
        show(&STATE_NAMES, &STATE_UNITS, DMatrix::from_column_slice(13, 13, l.a.as_slice()));
    }
    let b = Benchmark::new(5.0).unwrap();
    let l = linearize(&b, &nalgebra::SVector::<f64,4>::zeros(), &nalgebra::SVector::<f64,2>::zeros());
    println!("benchmark 5");
    show(b.state_names(), b.state_units(), DMatrix::from_column_slice(4, 4, l.a.as_slice()));
}
