//! Bad input gets a typed error naming what and where, never a panic.

use motodyn_model::models::AnyModel;
use motodyn_model::params::{BONCI2017_TOML, Params};
use motodyn_model::simulate::{ConstantInput, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{Model, ModelError, ModelKind, S};
use nalgebra::SVector;

fn with_line(key: &str, value: &str) -> String {
    // Replace `key = ...` inside the default file.
    let mut out = String::new();
    let mut done = false;
    for line in BONCI2017_TOML.lines() {
        if !done && line.trim_start().starts_with(&format!("{key} =")) {
            out.push_str(&format!("{key} = {value}\n"));
            done = true;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(done, "key {key} not in the default file");
    out
}

fn invalid(key: &str, value: &str) -> (&'static str, f64, &'static str) {
    match Params::from_toml_str(&with_line(key, value), "test").map_err(ModelError::into_root) {
        Err(ModelError::InvalidParam { field, value, rule }) => (field, value, rule),
        other => panic!("{key} = {value}: expected InvalidParam, got {other:?}"),
    }
}

#[test]
fn default_files_are_valid_and_round_trip() {
    let p = Params::default();
    let back = Params::from_toml_str(&p.to_toml_string(), "round trip").unwrap();
    assert_eq!(p, back);
    let q = Params::paper_load();
    assert_eq!(q.loads.zr, q.loads.zf);
    assert_ne!(p.loads.zr, q.loads.zr);
}

#[test]
fn non_finite_numbers_are_rejected() {
    for (key, v) in [
        ("mr", "nan"),
        ("h", "inf"),
        ("c_alpha", "-inf"),
        ("zf", "nan"),
    ] {
        let (field, _, rule) = invalid(key, v);
        assert!(field.ends_with(key), "{field}");
        assert!(rule.contains("finite"));
    }
}

#[test]
fn non_positive_masses_and_inertias_are_rejected() {
    for key in [
        "mr",
        "mf",
        "irx",
        "iry",
        "irz",
        "ifx",
        "ify",
        "ifz",
        "iry_wheel",
        "ify_wheel",
    ] {
        let (field, value, rule) = invalid(key, "-1.0");
        assert_eq!(field, format!("mass.{key}"));
        assert_eq!(value, -1.0);
        assert!(rule.contains("positive"));
    }
    let (field, ..) = invalid("mf", "0.0");
    assert_eq!(field, "mass.mf");
}

#[test]
fn non_positive_lengths_radii_and_stiffnesses_are_rejected() {
    for key in ["b", "h", "l", "rr", "rf", "t"] {
        let (field, ..) = invalid(key, "0.0");
        assert_eq!(field, format!("geometry.{key}"));
    }
    // a must also stay consistent with l cos(eps) + t
    let (field, _, rule) = invalid("a", "-0.9485");
    assert_eq!(field, "geometry.a");
    assert!(rule.contains("positive"));
    let (field, _, rule) = invalid("a", "0.99");
    assert_eq!(field, "geometry.a");
    assert!(rule.contains("l cos(eps) + t"));
    for key in ["c_alpha", "c_phi", "relax_y", "relax_x"] {
        let (field, ..) = invalid(key, "-5.0");
        assert_eq!(
            field,
            format!("rear_tyre.{key}"),
            "the first occurrence is the rear tyre"
        );
    }
    for key in ["bx", "cx", "dx", "cy", "dy", "v_min"] {
        let (field, ..) = invalid(key, "0.0");
        assert_eq!(field, format!("magic_formula.{key}"));
    }
    for key in ["ex", "ey"] {
        let (field, _, rule) = invalid(key, "1.5");
        assert_eq!(field, format!("magic_formula.{key}"));
        assert!(rule.contains("<= 1"));
    }
    let (field, ..) = invalid("g", "0.0");
    assert_eq!(field, "loads.g");
    let (field, ..) = invalid("damper", "-1.0");
    assert_eq!(field, "steering.damper");
    let (field, ..) = invalid("zr", "10.0");
    assert_eq!(field, "loads.zr");
}

#[test]
fn an_inertia_tensor_that_is_not_positive_definite_is_rejected() {
    let (field, value, rule) = invalid("crxz", "30.0");
    assert_eq!(field, "mass.crxz");
    assert_eq!(value, 30.0);
    assert!(rule.contains("positive definite"));
}

#[test]
fn caster_outside_zero_to_half_pi_is_rejected() {
    for v in ["0.0", "-0.2", "1.5708", "2.0"] {
        let (field, _, rule) = invalid("eps", v);
        assert_eq!(field, "geometry.eps");
        assert!(rule.contains("(0, pi/2)"));
    }
}

#[test]
fn unknown_and_missing_keys_are_rejected_with_the_key_named() {
    let typo = BONCI2017_TOML.replace("irx = 31.184", "irxx = 31.184");
    match Params::from_toml_str(&typo, "typo.toml") {
        Err(ModelError::Parse { path, message }) => {
            assert_eq!(path, "typo.toml");
            assert!(message.contains("irxx"), "{message}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
    let extra = format!("{BONCI2017_TOML}\n[extra]\nx = 1\n");
    assert!(matches!(
        Params::from_toml_str(&extra, "x"),
        Err(ModelError::Parse { .. })
    ));
    let missing = BONCI2017_TOML.replace("h = 0.6157", "");
    match Params::from_toml_str(&missing, "m") {
        Err(ModelError::Parse { message, .. }) => assert!(message.contains("h"), "{message}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        Params::load("/nonexistent/params.toml"),
        Err(ModelError::Io { .. })
    ));
}

#[test]
fn nan_state_gives_the_typed_error() {
    let s = S::new(Params::default()).unwrap();
    let mut x = [0.0; NX];
    x[X1] = 20.0;
    x[PSID] = f64::NAN;
    match s.rhs_checked(&x, &[0.0, 0.0]) {
        Err(ModelError::NonFiniteState { model, state, .. }) => {
            assert_eq!(model, "S");
            assert!(state.contains("psid"));
        }
        other => panic!("{other:?}"),
    }
    match s.rhs_checked(&x[..5], &[0.0, 0.0]) {
        Err(ModelError::Dimension {
            what,
            expected,
            got,
        }) => assert_eq!((what, expected, got), ("state", 13, 5)),
        other => panic!("{other:?}"),
    }
    x[PSID] = 0.0;
    assert!(matches!(
        s.rhs_checked(&x, &[f64::INFINITY, 0.0]),
        Err(ModelError::NonFiniteInput { input: "tau", .. })
    ));
    // In a simulation: the initial state is checked, and the run names the model.
    let mut x0 = SVector::<f64, NX>::from_column_slice(&x);
    x0[YF] = f64::NAN;
    match simulate(
        &s,
        &x0,
        [0.0; 3],
        &ConstantInput(SVector::<f64, NU>::zeros()),
        &Settings::default(),
    ) {
        Err(ModelError::NonFiniteState {
            model, state, time, ..
        }) => {
            assert_eq!((model, time), ("S", 0.0));
            assert!(state.contains("Yf"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_diverging_input_stops_the_run_with_an_error_naming_state_and_time() {
    let s = S::new(Params::default()).unwrap();
    let mut x0 = SVector::<f64, NX>::zeros();
    x0[X1] = 20.0;
    x0[THRD] = 20.0 / 0.3048;
    x0[THFD] = 20.0 / 0.3048;
    // An input that becomes NaN at t = 0.5 s.
    let law = motodyn_model::simulate::FnInput(|t: f64, _x: &SVector<f64, NX>| {
        SVector::<f64, NU>::new(if t > 0.5 { f64::NAN } else { 0.0 }, 0.0)
    });
    let settings = Settings {
        integrator: motodyn_model::simulate::Integrator::Rk4 { h: 1e-3 },
        t_end: 1.0,
        ..Settings::default()
    };
    match simulate(&s, &x0, [0.0; 3], &law, &settings) {
        Err(ModelError::NonFiniteState { model, time, .. }) => {
            assert_eq!(model, "S");
            assert!((time - 0.501).abs() < 2e-3, "{time}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn unknown_model_names_are_rejected() {
    match "s4".parse::<ModelKind>() {
        Err(ModelError::UnknownModel { name }) => assert_eq!(name, "s4"),
        other => panic!("{other:?}"),
    }
    assert_eq!("S3".parse::<ModelKind>().unwrap(), ModelKind::S3);
    assert!(matches!(
        AnyModel::new(ModelKind::S1, Params::default(), None),
        Err(ModelError::InvalidSetting { field: "x1", .. })
    ));
    assert!(matches!(
        AnyModel::new(ModelKind::S1, Params::default(), Some(-3.0)),
        Err(ModelError::InvalidSetting { field: "x1", .. })
    ));
}

#[test]
fn bad_settings_are_rejected() {
    let s = S::new(Params::default()).unwrap();
    let x0 = SVector::<f64, NX>::zeros();
    let st = Settings {
        t_end: -1.0,
        ..Settings::default()
    };
    assert!(matches!(
        simulate(
            &s,
            &x0,
            [0.0; 3],
            &ConstantInput(SVector::<f64, NU>::zeros()),
            &st
        ),
        Err(ModelError::InvalidSetting { field: "t_end", .. })
    ));
}

mod scenario_files {
    use motodyn_model::ModelError;
    use motodyn_model::scenario::{LOWSIDE_TOML, Scenario};

    fn parse(text: &str) -> Result<Scenario, ModelError> {
        Scenario::from_toml_str(text, "test.toml", None)
    }

    fn replaced(from: &str, to: &str) -> String {
        assert!(LOWSIDE_TOML.contains(from), "{from}");
        LOWSIDE_TOML.replacen(from, to, 1)
    }

    fn invalid_field(text: &str) -> &'static str {
        match parse(text).map_err(ModelError::into_root) {
            Err(ModelError::InvalidScenario { field, .. }) => field,
            other => panic!("expected InvalidScenario, got {other:?}"),
        }
    }

    #[test]
    fn shipped_scenarios_round_trip() {
        let s = Scenario::reference();
        assert_eq!(parse(&s.to_toml_string()).unwrap(), s);
        let p = Scenario::paper_load();
        assert_eq!(parse(&p.to_toml_string()).unwrap(), p);
    }

    #[test]
    fn a_typo_or_unknown_key_is_named_with_its_line() {
        let e = parse(&replaced("k_phi = 77.52", "k_ph = 77.52")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("test.toml") && msg.contains("k_ph"), "{msg}");
        assert!(msg.contains("line"), "{msg}");
        let e = parse(&replaced("[run]", "[run]\nsolver = \"rk4\"")).unwrap_err();
        assert!(e.to_string().contains("solver"), "{e}");
        let e = parse(&replaced("h_max = 0.005", "")).unwrap_err();
        assert!(e.to_string().contains("h_max"), "{e}");
        let e = parse(&replaced("tau_add_max = 30.0", "tau_add_mx = 30.0")).unwrap_err();
        assert!(e.to_string().contains("tau_add_mx"), "{e}");
    }

    #[test]
    fn the_actuators_section_is_optional_with_the_documented_limits() {
        let a = LOWSIDE_TOML.find("\n[actuators]\n").unwrap();
        let b = LOWSIDE_TOML.find("\n[run]\n").unwrap();
        let without = format!("{}{}", &LOWSIDE_TOML[..a], &LOWSIDE_TOML[b..]);
        let s = parse(&without).unwrap();
        assert_eq!(s.actuators, Scenario::reference().actuators);
        assert_eq!(
            (s.actuators.tau_add_max, s.actuators.tau_add_rate_max),
            (30.0, 500.0)
        );
    }

    #[test]
    fn bad_values_name_the_field() {
        assert_eq!(
            invalid_field(&replaced("speed = 40.0", "speed = -40.0")),
            "turn.speed"
        );
        assert_eq!(
            invalid_field(&replaced("roll = -0.6981317007977318", "roll = -40.0")),
            "turn.roll"
        );
        assert_eq!(
            invalid_field(&replaced(
                "times = [5.0, 6.0, 6.5]",
                "times = [5.0, 6.5, 6.0]"
            )),
            "brake.times"
        );
        assert_eq!(
            invalid_field(&replaced("times = [5.0, 6.0, 6.5]", "times = [5.0, 6.0]")),
            "brake.times"
        );
        assert_eq!(
            invalid_field(&replaced("lock_guard_rate = 1.0", "lock_guard_rate = 0.0")),
            "brake.lock_guard_rate"
        );
        assert_eq!(
            invalid_field(&replaced("stiffness = 5000.0", "stiffness = -1.0")),
            "steering_lock.stiffness"
        );
        assert_eq!(
            invalid_field(&replaced("tau_add_max = 30.0", "tau_add_max = -30.0")),
            "actuators.tau_add_max"
        );
        assert_eq!(
            invalid_field(&replaced(
                "tau_add_rate_max = 500.0",
                "tau_add_rate_max = 0.0"
            )),
            "actuators.tau_add_rate_max"
        );
        assert_eq!(
            invalid_field(&replaced("angle = 0.6108652381980153", "angle = 35.0")),
            "steering_lock.angle"
        );
        assert_eq!(
            invalid_field(&replaced("rtol = 1e-9", "rtol = 0.0")),
            "run.rtol"
        );
        for bad in ["-0.1", "0.0", "2.0", "nan"] {
            assert_eq!(
                invalid_field(&replaced(
                    "rtol = 1e-9",
                    &format!("rtol = 1e-9\nmax_sideslip = {bad}")
                )),
                "run.max_sideslip",
                "{bad}"
            );
        }
        assert_eq!(
            invalid_field(&replaced(
                "report_angles = [1.0471975511965976",
                "report_angles = [2.0"
            )),
            "run.report_angles"
        );
        assert_eq!(
            invalid_field(&replaced("k_int = 14.14", "k_int = nan")),
            "rider.k_int"
        );
        assert_eq!(
            invalid_field(&replaced(
                r#"models = ["s2", "s3", "s"]"#,
                r#"models = ["s1"]"#
            )),
            "models"
        );
        assert_eq!(
            invalid_field(&replaced(r#"models = ["s2", "s3", "s"]"#, "models = []")),
            "models"
        );
        let e = parse(&replaced(
            r#"models = ["s2", "s3", "s"]"#,
            r#"models = ["s4"]"#,
        ))
        .unwrap_err();
        assert!(e.to_string().contains("s4"), "{e}");
    }

    #[test]
    fn a_missing_parameter_file_is_an_io_error_naming_it() {
        let s = parse(&replaced(
            r#"params = "bonci2017""#,
            r#"params = "no-such-file.toml""#,
        ))
        .unwrap();
        match s.load_params() {
            Err(ModelError::Io { path, .. }) => assert!(path.contains("no-such-file.toml")),
            other => panic!("{other:?}"),
        }
        match Scenario::load("no/such/scenario.toml") {
            Err(ModelError::ScenarioIo { path, .. }) => assert!(path.contains("scenario.toml")),
            other => panic!("{other:?}"),
        }
    }
}
