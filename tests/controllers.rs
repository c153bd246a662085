//! The controller study's summary for any controller: the LQR on plants S3 and S
//! over the whole 10 s reference lowside, and a controller written here, on the
//! public API, summarized and written like the built-in ones.

use motodyn::mpc::{Entry, summarize, write_outputs};
use motodyn_control::closed_loop::run;
use motodyn_control::controller::{Command, Controller, ControllerError, LoopContext, Observation};
use motodyn_control::lqr::Schedule;
use motodyn_control::settings::MpcSettings;
use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_mpc::builtin::ControllerKind;

const FIELDS: [&str; 30] = [
    "plant",
    "controller",
    "prediction_model",
    "cap_nm",
    "fall_time_s",
    "near_fall",
    "max_roll_deviation_deg",
    "slide",
    "slide_time_s",
    "peak_sideslip_deg",
    "end_roll_deviation_deg",
    "peak_abs_phi_deg",
    "peak_abs_sigma_x_rear",
    "peak_abs_alpha_eq_front_deg",
    "brake_impulse_ratio",
    "x1_end_mps",
    "speed_drop_mps",
    "qp_solve_ms",
    "step_ms",
    "qp_iterations",
    "qp_status_counts",
    "fallbacks",
    "clamps",
    "compute_s",
    "nominal",
    "nominal_road_friction",
    "information",
    "estimator",
    "estimate",
    "estimator_step_ms",
];

fn check_fields(v: &serde_json::Value) {
    let obj = v.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    keys.sort();
    let mut want = FIELDS.to_vec();
    want.sort();
    assert_eq!(keys, want);
    for f in [
        "peak_abs_phi_deg",
        "peak_sideslip_deg",
        "peak_abs_sigma_x_rear",
        "peak_abs_alpha_eq_front_deg",
    ] {
        assert!(v[f].as_f64().unwrap().is_finite(), "{f}: {v}");
    }
    assert!(v["x1_end_mps"].as_f64().unwrap() > 20.0, "{v}");
    // What the braking took off: positive, and from no more than the turn's speed.
    let drop = v["speed_drop_mps"].as_f64().unwrap();
    assert!(
        drop > 0.0 && v["x1_end_mps"].as_f64().unwrap() + drop <= 40.0 + 1e-9,
        "{v}"
    );
    assert!(v["compute_s"].as_f64().unwrap() > 0.0, "{v}");
    // The reference has no [controller] section: the controller knew the plant's.
    assert_eq!(v["nominal"], "plant", "{v}");
    assert_eq!(v["nominal_road_friction"], 1.0, "{v}");
    assert_eq!(v["information"], "full_state", "{v}");
    assert_eq!(v["estimator"], "truth", "{v}");
    assert!(v["estimate"].is_null(), "{v}");
    assert!(v["brake_impulse_ratio"].is_number(), "{v}");
    for q in ["median", "p99", "max"] {
        assert!(v["step_ms"][q].as_f64().unwrap() >= 0.0, "{v}");
    }
}

#[test]
fn lqr_runs_ten_seconds_on_s3_and_s_with_every_summary_field() {
    let s = Scenario::reference();
    for plant in [ModelKind::S3, ModelKind::S] {
        let kind = ControllerKind::Lqr(MpcSettings::default(), Schedule::Fixed);
        let r = run(&s, plant, &mut kind.build()).unwrap();
        assert!((r.samples.last().unwrap().t - 10.0).abs() < 1e-6);
        let sum = summarize(&r, Some("S3"), None);
        let v = serde_json::to_value(&sum).unwrap();
        check_fields(&v);
        assert_eq!(v["controller"], "lqr");
        assert!(v["fall_time_s"].is_null(), "{v}");
        assert!(v["qp_solve_ms"].is_null(), "the LQR has no solver: {v}");
    }
}

/// Brakes at most half of what the rider demands.
struct Half;

impl Controller for Half {
    fn name(&self) -> &str {
        "half"
    }
    fn reset(&mut self, _ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        Ok(())
    }
    fn step(&mut self, obs: &Observation) -> Result<Command, ControllerError> {
        Ok(Command::brake(0.5 * obs.brake_demand))
    }
}

#[test]
fn a_users_controller_is_summarized_and_written_like_the_built_in_ones() {
    let mut s = Scenario::reference();
    s.run.t_end = 7.0;
    let r = run(&s, ModelKind::S3, &mut Half).unwrap();
    let summary = summarize(&r, None, None);
    let v = serde_json::to_value(&summary).unwrap();
    check_fields(&v);
    // Half the brake of a 500 N m peak: well above the 70 N m cap that holds, so
    // the bike falls (after the braking peak at 6 s).
    assert!(v["fall_time_s"].as_f64().unwrap() > 5.5, "{v}");
    let dir = std::env::temp_dir().join(format!("motodyn-half-{}", std::process::id()));
    let files = write_outputs(&s, None, &[Entry { run: r, summary }], &dir).unwrap();
    for f in ["summary.json", "s3_half.csv", "s3_brake.png", "s3_roll.svg"] {
        assert!(files.contains(&dir.join(f)), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(json["controller_settings"].is_null());
    assert_eq!(json["runs"][0]["controller"], "half");
    std::fs::remove_dir_all(&dir).ok();
}
