//! Steady-turn trims of S, S3, S2.

use motodyn_linearize::LinearizeError;
use motodyn_linearize::trim::{TrimOptions, residual, steady_turn};
use motodyn_model::{Bike, Params, S, S2, S3};

fn show<B: Bike>(b: &B, v: f64, deg: f64) {
    let o = TrimOptions::default();
    match steady_turn(b, v, deg.to_radians(), &o) {
        Ok(t) => println!(
            "{} {v} {deg}: delta {:.6} y1 {:.6} psid {:.6} tau {:.4} Yr {:.3} Yf {:.3} res {:e} it {}",
            t.model, t.delta, t.y1, t.psid, t.tau, t.yr, t.yf, t.residual, t.iterations
        ),
        Err(e) => println!("{e}"),
    }
}

#[test]
fn explore() {
    let p = Params::default();
    let q = Params::paper_load();
    show(&S::new(p.clone()).unwrap(), 40.0, -40.0);
    show(&S3::new(p.clone()).unwrap(), 40.0, -40.0);
    show(&S2::new(p.clone()).unwrap(), 40.0, -40.0);
    show(&S::new(q.clone()).unwrap(), 40.0, -40.0);
    show(&S3::new(q.clone()).unwrap(), 40.0, -40.0);
    show(&S2::new(q.clone()).unwrap(), 40.0, -40.0);
    show(&S2::new(q.clone()).unwrap(), 40.0, -43.0);
    show(&S::new(q.clone()).unwrap(), 40.0, -35.0);
    show(&S3::new(q.clone()).unwrap(), 40.0, -35.0);
    show(&S2::new(q.clone()).unwrap(), 40.0, -35.0);
    let _ = residual::<f64, S>;
    let _: Option<LinearizeError> = None;
}
