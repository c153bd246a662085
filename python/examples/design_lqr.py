"""Design an LQR in Python on motodyn's linearization and run it in the reference
lowside against the built-in MPC: the Python tutorial of docs/PYTHON.md.

    pip install ./python scipy matplotlib
    python python/examples/design_lqr.py --out out/design_lqr

1. the steady 40 deg turn of model S at 40 m/s (`motodyn.trim`);
2. its exact Jacobians (`motodyn.jacobians`) and modes (`motodyn.modes`);
3. the rider's steering law folded into the model (the rider keeps steering in the
   closed loop, so the controller acts on bike + rider), with the rider's roll
   integrator as a 14th state;
4. the zero-order-hold discretization at 100 Hz (scipy's expm) and the discrete
   LQR (scipy's solve_discrete_are) on roll, yaw rate, rear slip, brake toward the
   rider's demand and added steering torque, the LQR's tolerances of
   scenarios/mpc.toml ([lqr_tolerances]; [tolerances] if absent);
5. the LQR as a Python controller in `motodyn.closed_loop`, beside "mpc";
6. one figure: roll, rear brake and added steering torque of both.
"""

import argparse
import pathlib
import tomllib

import numpy as np
from scipy.linalg import expm, solve_discrete_are

import motodyn

ROOT = pathlib.Path(__file__).resolve().parents[2]
PHI, DELTA, X1, PSID, PHID, DELTAD, THRD = 0, 1, 2, 4, 5, 6, 7
# Typical sizes of the 13 states and the rider's integrator (scaling for the DARE).
SCALE = np.array([0.1, 0.1, 10, 1, 1, 1, 1, 10, 10, 1000, 1000, 1000, 1000, 0.1])
U_SCALE = np.array([10.0, 100.0])  # tau_add, Trw


def design(h=0.01):
    scenario = tomllib.loads((ROOT / "scenarios" / "lowside.toml").read_text())
    mpc = tomllib.loads((ROOT / "scenarios" / "mpc.toml").read_text())
    speed, roll = scenario["turn"]["speed"], scenario["turn"]["roll"]
    trim = motodyn.trim("s", speed, roll)
    x0, u0 = trim["state"], trim["input"]
    f, a, b = motodyn.jacobians("s", x0, u0)
    print(f"trim: delta {np.degrees(trim['delta']):.3f} deg, tau {trim['tau']:.3f} N m, "
          f"|f| at the trim {np.abs(f[[PSID, PHID, DELTAD]]).max():.1e}")
    modes = motodyn.modes("s", [speed], roll=roll)
    for e in modes["points"][0]["eigenvalues"]:
        if e["mode"] in ("weave", "wobble", "capsize") and e["im"] >= 0:
            print(f"  {e['mode']:8s} {e['re']:+8.3f} {e['im']:+8.3f}i /s  {e['freq_hz']:.2f} Hz")
    # The rider: tau = tau_t + k (x - x_t) + k_int z, dz/dt = phi - phi_t.
    g = scenario["rider"]
    k = np.zeros(13)
    k[PHI], k[DELTA], k[PSID], k[PHID], k[DELTAD] = g["k_phi"], g["k_delta"], g["k_psid"], g["k_phid"], g["k_deltad"]
    aa = np.zeros((14, 14))
    aa[:13, :13] = a + np.outer(b[:, 0], k)
    aa[:13, 13] = b[:, 0] * g["k_int"]
    aa[13, PHI] = 1.0
    bb = np.zeros((14, 2))
    bb[:13, 0] = b[:, 0]  # added steering torque
    bb[:13, 1] = b[:, 1]  # rear brake torque
    # Exact zero-order hold: exp([[A, B], [0, 0]] h).
    m = np.zeros((16, 16))
    m[:14, :14], m[:14, 14:] = aa * h, bb * h
    e = expm(m)
    ad, bd = e[:14, :14], e[:14, 14:]
    # Outputs: roll, yaw rate, rear slip lambda = (R thrd - x1) / x1 (linearized).
    # The LQR's own weights: the MPC's [tolerances] were retuned on the
    # training design, the LQR kept its [lqr_tolerances] (with the MPC's it
    # lets the rider's brake through and falls).
    t = mpc.get("lqr_tolerances", mpc["tolerances"])
    rr = motodyn.Params.load().to_dict()["geometry"]["rr"]
    c = np.zeros((3, 14))
    c[0, PHI] = 1 / t["roll"]
    c[1, PSID] = 1 / t["yaw_rate"]
    c[2, THRD] = rr / x0[X1] / t["rear_slip"]
    c[2, X1] = -rr * x0[THRD] / x0[X1] ** 2 / t["rear_slip"]
    r = np.diag([1 / t["tau_add"] ** 2, 1 / t["brake"] ** 2])
    # Scaled coordinates: x = S x~, u = Su u~.
    s, su = np.diag(SCALE), np.diag(U_SCALE)
    ads = np.linalg.solve(s, ad @ s)
    bds = np.linalg.solve(s, bd @ su)
    q = (c @ s).T @ (c @ s)
    p = solve_discrete_are(ads, bds, q, su @ r @ su)
    ks = np.linalg.solve(su @ r @ su + bds.T @ p @ bds, bds.T @ p @ ads)
    gain = su @ ks @ np.linalg.inv(s)
    rho = np.abs(np.linalg.eigvals(ads - bds @ ks)).max()
    print(f"LQR: closed-loop spectral radius {rho:.6f}")
    return x0, gain


class PythonLqr:
    """u = [0, demand] - K (x - x_t): steering torque and brake, about the trim."""

    name = "python_lqr"

    def __init__(self, x0, gain):
        self.x0, self.gain = x0, gain

    def reset(self, context):
        self.x0 = context["trim"]["state"]

    def step(self, obs):
        dx = np.append(obs["state"] - self.x0, obs["rider_integrator"])
        tau_add, trw = np.array([0.0, obs["brake_demand"]]) - self.gain @ dx
        return float(trw), float(tau_add)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/design_lqr", help="output directory")
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    x0, gain = design()
    runs = {
        "Python LQR": motodyn.closed_loop(PythonLqr(x0, gain), plant="s"),
        "built-in MPC": motodyn.closed_loop("mpc", plant="s"),
    }
    for name, r in runs.items():
        s = r["summary"]
        fall = "none" if s["fall_time_s"] is None else f"{s['fall_time_s']:.3f} s"
        print(f"{name:13s} fall {fall}, brake ratio {s['brake_impulse_ratio']:.3f}, "
              f"peak |phi| {s['peak_abs_phi_deg']:.1f} deg, peak |alpha_eq,f| "
              f"{s['peak_abs_alpha_eq_front_deg']:.1f} deg, clamps {s['clamps']}, "
              f"step median {1e3 * s['step_ms']['median']:.1f} us")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(9, 8))
    for name, r in runs.items():
        ts = r["series"]
        ax[0].plot(ts["t"], np.degrees(ts["phi"]), label=name)
        ax[1].plot(ts["t"], ts["Trw"], label=name)
        ax[2].plot(ts["t"], ts["tau_add"], label=name)
    ax[1].plot(ts["t"], ts["Trw_demand"], "k--", label="rider's demand")
    ax[0].set_ylabel("roll [deg]")
    ax[1].set_ylabel("rear torque [N m]")
    ax[2].set_ylabel("added steering [N m]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.axvspan(5.0, 6.5, color="0.9")
        a.legend(loc="lower left")
    ax[0].set_title("Reference lowside, plant S: an LQR designed in Python and the MPC")
    fig.tight_layout()
    fig.savefig(out / "design_lqr.png", dpi=100)
    print(f"wrote {out / 'design_lqr.png'}")


if __name__ == "__main__":
    main()
