"""The motodyn Python package against the command line and against itself:
right-hand sides bit for bit, Jacobians against central differences, a Python
controller that reproduces the built-in fixed cap, the documented exception for
every class of bad input, and a campaign on Dask equal to the CLI's."""

import csv
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import motodyn

import _processes

ROOT = pathlib.Path(__file__).resolve().parents[2]


def cli():
    """The motodyn binary of this checkout (built by `cargo test` / `cargo build`)."""
    exe = os.environ.get("MOTODYN_BIN", str(ROOT / "target" / "release" / "motodyn"))
    if not pathlib.Path(exe).exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "motodyn"], cwd=ROOT, check=True)
    return exe


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x1 = rng.uniform(5.0, 50.0)
        x = np.array(
            [
                rng.uniform(-0.8, 0.8),  # phi
                rng.uniform(-0.3, 0.3),  # delta
                x1,
                rng.uniform(-2, 2),  # y1
                rng.uniform(-0.5, 0.5),  # psid
                rng.uniform(-1, 1),  # phid
                rng.uniform(-2, 2),  # deltad
                x1 / 0.3048 * rng.uniform(0.9, 1.1),  # thrd
                x1 / 0.3048 * rng.uniform(0.95, 1.05),  # thfd
                rng.uniform(-1500, 500),  # Xr
                rng.uniform(-500, 500),  # Xf
                rng.uniform(-1500, 1500),  # Yr
                rng.uniform(-1500, 1500),  # Yf
            ]
        )
        u = np.array([rng.uniform(-20, 20), rng.uniform(-500, 100)])
        yield x, u


def test_rhs_equals_the_cli_bit_for_bit_at_100_random_states():
    exe = cli()
    for k, (x, u) in enumerate(random_states(100, seed=1)):
        model = ["s", "s3", "s2"][k % 3]
        out = subprocess.run(
            [exe, "rhs", "--model", model, "--state", json.dumps(x.tolist()), "--input", json.dumps(u.tolist())],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        want = json.loads(out)
        want = np.array(want["dxdt"] if isinstance(want, dict) else want)
        got = motodyn.rhs(model, x, u)
        assert got.dtype == np.float64 and got.shape == (13,)
        assert np.array_equal(got, want), (model, x, got - want)


def test_jacobians_equal_central_differences():
    for model in ["s", "s3", "s2"]:
        for x, u in random_states(5, seed=2):
            f, a, b = motodyn.jacobians(model, x, u)
            assert a.shape == (13, 13) and b.shape == (13, 2)
            # S's block Jacobians compute f on their own path: equal to rounding.
            np.testing.assert_allclose(f, motodyn.rhs(model, x, u), rtol=1e-12, atol=1e-9)
            scale = np.maximum(np.abs(x), 1.0)
            for j in range(13):
                h = 1e-6 * scale[j]
                xp, xm = x.copy(), x.copy()
                xp[j] += h
                xm[j] -= h
                col = (motodyn.rhs(model, xp, u) - motodyn.rhs(model, xm, u)) / (2 * h)
                tol = 1e-5 * (np.abs(a).max(axis=1) * scale.max() + 1.0)
                assert np.all(np.abs(col - a[:, j]) <= tol), (model, j, np.abs(col - a[:, j]).max())
            for j in range(2):
                h = 1e-4 * max(abs(u[j]), 1.0)
                up, um = u.copy(), u.copy()
                up[j] += h
                um[j] -= h
                col = (motodyn.rhs(model, x, up) - motodyn.rhs(model, x, um)) / (2 * h)
                assert np.allclose(col, b[:, j], rtol=1e-6, atol=1e-9), (model, j)


def test_trim_modes_simulate_and_params():
    t = motodyn.trim("s", 40.0, -0.6981317007977318)
    assert t["residual"] < 1e-9 and t["state"].shape == (13,)
    # The trim is an equilibrium of the lateral dynamics.
    dx = motodyn.rhs("s", t["state"], t["input"])
    assert abs(dx[4]) < 1e-8 and abs(dx[5]) < 1e-8
    m = motodyn.modes("s1", [10.0, 20.0])
    assert len(m["points"]) == 2 and m["model"] == "S1"
    # Sharp's 1971 motorcycle on its own parameters: wobble loses its damping
    # between 58 and 59 m/s (docs/MODEL.md section 8).
    sharp = motodyn.modes("sharp1971", [58.0, 59.0])
    assert sharp["model"] == "sharp1971"
    wobble = [max(e["re"] for e in pt["eigenvalues"] if e["mode"] == "wobble") for pt in sharp["points"]]
    assert wobble[0] < 0.0 < wobble[1], wobble
    sim = motodyn.simulate("s", t["state"], 1.0, tau=t["input"][0], dt=0.1)
    assert sim["t"].shape == (11,) and sim["outcome"] == "Completed"
    assert "phi" in sim and "lambda_r" in sim
    p = motodyn.Params.load()
    d = p.to_dict()
    d["mass"]["mr"] = 200.0
    q = motodyn.Params.from_dict(d)
    assert q.to_dict()["mass"]["mr"] == 200.0
    assert not np.array_equal(motodyn.rhs("s", t["state"], t["input"], params=q), dx)


class HalfCap:
    """Reproduces the built-in fixed cap: the rider's demand or -cap, whichever
    brakes less."""

    name = "python_cap"

    def __init__(self, cap):
        self.cap = cap
        self.resets = 0

    def reset(self, context):
        self.resets += 1
        assert context["plant"] == "S" and abs(context["period"] - 0.01) < 1e-15
        assert context["trim"]["state"].shape == (13,)
        assert context["actuators"]["tau_add_max"] == 30.0

    def step(self, obs):
        assert obs["state"].shape == (13,)
        return max(obs["brake_demand"], -self.cap), 0.0


def test_a_python_controller_gives_the_built_in_fixed_caps_summary():
    c = HalfCap(70.0)
    mine = motodyn.closed_loop(c, plant="s")
    assert c.resets == 1
    ref = motodyn.closed_loop(("fixed_cap", 70.0), plant="s")
    a, b = mine["summary"], ref["summary"]
    assert a["controller"] == "python_cap" and b["controller"] == "fixed_cap"
    for key in ["fall_time_s", "peak_abs_phi_deg", "peak_abs_sigma_x_rear",
                "peak_abs_alpha_eq_front_deg", "brake_impulse_ratio", "x1_end_mps"]:
        if b[key] is None:
            assert a[key] is None, key
        else:
            assert abs(a[key] - b[key]) <= 1e-12 * max(1.0, abs(b[key])), (key, a[key], b[key])
    assert a["clamps"] == b["clamps"] == {"brake": 0, "tau_add": 0, "tau_add_rate": 0}
    assert a["step_ms"]["median"] > 0.0
    np.testing.assert_array_equal(mine["series"]["Trw"], ref["series"]["Trw"])


def test_a_python_controller_is_held_to_the_loops_rules():
    class Greedy:
        def reset(self, context):
            pass

        def step(self, obs):
            return 2.0 * obs["brake_demand"] - 10.0, 100.0

    r = motodyn.closed_loop(Greedy(), plant="s3")
    s = r["summary"]
    assert s["clamps"]["brake"] > 0 and s["clamps"]["tau_add"] > 0
    assert np.all(np.abs(r["series"]["tau_add"]) <= 30.0 + 1e-12)
    assert np.all(r["series"]["Trw"] >= r["series"]["Trw_demand"] - 1e-9)


def test_bad_input_gives_the_documented_exception_naming_the_field(tmp_path):
    with pytest.raises(ValueError, match="unknown model|model"):
        motodyn.rhs("s9", np.zeros(13), np.zeros(2))
    with pytest.raises(ValueError, match="13"):
        motodyn.rhs("s", np.zeros(12), np.zeros(2))
    x = np.zeros(13)
    x[2] = np.nan
    with pytest.raises(ValueError, match="x1|NaN|finite"):
        motodyn.rhs("s", x, np.zeros(2))
    d = motodyn.Params.load().to_dict()
    d["mass"]["mrr"] = d["mass"].pop("mr")
    with pytest.raises(ValueError, match="mrr"):
        motodyn.Params.from_dict(d)
    d = motodyn.Params.load().to_dict()
    d["mass"]["mf"] = -1.0
    with pytest.raises(ValueError, match="mass.mf"):
        motodyn.Params.from_dict(d)
    bad_file = tmp_path / "p.toml"
    bad_file.write_text("[mass]\nmr = 1\n")
    with pytest.raises(ValueError, match="p.toml"):
        motodyn.Params.load(str(bad_file))
    with pytest.raises(ValueError, match="turn"):
        motodyn.trim("s", 40.0, 1.4)  # no 80 deg turn
    with pytest.raises(ValueError, match="controller"):
        motodyn.closed_loop("pid")
    with pytest.raises(ValueError, match="cap"):
        motodyn.closed_loop(("fixed_cap", -5.0))
    with pytest.raises(ValueError, match="samples"):
        motodyn.simulate("s", motodyn.trim("s", 30.0, 0.0)["state"], 1e6, dt=1e-4)
    camp = tmp_path / "c.toml"
    camp.write_text((ROOT / "python" / "tests" / "small_campaign.toml").read_text().replace("turn.speed", "turn.sped"))
    with pytest.raises(ValueError, match=r"axes\[0\].path"):
        motodyn.campaign_cases(str(camp))

    class Fails:
        def reset(self, context):
            pass

        def step(self, obs):
            if obs["t"] > 0.05:
                raise ZeroDivisionError("my controller broke")
            return None, 0.0

    with pytest.raises(RuntimeError, match="my controller broke"):
        motodyn.closed_loop(Fails(), plant="s3")

    class WrongShape:
        def reset(self, context):
            pass

        def step(self, obs):
            return "brake"

    with pytest.raises(RuntimeError, match=r"\(trw, tau_add\)"):
        motodyn.closed_loop(WrongShape(), plant="s3")


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_campaign_on_dask_writes_the_clis_results(tmp_path):
    camp = ROOT / "python" / "tests" / "small_campaign.toml"
    cli_out = tmp_path / "cli"
    subprocess.run([cli(), "campaign", str(camp), "--out", str(cli_out)], check=True, capture_output=True)
    dask_out = tmp_path / "dask"
    # The script, its scheduler and workers in one process group, ended whatever happens.
    _processes.run(
        [sys.executable, str(ROOT / "python" / "examples" / "campaign_dask.py"), str(camp),
         "--out", str(dask_out), "--workers", "2"],
        timeout=600,
    )
    a, b = read_csv(cli_out / "results.csv"), read_csv(dask_out / "results.csv")
    assert len(a) == len(b) == 12
    assert list(a[0].keys()) == list(b[0].keys())
    for ra, rb in zip(a, b):
        for key in ["case", "turn.speed", "road.friction", "plant", "controller", "outcome", "cap_nm"]:
            assert ra[key] == rb[key], key
        for key in ["brake_impulse_ratio", "fall_time_s", "peak_abs_phi_deg"]:
            if ra[key] == "":
                assert rb[key] == "", key
            else:
                assert abs(float(ra[key]) - float(rb[key])) <= 1e-12, (key, ra[key], rb[key])


def test_the_design_lqr_tutorial_runs_and_keeps_the_bike_up(tmp_path):
    out = subprocess.run(
        [sys.executable, str(ROOT / "python" / "examples" / "design_lqr.py"), "--out", str(tmp_path)],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    ).stdout
    assert "Python LQR    fall none" in out and "built-in MPC  fall none" in out, out
    assert "spectral radius 0.99" in out, out
    assert (tmp_path / "design_lqr.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sensors_and_the_filter_reach_python_and_a_python_estimator_works_like_a_controller():
    scn = str(ROOT / "scenarios" / "lowside-sensors.toml")
    ekf = str(ROOT / "scenarios" / "mpc-ekf.toml")
    r = motodyn.closed_loop("mpc", plant="s", scenario=scn, settings=ekf)
    s = r["summary"]
    assert (s["information"], s["estimator"], s["nominal"]) == ("sensors", "ekf", "bonci2017")
    assert 0.0 < s["estimate"]["roll_error_rms_deg"] < 1.0
    assert abs(s["estimate"]["friction_error_1s_after_onset"]) < 0.1

    class Believer:
        """The believed trim, with the roll rate from the gyro."""
        name = "believer"

        def reset(self, ctx):
            assert ctx["sensors"]["imu"]["rate_hz"] == 200.0
            self.x = np.array(ctx["trim"]["state"], dtype=float)
            self.kinds = set()

        def update(self, t, readings):
            for m in readings:
                self.kinds.add(m["sensor"])
                assert m["t"] <= t
                if m["sensor"] == "imu":
                    self.x[5] = m["gyro"][0]
            return {"state": self.x, "rider_integrator": 0.0, "friction": 1.0}

    seen = []

    class Spy:
        def reset(self, ctx):
            pass

        def step(self, obs):
            seen.append((obs["estimate"]["friction"], len(obs["measurement"]), obs["tau_rider"]))
            return None, 0.0

    b = Believer()
    r = motodyn.closed_loop(Spy(), plant="s", scenario=scn, estimator=b)
    assert r["summary"]["estimator"] == "believer"
    assert b.kinds == {"imu", "wheels"}
    assert all(f == 1.0 and tr is None for f, _, tr in seen)
    # 200 Hz IMU and 100 Hz wheels until the rider alone falls (near 6 s).
    fall = r["summary"]["fall_time_s"]
    assert abs(sum(n for _, n, _ in seen) - 300 * fall) < 6
    with pytest.raises(ValueError, match="estimator"):
        motodyn.closed_loop("rider", scenario=scn, estimator="kalman")
    with pytest.raises(ValueError, match="sensors"):
        motodyn.closed_loop("rider", estimator="ekf")


def test_optimal_gives_the_limit_above_the_cap_and_the_mpc_as_the_cli_does(tmp_path):
    """motodyn.optimal on a short lowside (the reference braking cut at 5.3 s):
    the limit's speed drop bounds the best cap's and the MPC's, its replay holds
    with the same speed drop, and the numbers are the CLI's summary.json."""
    text = (ROOT / "scenarios" / "lowside.toml").read_text().replace("t_end = 10.0 ", "t_end = 5.3 ")
    scenario = tmp_path / "short.toml"
    scenario.write_text(text)
    r = motodyn.optimal(scenario, plant="s3")
    lim = r["limit"]
    assert [x["controller"] for x in r["runs"]] == ["limit", "fixed_cap", "mpc"]
    for run in r["runs"][1:]:
        assert run["speed_drop_mps"] <= lim["speed_drop_mps"] + 1e-3, run
    assert lim["replay_held"] and abs(lim["replay_speed_drop_mps"] - lim["speed_drop_mps"]) < 1e-3, lim
    assert [s["start"] for s in lim["starts"]] == ["best_cap", "mpc"]
    series = r["series"]["limit (optimal control, full knowledge)"]
    assert series["t"].shape == series["phi"].shape and series["t"][-1] == pytest.approx(5.3)
    out = tmp_path / "cli"
    subprocess.run([cli(), "optimal", "--scenario", str(scenario), "--plant", "s3", "--out", str(out)],
                   check=True, capture_output=True)
    file = json.loads((out / "summary.json").read_text())["limit"]
    for key in ["speed_drop_mps", "relaxed_speed_drop_mps", "replay_speed_drop_mps", "iterations", "status"]:
        assert file[key] == lim[key], key
    with pytest.raises(ValueError, match="s3"):
        motodyn.optimal(scenario, plant="s2")
    with pytest.raises(ValueError, match="substeps"):
        motodyn.optimal(scenario, substeps=0)
