"""The baseline estimators (firmware/baselines) against independent references.

- hpf: steady sine response vs the analytic continuous transfer function s/(s+wb) * 1/(s+wc).
- ekf, linear limit (alpha = 0, gamma = beta = 0: the damper is linear, z decouples): the Kalman
  gain the C filter converges to vs the steady-state gain from scipy's discrete algebraic Riccati
  solver (correlated noise transformed to the standard form, see _steady_gain).
- ekf, nonlinear: the C float filter vs a float64 numpy EKF whose Jacobian is taken by central
  finite differences of the step (so the analytic Jacobian in ekf.c is checked independently).
- runner: bad input files give exit 2 and a one-line reason naming the file and line.
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bl_common import (DESIGN, RUNNER, SIM, default_fields, load_csv, pack_table, run_estimator,  # noqa: E402
                       write_inputs)

TS = 0.001


# ----------------------------------------------------------------------------- hpf

def _fit_phasor(t, y, w):
    """Least-squares amplitude/phase: y ~ Re(c exp(j w t))."""
    m = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(m, y, rcond=None)
    return complex(a, b)


@pytest.mark.parametrize("f_hz", [0.3, 1.0, 2.0, 4.0, 10.0])
def test_hpf_sine_matches_analytic_transfer_function(tmp_path, f_hz):
    fb, fc = 0.05, 0.1  # the documented defaults (baselines.h)
    n = 80000  # 80 s: the slowest pole (0.05 Hz, tau 3.2 s) has decayed by exp(-20) at 64 s
    t = np.arange(n) * TS
    w = 2 * math.pi * f_hz
    amp = 2.0
    a_s = amp * np.cos(w * t)
    inp = tmp_path / "in.csv"
    write_inputs(inp, t, a_s, np.zeros(n), np.zeros(n))
    out = tmp_path / "out.csv"
    run_estimator("hpf", inp, out)
    v = load_csv(out)["v_est_mps"]
    k = t >= 70.0
    got = _fit_phasor(t[k], v[k], w)
    s = 1j * w
    wb, wc = 2 * math.pi * fb, 2 * math.pi * fc
    want = amp * s / (s + wb) / (s + wc)
    # Tustin at 1 kHz: relative error ~ (w Ts)^2 / 12 < 3e-4 at 10 Hz; float32 state ~1e-6
    assert abs(got - want) / abs(want) < 1e-3, (got, want)


def test_hpf_documented_error_at_2hz():
    """README.md states the HPF's error against an ideal integrator at 2 Hz: 7.5 %."""
    w = 2 * math.pi * 2.0
    s = 1j * w
    h = s / (s + 2 * math.pi * 0.05) * s / (s + 2 * math.pi * 0.1)  # V_hat / V
    assert abs(1 - h) == pytest.approx(0.0748, abs=5e-4)


def test_hpf_rejects_constant_bias_from_the_start(tmp_path):
    n = 20000
    t = np.arange(n) * TS
    inp = tmp_path / "in.csv"
    write_inputs(inp, t, np.full(n, 0.05), np.full(n, -0.05), np.zeros(n))
    out = tmp_path / "out.csv"
    run_estimator("hpf", inp, out)
    v = load_csv(out)["v_est_mps"]
    assert np.max(np.abs(v)) < 1e-6  # primed DC blocker: a bias present at start is no step


# ----------------------------------------------------------------------------- ekf helpers

def _cfg(fields, noise_s, noise_u):
    """The EKF configuration mrobs_ekf_config_from_table builds (README.md, EKF tuning)."""
    zmax = fields["state_max"][2]
    return {
        "Ts": fields["Ts_s"], "ms": fields["m_s_kg"], "ks": fields["k_s_N_per_m"], "k0": fields["k0_N_per_m"],
        "c0a": fields["c0a_Ns_per_m"], "c0b": fields["c0b_Ns_per_mA"], "aa": fields["alpha_a_N_per_m"],
        "ab": fields["alpha_b_N_per_mA"], "A": fields["A"], "beta": fields["beta_per_m2"],
        "gamma": fields["gamma_per_m2"], "lag": fields["current_lag"], "imax": fields["current_max_A"],
        "xmin": np.array([min(fields["state_min"][0], -0.25), min(fields["state_min"][1], -5.0), -zmax,
                          fields["state_min"][3] or -0.5]),
        "xmax": np.array([max(fields["state_max"][0], 0.25), max(fields["state_max"][1], 5.0), zmax,
                          fields["state_max"][3] or 0.5]),
        "ss": noise_s, "su": noise_u, "qz": zmax * math.sqrt(fields["Ts_s"]), "qb": 1e-5,
        "p0": np.array([0.01, 0.1, 0.5 * zmax, 0.1]),
    }


def _predict(c, x, a_prev, a_k):
    """The core's step 2 (gain_table.h), float64; x = [x1, v, z] or [x1, v, z, b]."""
    x1, v, z = x[:3]
    b = x[3] if len(x) == 4 else 0.0
    ts = c["Ts"]
    vp = v + 0.5 * ts * ((a_prev - b) + (a_k - b))
    x1p = x1 + 0.5 * ts * (v + vp)
    vm = 0.5 * (v + vp)
    g = c["A"] * vm - c["gamma"] * abs(vm) * z * abs(z) - c["beta"] * vm * z * z
    j2 = -2 * c["gamma"] * abs(vm) * abs(z) - 2 * c["beta"] * vm * z
    zp = z + ts * g / (1 - ts * j2)
    return np.array([x1p, vp, zp] if len(x) == 3 else [x1p, vp, zp, b])


def _fd_jacobian(c, x, a_prev, a_k):
    n = len(x)
    jac = np.zeros((n, n))
    for j, h in enumerate([1e-6, 1e-6, 1e-8, 1e-6][:n]):
        d = np.zeros(n)
        d[j] = h
        jac[:, j] = (_predict(c, x + d, a_prev, a_k) - _predict(c, x - d, a_prev, a_k)) / (2 * h)
    return jac


def _fd_input(c, x, a_prev, a_k, both):
    """d(x-)/d(input): both=True: the noise held over the step (a_prev and a_k move together)."""
    h = 1e-4
    ap = a_prev + (h if both else 0.0)
    return (_predict(c, x, ap, a_k + h) - _predict(c, x, a_prev - (h if both else 0.0), a_k - h)) / (2 * h)


def reference_ekf(c, a_s, a_u, cmd, n_states=3):
    """Float64 EKF with finite-difference Jacobians; same noise model as ekf.c."""
    n = len(a_s)
    x = np.zeros(n_states)
    p = np.diag(c["p0"][:n_states] ** 2)
    i = 0.0
    ss2 = c["ss"] ** 2
    var_in = ss2 + c["su"] ** 2
    out_v = np.zeros(n)
    am_prev = None
    for k in range(n):
        u = min(max(cmd[k], 0.0), c["imax"])
        i = i + c["lag"] * (u - i)
        am = a_s[k] - a_u[k]
        if am_prev is None:
            am_prev = am
        f = _fd_jacobian(c, x, am_prev, am)
        g = _fd_input(c, x, am_prev, am, both=True)
        gk = _fd_input(c, x, am_prev, am, both=False)
        xp = _predict(c, x, am_prev, am)
        am_prev = am
        pm = f @ p @ f.T + var_in * np.outer(g, g)
        pm[2, 2] += c["qz"] ** 2
        if n_states == 4:
            pm[3, 3] += c["qb"] ** 2
        c0 = c["c0a"] + c["c0b"] * i
        al = c["aa"] + c["ab"] * i
        h = -np.array([c["ks"] + c["k0"], c0, al, 0.0][:n_states]) / c["ms"]
        sv = -ss2 * gk
        pxy = pm @ h + sv
        pyy = h @ pm @ h + 2 * h @ sv + ss2
        kg = pxy / pyy
        x = np.clip(xp + kg * (a_s[k] - h @ xp), c["xmin"][:n_states], c["xmax"][:n_states])
        p = pm - np.outer(pxy, pxy) / pyy
        out_v[k] = x[1]
    return out_v


def _steady_gain(f, gq, q_in, h, s_k, r):
    """Steady Kalman gain of x_k = F x_{k-1} + w_{k-1}, y_k = H x_k + v_k with E[w_{k-1} v_k] = S.
    Measuring y_k as a function of x_{k-1} (H~ = H F, v~ = H w + v) gives the standard predictor
    form with same-time cross-covariance S~ = Q H' + S; its DARE solution is the posterior P+."""
    q = q_in * np.outer(gq, gq)
    ht = (h @ f)[None, :]
    st = (q @ h + s_k)[:, None]
    rt = np.array([[h @ q @ h + 2 * h @ s_k + r]])
    pplus = scipy.linalg.solve_discrete_are(f.T, ht.T, q, rt, s=st)
    pm = f @ pplus @ f.T + q
    return (pm @ h + s_k) / (h @ pm @ h + 2 * h @ s_k + r), pplus


# ----------------------------------------------------------------------------- ekf tests

def test_steady_gain_helper_matches_plain_riccati_iteration():
    """The DARE route of _steady_gain against iterating the filter recursion (float64)."""
    f = np.array([[1.0, TS], [0.0, 1.0]])
    gq = np.array([TS * TS / 2, TS])
    h = np.array([-76.25, -3.75])
    s_k = -0.03 ** 2 * np.array([TS * TS / 4, TS / 2])
    k_dare, _ = _steady_gain(f, gq, 0.03 ** 2 + 0.02 ** 2, h, s_k, 0.03 ** 2)
    p = np.eye(2) * 1e-2
    q = (0.03 ** 2 + 0.02 ** 2) * np.outer(gq, gq)
    for _ in range(200000):
        pm = f @ p @ f.T + q
        pxy = pm @ h + s_k
        pyy = h @ pm @ h + 2 * h @ s_k + 0.03 ** 2
        k = pxy / pyy
        p = pm - np.outer(pxy, pxy) / pyy
    np.testing.assert_allclose(k, k_dare, rtol=1e-6)


@pytest.mark.parametrize("current", [0.0, 0.7])
def test_ekf_linear_limit_gain_matches_dare(tmp_path, current):
    fields = default_fields()
    fields.update(alpha_a_N_per_m=0.0, alpha_b_N_per_mA=0.0, gamma_per_m2=0.0, beta_per_m2=0.0)
    table = tmp_path / "linear.bin"
    table.write_bytes(pack_table(fields))
    ss, su = 0.03, 0.02
    n = 20000
    rng = np.random.default_rng(5)
    t = np.arange(n) * TS
    a_u = 3.0 * np.sin(2 * math.pi * 9 * t) + rng.normal(0, su, n)
    a_s = 0.5 * np.sin(2 * math.pi * 1.3 * t) + rng.normal(0, ss, n)
    inp = tmp_path / "in.csv"
    write_inputs(inp, t, a_s, a_u, np.full(n, current))
    out = tmp_path / "out.csv"
    run_estimator("ekf", inp, out, "--table", table, "--noise-sprung-mps2", ss, "--noise-unsprung-mps2", su,
                  "--detail", 1)
    d = load_csv(out)
    c0 = fields["c0a_Ns_per_m"] + fields["c0b_Ns_per_mA"] * d["current_A"][-1]
    ms = fields["m_s_kg"]
    f = np.array([[1.0, TS], [0.0, 1.0]])
    gq = np.array([TS * TS / 2, TS])
    h = -np.array([fields["k_s_N_per_m"] + fields["k0_N_per_m"], c0]) / ms
    s_k = -ss * ss * np.array([TS * TS / 4, TS / 2])
    k_ref, p_ref = _steady_gain(f, gq, ss * ss + su * su, h, s_k, ss * ss)
    k_c = np.array([d["k_x1"][-1], d["k_v"][-1]])
    # float32 Riccati recursion vs float64 DARE: 1e-3 relative (the cross term alone moves the
    # gain by ~2 %, so a wrong S fails this)
    np.testing.assert_allclose(k_c, k_ref, rtol=2e-3)
    np.testing.assert_allclose([d["p_x1"][-1], d["p_v"][-1]], np.diag(p_ref), rtol=5e-3)


def test_ekf_cross_covariance_matters():
    """Guard for the test above: without S the steady gain differs by more than its tolerance."""
    ss, su = 0.03, 0.02
    f = np.array([[1.0, TS], [0.0, 1.0]])
    gq = np.array([TS * TS / 2, TS])
    h = -np.array([30500.0, 1000.0]) / 400.0
    k1, _ = _steady_gain(f, gq, ss * ss + su * su, h, -ss * ss * np.array([TS * TS / 4, TS / 2]), ss * ss)
    k0, _ = _steady_gain(f, gq, ss * ss + su * su, h, np.zeros(2), ss * ss)
    assert np.max(np.abs(k1 - k0) / np.abs(k0)) > 1e-2


@pytest.mark.parametrize("est", ["ekf", "ekf-b"])
def test_ekf_nonlinear_matches_float64_fd_reference(tmp_path, est):
    assert SIM.exists(), f"{SIM}: build host_sim"
    sim_csv = tmp_path / "sim.csv"
    bias = []
    if est == "ekf-b":  # opposite biases on the two channels: 0.1 m/s^2 on a_s - a_u
        pf = tmp_path / "bias.params"
        pf.write_text("sensor.sprung.bias_mps2 = 0.05\nsensor.unsprung.bias_mps2 = -0.05\n")
        bias = ["--params", str(pf)]
    # the plant is the default design's vehicle and damper: the filter's own model
    subprocess.run([str(SIM), "paper-2hz-high", "--design", str(DESIGN), "--duration", "4", "--current",
                    "step:2:0:1", "--quiet", *bias, "--out", str(sim_csv)], check=True)
    sim = load_csv(sim_csv)
    out = tmp_path / "ekf.csv"
    run_estimator(est, sim_csv, out, "--noise-sprung-mps2", 0.03, "--noise-unsprung-mps2", 0.03)
    v_c = load_csv(out)["v_est_mps"]
    c = _cfg(default_fields(), 0.03, 0.03)
    a_s = sim["accel_sprung_mps2"].astype(np.float32).astype(float)
    a_u = sim["accel_unsprung_mps2"].astype(np.float32).astype(float)
    v_ref = reference_ekf(c, a_s, a_u, sim["current_cmd_A"], n_states=4 if est == "ekf-b" else 3)
    rms_v = np.sqrt(np.mean(sim["v_rel_true_mps"] ** 2))
    d = np.abs(v_c - v_ref)
    # float32 vs float64 and analytic vs central-difference Jacobians: < 0.01 % of the signal RMS
    # (seen: ~6e-6; a wrong Jacobian term or noise weight moves v by far more)
    print(f"max |v_c - v_ref| = {np.max(d):.3g} m/s, {np.max(d) / rms_v:.3g} of RMS v")
    assert np.max(d) < 1e-4 * rms_v, (np.max(d), np.argmax(d))
    # and the reference itself tracks the truth (so the comparison is not between two wrong filters)
    m = sim["t_s"] >= 1.0
    assert np.sqrt(np.mean((v_ref[m] - sim["v_rel_true_mps"][m]) ** 2)) / rms_v < 0.02


# ----------------------------------------------------------------------------- runner I/O

def test_runner_bad_cell_names_file_and_line(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A\n0.000,0,0,0\n0.001,x,0,0\n")
    res = run_estimator("ekf", p, tmp_path / "o.csv", check=False)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{p}:3:" in lines[0] and "accel_sprung_mps2" in lines[0]


def test_runner_missing_column_and_unknown_estimator(tmp_path):
    p = tmp_path / "nocol.csv"
    p.write_text("t_s,accel_sprung_mps2,current_cmd_A\n0,0,0\n")
    res = run_estimator("hpf", p, tmp_path / "o.csv", check=False)
    assert res.returncode == 2 and f"{p}:1:" in res.stderr and "accel_unsprung_mps2" in res.stderr
    res = subprocess.run([str(RUNNER), "--estimator", "kalman", "--in", str(p)], capture_output=True, text=True)
    assert res.returncode == 2 and "kalman" in res.stderr


def test_runner_nan_rows_are_rejected_and_counted(tmp_path):
    n = 200
    t = np.arange(n) * TS
    a_s = np.zeros(n)
    a_s[50:60] = np.nan
    inp = tmp_path / "in.csv"
    write_inputs(inp, t, a_s, np.zeros(n), np.zeros(n))
    for est in ("ts", "ekf", "ekf-b", "hpf"):
        res = run_estimator(est, inp, tmp_path / f"{est}.csv")
        assert "10 rejected" in res.stderr, res.stderr
        d = load_csv(tmp_path / f"{est}.csv")
        assert np.all(np.isfinite(d["v_est_mps"]))
        assert np.all(d["status"][50:60] == 1)  # DEGRADED while a required input is rejected
        if est != "ts":  # (the core's own status rules are tested in test/core)
            assert np.all(d["status"][60:] == 0)
