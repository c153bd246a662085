//! The `motodyn` Python module: a thin layer over the Rust crates. numpy arrays in
//! and out; dicts with the keys of the JSON files the command line writes; the
//! Rust error's message in a `ValueError` (bad input) or a `RuntimeError` (a run
//! that fails). The GIL is released while Rust computes, except while a Python
//! controller is called.

use motodyn_analysis::table::Table;
use motodyn_control::closed_loop as cl;
use motodyn_control::controller::{Command, Controller, ControllerError, LoopContext, Observation};
use motodyn_control::ekf::Ekf;
use motodyn_control::estimator::{Estimate, Estimator, Friction, Knowledge};
use motodyn_control::lqr::Schedule;
use motodyn_control::sensing::{Reading, Value};
use motodyn_control::settings::{EstimatorKind, MpcSettings};
use motodyn_core::campaign::Campaign;
use motodyn_core::campaign::runner::Row;
use motodyn_linearize::trim::TurnTrim;
use motodyn_model::models::AnyModel;
use motodyn_model::scenario::Scenario;
use motodyn_model::simulate::{ConstantInput, Settings, simulate as sim};
use motodyn_model::{Model, ModelKind, Params};
use motodyn_mpc::builtin::ControllerKind;
use nalgebra::SVector;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;

fn bad(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn failed(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// A Rust value as Python objects, through its JSON form (the files' keys).
fn to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(failed)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Python objects as a Rust value, through JSON; serde's message (unknown key,
/// missing field, wrong type) in a `ValueError`.
fn from_py<T: serde::de::DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let text: String = obj
        .py()
        .import("json")?
        .call_method1("dumps", (obj,))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| bad(format!("{what}: {e}")))
}

fn kind(model: &str) -> PyResult<ModelKind> {
    model.parse().map_err(bad)
}

/// A parameter set (`params/bonci2017.toml`'s keys), validated.
#[pyclass(name = "Params", module = "motodyn", from_py_object)]
#[derive(Clone)]
struct PyParams {
    inner: Params,
}

#[pymethods]
impl PyParams {
    /// The default set, or a TOML parameter file.
    #[staticmethod]
    #[pyo3(signature = (path=None))]
    fn load(path: Option<PathBuf>) -> PyResult<Self> {
        let inner = match path {
            Some(p) => Params::load(p).map_err(bad)?,
            None => default_params().clone(),
        };
        Ok(Self { inner })
    }

    /// From a dict with the file's keys (all required, unknown keys rejected).
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner: Params = from_py(d, "params")?;
        inner.validate().map_err(bad)?;
        Ok(Self { inner })
    }

    /// The set as a dict with the file's keys.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Params(mr={}, mf={}, zr={}, zf={})",
            self.inner.mass.mr, self.inner.mass.mf, self.inner.loads.zr, self.inner.loads.zf
        )
    }
}

/// The default parameter set, parsed once (parsing it costs more than a
/// right-hand side).
fn default_params() -> &'static Params {
    static DEFAULT: std::sync::OnceLock<Params> = std::sync::OnceLock::new();
    DEFAULT.get_or_init(Params::default)
}

fn params_of(p: Option<PyRef<'_, PyParams>>) -> Params {
    p.map_or_else(|| default_params().clone(), |p| p.inner.clone())
}

/// `dx/dt = f(x, u)` of a model: "s", "s3", "s2" (13 states, inputs [tau, Trw]),
/// "s1" (8 states, input [tau], speed `x1`), "sharp1971" (S1's states on Sharp's own
/// parameters, `params` unused), "benchmark" (4 states, speed `x1`).
#[pyfunction]
#[pyo3(signature = (model, state, input, params=None, x1=None))]
fn rhs<'py>(
    py: Python<'py>,
    model: &str,
    state: Vec<f64>,
    input: Vec<f64>,
    params: Option<PyRef<'_, PyParams>>,
    x1: Option<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m = AnyModel::new(kind(model)?, params_of(params), x1).map_err(bad)?;
    let dx = py.detach(|| m.rhs_checked(&state, &input)).map_err(bad)?;
    Ok(dx.into_pyarray(py))
}

type Jac = (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>);

fn jac_of<M: Model<N, U>, const N: usize, const U: usize>(
    m: &M,
    x: &[f64],
    u: &[f64],
) -> Result<Jac, String> {
    // The sizes first (from_column_slice would panic on a short slice), then
    // the Jacobians, each entry finite or an error naming it.
    m.rhs_checked(x, u).map_err(|e| e.to_string())?;
    let j = m
        .jacobians_checked(
            &SVector::from_column_slice(x),
            &SVector::from_column_slice(u),
        )
        .map_err(|e| e.to_string())?;
    let rows = |a: &dyn Fn(usize, usize) -> f64, r: usize, c: usize| {
        (0..r).map(|i| (0..c).map(|k| a(i, k)).collect()).collect()
    };
    Ok((
        j.f.iter().copied().collect(),
        rows(&|i, k| j.a[(i, k)], N, N),
        rows(&|i, k| j.b[(i, k)], N, U),
    ))
}

/// `(f, A, B)` at a state and input: the exact Jacobians (automatic
/// differentiation; by blocks for S).
#[pyfunction]
#[pyo3(signature = (model, state, input, params=None, x1=None))]
#[allow(clippy::type_complexity)]
fn jacobians<'py>(
    py: Python<'py>,
    model: &str,
    state: Vec<f64>,
    input: Vec<f64>,
    params: Option<PyRef<'_, PyParams>>,
    x1: Option<f64>,
) -> PyResult<(
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
)> {
    let m = AnyModel::new(kind(model)?, params_of(params), x1).map_err(bad)?;
    let (f, a, b) = py
        .detach(|| match &m {
            AnyModel::S(s) => jac_of(s, &state, &input),
            AnyModel::S3(s) => jac_of(s, &state, &input),
            AnyModel::S2(s) => jac_of(s, &state, &input),
            AnyModel::S1(s) => jac_of(s, &state, &input),
            AnyModel::Sharp1971(s) => jac_of(s, &state, &input),
            AnyModel::Benchmark(s) => jac_of(s, &state, &input),
        })
        .map_err(bad)?;
    Ok((
        f.into_pyarray(py),
        PyArray2::from_vec2(py, &a).map_err(failed)?,
        PyArray2::from_vec2(py, &b).map_err(failed)?,
    ))
}

fn trim_dict<'py>(py: Python<'py>, t: &TurnTrim) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("model", t.model)?;
    for (k, v) in [
        ("speed", t.speed),
        ("roll", t.roll),
        ("delta", t.delta),
        ("y1", t.y1),
        ("psid", t.psid),
        ("tau", t.tau),
        ("yr", t.yr),
        ("yf", t.yf),
        ("residual", t.residual),
    ] {
        d.set_item(k, v)?;
    }
    d.set_item(
        "state",
        t.x.iter().copied().collect::<Vec<f64>>().into_pyarray(py),
    )?;
    d.set_item(
        "input",
        t.u.iter().copied().collect::<Vec<f64>>().into_pyarray(py),
    )?;
    Ok(d)
}

/// The steady turn of "s", "s3" or "s2" at `speed` (m/s) and `roll` (rad), on the
/// branch connected to straight running.
#[pyfunction]
#[pyo3(signature = (model, speed, roll, params=None))]
fn trim<'py>(
    py: Python<'py>,
    model: &str,
    speed: f64,
    roll: f64,
    params: Option<PyRef<'_, PyParams>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (k, p) = (kind(model)?, params_of(params));
    let t = py
        .detach(|| motodyn_core::lowside::trim(k, &p, speed, roll))
        .map_err(bad)?;
    trim_dict(py, &t)
}

/// The modes over `speeds` (m/s) at `roll` (rad), as `modes.json`.
#[pyfunction]
#[pyo3(signature = (model, speeds, roll=0.0, params=None))]
fn modes<'py>(
    py: Python<'py>,
    model: &str,
    speeds: Vec<f64>,
    roll: f64,
    params: Option<PyRef<'_, PyParams>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (k, p) = (kind(model)?, params_of(params));
    if speeds.is_empty() || speeds.iter().any(|v| !v.is_finite()) {
        return Err(bad("speeds: give at least one speed, each finite (m/s)"));
    }
    let sweep = py
        .detach(|| motodyn_core::modes::run(k, p, &speeds, roll, |_, _| {}))
        .map_err(failed)?;
    to_py(py, &motodyn_core::modes::modes_json(&sweep))
}

fn table_dict<'py>(py: Python<'py>, t: &Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for c in &t.columns {
        d.set_item(&c.name, c.values.clone().into_pyarray(py))?;
    }
    Ok(d)
}

/// Simulate with constant inputs from `state` for `t_end` s; a dict of arrays
/// keyed by the CSV's column names (without units), and `outcome`.
#[pyfunction]
#[pyo3(signature = (model, state, t_end, tau=0.0, trw=0.0, params=None, x1=None, dt=0.01, tol=1e-8, fall_deg=89.0))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    model: &str,
    state: Vec<f64>,
    t_end: f64,
    tau: f64,
    trw: f64,
    params: Option<PyRef<'_, PyParams>>,
    x1: Option<f64>,
    dt: f64,
    tol: f64,
    fall_deg: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let m = AnyModel::new(kind(model)?, params_of(params), x1).map_err(bad)?;
    let settings = motodyn_core::sim::settings(motodyn_core::sim::dopri5(tol), t_end, dt, fall_deg)
        .map_err(bad)?;
    fn go<M: Model<N, U>, const N: usize, const U: usize>(
        m: &M,
        x: &[f64],
        u: &[f64],
        s: &Settings,
    ) -> Result<(Table, String), String> {
        if x.len() != N || u.len() != U {
            return Err(format!(
                "{} needs {N} states and {U} inputs, got {} and {}",
                m.name(),
                x.len(),
                u.len()
            ));
        }
        let x0 = SVector::<f64, N>::from_column_slice(x);
        let u0 = SVector::<f64, U>::from_column_slice(u);
        m.rhs_checked(x, u).map_err(|e| e.to_string())?;
        let tr = sim(m, &x0, [0.0; 3], &ConstantInput(u0), s).map_err(|e| e.to_string())?;
        Ok((Table::from_trajectory(m, &tr), format!("{:?}", tr.outcome)))
    }
    let (table, outcome) = py
        .detach(|| match &m {
            AnyModel::S(s) => go(s, &state, &[tau, trw], &settings),
            AnyModel::S3(s) => go(s, &state, &[tau, trw], &settings),
            AnyModel::S2(s) => go(s, &state, &[tau, trw], &settings),
            AnyModel::S1(s) => go(s, &state, &[tau], &settings),
            AnyModel::Sharp1971(s) => go(s, &state, &[tau], &settings),
            AnyModel::Benchmark(s) => go(s, &state, &[0.0, tau], &settings),
        })
        .map_err(failed)?;
    let d = table_dict(py, &table)?;
    d.set_item("outcome", outcome)?;
    Ok(d)
}

fn scenario_of(path: Option<PathBuf>) -> PyResult<Scenario> {
    match path {
        Some(p) => Scenario::load(p).map_err(bad),
        None => Ok(Scenario::reference()),
    }
}

/// The lowside of a scenario file (the reference if None) for its models (or
/// these): `summary` (as `summary.json`) and `series` (per model, arrays by column).
#[pyfunction]
#[pyo3(signature = (scenario=None, models=None))]
fn lowside<'py>(
    py: Python<'py>,
    scenario: Option<PathBuf>,
    models: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut s = scenario_of(scenario)?;
    if let Some(ms) = models {
        s.models = ms.iter().map(|m| kind(m)).collect::<PyResult<_>>()?;
        s.validate().map_err(bad)?;
    }
    let result = py
        .detach(|| motodyn_core::lowside::run(&s, |_| {}))
        .map_err(failed)?;
    let d = PyDict::new(py);
    d.set_item("summary", to_py(py, &result.summary())?)?;
    let series = PyDict::new(py);
    for r in &result.runs {
        series.set_item(r.summary.model.as_str(), table_dict(py, &r.table)?)?;
    }
    d.set_item("series", series)?;
    Ok(d)
}

/// What the loop tells a Python controller or estimator before a run: plant,
/// period, the believed trim, the nominal parameters, the scenario, the
/// actuator limits and the sensors' specifications (None with ideal sensors).
fn context_dict<'py>(py: Python<'py>, ctx: &LoopContext<'_>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("plant", format!("{:?}", ctx.plant))?;
    d.set_item("period", ctx.period)?;
    d.set_item("trim", trim_dict(py, ctx.trim)?)?;
    d.set_item("params", to_py(py, ctx.params)?)?;
    d.set_item("scenario", to_py(py, ctx.scenario)?)?;
    d.set_item("actuators", to_py(py, &ctx.actuators())?)?;
    match ctx.sensors {
        Some(s) => d.set_item("sensors", to_py(py, s)?)?,
        None => d.set_item("sensors", py.None())?,
    }
    Ok(d)
}

/// `obj.reset(context)` for a Python controller or estimator.
fn py_reset(obj: &Py<PyAny>, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
    Python::attach(|py| -> PyResult<()> {
        obj.call_method1(py, "reset", (context_dict(py, ctx)?,))?;
        Ok(())
    })
    .map_err(py_err)
}

/// Sensor readings as a list of dicts: `t`, `sensor` ("imu", "wheels",
/// "steer"), the values, and the applied `trw` and `tau_add`.
fn readings_list<'py>(py: Python<'py>, readings: &[Reading]) -> PyResult<Bound<'py, PyList>> {
    let meas = PyList::empty(py);
    for r in readings {
        let m = PyDict::new(py);
        m.set_item("t", r.t)?;
        m.set_item("trw", r.trw)?;
        m.set_item("tau_add", r.tau_add)?;
        match r.value {
            Value::Imu { gyro, accel } => {
                m.set_item("sensor", "imu")?;
                m.set_item("gyro", gyro.to_vec())?;
                m.set_item("accel", accel.to_vec())?;
            }
            Value::Wheels { rear, front } => {
                m.set_item("sensor", "wheels")?;
                m.set_item("rear", rear)?;
                m.set_item("front", front)?;
            }
            Value::Steer { delta } => {
                m.set_item("sensor", "steer")?;
                m.set_item("delta", delta)?;
            }
        }
        meas.append(m)?;
    }
    Ok(meas)
}

/// An estimator written in Python: `reset(context)` and `update(t, readings) ->
/// {"state": 13 numbers, "rider_integrator": float, "sd": 13 numbers (optional),
/// "friction": float (optional), "friction_sd": float (optional)}`.
struct PyEstimator {
    obj: Py<PyAny>,
    name: String,
}

impl Estimator for PyEstimator {
    fn name(&self) -> &str {
        &self.name
    }
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        py_reset(&self.obj, ctx)
    }
    fn update(&mut self, t: f64, readings: &[Reading]) -> Result<Estimate, ControllerError> {
        Python::attach(|py| -> PyResult<Estimate> {
            let r = self
                .obj
                .call_method1(py, "update", (t, readings_list(py, readings)?))?;
            let d = r.bind(py).cast::<PyDict>().map_err(|_| {
                bad("update must return a dict with \"state\" (13 numbers) and \"rider_integrator\"")
            })?;
            let vec13 = |key: &str| -> PyResult<Option<SVector<f64, 13>>> {
                match d.get_item(key)? {
                    None => Ok(None),
                    Some(v) if v.is_none() => Ok(None),
                    Some(v) => {
                        let v: Vec<f64> = v
                            .extract()
                            .map_err(|_| bad(format!("update: \"{key}\" must be 13 numbers")))?;
                        if v.len() != 13 {
                            return Err(bad(format!(
                                "update: \"{key}\" must be 13 numbers, got {}",
                                v.len()
                            )));
                        }
                        Ok(Some(SVector::from_column_slice(&v)))
                    }
                }
            };
            let num = |key: &str| -> PyResult<Option<f64>> {
                match d.get_item(key)? {
                    None => Ok(None),
                    Some(v) if v.is_none() => Ok(None),
                    Some(v) => Ok(Some(
                        v.extract()
                            .map_err(|_| bad(format!("update: \"{key}\" must be a number")))?,
                    )),
                }
            };
            let x = vec13("state")?.ok_or_else(|| bad("update: the dict has no \"state\""))?;
            let mut e = Estimate::exact(x, num("rider_integrator")?.unwrap_or(0.0));
            if let Some(sd) = vec13("sd")? {
                e.sd = sd;
            }
            if let Some(scale) = num("friction")? {
                e.friction = Some(Friction {
                    scale,
                    sd: num("friction_sd")?.unwrap_or(0.0),
                });
            }
            Ok(e)
        })
        .map_err(py_err)
    }
}

/// A controller written in Python: `reset(context)` and `step(observation) ->
/// (trw, tau_add)`; `trw` None lets the rider's demand through.
struct PyController {
    obj: Py<PyAny>,
    name: String,
    period: Option<f64>,
}

fn py_err(e: PyErr) -> ControllerError {
    Python::attach(|py| {
        let tb = e
            .traceback(py)
            .and_then(|t| t.format().ok())
            .unwrap_or_default();
        format!(
            "{e}{}",
            if tb.is_empty() {
                String::new()
            } else {
                format!("\n{tb}")
            }
        )
        .into()
    })
}

impl Controller for PyController {
    fn name(&self) -> &str {
        &self.name
    }
    fn period(&self) -> Option<f64> {
        self.period
    }
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        py_reset(&self.obj, ctx)
    }
    fn step(&mut self, obs: &Observation) -> Result<Command, ControllerError> {
        Python::attach(|py| -> PyResult<Command> {
            let d = PyDict::new(py);
            d.set_item("t", obs.t)?;
            let e = &obs.estimate;
            let arr = |v: &nalgebra::SVector<f64, 13>| v.iter().copied().collect::<Vec<f64>>();
            // "state" and "rider_integrator": what the controller knows (the
            // estimate; the truth with the full state).
            d.set_item("state", arr(&e.x).into_pyarray(py))?;
            d.set_item("rider_integrator", e.rider_integrator)?;
            d.set_item("brake_demand", obs.brake_demand)?;
            d.set_item("tau_rider", obs.tau_rider)?;
            let est = PyDict::new(py);
            est.set_item("state", arr(&e.x).into_pyarray(py))?;
            est.set_item("sd", arr(&e.sd).into_pyarray(py))?;
            est.set_item("rider_integrator", e.rider_integrator)?;
            est.set_item("friction", e.friction.map(|f| f.scale))?;
            est.set_item("friction_sd", e.friction.map(|f| f.sd))?;
            d.set_item("estimate", est)?;
            let meas = readings_list(py, obs.readings)?;
            d.set_item("measurement", meas)?;
            let r = self.obj.call_method1(py, "step", (d,))?;
            let (trw, tau_add): (Option<f64>, f64) = r.extract(py).map_err(|_| {
                PyValueError::new_err(
                    "step must return (trw, tau_add): trw a float or None, tau_add a float",
                )
            })?;
            Ok(Command {
                trw,
                tau_add,
                solver: None,
            })
        })
        .map_err(py_err)
    }
}

/// The controller of a `closed_loop` call, and its (prediction model, cap) for the
/// summary.
type Built = (
    Box<dyn Controller + Send>,
    Option<&'static str>,
    Option<f64>,
);

fn build_controller(c: &Bound<'_, PyAny>, settings: &MpcSettings) -> PyResult<Built> {
    let pred = motodyn_core::mpc::model_name(settings.mpc.prediction_model);
    if let Ok(name) = c.extract::<String>() {
        return Ok(match name.as_str() {
            "rider" => (ControllerKind::Rider.build(), None, None),
            "mpc" => (
                ControllerKind::Mpc(settings.clone()).build(),
                Some(pred),
                None,
            ),
            "lqr" => (
                ControllerKind::Lqr(settings.clone(), Schedule::Fixed).build(),
                Some(pred),
                None,
            ),
            "lqr_scheduled" => (
                ControllerKind::Lqr(settings.clone(), Schedule::EveryStep).build(),
                Some(pred),
                None,
            ),
            other => {
                return Err(bad(format!(
                    "controller `{other}`: use \"rider\", \"mpc\", \"lqr\", \"lqr_scheduled\", (\"fixed_cap\", N m) or an object with reset and step"
                )));
            }
        });
    }
    if let Ok(t) = c.cast::<PyTuple>()
        && t.len() == 2
        && t.get_item(0)?
            .extract::<String>()
            .is_ok_and(|s| s == "fixed_cap")
    {
        let cap: f64 = t
            .get_item(1)?
            .extract()
            .map_err(|_| bad("(\"fixed_cap\", cap): cap must be a number (N m)"))?;
        if !(cap.is_finite() && cap > 0.0) {
            return Err(bad(format!(
                "fixed_cap: cap must be finite and positive, got {cap}"
            )));
        }
        return Ok((ControllerKind::FixedCap(cap).build(), None, Some(cap)));
    }
    if c.hasattr("reset")? && c.hasattr("step")? {
        let name = match c.getattr("name") {
            Ok(n) => n.extract::<String>().unwrap_or_else(|_| "python".into()),
            Err(_) => c.get_type().name()?.to_string(),
        };
        let period = match c.getattr("period") {
            Ok(p) if !p.is_none() => Some(
                p.extract::<f64>()
                    .map_err(|_| bad("controller.period must be a number (s)"))?,
            ),
            _ => None,
        };
        return Ok((
            Box::new(PyController {
                obj: c.clone().unbind(),
                name,
                period,
            }),
            None,
            None,
        ));
    }
    Err(bad(
        "controller: a name, (\"fixed_cap\", N m), or an object with reset(context) and step(observation)",
    ))
}

/// One closed-loop run in a scenario (the reference if None) on plant "s", "s3"
/// or "s2": `summary` (the run's entry of `summary.json`) and `series` (arrays).
/// The scenario's `[controller]` and `[sensors]` sections apply. `estimator`:
/// None (the settings' `[estimator]` for "mpc" and "lqr", else the full state),
/// "truth", "ekf" (the settings' tuning), or an object with `reset(context)`
/// and `update(t, readings)`.
#[pyfunction]
#[pyo3(signature = (controller, plant="s", scenario=None, settings=None, estimator=None))]
fn closed_loop<'py>(
    py: Python<'py>,
    controller: &Bound<'py, PyAny>,
    plant: &str,
    scenario: Option<PathBuf>,
    settings: Option<PathBuf>,
    estimator: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = scenario_of(scenario)?;
    let k = kind(plant)?;
    let mpc = match settings {
        Some(p) => MpcSettings::load(p).map_err(bad)?,
        None => MpcSettings::default(),
    };
    let (mut ctrl, pred, cap) = build_controller(controller, &mpc)?;
    let ekf = || -> Box<dyn Estimator + Send> {
        let mut e = mpc.estimator.clone();
        e.kind = EstimatorKind::Ekf;
        Box::new(Ekf::new(e))
    };
    let mut est: Option<Box<dyn Estimator + Send>> = match estimator {
        None => match controller.extract::<String>().as_deref() {
            Ok("mpc" | "lqr" | "lqr_scheduled") => ControllerKind::Mpc(mpc.clone()).estimator(),
            _ => None,
        },
        Some(e) => match e.extract::<String>().as_deref() {
            Ok("truth") => None,
            Ok("ekf") => Some(ekf()),
            Ok(other) => {
                return Err(bad(format!(
                    "estimator `{other}`: use \"truth\", \"ekf\" or an object with reset and update"
                )));
            }
            Err(_) if e.hasattr("reset")? && e.hasattr("update")? => {
                let name = match e.getattr("name") {
                    Ok(n) => n.extract::<String>().unwrap_or_else(|_| "python".into()),
                    Err(_) => e.get_type().name()?.to_string(),
                };
                Some(Box::new(PyEstimator {
                    obj: e.clone().unbind(),
                    name,
                }))
            }
            Err(_) => {
                return Err(bad(
                    "estimator: \"truth\", \"ekf\" or an object with reset(context) and update(t, readings)",
                ));
            }
        },
    };
    let truth = s.load_params().map_err(bad)?;
    let nominal = s.nominal_params(&truth).map_err(bad)?;
    let run = py
        .detach(|| {
            let knowledge = match est.as_mut() {
                Some(e) => Knowledge::Estimated(e),
                None => Knowledge::FullState,
            };
            cl::run_believing(&s, &truth, &nominal, k, &mut ctrl, knowledge)
        })
        .map_err(|e| match e {
            motodyn_control::ControlError::InvalidSetting { .. } => bad(e),
            _ => failed(e),
        })?;
    let d = PyDict::new(py);
    d.set_item(
        "summary",
        to_py(py, &motodyn_core::mpc::summarize(&run, pred, cap))?,
    )?;
    d.set_item(
        "series",
        table_dict(py, &motodyn_core::mpc::run_table(&run))?,
    )?;
    Ok(d)
}

fn campaign(path: PathBuf) -> PyResult<Campaign> {
    Campaign::load(path).map_err(bad)
}

/// The cases of a campaign file: `[{"case": k, "values": {path: value}, "runs": n}]`,
/// `n` the runs (rows) of a case: plants x controllers.
#[pyfunction]
fn campaign_cases<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyList>> {
    let c = campaign(path)?;
    let out = PyList::empty(py);
    let axes = c.axis_paths();
    for (k, case) in c.cases.iter().enumerate() {
        let d = PyDict::new(py);
        d.set_item("case", k)?;
        let v = PyDict::new(py);
        for (a, x) in axes.iter().zip(case) {
            v.set_item(*a, *x)?;
        }
        d.set_item("values", v)?;
        d.set_item("runs", c.file.plants.len() * c.controllers.len())?;
        out.append(d)?;
    }
    Ok(out)
}

/// The rows of case `index` of a campaign file (every plant x controller), as in
/// `results.jsonl`. Any scheduler can map this over the cases.
#[pyfunction]
fn run_case<'py>(
    py: Python<'py>,
    path: PathBuf,
    index: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let c = campaign(path)?;
    // Any object, so that a negative or huge integer is this ValueError and
    // not pyo3's OverflowError.
    let Some(index) = index.extract::<usize>().ok().filter(|&i| i < c.cases.len()) else {
        return Err(bad(format!(
            "case {index}: the campaign has {} cases (0 to {})",
            c.cases.len(),
            c.cases.len().saturating_sub(1)
        )));
    };
    let rows = py
        .detach(|| motodyn_core::campaign::runner::run_case(&c, index))
        .map_err(failed)?;
    to_py(py, &rows)
}

/// Write rows (as `run_case` returns them) into `results.csv` exactly as
/// `motodyn campaign` writes it (ordered by case, plant and controller).
#[pyfunction]
fn write_results_csv(path: PathBuf, rows: &Bound<'_, PyAny>, out: PathBuf) -> PyResult<()> {
    let c = campaign(path)?;
    let mut rows: Vec<Row> = from_py(rows, "rows")?;
    motodyn_core::campaign::runner::sort_rows(&c, &mut rows);
    motodyn_core::campaign::report::write_csv(&c, &rows, &out).map_err(failed)
}

/// Open `out` for a campaign as `motodyn campaign` does (the same rules: a new or
/// empty directory, or with `resume` one that holds this campaign unchanged; the
/// marker `campaign.json`; `results.jsonl` started, or cleaned of a line cut short)
/// and return the rows already in its `results.jsonl` (with `resume`). A scheduler
/// then appends each finished row to `results.jsonl` as one JSON line.
#[pyfunction]
#[pyo3(signature = (path, out, resume=false))]
fn campaign_open<'py>(
    py: Python<'py>,
    path: PathBuf,
    out: PathBuf,
    resume: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let c = campaign(path)?;
    let rows = motodyn_core::campaign::runner::prepare_out(&c, &out, resume).map_err(bad)?;
    to_py(py, &rows)
}

/// Write what `motodyn campaign` writes at its end from `rows` (every row of the
/// campaign, in any order): `results.csv`, `summary.json`, `summary.txt`, the maps
/// and `report.html` into `out`.
#[pyfunction]
fn campaign_finish(path: PathBuf, out: PathBuf, rows: &Bound<'_, PyAny>) -> PyResult<()> {
    let c = campaign(path)?;
    let mut rows: Vec<Row> = from_py(rows, "rows")?;
    motodyn_core::campaign::runner::sort_rows(&c, &mut rows);
    motodyn_core::campaign::report::write_all(&c, &rows, &out).map_err(failed)?;
    Ok(())
}

/// motodyn: motorcycle dynamics for active-safety controller design, from Python.
#[pymodule]
fn motodyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyParams>()?;
    m.add_function(wrap_pyfunction!(rhs, m)?)?;
    m.add_function(wrap_pyfunction!(jacobians, m)?)?;
    m.add_function(wrap_pyfunction!(trim, m)?)?;
    m.add_function(wrap_pyfunction!(modes, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(lowside, m)?)?;
    m.add_function(wrap_pyfunction!(closed_loop, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_cases, m)?)?;
    m.add_function(wrap_pyfunction!(run_case, m)?)?;
    m.add_function(wrap_pyfunction!(write_results_csv, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_open, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_finish, m)?)?;
    Ok(())
}
