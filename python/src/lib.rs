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

/// A validated parameter set of the motorcycle models.
///
/// Its keys are those of `params/bonci2017.toml` (sections `mass`, `geometry`,
/// `loads`, `steering`, `rear_tyre`, `front_tyre`, `magic_formula`), SI units
/// and radians. There is no constructor: make one with `Params.load()` (the
/// default set or a TOML file) or `Params.from_dict(d)`, and pass it as the
/// `params` argument of `rhs`, `jacobians`, `trim`, `modes` and `simulate`.
///
/// Example:
///
///     >>> import motodyn
///     >>> p = motodyn.Params.load()
///     >>> d = p.to_dict()
///     >>> d["mass"]["mr"] = 200.0
///     >>> q = motodyn.Params.from_dict(d)
///     >>> q.to_dict()["mass"]["mr"]
///     200.0
#[pyclass(name = "Params", module = "motodyn", from_py_object)]
#[derive(Clone)]
struct PyParams {
    inner: Params,
}

#[pymethods]
impl PyParams {
    /// The default parameter set, or the one of a TOML parameter file.
    ///
    /// Args:
    ///     path: a TOML file with the keys of `params/bonci2017.toml` (str or
    ///         path-like); None (the default) for the default set.
    ///
    /// Returns:
    ///     Params: the validated set.
    ///
    /// Raises:
    ///     ValueError: the file cannot be read or parsed, has an unknown or missing
    ///         key, or a value that breaks its rule (the message names the file and
    ///         the field).
    ///
    /// Example:
    ///
    ///     >>> import motodyn
    ///     >>> p = motodyn.Params.load()
    ///     >>> q = motodyn.Params.load("params/bonci2017.toml")
    ///     >>> p.to_dict() == q.to_dict()
    ///     True
    #[staticmethod]
    #[pyo3(signature = (path=None))]
    fn load(path: Option<PathBuf>) -> PyResult<Self> {
        let inner = match path {
            Some(p) => Params::load(p).map_err(bad)?,
            None => default_params().clone(),
        };
        Ok(Self { inner })
    }

    /// A parameter set from a dict with the file's keys.
    ///
    /// Args:
    ///     d: a dict shaped as `Params.to_dict()` returns it (nested by section,
    ///         SI units, radians). Every key is required; unknown keys are rejected.
    ///
    /// Returns:
    ///     Params: the validated set.
    ///
    /// Raises:
    ///     ValueError: an unknown, missing or mistyped key, or a value that breaks
    ///         its rule (the message names the field, e.g. `mass.mf`).
    ///     TypeError: `d` holds something that is not JSON-serializable.
    ///
    /// Example:
    ///
    ///     >>> import motodyn
    ///     >>> d = motodyn.Params.load().to_dict()
    ///     >>> d["mass"]["mr"] = 200.0
    ///     >>> motodyn.Params.from_dict(d).to_dict()["mass"]["mr"]
    ///     200.0
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner: Params = from_py(d, "params")?;
        inner.validate().map_err(bad)?;
        Ok(Self { inner })
    }

    /// The set as a dict with the file's keys.
    ///
    /// Returns:
    ///     dict[str, Any]: a new dict (changing it does not change the set), nested
    ///     by section as in `params/bonci2017.toml`: `d["mass"]["mr"]` and the like.
    ///
    /// Example:
    ///
    ///     >>> import motodyn
    ///     >>> d = motodyn.Params.load().to_dict()
    ///     >>> "mass" in d and "geometry" in d
    ///     True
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

/// The right-hand side dx/dt = f(x, u) of a model at a state and an input.
///
/// Models, their states and inputs (SI units, radians):
///
///     "s", "s3", "s2": 13 states [phi, delta, x1, y1, psid, phid, deltad,
///         thrd, thfd, Xr, Xf, Yr, Yf] (rad, rad, m/s, m/s, rad/s x 5, N x 4),
///         inputs [tau, Trw] (steering torque, rear wheel torque; N m, Trw < 0
///         brakes).
///     "s1": 8 states [phi, delta, y1, psid, phid, deltad, Yr, Yf], input
///         [tau], at the constant speed `x1` (required).
///     "sharp1971": S1's states on Sharp's own 1971 parameters (`params`
///         unused), input [tau], speed `x1` (required).
///     "benchmark": the benchmark bicycle, 4 states [phi, delta, phid, deltad],
///         inputs [T_phi, T_delta] (N m), speed `x1` (required).
///
/// Args:
///     model: the model's name (case-insensitive).
///     state: the state, a 1-D sequence or array of floats of the model's size.
///     input: the input, a 1-D sequence or array of floats of the model's size.
///     params: a parameter set; None for the default one.
///     x1: the constant forward speed (m/s) of "s1", "sharp1971", "benchmark".
///
/// Returns:
///     numpy.ndarray: dx/dt, float64, the shape of `state`.
///
/// Raises:
///     ValueError: an unknown model, a state or input of the wrong length, a
///         non-finite value, a missing `x1`.
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import numpy as np, motodyn
///     >>> t = motodyn.trim("s", 40.0, np.radians(-40))
///     >>> dx = motodyn.rhs("s", t["state"], t["input"])
///     >>> dx.shape
///     (13,)
///     >>> bool(abs(dx[4]) < 1e-8 and abs(dx[5]) < 1e-8)  # a steady turn
///     True
///     >>> motodyn.rhs("s1", np.zeros(8), [0.0], x1=20.0).shape
///     (8,)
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

/// The right-hand side and its exact Jacobians at a state and an input.
///
/// Automatic differentiation (by blocks for S), no finite differences.
///
/// Args:
///     model: "s", "s3", "s2", "s1", "sharp1971" or "benchmark" (see `rhs`).
///     state: the state, a 1-D sequence or array of floats of the model's size.
///     input: the input, a 1-D sequence or array of floats of the model's size.
///     params: a parameter set; None for the default one.
///     x1: the constant forward speed (m/s) of "s1", "sharp1971", "benchmark".
///
/// Returns:
///     tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]: `(f, A, B)`, float64:
///     f = dx/dt (n,), A = df/dx (n, n), B = df/du (n, m), with n states and m
///     inputs.
///
/// Raises:
///     ValueError: as `rhs`, and a Jacobian entry that is not finite.
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import numpy as np, motodyn
///     >>> t = motodyn.trim("s", 40.0, np.radians(-40))
///     >>> f, A, B = motodyn.jacobians("s", t["state"], t["input"])
///     >>> f.shape, A.shape, B.shape
///     ((13,), (13, 13), (13, 2))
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

/// The steady turn of "s", "s3" or "s2" at a speed and a roll angle.
///
/// The branch of solutions connected to straight running.
///
/// Args:
///     model: "s", "s3" or "s2".
///     speed: the forward speed x1 (m/s).
///     roll: the roll angle phi (rad; < 0 leans left, a left turn).
///     params: a parameter set; None for the default one.
///
/// Returns:
///     dict[str, Any]: `model` (str, e.g. "S"), `speed` (m/s), `roll`, `delta`
///     (rad), `y1` (m/s), `psid` (rad/s), `tau` (N m), `yr`, `yf` (N),
///     `residual` (largest |residual|), all floats, and `state` (13,) and
///     `input` (2,) as float64 arrays (`input` is [tau, 0]).
///
/// Raises:
///     ValueError: an unknown model or one without a trim ("s1", "benchmark"),
///         or no such turn (e.g. too much roll for the speed).
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import numpy as np, motodyn
///     >>> t = motodyn.trim("s", 40.0, np.radians(-40))
///     >>> t["model"], t["state"].shape, t["input"].shape
///     ('S', (13,), (2,))
///     >>> bool(t["residual"] < 1e-9)
///     True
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

/// The modes (eigenvalues of the linearized model) over a sweep of speeds.
///
/// Args:
///     model: "s", "s3", "s2", "s1", "sharp1971" or "benchmark".
///     speeds: the forward speeds (m/s), at least one, each finite.
///     roll: the roll angle (rad) of the steady turn at each speed; 0.0 is
///         straight running.
///     params: a parameter set; None for the default one.
///
/// Returns:
///     dict[str, Any]: as `modes.json` of `motodyn modes`: `model` (str),
///     `state_names`, `points` (one per speed: `speed`, `roll`, `eigenvalues`,
///     each a dict with `re`, `im`, `mode` (e.g. "wobble", "weave"), `track`,
///     `freq_hz`, `damping_ratio`) and `critical_speeds` (`mode`, `speed`,
///     `freq_hz`, `destabilizing`).
///
/// Raises:
///     ValueError: an unknown model, no speeds or a non-finite one.
///     RuntimeError: the sweep fails (e.g. no trim at a speed).
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import motodyn
///     >>> m = motodyn.modes("s1", [10.0, 20.0])
///     >>> m["model"], len(m["points"])
///     ('S1', 2)
///     >>> sharp = motodyn.modes("sharp1971", [58.0, 59.0])
///     >>> [max(e["re"] for e in p["eigenvalues"] if e["mode"] == "wobble") < 0
///     ...  for p in sharp["points"]]
///     [True, False]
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

/// Simulate a model with constant inputs from a state for `t_end` seconds.
///
/// Integrated with adaptive Dormand-Prince (steps of at most 0.02 s); the run
/// stops early if |phi| reaches `fall_deg`.
///
/// Args:
///     model: "s", "s3", "s2", "s1", "sharp1971" or "benchmark" (see `rhs`).
///     state: the initial state, a 1-D sequence or array of the model's size.
///     t_end: the end time (s).
///     tau: the steering torque (N m); for "benchmark" the steer torque T_delta.
///     trw: the rear wheel torque (N m, < 0 brakes) of "s", "s3", "s2"
///         (unused by the others).
///     params: a parameter set; None for the default one.
///     x1: the constant forward speed (m/s) of "s1", "sharp1971", "benchmark".
///     dt: the output step (s).
///     tol: the integrator's relative and absolute tolerance.
///     fall_deg: the fall angle (degrees) at which the run ends.
///
/// Returns:
///     dict[str, Any]: float64 arrays keyed by the column names of the CSV that
///     `motodyn simulate` writes, without units: `t` (s), the model's states
///     (`phi`, `delta`, ...), the pose, the inputs and the signals (`lambda_r`,
///     ...); and `outcome` (str): "Completed", or "Fell { t: ... }" and the like.
///
/// Raises:
///     ValueError: an unknown model, a missing `x1`, `t_end` or `dt` not finite
///         and positive, more than 1e6 output samples.
///     RuntimeError: a state of the wrong size or not finite, or a simulation
///         that fails (diverges, step size collapse).
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import numpy as np, motodyn
///     >>> t = motodyn.trim("s", 40.0, np.radians(-40))
///     >>> sim = motodyn.simulate("s", t["state"], 1.0, tau=t["input"][0], dt=0.1)
///     >>> sim["outcome"], sim["t"].shape
///     ('Completed', (11,))
///     >>> "phi" in sim and "lambda_r" in sim
///     True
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

/// The lowside of a scenario: its rider brakes hard in the turn, no controller added.
///
/// Args:
///     scenario: a scenario file (str or path-like); None for the reference
///         `scenarios/lowside.toml`.
///     models: the models to run ("s", "s3", "s2"), instead of the scenario's.
///
/// Returns:
///     dict[str, Any]: `summary` (as `summary.json` of `motodyn lowside`:
///     `scenario`, `description`, `runs` with one dict per model: `model`,
///     `trim`, `fall_time_s` (None without a fall), ...) and `series` (per model
///     name, e.g. "S", a dict of float64 arrays keyed by column name).
///
/// Raises:
///     ValueError: a scenario file that cannot be read or is invalid, an
///         unknown model.
///     RuntimeError: a run that fails.
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import motodyn
///     >>> r = motodyn.lowside(models=["s"])
///     >>> [run["model"] for run in r["summary"]["runs"]]
///     ['S']
///     >>> r["series"]["S"]["phi"].shape == r["series"]["S"]["t"].shape
///     True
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

/// The physical limit of a scenario on one plant, by optimal control
/// (docs/OPTIMAL.md): the most speed any controller with the loop's authority
/// could take off without a fall or a near fall, with full knowledge, solved
/// from the best constant cap's run and the MPC's (`motodyn optimal`).
///
/// Args:
///     scenario: a scenario file (str or path-like); the reference lowside if None.
///     plant: "s3" or "s".
///     settings: the MPC's settings file beside it (scenarios/mpc.toml's if None).
///     substeps: Runge-Kutta steps per control period in the transcription.
///     max_iter: IPOPT's iteration limit per solve.
///
/// Returns:
///     A dict: `limit` (its speed drop and bound in m/s, the replay's speed
///     drop, brake ratio and verdict, the solver's status, iterations, KKT
///     residual, largest violation, time, which start won, and every start),
///     `runs` (one summary per run: the limit's replay, the best cap, the MPC)
///     and `series` (per run's controller label, float64 arrays by column).
///
/// Raises:
///     ValueError: a scenario or settings file that cannot be read or is
///         invalid, a plant other than s or s3, substeps of 0.
///     RuntimeError: no steady turn, no solver (IPOPT is not installed), no
///         start solved (the message names the scenario and the solver's status).
///
/// Example:
///
///     >>> import motodyn
///     >>> r = motodyn.optimal("short.toml", plant="s3")
///     >>> r["limit"]["speed_drop_mps"] >= r["runs"][1]["speed_drop_mps"] - 1e-3
///     True
#[pyfunction]
#[pyo3(signature = (scenario=None, plant="s3", settings=None, substeps=None, max_iter=3000))]
fn optimal<'py>(
    py: Python<'py>,
    scenario: Option<PathBuf>,
    plant: &str,
    settings: Option<PathBuf>,
    substeps: Option<usize>,
    max_iter: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let s = scenario_of(scenario)?;
    let k = kind(plant)?;
    if !matches!(k, ModelKind::S3 | ModelKind::S) {
        return Err(bad(format!("plant must be \"s3\" or \"s\", got {plant:?}")));
    }
    let settings = match settings {
        Some(p) => motodyn_control::settings::MpcSettings::load(p).map_err(bad)?,
        None => motodyn_control::settings::MpcSettings::default(),
    };
    let mut opts = motodyn_core::optimal::OptimalOptions {
        max_iter,
        ..Default::default()
    };
    if let Some(n) = substeps {
        if n == 0 {
            return Err(bad("substeps must be at least 1"));
        }
        opts.substeps = n;
    }
    let (limit, entries) = py
        .detach(|| motodyn_core::optimal::study(&s, k, &settings, &opts))
        .map_err(failed)?;
    let d = PyDict::new(py);
    d.set_item("limit", to_py(py, &limit)?)?;
    let runs: Vec<&motodyn_core::mpc::RunSummary> = entries.iter().map(|e| &e.summary).collect();
    d.set_item("runs", to_py(py, &runs)?)?;
    let series = PyDict::new(py);
    for e in &entries {
        let t = motodyn_core::mpc::run_table(&e.run);
        series.set_item(motodyn_core::mpc::label(&e.summary), table_dict(py, &t)?)?;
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

/// One closed-loop run of a controller in a scenario on plant "s", "s3" or "s2".
///
/// The scenario's `[controller]` and `[sensors]` sections apply. The loop holds
/// every controller to the same rules: the brake never above the rider's demand,
/// |tau_add| and its rate bounded (the scenario's `[actuators]`), clamps counted.
///
/// Args:
///     controller: "rider" (no controller), "mpc", "lqr", "lqr_scheduled",
///         ("fixed_cap", cap) with the cap in N m, or an object with
///         `reset(context)` and `step(observation) -> (trw, tau_add)`: `trw`
///         the rear wheel torque (N m, None lets the rider's demand through),
///         `tau_add` the added steering torque (N m). Optional attributes:
///         `name` (str, for the summary) and `period` (s). `context` is a dict:
///         `plant`, `period`, `trim`, `params`, `scenario`, `actuators`,
///         `sensors` (None with ideal sensors); `observation` is a dict: `t`,
///         `state` (13,), `rider_integrator`, `brake_demand` (N m, <= 0),
///         `tau_rider` (None with sensors), `estimate` and `measurement`.
///     plant: "s", "s3" or "s2".
///     scenario: a scenario file (str or path-like); None for the reference
///         `scenarios/lowside.toml`.
///     settings: a controller settings file (e.g. `scenarios/mpc.toml`); None
///         for the built-in defaults.
///     estimator: None (the settings' `[estimator]` for "mpc", "lqr" and
///         "lqr_scheduled", else the full state), "truth", "ekf" (the built-in
///         filter with the settings' tuning), or an object with `reset(context)`
///         and `update(t, readings) -> dict` ("state": 13 numbers, and optional
///         "rider_integrator", "sd", "friction", "friction_sd"). An estimator
///         needs a scenario with sensors.
///
/// Returns:
///     dict[str, Any]: `summary` (the run's entry of `summary.json` of
///     `motodyn mpc`: `plant`, `controller`, `fall_time_s` (None without a
///     fall), `brake_impulse_ratio`, `clamps`, `step_ms`, ...) and `series` (a
///     dict of float64 arrays: `t`, the states, `Trw_demand`, `Trw`, `tau_add`,
///     ...).
///
/// Raises:
///     ValueError: an unknown plant, controller or estimator, a settings or
///         scenario file that cannot be read or is invalid, an estimator without
///         sensors.
///     RuntimeError: a run that fails, e.g. a Python controller or estimator
///         that raises or returns the wrong shape (the message has its
///         traceback).
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import motodyn
///     >>> class Cap:
///     ...     name = "python_cap"
///     ...     def reset(self, context):
///     ...         pass
///     ...     def step(self, obs):
///     ...         return max(obs["brake_demand"], -70.0), 0.0
///     >>> run = motodyn.closed_loop(Cap(), plant="s")
///     >>> run["summary"]["controller"]
///     'python_cap'
///     >>> ref = motodyn.closed_loop(("fixed_cap", 70.0), plant="s")
///     >>> bool((run["series"]["Trw"] == ref["series"]["Trw"]).all())
///     True
///     >>> motodyn.closed_loop("mpc", plant="s")["summary"]["fall_time_s"] is None
///     True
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

/// The cases of a campaign file, checked against every rule before any run.
///
/// Args:
///     path: the campaign file (str or path-like), e.g.
///         `campaigns/lowside-envelope.toml`.
///
/// Returns:
///     list[dict[str, Any]]: one dict per case: `case` (its index, int),
///     `values` (the axis values by axis path, e.g. {"turn.speed": 35.0}) and
///     `runs` (int: the rows of the case, plants x controllers).
///
/// Raises:
///     ValueError: a file that cannot be read or is invalid (the message names
///         the field, e.g. `axes[0].path`).
///     TypeError: an argument of the wrong Python type.
///
/// Example:
///
///     >>> import motodyn
///     >>> cases = motodyn.campaign_cases("python/tests/small_campaign.toml")
///     >>> len(cases), cases[0]["case"], cases[0]["runs"]
///     (4, 0, 3)
///     >>> sorted(cases[0]["values"])
///     ['road.friction', 'turn.speed']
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

/// Run one case of a campaign file: every plant x controller of it.
///
/// Any scheduler can map this over the cases (see `campaign_cases`).
///
/// Args:
///     path: the campaign file (str or path-like).
///     index: the case's index, 0 to the number of cases - 1.
///
/// Returns:
///     list[dict[str, Any]]: the case's rows as in `results.jsonl` of
///     `motodyn campaign`: `case`, `values`, `plant`, `controller`, `outcome`,
///     `error`, `cap_nm`, `fall_time_s`, ...
///
/// Raises:
///     ValueError: a file that cannot be read or is invalid, an index that is
///         not a case's.
///     RuntimeError: a run that fails.
///
/// Example:
///
///     >>> import motodyn
///     >>> rows = motodyn.run_case("python/tests/small_campaign.toml", 0)
///     >>> len(rows), rows[0]["case"], rows[0]["plant"]
///     (3, 0, 'S3')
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

/// Write rows into a CSV file exactly as `motodyn campaign` writes `results.csv`.
///
/// The rows are ordered by case, plant and controller first.
///
/// Args:
///     path: the campaign file (str or path-like) the rows come from.
///     rows: rows as `run_case` returns them (a list of dicts).
///     out: the CSV file to write (str or path-like).
///
/// Returns:
///     None
///
/// Raises:
///     ValueError: a campaign file that cannot be read or is invalid, a row with
///         an unknown, missing or mistyped key.
///     RuntimeError: the file cannot be written.
///     TypeError: `rows` holds something that is not JSON-serializable.
///
/// Example:
///
///     >>> import motodyn
///     >>> path = "python/tests/small_campaign.toml"
///     >>> rows = motodyn.run_case(path, 1) + motodyn.run_case(path, 0)
///     >>> motodyn.write_results_csv(path, rows, "results.csv")
#[pyfunction]
fn write_results_csv(path: PathBuf, rows: &Bound<'_, PyAny>, out: PathBuf) -> PyResult<()> {
    let c = campaign(path)?;
    let mut rows: Vec<Row> = from_py(rows, "rows")?;
    motodyn_core::campaign::runner::sort_rows(&c, &mut rows);
    motodyn_core::campaign::report::write_csv(&c, &rows, &out).map_err(failed)
}

/// Open an output directory for a campaign as `motodyn campaign` does.
///
/// The same rules: a new or empty directory, or with `resume` one that holds
/// this campaign unchanged; the marker `campaign.json` written; `results.jsonl`
/// started, or cleaned of a line cut short. A scheduler then appends each
/// finished row to `results.jsonl` as one JSON line, and ends with
/// `campaign_finish`.
///
/// Args:
///     path: the campaign file (str or path-like).
///     out: the output directory (str or path-like).
///     resume: accept a directory this campaign already started and return its
///         rows.
///
/// Returns:
///     list[dict[str, Any]]: the rows already in `results.jsonl` (with
///     `resume`; else an empty list).
///
/// Raises:
///     ValueError: a campaign file that cannot be read or is invalid, or an
///         output directory that the rules refuse.
///
/// Example:
///
///     >>> import json, motodyn
///     >>> path, out = "python/tests/small_campaign.toml", "out/small"
///     >>> rows = motodyn.campaign_open(path, out)
///     >>> rows
///     []
///     >>> for case in motodyn.campaign_cases(path):
///     ...     new = motodyn.run_case(path, case["case"])
///     ...     with open(out + "/results.jsonl", "a") as f:
///     ...         f.writelines(json.dumps(r) + "\n" for r in new)
///     ...     rows += new
///     >>> motodyn.campaign_finish(path, out, rows)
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

/// Write what `motodyn campaign` writes at its end, from every row.
///
/// Into `out`: `results.csv`, `summary.json`, `summary.txt`, the maps and
/// `report.html`. The rows may come in any order (they are sorted by case,
/// plant and controller); the files do not depend on the scheduler.
///
/// Args:
///     path: the campaign file (str or path-like).
///     out: the output directory (str or path-like), as `campaign_open` opened
///         it.
///     rows: every row of the campaign, as `run_case` returns them.
///
/// Returns:
///     None
///
/// Raises:
///     ValueError: a campaign file that cannot be read or is invalid, a row with
///         an unknown, missing or mistyped key.
///     RuntimeError: the files cannot be written.
///     TypeError: `rows` holds something that is not JSON-serializable.
///
/// Example:
///
///     >>> import motodyn
///     >>> path, out = "python/tests/small_campaign.toml", "out/small-all"
///     >>> rows = motodyn.campaign_open(path, out)
///     >>> for case in motodyn.campaign_cases(path):
///     ...     rows += motodyn.run_case(path, case["case"])
///     >>> motodyn.campaign_finish(path, out, rows)
#[pyfunction]
fn campaign_finish(path: PathBuf, out: PathBuf, rows: &Bound<'_, PyAny>) -> PyResult<()> {
    let c = campaign(path)?;
    let mut rows: Vec<Row> = from_py(rows, "rows")?;
    motodyn_core::campaign::runner::sort_rows(&c, &mut rows);
    motodyn_core::campaign::report::write_all(&c, &rows, &out).map_err(failed)?;
    Ok(())
}

/// motodyn: motorcycle dynamics for active-safety controller design, from Python.
///
/// The Bonci et al. 2017 models (S, S3, S2, S1), Sharp's 1971 model and the
/// benchmark bicycle, computed in Rust. numpy arrays come in and out; dicts have
/// the keys of the JSON files the command line writes. SI units, angles in
/// radians.
///
/// Parameters: Params. Models: rhs, jacobians, trim, modes, simulate. The
/// lowside and closed loops with built-in or Python controllers: lowside,
/// closed_loop. Campaigns for any scheduler: campaign_cases, campaign_open,
/// run_case, campaign_finish, write_results_csv. Each has its own help, with an
/// example: help(motodyn.closed_loop).
///
/// Errors: bad input (an unknown model or key, a state of the wrong length, NaN,
/// a parameter that breaks its rule) raises ValueError, naming the field; a run
/// that fails raises RuntimeError; an argument of the wrong Python type raises
/// TypeError.
///
/// Example:
///
///     >>> import numpy as np, motodyn
///     >>> t = motodyn.trim("s", 40.0, np.radians(-40))
///     >>> f, A, B = motodyn.jacobians("s", t["state"], t["input"])
///     >>> A.shape
///     (13, 13)
///     >>> run = motodyn.closed_loop(("fixed_cap", 70.0), plant="s")
///     >>> sorted(run)
///     ['series', 'summary']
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
    m.add_function(wrap_pyfunction!(optimal, m)?)?;
    m.add_function(wrap_pyfunction!(closed_loop, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_cases, m)?)?;
    m.add_function(wrap_pyfunction!(run_case, m)?)?;
    m.add_function(wrap_pyfunction!(write_results_csv, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_open, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_finish, m)?)?;
    Ok(())
}
