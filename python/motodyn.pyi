"""motodyn: motorcycle dynamics for active-safety controller design, from Python.

Type stubs of the extension module (python/src/lib.rs). numpy arrays come in and
out; dicts have the keys of the JSON files the command line writes. SI units,
angles in radians. Bad input raises ValueError, a run that fails RuntimeError, an
argument of the wrong Python type TypeError.
"""

import os
from typing import Any, Optional, Protocol, Sequence, Union, final, type_check_only

import numpy as np
from numpy.typing import NDArray

__version__: str

@type_check_only
class _Controller(Protocol):
    """A controller written in Python (stub-only: any object with these methods)."""

    def reset(self, context: dict[str, Any], /) -> object: ...
    def step(self, observation: dict[str, Any], /) -> tuple[Optional[float], float]:
        """Return (trw, tau_add) in N m; trw None lets the rider's demand through."""
        ...

@type_check_only
class _Estimator(Protocol):
    """An estimator written in Python (stub-only: any object with these methods)."""

    def reset(self, context: dict[str, Any], /) -> object: ...
    def update(self, t: float, readings: list[dict[str, Any]], /) -> dict[str, Any]:
        """Return {"state": 13 numbers, and optional "rider_integrator", "sd",
        "friction", "friction_sd"}."""
        ...

@final
class Params:
    """A validated parameter set (the keys of params/bonci2017.toml).

    No constructor: use Params.load() or Params.from_dict(d).
    """

    @staticmethod
    def load(path: Optional[Union[str, os.PathLike[str]]] = ...) -> Params:
        """The default set (path None), or the one of a TOML parameter file."""
        ...
    @staticmethod
    def from_dict(d: dict[str, Any]) -> Params:
        """From a dict with the file's keys (all required, unknown keys rejected)."""
        ...
    def to_dict(self) -> dict[str, Any]:
        """The set as a new dict with the file's keys, nested by section."""
        ...
    def __repr__(self) -> str: ...

def rhs(
    model: str,
    state: Union[Sequence[float], NDArray[np.float64]],
    input: Union[Sequence[float], NDArray[np.float64]],
    params: Optional[Params] = ...,
    x1: Optional[float] = ...,
) -> NDArray[np.float64]:
    """dx/dt = f(x, u) of "s", "s3", "s2", "s1", "sharp1971" or "benchmark"."""
    ...

def jacobians(
    model: str,
    state: Union[Sequence[float], NDArray[np.float64]],
    input: Union[Sequence[float], NDArray[np.float64]],
    params: Optional[Params] = ...,
    x1: Optional[float] = ...,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(f, A, B): dx/dt (n,), df/dx (n, n), df/du (n, m), exact."""
    ...

def trim(
    model: str,
    speed: float,
    roll: float,
    params: Optional[Params] = ...,
) -> dict[str, Any]:
    """The steady turn of "s", "s3" or "s2" at speed (m/s) and roll (rad):
    model, speed, roll, delta, y1, psid, tau, yr, yf, residual, state, input."""
    ...

def modes(
    model: str,
    speeds: Union[Sequence[float], NDArray[np.float64]],
    roll: float = ...,
    params: Optional[Params] = ...,
) -> dict[str, Any]:
    """The modes over speeds (m/s) at roll (rad), as modes.json: model,
    state_names, points, critical_speeds."""
    ...

def simulate(
    model: str,
    state: Union[Sequence[float], NDArray[np.float64]],
    t_end: float,
    tau: float = ...,
    trw: float = ...,
    params: Optional[Params] = ...,
    x1: Optional[float] = ...,
    dt: float = ...,
    tol: float = ...,
    fall_deg: float = ...,
) -> dict[str, Any]:
    """Simulate with constant inputs: float64 arrays keyed by the CSV's column
    names (t, the states, ...) and outcome (str)."""
    ...

def lowside(
    scenario: Optional[Union[str, os.PathLike[str]]] = ...,
    models: Optional[Sequence[str]] = ...,
) -> dict[str, Any]:
    """The lowside of a scenario (the reference if None): summary and series
    (per model, arrays by column)."""
    ...

def optimal(
    scenario: Optional[Union[str, os.PathLike[str]]] = ...,
    plant: str = ...,
    settings: Optional[Union[str, os.PathLike[str]]] = ...,
    substeps: Optional[int] = ...,
    max_iter: int = ...,
) -> dict[str, Any]:
    """The physical limit of a scenario on plant s or s3 by optimal control:
    `limit` (speed drop, bound, replay, solver figures, starts), `runs` and
    `series`."""
    ...

def closed_loop(
    controller: Union[str, tuple[str, float], _Controller],
    plant: str = ...,
    scenario: Optional[Union[str, os.PathLike[str]]] = ...,
    settings: Optional[Union[str, os.PathLike[str]]] = ...,
    estimator: Optional[Union[str, _Estimator]] = ...,
) -> dict[str, Any]:
    """One closed-loop run: summary (the run's entry of summary.json) and series
    (arrays). controller: "rider", "mpc", "lqr", "lqr_scheduled",
    ("fixed_cap", N m) or an object with reset and step."""
    ...

def campaign_cases(path: Union[str, os.PathLike[str]]) -> list[dict[str, Any]]:
    """The cases of a campaign file: [{"case": k, "values": {...}, "runs": n}]."""
    ...

def run_case(path: Union[str, os.PathLike[str]], index: int) -> list[dict[str, Any]]:
    """The rows of case index of a campaign file, as in results.jsonl."""
    ...

def write_results_csv(
    path: Union[str, os.PathLike[str]],
    rows: Sequence[dict[str, Any]],
    out: Union[str, os.PathLike[str]],
) -> None:
    """Write rows into the CSV file out exactly as motodyn campaign writes results.csv."""
    ...

def campaign_open(
    path: Union[str, os.PathLike[str]],
    out: Union[str, os.PathLike[str]],
    resume: bool = ...,
) -> list[dict[str, Any]]:
    """Open the output directory out as motodyn campaign does; the rows already
    in its results.jsonl (with resume)."""
    ...

def campaign_finish(
    path: Union[str, os.PathLike[str]],
    out: Union[str, os.PathLike[str]],
    rows: Sequence[dict[str, Any]],
) -> None:
    """Write results.csv, summary.json, summary.txt, the maps and report.html
    into out from every row of the campaign."""
    ...
