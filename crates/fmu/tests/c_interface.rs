//! The FMI 2.0 C interface called as a host calls it (the exported functions,
//! raw pointers, a C logger): the plant against the project's integrator,
//! several instances in one process and on threads, the FMU state saved,
//! restored and serialized, and bad input of every kind answered with a status
//! and a logged message. FMPy drives the built archives in
//! `python/tests/test_fmu.py`.

use motodyn_control::closed_loop;
use motodyn_control::settings::MpcSettings;
use motodyn_fmu::ffi::*;
use motodyn_fmu::package::{Contents, Request, contents, stage};
use motodyn_fmu::{ControllerChoice, Instance};
use motodyn_model::scenario::Scenario;
use motodyn_model::simulate::{ConstantInput, Integrator, Settings, simulate};
use motodyn_model::state::*;
use motodyn_model::{ModelKind, Params, S};
use motodyn_mpc::mpc::MpcController;
use nalgebra::SVector;
use std::collections::HashMap;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

const OK: c_int = 0;
const DISCARD: c_int = 2;
const ERROR: c_int = 3;

type Log = Mutex<Vec<(c_int, String)>>;
type HostLogger =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The host's logger. FMI declares it variadic; the FMU passes no variadic
/// arguments (the message is the format, `%` doubled), so a fixed-argument
/// function is called correctly through the variadic pointer on x86-64 and
/// aarch64 (as FMPy's ctypes logger is).
unsafe extern "C" fn logger(
    env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    _category: *const c_char,
    message: *const c_char,
) {
    let log = unsafe { &*env.cast::<Log>() };
    let text = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    log.lock().unwrap().push((status, text));
}

fn callbacks(log: &Log) -> fmi2CallbackFunctions {
    let f: HostLogger = logger;
    fmi2CallbackFunctions {
        // SAFETY: see `logger`.
        logger: Some(unsafe { std::mem::transmute::<HostLogger, fmi2CallbackLogger>(f) }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::from_ref(log).cast_mut().cast(),
    }
}

static STAGED: AtomicUsize = AtomicUsize::new(0);

/// An FMU's resources, staged in a fresh directory.
struct Staged {
    dir: PathBuf,
    contents: Contents,
    vr: HashMap<String, u32>,
}

impl Drop for Staged {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn staged(req: Request) -> Staged {
    let contents = contents(req).expect("contents");
    let dir = std::env::temp_dir().join(format!(
        "motodyn-fmu-test-{}-{}",
        std::process::id(),
        STAGED.fetch_add(1, Ordering::SeqCst)
    ));
    stage(&contents, &dir).expect("stage");
    let c = &contents.config;
    let inst = Instance::new("probe", &c.guid, &dir).expect("instance");
    let vr = inst
        .vars
        .iter()
        .enumerate()
        .map(|(i, v)| (v.name.clone(), i as u32))
        .collect();
    Staged { dir, contents, vr }
}

fn request(model: ModelKind) -> Request {
    Request {
        identifier: "motodyn_test".into(),
        model,
        scenario: None,
        controller: None,
        choice: ControllerChoice::Mpc,
        params: None,
        files: Vec::new(),
    }
}

fn plant() -> Staged {
    staged(request(ModelKind::S))
}

fn scenario_plant(model: ModelKind) -> Staged {
    staged(Request {
        scenario: Some(Scenario::reference()),
        ..request(model)
    })
}

fn controller(model: ModelKind) -> Staged {
    staged(Request {
        scenario: Some(Scenario::reference()),
        controller: Some(MpcSettings::default().to_toml_string().into_bytes()),
        ..request(model)
    })
}

/// One instance, as a host holds it.
struct Fmu<'a> {
    c: fmi2Component,
    log: Box<Log>,
    s: &'a Staged,
}

// SAFETY: the component is used by one thread at a time (each test thread
// owns its instance).
unsafe impl Send for Fmu<'_> {}

impl<'a> Fmu<'a> {
    fn try_new(s: &'a Staged, guid: &str) -> Result<Self, Vec<String>> {
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let cb = callbacks(&log);
        let name = CString::new("test").unwrap();
        let guid = CString::new(guid).unwrap();
        let uri = CString::new(format!("file://{}", s.dir.display())).unwrap();
        let c =
            unsafe { fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), uri.as_ptr(), &cb, 0, 0) };
        if c.is_null() {
            return Err(log.lock().unwrap().iter().map(|m| m.1.clone()).collect());
        }
        Ok(Self { c, log, s })
    }

    fn new(s: &'a Staged) -> Self {
        Self::try_new(s, &s.contents.config.guid).expect("instantiates")
    }

    fn vr(&self, name: &str) -> u32 {
        self.s.vr[name]
    }

    fn last_message(&self) -> String {
        self.log
            .lock()
            .unwrap()
            .last()
            .map(|m| m.1.clone())
            .unwrap_or_default()
    }

    fn set(&self, name: &str, v: f64) -> c_int {
        let vr = [self.vr(name)];
        unsafe { fmi2SetReal(self.c, vr.as_ptr(), 1, &v) }
    }

    fn set_bool(&self, name: &str, v: bool) -> c_int {
        let vr = [self.vr(name)];
        let b = c_int::from(v);
        unsafe { fmi2SetBoolean(self.c, vr.as_ptr(), 1, &b) }
    }

    fn init(&self, reals: &[(&str, f64)]) -> c_int {
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(self.c), OK);
        }
        for (n, v) in reals {
            assert_eq!(self.set(n, *v), OK, "{}", self.last_message());
        }
        unsafe { fmi2ExitInitializationMode(self.c) }
    }

    fn get(&self, names: &[&str]) -> Vec<f64> {
        let vr: Vec<u32> = names.iter().map(|n| self.vr(n)).collect();
        let mut out = vec![0.0; vr.len()];
        let st = unsafe { fmi2GetReal(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        assert_eq!(st, OK, "{}", self.last_message());
        out
    }

    fn get_bool(&self, name: &str) -> bool {
        let vr = [self.vr(name)];
        let mut b = 0;
        assert_eq!(
            unsafe { fmi2GetBoolean(self.c, vr.as_ptr(), 1, &mut b) },
            OK
        );
        b != 0
    }

    fn step(&self, t: f64, h: f64) -> c_int {
        unsafe { fmi2DoStep(self.c, t, h, 1) }
    }
}

impl Drop for Fmu<'_> {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// Every output of the plant: states and pose.
fn plant_outputs() -> Vec<&'static str> {
    STATE_NAMES.iter().chain(&POSE_NAMES).copied().collect()
}

/// `n` steps of `h` from t = 0 with the torques `u(k)`; the outputs after each.
fn run_plant(f: &Fmu, n: usize, h: f64, u: impl Fn(usize) -> [f64; 2]) -> Vec<Vec<f64>> {
    let names = plant_outputs();
    let mut out = Vec::new();
    let mut t = 0.0;
    for k in 0..n {
        let [tau, trw] = u(k);
        assert_eq!(f.set("tau", tau), OK);
        assert_eq!(f.set("Trw", trw), OK);
        assert_eq!(f.step(t, h), OK, "{}", f.last_message());
        t += h;
        out.push(f.get(&names));
    }
    out
}

fn bits(v: &[Vec<f64>]) -> Vec<Vec<u64>> {
    v.iter()
        .map(|r| r.iter().map(|x| x.to_bits()).collect())
        .collect()
}

#[test]
fn the_plant_steps_with_the_project_integrator_bit_for_bit() {
    let s = plant();
    let f = Fmu::new(&s);
    assert_eq!(f.init(&[("start_speed", 30.0), ("start_roll", 0.02)]), OK);
    let fmu = run_plant(&f, 100, 0.01, |_| [0.0, -50.0]);
    // The same: simulate over each communication step from the last state.
    let m = S::new(Params::default()).unwrap();
    let mut x = straight_running(m.params(), 30.0, 0.02);
    let mut pose = [0.0; 3];
    let settings = Settings {
        integrator: Integrator::Dopri5 {
            rtol: 1e-8,
            atol: 1e-8,
            h_max: 0.01,
        },
        t_end: 0.01,
        output_dt: 0.01,
        ..Settings::default()
    };
    let u = ConstantInput(SVector::<f64, NU>::new(0.0, -50.0));
    for row in &fmu {
        let tr = simulate(&m, &x, pose, &u, &settings).unwrap();
        x = *tr.x.last().unwrap();
        pose = *tr.pose.last().unwrap();
        let mine: Vec<f64> = x.iter().copied().chain(pose).collect();
        assert_eq!(bits(&[mine]), bits(std::slice::from_ref(row)));
    }
    // The signals are the model's at the state and input.
    let sig = f.get(&["lambda_r", "alpha_eq_f"]);
    assert!(sig.iter().all(|v| v.is_finite()));
    assert!(!f.get_bool("fallen"));
}

#[test]
fn two_instances_stepped_alternately_equal_each_alone() {
    let s = plant();
    let u1 = |k: usize| [if k < 50 { 2.0 } else { -1.0 }, -40.0];
    let u2 = |_k: usize| [0.0, 20.0];
    let alone = |u: &dyn Fn(usize) -> [f64; 2], roll: f64| {
        let f = Fmu::new(&s);
        assert_eq!(f.init(&[("start_roll", roll)]), OK);
        run_plant(&f, 120, 0.01, u)
    };
    let a1 = alone(&u1, 0.05);
    let a2 = alone(&u2, -0.1);
    let (f1, f2) = (Fmu::new(&s), Fmu::new(&s));
    assert_eq!(f1.init(&[("start_roll", 0.05)]), OK);
    assert_eq!(f2.init(&[("start_roll", -0.1)]), OK);
    let names = plant_outputs();
    let (mut b1, mut b2) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    for k in 0..120 {
        for (f, u, out) in [(&f1, u1(k), &mut b1), (&f2, u2(k), &mut b2)] {
            assert_eq!(f.set("tau", u[0]), OK);
            assert_eq!(f.set("Trw", u[1]), OK);
            assert_eq!(f.step(t, 0.01), OK);
            out.push(f.get(&names));
        }
        t += 0.01;
    }
    assert_eq!(bits(&a1), bits(&b1));
    assert_eq!(bits(&a2), bits(&b2));
    assert_ne!(bits(&b1), bits(&b2));
    // fmi2Reset: back to the start values; the same run again.
    assert_eq!(unsafe { fmi2Reset(f1.c) }, OK);
    assert_eq!(f1.init(&[("start_roll", 0.05)]), OK);
    assert_eq!(bits(&run_plant(&f1, 120, 0.01, u1)), bits(&a1));
}

#[test]
fn instances_on_threads_equal_each_alone() {
    let s = plant();
    let run = |roll: f64| {
        let f = Fmu::new(&s);
        assert_eq!(f.init(&[("start_roll", roll)]), OK);
        run_plant(&f, 100, 0.01, |k| [0.5 * (k as f64 * 0.05).sin(), -30.0])
    };
    let alone: Vec<_> = [0.01, 0.03, -0.02, 0.04].iter().map(|r| run(*r)).collect();
    let threaded: Vec<_> = std::thread::scope(|sc| {
        let hs: Vec<_> = [0.01, 0.03, -0.02, 0.04]
            .iter()
            .map(|r| sc.spawn(move || run(*r)))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (a, b) in alone.iter().zip(&threaded) {
        assert_eq!(bits(a), bits(b));
    }
}

/// Save at 0.5 s, run to 1 s; restore (directly, or through the serialized
/// bytes into a second instance) and run again: the same bits.
#[test]
fn fmu_states_restore_and_deserialize_bit_for_bit() {
    for s in [plant(), scenario_plant(ModelKind::S3)] {
        let free = s.contents.config.kind == motodyn_fmu::FmuKind::Plant;
        let f = Fmu::new(&s);
        assert_eq!(f.init(&[]), OK);
        let names: Vec<&str> = STATE_NAMES.iter().chain(&POSE_NAMES).copied().collect();
        let mut t = 0.0;
        let drive = |f: &Fmu, k: usize| {
            if free {
                assert_eq!(f.set("Trw", -10.0 * k as f64), OK);
            } else {
                assert_eq!(f.set("tau_add", 0.5 * (k as f64 * 0.3).sin()), OK);
            }
        };
        for k in 0..50 {
            drive(&f, k);
            assert_eq!(f.step(t, 0.01), OK);
            t += 0.01;
        }
        let t_saved = t;
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut state) }, OK);
        let mut size = 0usize;
        assert_eq!(
            unsafe { fmi2SerializedFMUstateSize(f.c, state, &mut size) },
            OK
        );
        let mut bytes = vec![0 as c_char; size];
        assert_eq!(
            unsafe { fmi2SerializeFMUstate(f.c, state, bytes.as_mut_ptr(), size) },
            OK
        );
        let tail = |f: &Fmu, mut t: f64| {
            let mut out = Vec::new();
            for k in 50..100 {
                drive(f, k);
                assert_eq!(f.step(t, 0.01), OK);
                t += 0.01;
                out.push(f.get(&names));
            }
            out
        };
        let first = tail(&f, t);
        assert_eq!(unsafe { fmi2SetFMUstate(f.c, state) }, OK);
        let again = tail(&f, t_saved);
        assert_eq!(bits(&first), bits(&again));
        // Into another instance, through the bytes.
        let g = Fmu::new(&s);
        assert_eq!(g.init(&[]), OK);
        let mut other: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            unsafe { fmi2DeSerializeFMUstate(g.c, bytes.as_ptr(), size, &mut other) },
            OK
        );
        assert_eq!(unsafe { fmi2SetFMUstate(g.c, other) }, OK);
        let third = tail(&g, t_saved);
        assert_eq!(bits(&first), bits(&third));
        // Garbage is refused.
        let junk = [7 as c_char; 40];
        let mut none: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            unsafe { fmi2DeSerializeFMUstate(g.c, junk.as_ptr(), 40, &mut none) },
            ERROR
        );
        assert!(
            g.last_message().contains("not one of this FMU"),
            "{}",
            g.last_message()
        );
        unsafe {
            assert_eq!(fmi2FreeFMUstate(f.c, &mut state), OK);
            assert_eq!(fmi2FreeFMUstate(g.c, &mut other), OK);
        }
        assert!(state.is_null());
    }
}

/// The scenario plant FMU and the MPC FMU of `scn`, wired as `motodyn mpc`
/// wires them: the closed loop's samples bit for bit.
fn fmu_pair_equals_closed_loop(scn: Scenario, model: ModelKind) {
    let truth = scn.load_params().unwrap();
    let nominal = scn.nominal_params(&truth).unwrap();
    let mut mpc = MpcController::new(MpcSettings::default());
    let reference = closed_loop::run_believing(
        &scn,
        &truth,
        &nominal,
        model,
        &mut mpc,
        motodyn_control::estimator::Knowledge::FullState,
    )
    .unwrap();
    let with = |controller: Option<Vec<u8>>| {
        staged(Request {
            scenario: Some(scn.clone()),
            controller,
            ..request(model)
        })
    };
    let (ps, cs) = (
        with(None),
        with(Some(MpcSettings::default().to_toml_string().into_bytes())),
    );
    let (p, c) = (Fmu::new(&ps), Fmu::new(&cs));
    assert_eq!(p.init(&[]), OK);
    assert_eq!(c.init(&[]), OK);
    let h = c.get(&["period"])[0];
    assert_eq!(h, reference.period);
    let seen: Vec<&str> = STATE_NAMES
        .iter()
        .copied()
        .chain(["rider_int_phi", "trw_demand", "tau_rider"])
        .collect();
    let mut t = 0.0;
    let n = (scn.run.t_end / h).round() as usize;
    let mut samples = Vec::new();
    for _ in 0..n {
        let v = p.get(&seen);
        for (name, value) in seen.iter().zip(&v) {
            assert_eq!(c.set(name, *value), OK);
        }
        let cmd = c.get(&["trw_cmd", "tau_add"]);
        assert_eq!(p.set("trw_cmd", cmd[0]), OK);
        assert_eq!(p.set("tau_add", cmd[1]), OK);
        assert_eq!(
            p.set_bool("trw_cmd_active", c.get_bool("trw_cmd_active")),
            OK
        );
        samples.push((t, p.get(&["phi", "Trw", "trw_demand", "tau"])));
        assert_eq!(c.step(t, h), OK);
        assert_eq!(p.step(t, h), OK, "{}", p.last_message());
        t += h;
    }
    assert_eq!(samples.len() + 1, reference.samples.len());
    for ((t, s), r) in samples.iter().zip(&reference.samples) {
        assert_eq!(t.to_bits(), r.t.to_bits());
        let want = [r.x[PHI], r.trw_applied, r.trw_demand, r.tau];
        assert_eq!(
            bits(std::slice::from_ref(s)),
            bits(&[want.to_vec()]),
            "at t = {t}: {s:?} against {want:?}"
        );
    }
    assert!(!p.get_bool("fallen"));
}

#[test]
fn the_fmu_pair_is_the_closed_loop_bit_for_bit() {
    fmu_pair_equals_closed_loop(Scenario::reference(), ModelKind::S3);
}

/// A controller that believes the road grips 10 % more than it does (its
/// believed turn is then not the plant's: reading `period` before the inputs
/// are set once computed the first command from the believed turn's state, the
/// inputs' start values, and the loops parted at 5.01 s).
#[test]
fn the_fmu_pair_is_the_closed_loop_with_a_belief() {
    let mut scn = Scenario::reference();
    scn.controller = Some(toml::from_str("params = \"bonci2017\"\nroad_friction = 1.1\n").unwrap());
    fmu_pair_equals_closed_loop(scn, ModelKind::S);
}

#[test]
fn a_fall_ends_the_step_with_discard_and_no_step_follows() {
    let s = scenario_plant(ModelKind::S3);
    let f = Fmu::new(&s);
    assert_eq!(f.init(&[]), OK);
    // The rider alone falls in the reference lowside (6.055 s on S3).
    let mut t = 0.0;
    let status = loop {
        let st = f.step(t, 0.01);
        if st != OK {
            break st;
        }
        t += 0.01;
        assert!(t < 10.0, "no fall");
    };
    assert_eq!(status, DISCARD);
    assert!(f.last_message().contains("fell"), "{}", f.last_message());
    assert!(f.get_bool("fallen"));
    let mut last = 0.0;
    assert_eq!(unsafe { fmi2GetRealStatus(f.c, 2, &mut last) }, OK);
    assert!(last > t && last < t + 0.01, "{last}");
    assert!((last - 6.055).abs() < 0.01, "fell at {last}");
    assert!(f.get(&["phi"])[0].abs() >= 89f64.to_radians() - 1e-9);
    let mut terminated = 0;
    assert_eq!(unsafe { fmi2GetBooleanStatus(f.c, 3, &mut terminated) }, OK);
    assert_eq!(terminated, 1);
    assert_eq!(f.step(last, 0.01), ERROR);
    assert!(
        f.last_message().contains("no step after a fall"),
        "{}",
        f.last_message()
    );
}

#[test]
fn bad_input_is_an_error_with_a_logged_message() {
    let s = plant();
    // A wrong GUID.
    let e = Fmu::try_new(&s, "{00000000-0000-0000-0000-000000000000}")
        .err()
        .unwrap();
    assert!(
        e.iter()
            .any(|m| m.contains("GUID") && m.contains("not this FMU's")),
        "{e:?}"
    );
    let f = Fmu::new(&s);
    // A wrong value reference, and the wrong type.
    let mut v = 0.0;
    assert_eq!(unsafe { fmi2GetReal(f.c, &9999, 1, &mut v) }, ERROR);
    assert!(
        f.last_message().contains("value reference 9999"),
        "{}",
        f.last_message()
    );
    let mut b = 0;
    assert_eq!(
        unsafe { fmi2GetBoolean(f.c, &f.vr("tau"), 1, &mut b) },
        ERROR
    );
    assert!(
        f.last_message().contains("not a Boolean"),
        "{}",
        f.last_message()
    );
    // An output is not set.
    assert_eq!(f.set("phi", 0.1), ERROR);
    assert!(
        f.last_message().contains("cannot be set"),
        "{}",
        f.last_message()
    );
    // Outputs before initialization.
    assert_eq!(unsafe { fmi2GetReal(f.c, &f.vr("phi"), 1, &mut v) }, ERROR);
    assert!(
        f.last_message()
            .contains("after fmi2ExitInitializationMode")
    );
    // NaN and out-of-range inputs are refused, the value kept.
    assert_eq!(f.set("tau", f64::NAN), ERROR);
    assert!(
        f.last_message().contains("not a finite number"),
        "{}",
        f.last_message()
    );
    assert_eq!(f.set("Trw", 1e9), ERROR);
    assert!(f.last_message().contains("outside"), "{}", f.last_message());
    // A missing parameter file.
    let name = CString::new("missing.toml").unwrap();
    let p = name.as_ptr();
    unsafe {
        assert_eq!(fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(f.c), OK);
        assert_eq!(fmi2SetString(f.c, &f.vr("params_file"), 1, &p), OK);
        assert_eq!(fmi2ExitInitializationMode(f.c), ERROR);
    }
    assert!(
        f.last_message().contains("missing.toml") && f.last_message().contains("could not be read"),
        "{}",
        f.last_message()
    );
    // A good instance: a negative step, a communication point not its time,
    // a parameter after initialization.
    let g = Fmu::new(&s);
    assert_eq!(g.init(&[]), OK);
    assert_eq!(g.step(0.0, -0.01), ERROR);
    assert!(
        g.last_message().contains("must be finite and positive"),
        "{}",
        g.last_message()
    );
    assert_eq!(g.step(0.5, 0.01), ERROR);
    assert!(
        g.last_message().contains("is not the FMU's time"),
        "{}",
        g.last_message()
    );
    assert_eq!(g.set("start_speed", 20.0), ERROR);
    assert!(
        g.last_message().contains("is fixed"),
        "{}",
        g.last_message()
    );
    // The plant falls at low speed with a large roll; no step after the fall.
    let h = Fmu::new(&s);
    assert_eq!(h.init(&[("start_speed", 3.0), ("start_roll", 0.6)]), OK);
    let mut t = 0.0;
    let st = loop {
        let st = h.step(t, 0.1);
        if st != OK || t > 20.0 {
            break st;
        }
        t += 0.1;
    };
    assert_eq!(st, DISCARD, "{}", h.last_message());
    assert!(h.get_bool("fallen"));
    assert_eq!(h.step(t + 0.1, 0.1), ERROR);
    assert!(h.last_message().contains("no step after a fall"));
    // What is not supported says so.
    assert_eq!(
        unsafe {
            fmi2GetDirectionalDerivative(
                g.c,
                std::ptr::null(),
                0,
                std::ptr::null(),
                0,
                std::ptr::null(),
                std::ptr::null_mut(),
            )
        },
        ERROR
    );
    assert!(g.last_message().contains("not supported"));
    assert_eq!(unsafe { fmi2SetTime(g.c, 1.0) }, ERROR);
    assert!(g.last_message().contains("co-simulation only"));
    assert_eq!(unsafe { fmi2CancelStep(g.c) }, ERROR);
    // A null component is an error, not a crash.
    assert_eq!(
        unsafe { fmi2DoStep(std::ptr::null_mut(), 0.0, 0.01, 1) },
        ERROR
    );
}

#[test]
fn a_missing_resource_or_wrong_type_fails_instantiation_with_a_message() {
    let s = scenario_plant(ModelKind::S);
    std::fs::remove_file(s.dir.join("scenario.toml")).unwrap();
    let e = Fmu::try_new(&s, &s.contents.config.guid).err().unwrap();
    assert!(
        e.iter()
            .any(|m| m.contains("scenario.toml") && m.contains("could not be read")),
        "{e:?}"
    );
    let s = plant();
    let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let guid = CString::new(s.contents.config.guid.clone()).unwrap();
    let uri = CString::new(format!("file://{}", s.dir.display())).unwrap();
    // Model exchange is refused.
    let c = unsafe { fmi2Instantiate(c"me".as_ptr(), 0, guid.as_ptr(), uri.as_ptr(), &cb, 0, 0) };
    assert!(c.is_null());
    assert!(
        log.lock()
            .unwrap()
            .iter()
            .any(|m| m.1.contains("co-simulation only"))
    );
    // A resource location that is not a file URI.
    let bad = CString::new("http://example.invalid/resources").unwrap();
    let c = unsafe { fmi2Instantiate(c"web".as_ptr(), 1, guid.as_ptr(), bad.as_ptr(), &cb, 0, 0) };
    assert!(c.is_null());
    assert!(
        log.lock()
            .unwrap()
            .iter()
            .any(|m| m.1.contains("not a file: URI"))
    );
}

#[test]
fn the_controller_fmu_has_no_state_to_save() {
    let s = controller(ModelKind::S3);
    let f = Fmu::new(&s);
    assert_eq!(f.init(&[]), OK);
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut state) }, ERROR);
    assert!(f.last_message().contains("canGetAndSetFMUstate = false"));
    // At the believed trim with no brake demand the MPC passes the rider's
    // demand through: no brake, almost no steering.
    let cmd = f.get(&["trw_cmd", "tau_add"]);
    assert!(cmd[0] <= 0.0 && cmd[1].abs() < 1.0, "{cmd:?}");
}
