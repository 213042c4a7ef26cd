"""Independent Python implementation of the host_sim plant (paper eqs. 1-7; Spencer et al. 1997)
for reference solutions with scipy's solve_ivp. Written from the equations, not from plant.c.

State: [z_s, zdot_s, z_u, zdot_u, z, y, i] (y is Spencer's internal displacement; unused for
Bouc-Wen). Parameters are read from `mrobs-sim --dump-params` output, so both sides use the
same numbers.
"""
from __future__ import annotations

import math
import os
import subprocess
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[3]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
SIM = BUILD / "host_sim" / "mrobs-sim"


def run_sim(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run([str(SIM), *args], capture_output=True, text=True, check=check)


def dump_params(*args: str) -> dict:
    out = run_sim(*args, "--dump-params").stdout
    p: dict = {}
    for line in out.splitlines():
        k, v = (s.strip() for s in line.split("=", 1))
        p[k] = v if k == "damper.model" else float(v)
    return p


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        head = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {h: data[:, i] for i, h in enumerate(head)}


def sim_csv(tmp_path: Path, scenario: str, *args: str) -> tuple[dict[str, np.ndarray], str]:
    out = tmp_path / f"{scenario}.csv"
    r = run_sim(scenario, "--out", str(out), *args)
    return read_csv(out), r.stderr


def rhs_factory(p: dict, road, u: float):
    """f(t, x) of the quarter car with current command u (held), road(t) -> (z_r, zdot_r)."""
    ms, mu = p["vehicle.m_s_kg"], p["vehicle.m_u_kg"]
    ks, kt, ct = p["vehicle.k_s_N_per_m"], p["vehicle.k_t_N_per_m"], p["vehicle.c_t_Ns_per_m"]
    eta = p["damper.eta_per_s"]
    lift_off = p["vehicle.tyre_lift_off"] == 1.0
    spencer = p["damper.model"] == "spencer"
    pre = "spencer." if spencer else "damper."
    A, beta, gamma, n = p[pre + "A"], p[pre + "beta_per_m_n"], p[pre + "gamma_per_m_n"], p[pre + "n"]

    def hyst(z: float, w: float) -> float:
        # eq. (2): zdot = -gamma |w| z |z|^(n-1) - beta w |z|^n + A w
        az = abs(z)
        return -gamma * abs(w) * z * az ** (n - 1) - beta * w * az ** n + A * w

    def f(t: float, x: np.ndarray) -> np.ndarray:
        zs, vs, zu, vu, z, y, i = x
        zr, zrd = road(t)
        xr, v = zs - zu, vs - vu
        if spencer:
            c0 = p["spencer.c0a_Ns_per_m"] + p["spencer.c0b_Ns_per_mA"] * i
            c1 = p["spencer.c1a_Ns_per_m"] + p["spencer.c1b_Ns_per_mA"] * i
            al = p["spencer.alpha_a_N_per_m"] + p["spencer.alpha_b_N_per_mA"] * i
            yd = (al * z + c0 * v + p["spencer.k0_N_per_m"] * (xr - y)) / (c0 + c1)
            zd = hyst(z, v - yd)
            F = c1 * yd + p["spencer.k1_N_per_m"] * xr
        else:
            c0 = p["damper.c0a_Ns_per_m"] + p["damper.c0b_Ns_per_mA"] * i   # (4)
            al = p["damper.alpha_a_N_per_m"] + p["damper.alpha_b_N_per_mA"] * i  # (3)
            yd = 0.0
            zd = hyst(z, v)
            F = c0 * v + p["damper.k0_N_per_m"] * xr + al * z  # (1)
        Ft = kt * (zu - zr) + ct * (vu - zrd)
        if lift_off:  # the tyre cannot pull: contact force (ms + mu) g - Ft >= 0
            Ft = min(Ft, (ms + mu) * 9.80665)
        return np.array([vs, (-ks * xr - F) / ms, vu, (ks * xr + F - Ft) / mu, zd, yd, -eta * (i - u)])

    return f


def sine_road(freq: float, amp: float):
    w = 2 * math.pi * freq
    return lambda t: (amp * math.sin(w * t), amp * w * math.cos(w * t))


def pothole_road(depth: float, length: float, ramp: float, speed: float, t0: float):
    """Flat-bottomed hole with linear edge ramps, point contact."""
    def road(t: float):
        s = speed * (t - t0)
        if s <= 0 or s >= length:
            return 0.0, 0.0
        if s < ramp:
            return -depth * s / ramp, -depth * speed / ramp
        if s > length - ramp:
            return -depth * (length - s) / ramp, depth * speed / ramp
        return -depth, 0.0
    road.breaks = [t0, t0 + ramp / speed, t0 + (length - ramp) / speed, t0 + length / speed]
    return road


def reference_step_run(p: dict, road, t_grid: np.ndarray, t_step: float, i0: float, i1: float,
                       rtol: float = 1e-10, method: str = "Radau") -> np.ndarray:
    """Solve over t_grid with the command i0 before t_step and i1 after (segments restarted at
    the switch, so the discontinuity is exact). Returns the states at t_grid, shape (7, N)."""
    x0 = np.zeros(7)
    out = np.zeros((7, t_grid.size))
    # restart at the current step and at the road's corners, so no step straddles a kink
    cuts = sorted({float(t_grid[0]), float(t_grid[-1]), t_step,
                   *[b for b in getattr(road, "breaks", []) if t_grid[0] < b < t_grid[-1]]})
    segs = [(a, b, i0 if b <= t_step else i1) for a, b in zip(cuts[:-1], cuts[1:])]
    atol = rtol * np.array([1e-2, 1e-1, 1e-2, 1e-1, 1e-2, 1e-2, 1.0])
    for ta, tb, u in segs:
        sel = (t_grid >= ta - 1e-12) & (t_grid <= tb + 1e-12)
        t_ev = np.append(t_grid[sel], tb)  # always end exactly at tb: its state seeds the next segment
        t_ev = np.unique(np.clip(t_ev, ta, tb))
        sol = solve_ivp(rhs_factory(p, road, u), (ta, tb), x0, method=method, t_eval=t_ev,
                        rtol=rtol, atol=atol)
        assert sol.success, sol.message
        keep = np.isin(sol.t, t_grid[sel])
        out[:, np.flatnonzero(sel)[:int(keep.sum())]] = sol.y[:, keep]
        x0 = sol.y[:, -1]
    return out
