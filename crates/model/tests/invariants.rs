//! Physical invariants of the mechanics (docs/MODEL.md section 7).
//!
//! With the tyre forces, the front vertical-load terms (Zf in Q_phi, Q_delta: they do
//! not come from a potential), the inputs and the steering damper off, the motion is
//! that of two rigid bodies over a frictionless floor under gravity:
//! - T + V is conserved;
//! - the horizontal linear momentum is conserved (no horizontal force);
//! - the angular momentum about a fixed vertical axis is conserved (the remaining
//!   constraint forces are vertical).
//!
//! Plain Lagrange equations for the body-frame velocities x1, y1 would conserve the
//! energy but not the momenta: those test the quasi-coordinate terms.

use motodyn_model::mechanics::{ForceSwitches, Vec7, invariants};
use motodyn_model::simulate::{ConstantInput, Integrator, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Params, S};
use nalgebra::SVector;

fn free_model() -> (S, Params) {
    let mut p = Params::default();
    p.steering.damper = 0.0;
    let s = S::with_switches(
        p.clone(),
        ForceSwitches {
            tyres: false,
            front_load: false,
        },
    )
    .unwrap();
    (s, p)
}

fn quantities(p: &Params, x: &SVector<f64, NX>, pose: [f64; 3]) -> (f64, [f64; 2], f64) {
    let wv = Vec7::from([x[X1], x[Y1], x[PSID], x[PHID], x[DELTAD], x[THRD], x[THFD]]);
    let inv = invariants(p, x[PHI], x[DELTA], &wv, pose);
    (
        inv.kinetic + inv.potential,
        inv.momentum,
        inv.angular_momentum_z,
    )
}

#[test]
fn free_motion_conserves_energy_and_momenta() {
    let (model, p) = free_model();
    let mut x0 = SVector::<f64, NX>::zeros();
    x0[PHI] = 0.15;
    x0[DELTA] = 0.1;
    x0[X1] = 12.0;
    x0[Y1] = 0.8;
    x0[PSID] = 0.4;
    x0[PHID] = -0.5;
    x0[DELTAD] = 1.5;
    x0[THRD] = 40.0;
    x0[THFD] = 38.0;
    let pose0 = [0.3, 1.0, -2.0];
    let settings = Settings {
        integrator: Integrator::Dopri5 {
            rtol: 1e-12,
            atol: 1e-12,
            h_max: 0.01,
        },
        t_end: 3.0,
        output_dt: 0.05,
        fall_angle: None,
        ..Settings::default()
    };
    let traj = simulate(
        &model,
        &x0,
        pose0,
        &ConstantInput(SVector::<f64, NU>::zeros()),
        &settings,
    )
    .unwrap();
    assert_eq!(traj.t.last().copied(), Some(3.0));
    let (e0, p0, h0) = quantities(&p, &x0, pose0);
    let pnorm = p0[0].hypot(p0[1]);
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for (x, pose) in traj.x.iter().zip(&traj.pose) {
        let (e, pm, h) = quantities(&p, x, *pose);
        worst.0 = worst.0.max((e - e0).abs() / e0.abs());
        worst.1 = worst.1.max((pm[0] - p0[0]).hypot(pm[1] - p0[1]) / pnorm);
        worst.2 = worst.2.max((h - h0).abs() / h0.abs());
    }
    // The motion must be large for the test to mean something: the bike falls over.
    let max_roll = traj.x.iter().map(|x| x[PHI].abs()).fold(0.0, f64::max);
    assert!(max_roll > 1.0, "roll stayed below {max_roll} rad");
    assert!(worst.0 < 1e-8, "T + V drift {:.2e}", worst.0);
    assert!(worst.1 < 1e-8, "horizontal momentum drift {:.2e}", worst.1);
    assert!(
        worst.2 < 1e-8,
        "vertical angular momentum drift {:.2e}",
        worst.2
    );
}

#[test]
fn the_damper_dissipates_exactly_its_power() {
    // The same free motion with the steering damper on: dE/dt = -K deltad^2, so the
    // loss of T + V equals the integral of K deltad^2 (trapezoid on a 1 ms grid).
    // This shows the energy test is sensitive to a non-conservative term.
    let p = Params::default();
    let model = S::with_switches(
        p.clone(),
        ForceSwitches {
            tyres: false,
            front_load: false,
        },
    )
    .unwrap();
    let mut x0 = SVector::<f64, NX>::zeros();
    x0[PHI] = 0.05;
    x0[X1] = 10.0;
    x0[DELTAD] = 3.0;
    x0[THRD] = 10.0 / 0.3048;
    x0[THFD] = 10.0 / 0.3048;
    let settings = Settings {
        integrator: Integrator::Dopri5 {
            rtol: 1e-11,
            atol: 1e-11,
            h_max: 0.01,
        },
        t_end: 0.5,
        output_dt: 0.001,
        fall_angle: None,
        ..Settings::default()
    };
    let traj = simulate(
        &model,
        &x0,
        [0.0; 3],
        &ConstantInput(SVector::<f64, NU>::zeros()),
        &settings,
    )
    .unwrap();
    let (e0, _, _) = quantities(&p, &x0, [0.0; 3]);
    let (e1, _, _) = quantities(&p, traj.x.last().unwrap(), *traj.pose.last().unwrap());
    let k = p.steering.damper;
    let work: f64 = traj
        .t
        .windows(2)
        .zip(traj.x.windows(2))
        .map(|(t, x)| 0.5 * (t[1] - t[0]) * k * (x[0][DELTAD].powi(2) + x[1][DELTAD].powi(2)))
        .sum();
    assert!(work > 1.0, "the damper did almost nothing: {work} J");
    assert!(
        ((e0 - e1) - work).abs() < 1e-3 * work,
        "energy loss {} J vs damper work {work} J",
        e0 - e1
    );
}
