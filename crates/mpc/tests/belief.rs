//! Truth apart from belief: the scenario's `[controller]` section gives the
//! controller nominal parameters of its own while the plant runs on the truth.
//!
//! - Naming the plant's own set at friction 1.0 changes no number of the run.
//! - The controller is told the nominal parameters and the nominal model's own
//!   trim, not the plant's.
//! - The wrong-friction lowside of the issue "What a controller may know": the
//!   road 10 % less grippy than the shipped MPC assumes (plant friction 0.9,
//!   nominal 1.0, full state): the MPC steers the bike into a fall before any
//!   braking (braking starts at 5 s), where the rider alone holds, without its
//!   model-error estimate; with it, it holds.

use motodyn_control::closed_loop::{ClosedLoopRun, run_with};
use motodyn_control::controller::{Command, Controller, ControllerError, LoopContext, Observation};
use motodyn_control::settings::MpcSettings;
use motodyn_model::scenario::{Belief, Scenario};
use motodyn_model::{ModelKind, Params};
use motodyn_mpc::builtin::ControllerKind;

fn same(a: &ClosedLoopRun, b: &ClosedLoopRun) {
    assert_eq!(a.samples.len(), b.samples.len());
    assert_eq!(a.fall_time, b.fall_time);
    for (x, y) in a.samples.iter().zip(&b.samples) {
        for i in 0..13 {
            assert!(
                (x.x[i] - y.x[i]).abs() <= 1e-9 * (1.0 + y.x[i].abs()),
                "{i} at {}",
                x.t
            );
        }
        assert!((x.trw_applied - y.trw_applied).abs() <= 1e-9);
        assert!((x.tau_add - y.tau_add).abs() <= 1e-9);
    }
}

/// Records what the loop told it.
#[derive(Default)]
struct Spy {
    params: Option<Params>,
    trim_delta: f64,
    trim_yf: f64,
    trim_roll: f64,
}

impl Controller for Spy {
    fn name(&self) -> &str {
        "spy"
    }
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        self.params = Some(ctx.params.clone());
        self.trim_delta = ctx.trim.delta;
        self.trim_yf = ctx.trim.yf;
        self.trim_roll = ctx.trim.roll;
        Ok(())
    }
    fn step(&mut self, _obs: &Observation) -> Result<Command, ControllerError> {
        Ok(Command::PASS)
    }
}

fn with_belief(s: &Scenario, road_friction: f64) -> Scenario {
    let mut s = s.clone();
    s.controller = Some(Belief {
        params: Some("bonci2017".into()),
        road_friction,
        ..Belief::default()
    });
    s.validate().unwrap();
    s
}

#[test]
fn naming_the_plants_own_set_changes_nothing() {
    let s = Scenario::reference();
    let b = with_belief(&s, 1.0);
    let p = s.load_params().unwrap();
    let mpc = ControllerKind::Mpc(MpcSettings::default());
    let a = run_with(&s, &p, ModelKind::S3, &mut mpc.build()).unwrap();
    let c = run_with(&b, &p, ModelKind::S3, &mut mpc.build()).unwrap();
    same(&a, &c);
    // So does an ideal [sensors] section: the controller reads the true state.
    let mut ideal = b.clone();
    ideal.sensors = Some(motodyn_model::sensors::SensorsSection::default());
    ideal.validate().unwrap();
    let d = run_with(&ideal, &p, ModelKind::S3, &mut mpc.build()).unwrap();
    same(&a, &d);
    assert_eq!(
        (d.information, d.estimator.as_str()),
        ("full_state", "truth")
    );
    assert_eq!(a.nominal, "plant");
    assert_eq!(c.nominal, "bonci2017");
    assert_eq!(c.nominal_road_friction, 1.0);
}

#[test]
fn the_controller_is_told_its_nominal_model_not_the_truth() {
    let s = with_belief(&Scenario::reference(), 1.0);
    let mut truth = s.load_params().unwrap();
    truth.scale_friction(0.9);
    let mut spy = Spy::default();
    let r = run_with(&s, &truth, ModelKind::S, &mut spy).unwrap();
    let told = spy.params.unwrap();
    assert_eq!(told, Params::default());
    assert_ne!(told, truth);
    // The believed turn is the nominal model's (same speed and roll), not the
    // plant's: on a less grippy road the plant's trim differs.
    assert_eq!(r.trim.roll, s.turn.roll);
    assert!(
        (spy.trim_delta - r.trim.delta).abs() > 1e-6,
        "{} vs {}",
        spy.trim_delta,
        r.trim.delta
    );
    let own = run_with(
        &Scenario::reference(),
        &truth,
        ModelKind::S,
        &mut Spy::default(),
    )
    .unwrap();
    assert_eq!(
        own.trim.delta, r.trim.delta,
        "the plant starts from its own trim"
    );
    assert!(spy.trim_yf.is_finite());
    // The rider is part of the plant: a passive controller's run is the same
    // whatever it believes.
    same(&r, &own);
}

/// The wrong-friction lowside of the issue "What a controller may know": the
/// road 10 % less grippy than the MPC assumes (plant friction 0.9, nominal
/// 1.0, full state). Without its model-error estimate the MPC steers the bike
/// into a fall before any braking (braking starts at 5 s), where the rider alone
/// holds: linearized at the plant's steady state, which the nominal model does
/// not hold, it predicted a drift that was not happening (its tyre forces
/// growing toward the grippier road's) and steered against it with all its
/// authority. With the estimate (`mpc.disturbance_time_constant`, the default
/// 0.3 s) it holds, and brakes. (Both steering from the first step,
/// `bounds.tau_add_before_braking = true`: by default the MPC adds no steering
/// torque before the rider brakes, and then without the estimate it falls
/// after the braking starts.)
#[test]
fn the_mpc_on_a_road_less_grippy_than_it_assumes_holds_with_its_model_error_estimate() {
    let s = with_belief(&Scenario::reference(), 1.0);
    let mut truth = s.load_params().unwrap();
    truth.scale_friction(0.9);
    let rider = run_with(&s, &truth, ModelKind::S, &mut ControllerKind::Rider.build()).unwrap();
    // Without braking the rider alone would hold: its run falls only after 5 s.
    assert!(
        rider.fall_time.is_none_or(|t| t > 5.0),
        "{:?}",
        rider.fall_time
    );
    // The cause, shown in the MPC as it was tuned when it was found.
    let mut steering = MpcSettings::before_training();
    steering.bounds.tau_add_before_braking = true;
    let mut without = steering.clone();
    without.mpc.disturbance_time_constant = 0.0;
    let wrong = run_with(
        &s,
        &truth,
        ModelKind::S,
        &mut ControllerKind::Mpc(without).build(),
    )
    .unwrap();
    let t = wrong.fall_time.expect("without the estimate the MPC falls");
    println!("plant friction 0.9, nominal 1.0, no model-error estimate: falls at {t:.3} s");
    assert!(t < 5.0, "it falls before braking starts: {t}");
    let with = run_with(
        &s,
        &truth,
        ModelKind::S,
        &mut ControllerKind::Mpc(steering).build(),
    )
    .unwrap();
    let ratio = with.brake_impulse_ratio(5.0, 6.5).unwrap();
    println!("with it: fall {:?}, brake ratio {ratio:.3}", with.fall_time);
    assert!(with.held(), "{:?}", with.fall_time);
    assert!(ratio > 0.1, "and it brakes: {ratio}");
    // The shipped MPC (no steering before the brake) holds too.
    let mpc = ControllerKind::Mpc(MpcSettings::default());
    let shipped = run_with(&s, &truth, ModelKind::S, &mut mpc.build()).unwrap();
    assert!(shipped.held(), "{:?}", shipped.fall_time);
    // The omniscient MPC on the same road holds.
    let knows = run_with(
        &Scenario::reference(),
        &truth,
        ModelKind::S,
        &mut mpc.build(),
    )
    .unwrap();
    assert!(knows.held());
}

#[test]
fn a_controller_section_with_bad_values_names_the_field() {
    let text = motodyn_model::scenario::LOWSIDE_TOML.to_string();
    for (extra, field) in [
        (
            "[controller]\nroad_friction = 0.0\n",
            "controller.road_friction",
        ),
        (
            "[controller]\nroad_friction = -1.0\n",
            "controller.road_friction",
        ),
        ("[controller]\nroad_frction = 1.0\n", "road_frction"),
    ] {
        let e = Scenario::from_toml_str(&format!("{text}\n{extra}"), "x.toml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{e}");
    }
    let s = Scenario::from_toml_str(
        &format!("{text}\n[controller]\nparams = \"no-such.toml\"\n"),
        "x.toml",
        None,
    )
    .unwrap();
    let e = s
        .nominal_params(&Params::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no-such.toml"), "{e}");
}

#[test]
fn a_turn_the_nominal_model_cannot_hold_raises_the_believed_friction() {
    // 45 deg at 40 m/s holds on a road of 1.1 but not on the believed 1.0: the
    // bike in that steady turn shows the road holds at least the least friction
    // at which the nominal model holds it; the belief is 5 % above that.
    let mut s = with_belief(&Scenario::reference(), 1.0);
    s.turn.roll = -45f64.to_radians();
    let mut truth = s.load_params().unwrap();
    truth.scale_friction(1.1);
    let mut spy = Spy::default();
    let r = run_with(&s, &truth, ModelKind::S, &mut spy).unwrap();
    assert!(
        (r.trim.roll - s.turn.roll).abs() < 1e-12,
        "the plant holds it"
    );
    let told = spy.params.unwrap();
    let k = told.magic_formula.dx / Params::default().magic_formula.dx;
    assert!((told.magic_formula.dy / Params::default().magic_formula.dy - k).abs() < 1e-12);
    println!("believed friction raised to {k:.4}");
    assert!((r.nominal_road_friction - k).abs() < 1e-12);
    assert!(k > 1.0 && k < 1.1, "{k}");
    let holds = |scale: f64| {
        let mut p = Params::default();
        p.scale_friction(scale);
        motodyn_linearize::trim::steady_turn(
            &motodyn_model::S::new(p).unwrap(),
            40.0,
            s.turn.roll,
            &Default::default(),
        )
        .is_ok()
    };
    let least = k / motodyn_control::closed_loop::RAISED_FRICTION_MARGIN;
    assert!(
        !holds(1.0) && holds(least) && !holds(least / 1.002),
        "least {least}"
    );
    // The believed turn is at the scenario's roll.
    assert!(
        (spy.trim_roll - s.turn.roll).abs() < 1e-12,
        "{}",
        spy.trim_roll
    );
    assert!(spy.trim_delta.is_finite() && spy.trim_yf.is_finite());
    // The MPC designed about that belief runs.
    let mpc = ControllerKind::Mpc(MpcSettings::default());
    assert!(run_with(&s, &truth, ModelKind::S, &mut mpc.build()).is_ok());
}

#[test]
fn the_belief_scales_mass_and_cornering_stiffness_and_bad_ones_name_the_field() {
    let mut s = Scenario::reference();
    s.controller = Some(Belief {
        mass_scale: 1.1,
        cornering_stiffness_scale: 0.8,
        ..Belief::default()
    });
    s.validate().unwrap();
    let p = Params::default();
    let n = s.nominal_params(&p).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    assert!(close(n.mass.mr, 1.1 * p.mass.mr) && close(n.mass.irx, 1.1 * p.mass.irx));
    assert!(close(n.loads.zr, 1.1 * p.loads.zr) && close(n.loads.zf, 1.1 * p.loads.zf));
    assert_eq!(n.mass.iry_wheel, p.mass.iry_wheel, "the wheels stay");
    assert!(close(n.rear_tyre.c_alpha, 0.8 * p.rear_tyre.c_alpha));
    assert!(close(n.front_tyre.c_alpha, 0.8 * p.front_tyre.c_alpha));
    assert_eq!(
        n.rear_tyre.c_phi, p.rear_tyre.c_phi,
        "camber stiffness stays"
    );
    let text = motodyn_model::scenario::LOWSIDE_TOML.to_string();
    for (extra, field) in [
        ("mass_scale = 0.0", "controller.mass_scale"),
        (
            "cornering_stiffness_scale = -1.0",
            "controller.cornering_stiffness_scale",
        ),
    ] {
        let e =
            Scenario::from_toml_str(&format!("{text}\n[controller]\n{extra}\n"), "x.toml", None)
                .unwrap_err()
                .to_string();
        assert!(e.contains(field), "{e}");
    }
}

#[test]
fn the_mpc_weighs_a_friction_estimate_by_what_it_knows() {
    use motodyn_control::estimator::Friction;
    let f = motodyn_control::settings::FrictionUse::default();
    assert_eq!(f.scales(None), (1.0, 1.0));
    // A certain estimate is used as it is.
    let (mu, low) = f.scales(Some(Friction {
        scale: 0.8,
        sd: 0.0,
    }));
    assert!((mu - 0.8).abs() < 1e-12 && (low - 0.8).abs() < 1e-12);
    // No better than the prior: the nominal, the bound one sd below.
    let (mu, low) = f.scales(Some(Friction {
        scale: 0.8,
        sd: 0.1,
    }));
    assert!(
        (mu - 1.0).abs() < 1e-12 && (low - 0.9).abs() < 1e-12,
        "{mu} {low}"
    );
    // In between: shrunk toward the nominal by (sd / 0.1)^2.
    let (mu, low) = f.scales(Some(Friction {
        scale: 0.8,
        sd: 0.05,
    }));
    assert!(
        (mu - 0.85).abs() < 1e-12 && (low - 0.80).abs() < 1e-12,
        "{mu} {low}"
    );
    // Ignored when told to.
    let off = motodyn_control::settings::FrictionUse {
        use_estimate: false,
        ..f
    };
    assert_eq!(
        off.scales(Some(Friction {
            scale: 0.8,
            sd: 0.0
        })),
        (1.0, 1.0)
    );
}

#[test]
fn a_run_that_leaves_the_turn_by_more_than_the_bound_is_a_near_fall() {
    let mut s = Scenario::reference();
    let p = s.load_params().unwrap();
    let cap = ControllerKind::Mpc(MpcSettings::default());
    let r = run_with(&s, &p, ModelKind::S3, &mut cap.build()).unwrap();
    assert!(r.fall_time.is_none() && !r.near_fall && r.held());
    let dev = r.max_roll_deviation.to_degrees();
    println!(
        "MPC: roll leaves the turn by {dev:.2} deg, {:.2} at the end",
        r.end_roll_deviation.to_degrees()
    );
    assert!(dev > 0.1 && dev < 20.0, "{dev}");
    // The same run with a bound below what it reached.
    s.run.max_roll_deviation = (0.5 * dev).to_radians();
    let r = run_with(&s, &p, ModelKind::S3, &mut cap.build()).unwrap();
    assert!(r.fall_time.is_none() && r.near_fall && !r.held());
    let bad = format!(
        "{}\n",
        motodyn_model::scenario::LOWSIDE_TOML
            .replace("h_max = 0.005", "h_max = 0.005\nmax_roll_deviation = -1.0")
    );
    let e = Scenario::from_toml_str(&bad, "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("run.max_roll_deviation"), "{e}");
}
