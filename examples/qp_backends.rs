//! Clarabel and OSQP side by side on the same QPs: the MPC's 1000 steps of the
//! reference lowside on plant S3, each QP re-solved by OSQP (warm-started, same
//! sparsity, values updated in place) right after Clarabel solved it.
//!
//! Needs the `osqp` feature (osqp 0.6 builds its bundled linear solver with cmake;
//! `pip install cmake` works, and cmake 4 needs `CMAKE_POLICY_VERSION_MINIMUM=3.5`):
//!
//! `CMAKE_POLICY_VERSION_MINIMUM=3.5 cargo run --release --features osqp --example qp_backends`

use motodyn_control::closed_loop::run;
use motodyn_control::prediction::Prediction;
use motodyn_control::settings::MpcSettings;
use motodyn_linearize::trim::{TrimOptions, steady_turn};
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, Params, S3};
use motodyn_mpc::builtin::ControllerKind;
use motodyn_mpc::mpc::Mpc;
use motodyn_mpc::osqp_backend::OsqpMirror;
use std::collections::BTreeMap;

fn spread(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] * 1e3;
    format!(
        "median {:.3} ms, p90 {:.3}, p99 {:.3}, max {:.3}",
        at(0.5),
        at(0.9),
        at(0.99),
        at(1.0)
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let s = Scenario::reference();
    let settings = MpcSettings::default();
    // The closed loop gives the sequence of states; replaying it reproduces the QPs.
    let closed = run(
        &s,
        ModelKind::S3,
        &mut ControllerKind::Mpc(settings.clone()).build(),
    )?;
    let bike = S3::new(Params::default())?;
    let t = steady_turn(&bike, s.turn.speed, s.turn.roll, &TrimOptions::default())?;
    let pred = Prediction::new(bike, &s, t.reference());
    let mut mpc = Mpc::new(settings, pred);
    let brake = s.brake_profile();
    let mut mirror: Option<OsqpMirror> = None;
    let (mut tc, mut to) = (Vec::new(), Vec::new());
    let (mut ic, mut io) = (Vec::new(), Vec::new());
    let mut statuses: BTreeMap<String, usize> = BTreeMap::new();
    let mut du = [0.0f64; 2];
    for smp in closed.samples.iter().take(closed.samples.len() - 1) {
        let d = mpc.step(&smp.x, smp.z, brake.demand(smp.t))?;
        let Some(qp) = mpc.qp() else { continue };
        let m = match mirror.as_mut() {
            Some(m) => m,
            None => mirror.insert(OsqpMirror::new(qp)?),
        };
        let o = m.solve(qp);
        tc.push(d.solve_time);
        to.push(o.time);
        ic.push(f64::from(d.iterations));
        io.push(f64::from(o.iterations));
        *statuses.entry(o.status.clone()).or_insert(0) += 1;
        if let Some(u) = &o.u0 {
            let c = &qp.solution().u[0];
            du[0] = du[0].max((u[0] - c[0]).abs());
            du[1] = du[1].max((u[1] - c[1]).abs());
        }
    }
    let (n, m) = mpc.qp_size().unwrap_or((0, 0));
    println!(
        "{} QPs of {n} variables and {m} constraints (plant S3, MPC with S3 prediction)",
        tc.len()
    );
    println!(
        "Clarabel: {}; iterations median {:.0}, max {:.0}",
        spread(tc),
        spread_it(&ic).0,
        spread_it(&ic).1
    );
    println!(
        "OSQP:     {}; iterations median {:.0}, max {:.0}; statuses {statuses:?}",
        spread(to),
        spread_it(&io).0,
        spread_it(&io).1
    );
    println!(
        "largest |u0(OSQP) - u0(Clarabel)|: Trw {:.3e} N m, tau_add {:.3e} N m",
        du[0], du[1]
    );
    Ok(())
}

fn spread_it(v: &[f64]) -> (f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    (s[s.len() / 2], s[s.len() - 1])
}
