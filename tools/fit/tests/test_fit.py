"""Tests of the damper-model fitter (tools/fit, `tools/mrobs fit`).

1. Parameter recovery: `mrobs-fit synth` simulates the paper's Bouc-Wen model (eqs. 1-4, n = 2)
   with known parameters over sine tests, adds 2 % white force noise; the normal fit pipeline
   (parser, multi-start, ceres fit, covariance) must recover the parameters.
2. Bad input: malformed data files end with exit status 2 and ONE line naming file and line.
3. The committed gains/fit/damper_fit.json has the schema its readers rely on.
"""
from __future__ import annotations

import json
import os
import math
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

# Two truths (SI, z in m, A = 1), each simulated by `mrobs-fit synth` and fitted by the normal
# pipeline (variable-projection grid -> multi-start ceres -> covariance):
# - "real": constants like this damper's optimum (z_max = sqrt(A/(gamma+beta)) = 0.25 mm,
#   beta/gamma = -0.9: fast unloading, slow loading; yield force alpha(1 A)*z_max = 1.1 kN);
# - "mm": the same yield force carried by a mm-scale loop (z_max = 2.5 mm, beta/gamma = +0.3,
#   corners rounded over millimetres), the basin a rounded force-displacement loop suggests.
# The fitter must land in the right basin for both: the start grid spans z_max 0.05-10 mm.
TRUTHS = {
    "real": {"c0a": 1450.0, "c0b": 8500.0, "k0": 900.0, "alpha_a": 6.0e5, "alpha_b": 3.8e6,
             "gamma": 1.6e8, "beta": -1.44e8, "A": 1.0, "f0": 5.0},
    "mm": {"c0a": 800.0, "c0b": 5000.0, "k0": 300.0, "alpha_a": 6.0e4, "alpha_b": 3.8e5,
           "gamma": 1.2307692e5, "beta": 3.6923077e4, "A": 1.0, "f0": 5.0},
}
JSON_KEY = {"c0a": "c0a_Ns_per_m", "c0b": "c0b_Ns_per_mA", "k0": "k0_N_per_m",
            "alpha_a": "alpha_a_N_per_m", "alpha_b": "alpha_b_N_per_mA",
            "gamma": "gamma_per_m_n", "beta": "beta_per_m_n", "f0": "f0_N"}
# Tolerances, relative (per truth: the identifiability differs). With 2 % white force noise on
# 12 tests the largest errors seen over seeds 1-5 and 11 were, "real": c0 0.8 %, alpha 0.7 %,
# gamma 1.6 %, beta 1.9 %, k0 11 N/m, f0 0.17 N; "mm": c0 0.6 %, alpha 0.2 %, gamma 0.5 %,
# beta 3.7 % (beta is small against gamma there), k0 12 N/m, f0 0.08 N; never more than
# 3.1 reported standard errors. The bounds leave a factor 2-3 on that and stay far below what
# the wrong basin gives (z_max off by one grid cell, a factor 1.42, moves gamma+beta by 2x).
TOL_REL = {
    "real": {"c0a": 0.02, "c0b": 0.02, "alpha_a": 0.02, "alpha_b": 0.02, "gamma": 0.05, "beta": 0.06},
    "mm": {"c0a": 0.015, "c0b": 0.015, "alpha_a": 0.01, "alpha_b": 0.01, "gamma": 0.015, "beta": 0.10},
}
# k0 (900 N/m x 25 mm = 22 N) and f0 (5 N) are small against forces of ~1 kN: absolute bounds.
TOL_ABS = {"k0": 40.0, "f0": 0.5}


def _sanitized() -> bool:
    """The fitter of the ASan+UBSan tree (asan.fit.pytest) runs ceres' Jet code about 8x slower."""
    cache = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release")) / "CMakeCache.txt"
    return cache.exists() and "-fsanitize=address" in cache.read_text(errors="replace")


RUN_TIMEOUT_S = 120 * (8 if _sanitized() else 1)


def run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=RUN_TIMEOUT_S, **kw)


@pytest.fixture(scope="module", params=sorted(TRUTHS))
def synthetic_fit(request, fitter, tmp_path_factory):
    name = request.param
    d = tmp_path_factory.mktemp("synth_" + name)
    sets = ",".join(f"{k}={v}" for k, v in TRUTHS[name].items())
    r = run([fitter, "synth", "--out", d, "--set", sets, "--noise-rel", "0.02", "--seed", "11"])
    assert r.returncode == 0, r.stderr
    r = run([fitter, "--data", d, "--train", "25mm0x5Hz,5mm3Hz,2mm5Hz", "--heldout", "10mm1Hz",
             "--nees", "none", "--models", "bw", "--json", d / "fit.json", "--out", d / "out"])
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    return name, json.loads((d / "fit.json").read_text()), json.loads((d / "truth.json").read_text())


def test_synth_truth_file_matches_requested_parameters(synthetic_fit):
    name, _, truth = synthetic_fit
    for k, key in JSON_KEY.items():
        assert truth["params"][key] == pytest.approx(TRUTHS[name][k], rel=1e-9)


def test_fit_recovers_known_parameters(synthetic_fit):
    name, fit, _ = synthetic_fit
    bw = fit["bouc_wen"]
    for k, key in JSON_KEY.items():
        got, want, err = bw["params"][key], TRUTHS[name][k], bw["stderr"][key]
        if k in TOL_REL[name]:
            assert abs(got - want) <= TOL_REL[name][k] * abs(want), f"{name} {key}: {got} vs {want} (stderr {err})"
        else:
            assert abs(got - want) <= TOL_ABS[k], f"{name} {key}: {got} vs {want} (stderr {err})"
        # the reported uncertainty must be honest: truth within 5 reported standard errors
        # (the errors include the autocorrelation inflation, which is ~1 for white noise)
        assert err > 0 and abs(got - want) <= 5 * err + 1e-12 * abs(want), f"{name} {key}: |{got}-{want}| > 5*{err}"


def test_start_grid_finds_the_true_basin(synthetic_fit):
    # the variable-projection profile (best cost per z_max) has its minimum within one grid
    # cell (factor 1.42) of the true z_max, and the reported starts include it
    name, fit, _ = synthetic_fit
    t = TRUTHS[name]
    zmax = math.sqrt(t["A"] / (t["gamma"] + t["beta"]))
    prof = fit["bouc_wen"]["variable_projection_profile"]
    k = min(range(len(prof["cost"])), key=lambda j: prof["cost"][j])
    assert abs(math.log(prof["zmax_m"][k] / zmax)) <= math.log(1.42) + 1e-6, (prof["zmax_m"][k], zmax)
    starts = fit["bouc_wen"]["starts"]
    assert any(abs(math.log(s["final_zmax_m"] / zmax)) < 0.05 for s in starts), starts


def test_fit_reaches_the_noise_floor_on_held_out_tests(synthetic_fit):
    # 2 % white noise is the floor: NRMSE = sqrt(model error^2 + 0.02^2). A correct model and
    # optimum give 0.020-0.021 on the held-out 10 mm / 1 Hz tests, never seen in training.
    _, fit, _ = synthetic_fit
    bw = fit["bouc_wen"]
    assert 0.018 <= bw["heldout_force_nrmse"] <= 0.022
    for f in bw["per_file"]:
        assert f["force_nrmse"] <= 0.024, f
    # the exact n = 2 integrator agrees with a fine ROS2 integration
    assert bw["fit"]["integrator_check_max_abs_dnrmse"] < 1e-3


def _copy_sine(tmp: Path, name: str, mutate) -> Path:
    src = ROOT.parent / "shared" / "data" / "mr-dyno-sine" / "2mm5Hz1A.txt"
    d = tmp / "data" / "mr-dyno-sine"
    d.mkdir(parents=True)
    lines = src.read_text().splitlines() if src.is_file() else [
        f"{k * 0.005:.7e} {1.6 * math.sin(k * 0.157):.7e} {0.0:.7e} {100.0:.7e}" for k in range(400)]
    (d / name).write_text("\n".join(mutate(lines)) + "\n")
    return tmp / "data"


@pytest.mark.parametrize("mutate, line, why", [
    (lambda L: L[:6] + [L[6].replace(L[6].split()[3], "12.5abc")] + L[7:], 7, "not a finite number"),
    (lambda L: L[:9] + [" ".join(L[9].split()[:3])] + L[10:], 10, "expected 4 columns"),
    (lambda L: L[:20] + [L[18]] + L[21:], 21, "time not strictly increasing"),
    (lambda L: L[:4] + [L[4].replace(L[4].split()[1], "nan")] + L[5:], 5, "not a finite number"),
])
def test_bad_sine_file_gives_one_line_error_with_line_number(fitter, tmp_path, mutate, line, why):
    data = _copy_sine(tmp_path, "2mm5Hz1A.txt", mutate)
    r = run([fitter, "--data", data, "--train", "2mm5Hz", "--heldout", "none", "--nees", "none",
             "--models", "bw", "--out", tmp_path / "out"])
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1, r.stderr
    assert f"2mm5Hz1A.txt:{line}: " in err[0] and why in err[0], err[0]


def test_bad_nees_file_gives_one_line_error_with_line_number(fitter, tmp_path):
    data = _copy_sine(tmp_path, "2mm5Hz1A.txt", lambda L: L)
    nd = data / "mr-dyno-whitenoise"
    nd.mkdir()
    rows = ['"t","A","D","Y","fs","V","F",'] + [
        f"{k * 3.3e-4:.7g},0.1,{0.01 * k:.6g},2.25,{'3004.8' if k == 0 else ''},1.0,100.0," for k in range(40)]
    rows[13] = rows[13].replace(",1.0,100.0,", ",1.0,")  # data line 12 loses two columns
    (nd / "bad.csv").write_text("\n".join(rows) + "\n")
    r = run([fitter, "--data", data, "--train", "2mm5Hz", "--heldout", "none",
             "--nees", "mr-dyno-whitenoise/bad.csv", "--models", "bw", "--out", tmp_path / "out"])
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "bad.csv:14: expected 7 columns" in err[0], r.stderr


def test_bad_option_gives_one_line_error(fitter, tmp_path):
    r = run([fitter, "--models", "bw,magic", "--out", tmp_path])
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "magic" in r.stderr


def test_committed_fit_has_the_schema_its_readers_use():
    p = ROOT / "gains" / "fit" / "damper_fit.json"
    fit = json.loads(p.read_text())
    assert fit["schema"] == "mrobs.damperfit/1" and fit["generated_by"] == "tools/mrobs fit"
    assert fit["observer_model"] in fit and fit[fit["observer_model"]]["law"] == "linear"
    bw = fit["bouc_wen"]
    assert bw["law"] == "linear" and bw["params"]["n"] == 2
    for key in ("c0a_Ns_per_m", "c0b_Ns_per_mA", "k0_N_per_m", "alpha_a_N_per_m", "alpha_b_N_per_mA",
                "A", "beta_per_m_n", "gamma_per_m_n", "n", "eta_per_s", "f0_N", "x0_m"):
        v = bw["params"][key]
        assert isinstance(v, (int, float)) and math.isfinite(v), key
        assert key in bw["stderr"], key
    assert bw["params"]["gamma_per_m_n"] > 0 and abs(bw["params"]["beta_per_m_n"]) <= bw["params"]["gamma_per_m_n"]
    assert bw["params"]["eta_per_s"] > 0
    for m in ("bouc_wen", "spencer"):
        blk = fit[m]
        assert 0 < blk["heldout_force_nrmse"] < 1 and 0 < blk["train_force_nrmse"] < 1
        roles = {f["role"] for f in blk["per_file"]}
        assert roles == {"train", "heldout"}
        assert {f["file"] for f in blk["per_file"] if f["role"] == "heldout"} == set(fit["data"]["heldout"])
    n = fit["nees"]
    assert n["spencer_fit_force_nrmse"] < n["spencer_published_force_nrmse"]
    # the start grid: the reported optimum is the lowest basin of the profile (within one grid
    # cell of its argmin) and no refined start ended lower than the reported optimum
    prof = bw["variable_projection_profile"]
    z_opt = math.sqrt(bw["params"]["A"] / (bw["params"]["gamma_per_m_n"] + bw["params"]["beta_per_m_n"]))
    k = min(range(len(prof["cost"])), key=lambda j: prof["cost"][j])
    assert abs(math.log(prof["zmax_m"][k] / z_opt)) <= math.log(1.42) + 1e-6
    assert min(st["cost"] for st in bw["starts"]) >= bw["fit"]["cost"] * (1 - 1e-9)
    # the design record must say plainly which blocks meet their bar
    for m in ("bouc_wen", "spencer"):
        blk = fit[m]
        assert blk["meets_bar"] == (blk["heldout_force_nrmse"] <= blk["heldout_bar"])
        note, tag = fit["observer_model_note"], f"{m} {100 * blk['heldout_force_nrmse']:.1f} %"
        pos, mis = note.find(tag), note.find("misses its bar")
        assert pos >= 0, (tag, note)
        assert (mis >= 0 and pos > mis) == (not blk["meets_bar"]), note


def z_jacobian(params, v_env):
    """Independent recomputation of the z-law (2) Jacobian bounds (n = 2) over |z| <= z_max,
    |v| <= v_env: J1 = dg/dv = A - gamma sign(v) z|z| - beta z^2, J2 = dg/dz = -2 (gamma |v||z| +
    beta v z), by brute force over a grid of (v, z) (the extremes sit on the grid's corners)."""
    A, g, b = params["A"], params["gamma_per_m_n"], params["beta_per_m_n"]
    zmax = math.sqrt(A / (g + b))
    j1, j2 = -math.inf, math.inf
    for k in range(-20, 21):
        z = zmax * k / 20
        for v in (-v_env, -1e-9, 1e-9, v_env):
            sv = math.copysign(1.0, v)
            j1 = max(j1, A - g * sv * z * abs(z) - b * z * z)
            j2 = min(j2, -2 * (g * abs(v) * abs(z) + b * v * z))
    return zmax, b / g, j1, j2


def test_committed_observer_block_is_certifiable_and_reported():
    fit = json.loads((ROOT / "gains" / "fit" / "damper_fit.json").read_text())
    # the observer uses the constrained block, and the note says so with its held-out NRMSE
    assert fit["observer_model"] == "bouc_wen_observer"
    obs, bw = fit["bouc_wen_observer"], fit["bouc_wen"]
    c = obs["constraints"]
    assert c["z_max_min_m"] == pytest.approx(5e-4, rel=1e-12) and c["beta_over_gamma_min"] == 0.0
    p = obs["params"]
    assert obs["law"] == "linear" and p["n"] == 2 and p["A"] == 1
    for key in ("c0a_Ns_per_m", "c0b_Ns_per_mA", "k0_N_per_m", "alpha_a_N_per_m", "alpha_b_N_per_mA",
                "beta_per_m_n", "gamma_per_m_n", "eta_per_s", "f0_N"):
        assert math.isfinite(p[key]) and key in obs["stderr"], key
    assert p["eta_per_s"] == bw["params"]["eta_per_s"] and p["k0_N_per_m"] >= 0
    # the constraints hold on the reported physical parameters (not only on the internal ones);
    # 1e-9 relative: the JSON carries 10 significant digits
    zmax, ratio, j1, j2 = z_jacobian(p, c["v_env_mps"])
    assert zmax >= c["z_max_min_m"] * (1 - 1e-9), zmax
    assert c["beta_over_gamma_min"] - 1e-12 <= ratio <= 1.0
    # hence the synthesis' rule: J1 <= 2 A, |J2| <= 2 A v_env / z_max_min (= J2_max)
    assert j1 <= 2 * p["A"] * (1 + 1e-9) and -j2 <= c["J2_max_per_s"] * (1 + 1e-9)
    assert obs["z_jacobian"]["J1_max"] == pytest.approx(j1, rel=1e-8)
    assert obs["z_jacobian"]["J2_min_per_s"] == pytest.approx(j2, rel=1e-8)
    # the unconstrained optimum violates the rule, and the reason quotes its computed numbers
    zu, ru, j1u, j2u = z_jacobian(bw["params"], c["v_env_mps"])
    assert zu < c["z_max_min_m"] or ru < 0
    assert -j2u > c["J2_max_per_s"]
    ju = obs["z_jacobian_unconstrained"]
    assert ju["J1_max"] == pytest.approx(j1u, rel=1e-8) and ju["J2_min_per_s"] == pytest.approx(j2u, rel=1e-8)
    assert f"J1 up to {j1u:.1f}" in c["reason"] and f"J2 down to {j2u:.3g} 1/s" in c["reason"], c["reason"]
    # same data and objective as bouc_wen on a subset of its parameter space: the training cost
    # cannot be lower than the unconstrained optimum's
    assert obs["fit"]["cost"] >= bw["fit"]["cost"] * (1 - 1e-9)
    assert obs["fit"]["covariance_ok"]
    # its held-out NRMSE is reported: per held-out file, their mean, and in the note
    held = [f for f in obs["per_file"] if f["role"] == "heldout"]
    assert {f["file"] for f in held} == set(fit["data"]["heldout"])
    mean = sum(f["force_nrmse"] for f in held) / len(held)
    assert obs["heldout_force_nrmse"] == pytest.approx(mean, rel=1e-6) and 0 < mean < 1
    assert obs["meets_bar"] == (obs["heldout_force_nrmse"] <= obs["heldout_bar"])
    assert obs["cost_vs_bouc_wen"]["heldout_force_nrmse_increase"] == pytest.approx(
        obs["heldout_force_nrmse"] - bw["heldout_force_nrmse"], abs=1e-9)
    note = fit["observer_model_note"]
    assert "uses the bouc_wen_observer block" in note
    assert f"bouc_wen_observer {100 * obs['heldout_force_nrmse']:.1f} %" in note
    assert f"held-out mean NRMSE {100 * obs['heldout_force_nrmse']:.1f} % instead of " \
           f"{100 * bw['heldout_force_nrmse']:.1f} %" in note
    if "bouc_wen_tanh_viscous" in fit:
        assert "not in the core's eq. (1)" in note


def test_simulator_matches_an_independent_stiff_ode_solution(fitter, tmp_path):
    """The fitter's Bouc-Wen simulation (exact per-interval Riccati solution of eq. 2) against
    scipy's Radau on eqs. (1)-(2) for the same sine input, stiff constants (|dzd/dz| up to
    2*gamma*|v|*z_max = 2e3 /s, 4 per 2 ms sample) -- an implementation sharing no code with
    the fitter."""
    import numpy as np
    from scipy.integrate import solve_ivp

    P = dict(c0a=1500.0, c0b=8000.0, k0=900.0, alpha_a=6e5, alpha_b=4e6, gamma=5e7, beta=-3e7, A=1.0, f0=2.0)
    sets = ",".join(f"{k}={v}" for k, v in P.items())
    r = run([fitter, "synth", "--out", tmp_path, "--set", sets, "--noise-rel", "0",
             "--tests", "5mm3Hz", "--currents", "0x5"])
    assert r.returncode == 0, r.stderr
    d = np.loadtxt(tmp_path / "mr-dyno-sine" / "5mm3Hz0x5A.txt")
    t, F = d[:, 0], d[:, 3]
    i_A, X, w = 0.5, 5e-3, 2 * np.pi * 3.0
    alpha, c0 = P["alpha_a"] + P["alpha_b"] * i_A, P["c0a"] + P["c0b"] * i_A

    def v_of(tt):
        return X * w * np.cos(w * tt)

    def rhs(tt, z):  # eq. (2), n = 2
        v = v_of(tt)
        return [-P["gamma"] * abs(v) * z[0] * abs(z[0]) - P["beta"] * v * z[0] ** 2 + P["A"] * v]

    T = 1.0 / 3.0
    warm = solve_ivp(rhs, (0.0, T), [0.0], method="Radau", rtol=1e-10, atol=1e-14, max_step=2e-4)
    sol = solve_ivp(rhs, (0.0, t[-1]), [warm.y[0, -1]], method="Radau", rtol=1e-10, atol=1e-14,
                    max_step=2e-4, t_eval=t)
    z = sol.y[0]
    F_ref = c0 * v_of(t) + P["k0"] * X * np.sin(w * t) + alpha * z + P["f0"]
    err = np.abs(F - F_ref)
    # The fitter's input is the sampled velocity, linearly interpolated over 2 ms (the data it
    # gets); the reference uses the exact cosine. The travel per interval then differs by
    # O(dt^3 * d2v/dt2), which moves z by < 1e-4 of z_max; the file keeps 8 digits. Seen: 5e-5
    # of the peak force at most, 1.5e-5 RMS; bounds 1e-3 and 2e-4 (a sub-stepped explicit
    # scheme or a wrong sign of beta misses them by orders of magnitude).
    assert err.max() <= 1e-3 * np.abs(F_ref).max(), err.max()
    assert np.sqrt(np.mean(err ** 2)) <= 2e-4 * np.sqrt(np.mean(F_ref ** 2))


def test_front_door_wrapper_passes_the_one_line_error_through(fitter, tmp_path):
    import os
    import sys

    data = _copy_sine(tmp_path, "2mm5Hz1A.txt", lambda L: L[:2] + ["0.01 1.0 2.0"] + L[3:])
    env = dict(os.environ)
    env.setdefault("MROBS_BUILD_DIR", str(fitter.parents[2]))  # <build>/tools/fit/mrobs-fit
    r = run([sys.executable, ROOT / "tools" / "fit" / "mrobs_fit.py", "--data", data, "--json", tmp_path / "x.json",
             "--out", tmp_path / "out", "--no-plots", "--train", "2mm5Hz", "--heldout", "none", "--nees", "none",
             "--models", "bw"], env=env)
    assert r.returncode == 2, r.stdout + r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "2mm5Hz1A.txt:3: expected 4 columns" in err[0], r.stderr
    assert not (tmp_path / "x.json").exists()


SPENCER_PUBLISHED = dict(c0a=2100.0, c0b=350.0, k0=4690.0, c1a=28300.0, c1b=295.0, k1=500.0, alpha_a=14000.0,
                         alpha_b=69500.0, gamma=3.63e6, beta=3.63e6, A=301.0, f0=-71.5)
SPENCER_STIFF = dict(c0a=1286.0, c0b=6574.0, k0=0.0, c1a=18300.0, c1b=115300.0, k1=1127.0, alpha_a=1.18e6,
                     alpha_b=9.09e6, gamma=1.237e9, beta=-1.131e9, A=1.0, f0=-1.4)


@pytest.mark.parametrize("params, test, max_rel, rms_rel", [
    # Spencer et al. (1997) table, 10 mm / 2 Hz at u = 1: seen 0.4 % / 0.13 %
    (SPENCER_PUBLISHED, "10mm2Hz", 0.01, 0.003),
    # constants like this damper's Spencer fit (beta/gamma = -0.91, z_max = 0.1 mm: unloading
    # |dzd/dz| ~ 1e5 /s), 5 mm / 3 Hz at 1 A: seen 1.4 % / 0.28 %, the size of the fit's
    # integrator check (max |dNRMSE| ~ 3e-3), against model errors of ~13 %
    (SPENCER_STIFF, "5mm3Hz", 0.03, 0.006),
])
def test_spencer_simulation_matches_an_independent_stiff_ode_solution(fitter, tmp_path, params, test, max_rel, rms_rel):
    """The fitter's Spencer simulation (exact z along the travel r = x - y, ROS2 on r) against
    scipy's Radau on the model's two ODEs for y and z, same sine input and warm-up (two periods)."""
    import numpy as np
    from scipy.integrate import solve_ivp

    sets = ",".join(f"{k}={v}" for k, v in params.items())
    r = run([fitter, "synth", "--model", "spencer", "--out", tmp_path, "--set", sets, "--noise-rel", "0",
             "--tests", test, "--currents", "1"])
    assert r.returncode == 0, r.stderr
    d = np.loadtxt(tmp_path / "mr-dyno-sine" / f"{test}1A.txt")
    t, F = d[:, 0], d[:, 3]
    amp_mm, f_hz = (float(s.replace("x", ".")) for s in test.replace("Hz", "").split("mm"))
    X, w, u = amp_mm * 1e-3, 2 * np.pi * f_hz, 1.0
    P = params
    al, c0, c1 = P["alpha_a"] + P["alpha_b"] * u, P["c0a"] + P["c0b"] * u, P["c1a"] + P["c1b"] * u

    def x_of(tt):
        return X * np.sin(w * tt)

    def v_of(tt):
        return X * w * np.cos(w * tt)

    def ydot(tt, y, z):
        return (al * z + c0 * v_of(tt) + P["k0"] * (x_of(tt) - y)) / (c0 + c1)

    def rhs(tt, s):
        y, z = s
        yd = ydot(tt, y, z)
        wr = v_of(tt) - yd
        return [yd, -P["gamma"] * abs(wr) * z * abs(z) - P["beta"] * wr * z * z + P["A"] * wr]

    s0 = [0.0, 0.0]
    for _ in range(2):  # warm-up passes over the first period, as the fitter's evaluation does
        s0 = solve_ivp(rhs, (0.0, 1.0 / f_hz), s0, method="Radau", rtol=1e-10, atol=1e-13, max_step=1e-4).y[:, -1]
    sol = solve_ivp(rhs, (0.0, t[-1]), s0, method="Radau", rtol=1e-10, atol=1e-13, max_step=1e-4, t_eval=t)
    F_ref = c1 * ydot(t, sol.y[0], sol.y[1]) + P["k1"] * x_of(t) + P["f0"]
    err = np.abs(F - F_ref)
    assert err.max() <= max_rel * np.abs(F_ref).max(), err.max()
    assert np.sqrt(np.mean(err ** 2)) <= rms_rel * np.sqrt(np.mean(F_ref ** 2))


def test_backward_difference_velocity_column_is_recentred(fitter, tmp_path):
    """The dyno files' xdot column equals (x_k - x_(k-1))/dt: half a sample late. The loader
    re-centres such a column (and only such: the synthetic files carry the exact velocity)."""
    src = ROOT.parent / "shared" / "data" / "mr-dyno-sine" / "2mm5Hz1A.txt"
    if not src.is_file():
        pytest.skip("shared dyno data not present")  # the recentring needs a real dyno file
    data = _copy_sine(tmp_path, "2mm5Hz1A.txt", lambda L: L)
    r = run([fitter, "--data", data, "--train", "2mm5Hz", "--heldout", "none", "--nees", "none",
             "--models", "bw", "--starts", "1", "--out", tmp_path / "out"])
    assert r.returncode == 0, r.stderr
    assert "1 with a backward-difference velocity column" in r.stdout
    syn = tmp_path / "syn"
    assert run([fitter, "synth", "--out", syn, "--tests", "2mm5Hz", "--currents", "1"]).returncode == 0
    r = run([fitter, "--data", syn, "--train", "2mm5Hz", "--heldout", "none", "--nees", "none",
             "--models", "bw", "--starts", "1", "--out", tmp_path / "out2"])
    assert r.returncode == 0, r.stderr
    assert "0 with a backward-difference velocity column" in r.stdout


def test_spencer_extended_block_is_present_and_sane(fitter, tmp_path):
    """The spencer_extended block (extended current laws / viscous element on Spencer's
    structure) through the front door on synthetic Spencer data (constants like this damper's
    Spencer fit, 2 % noise): present in the JSON with its bar, scores, per-file table, standard
    errors and trace column, and in the report's summary table. Its model contains Spencer's
    (extension zero), so it must reach the noise floor on the held-out tests as Spencer does.
    Training on one cycle per file (the tool's default is two) reaches it too: 2.13 % held out
    (2.08 % with two cycles), 15 s instead of 22 s here. In the ASan+UBSan tree that run still took
    231 s (ceres' Jet code ~16x slower), so there it trains on a quarter cycle (113 s): the same
    code paths under the sanitizers and a looser floor (measured 4.07 %, bound 5 %). The two trees
    print the same numbers (checked on both settings), so the release tree's bound is the
    numerical check."""
    import os
    import sys

    sets = ",".join(f"{k}={v}" for k, v in SPENCER_STIFF.items())
    d = tmp_path / "syn"
    r = run([fitter, "synth", "--model", "spencer", "--out", d, "--set", sets, "--noise-rel", "0.02", "--seed", "3",
             "--tests", "5mm3Hz,10mm1Hz", "--currents", "0,1"])
    assert r.returncode == 0, r.stderr
    env = dict(os.environ)
    env.setdefault("MROBS_BUILD_DIR", str(fitter.parents[2]))  # <build>/tools/fit/mrobs-fit
    out, js = tmp_path / "out", tmp_path / "fit.json"
    r = run([sys.executable, ROOT / "tools" / "fit" / "mrobs_fit.py", "--data", d, "--json", js, "--out", out,
             "--no-plots", "--train", "5mm3Hz", "--heldout", "10mm1Hz", "--nees", "none",
             "--models", "bw,spencer,spx", "--starts", "1", "--sp-starts", "1",
             "--train-cycles", "0.25" if _sanitized() else "1"], env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    assert "[spencer extended]" in r.stdout and "spencer-ext refine" in r.stdout  # progress shown
    fit = json.loads(js.read_text())
    sp, spx = fit["spencer"], fit["spencer_extended"]
    assert spx["heldout_bar"] == 0.08 and spx["meets_bar"] == (spx["heldout_force_nrmse"] <= 0.08)
    p, e = spx["params"], spx["stderr"]
    for key in ("c0a_Ns_per_m", "c0b_Ns_per_mA", "k0_N_per_m", "c1a_Ns_per_m", "c1b_Ns_per_mA", "k1_N_per_m",
                "alpha_a_N_per_m", "alpha_b_N_per_mA", "alpha_c_N_per_mA2", "alpha_d_N_per_mA3",
                "gamma_per_m_n", "beta_per_m_n", "f0_N", "eta_per_s"):
        assert math.isfinite(p[key]) and key in e and e[key] is not None and e[key] >= 0, key
    assert p["n"] == 2 and p["A"] == 1 and {"n", "A"} <= set(spx["fixed"])
    assert abs(p["beta_per_m_n"]) <= p["gamma_per_m_n"] and spx["fit"]["covariance_ok"]
    assert set(p) == set(e)
    held = [f for f in spx["per_file"] if f["role"] == "heldout"]
    assert {f["file"] for f in held} == set(fit["data"]["heldout"]) and len(spx["per_file"]) == len(sp["per_file"])
    assert spx["heldout_force_nrmse"] == pytest.approx(sum(f["force_nrmse"] for f in held) / len(held), rel=1e-6)
    assert spx["heldout_force_nrmse_max"] == pytest.approx(max(f["force_nrmse"] for f in held), rel=1e-9)
    assert spx["vs_spencer"]["heldout_force_nrmse_change"] == pytest.approx(
        spx["heldout_force_nrmse"] - sp["heldout_force_nrmse"], abs=1e-9)
    # noise floor 2 %: Spencer's truth lies inside the extended model
    floor = 0.05 if _sanitized() else 0.025
    assert spx["heldout_force_nrmse"] <= floor and spx["train_force_nrmse"] <= floor, spx["per_file"]
    assert spx["fit"]["integrator_check_max_abs_dnrmse"] < 5e-3
    assert "spencer_extended" in fit["observer_model_note"] and fit["observer_model"] == "bouc_wen_observer"
    trace = next((out / "traces").glob("10mm1Hz1A.csv")).read_text().splitlines()[1]
    assert "F_spencer_extended_N" in trace.split(",")
    rep = (out / "report.md").read_text()
    assert "| `spencer_extended` |" in rep and "## Spencer, extended" in rep


def test_model_floor_reaches_the_noise_floor_when_the_model_is_the_truth(fitter, tmp_path):
    """tools/mrobs fit-floor (tools/fit/model_floor.py) trains on every test at one current and
    reports the NRMSE on the held-out families. On synthetic Bouc-Wen data (the fitter's default
    truth, 2 % force noise) the Bouc-Wen floor must be the noise floor (~2 %), far below the 10 %
    bar it is compared with on the dyno data; the JSON carries what the README quotes. (Bouc-Wen,
    not Spencer: the same code path, and a Spencer fit of stiff constants takes minutes here.)"""
    import sys

    d = tmp_path / "syn"
    r = run([fitter, "synth", "--out", d, "--noise-rel", "0.02", "--seed", "5",
             "--tests", "25mm0x25Hz,10mm1Hz,5mm3Hz", "--currents", "1"])
    assert r.returncode == 0, r.stderr
    env = dict(os.environ, MROBS_BUILD_DIR=str(fitter.parents[2]))
    out = tmp_path / "floor.json"
    r = run([sys.executable, ROOT / "tools" / "fit" / "model_floor.py", "--data", d, "--json", out,
             "--currents", "1A", "--models", "bw"], env=env)
    assert r.returncode == 0, r.stderr
    rec = json.loads(out.read_text())
    assert rec["schema"] == "mrobs.fitfloor/1" and [c["current"] for c in rec["currents"]] == ["1A"]
    bw = rec["currents"][0]["bouc_wen"]
    assert set(bw["per_file"]) == {"25mm0x25Hz1A.txt", "10mm1Hz1A.txt", "5mm3Hz1A.txt"}
    assert 0.01 <= bw["heldout_families_nrmse"] <= 0.035, bw
    # an unknown current is a one-line error naming the option
    r = run([sys.executable, ROOT / "tools" / "fit" / "model_floor.py", "--data", d, "--json", out,
             "--currents", "0x5A"], env=env)
    assert r.returncode == 2 and "--currents" in r.stderr and len(r.stderr.strip().splitlines()) == 1
