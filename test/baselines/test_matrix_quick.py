"""tools/bench/matrix.py: metric definitions against analytic cases, and the --quick matrix run.

The quick run checks the structure of the JSON, that every figure is produced, the Cortex-M4F
counts are there, and properties that hold independently of the core's tuning: the EKF reaches
the reference accuracy of shared/notes/observer-maths.md on a perfect-model paper test, the HPF's
error is that of its transfer function, a current-independent estimator shows no recovery time.
The bars themselves are reported by the matrix, not asserted here (they judge the core).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "bench"))
import matrix  # noqa: E402

DT = 0.001


def test_moving_rms_matches_brute_force():
    rng = np.random.default_rng(1)
    e = rng.normal(size=500)
    got = matrix.moving_rms(e, 20)
    want = [math.sqrt(np.mean(e[max(0, k - 19):k + 1] ** 2)) for k in range(500)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_nrmse_of_a_scaled_estimate():
    t = np.arange(0, 10, DT)
    v = 0.2 * np.sin(2 * math.pi * 2 * t)
    sim = {"t_s": t, "v_rel_true_mps": v, "current_cmd_A": np.zeros_like(t)}
    m = matrix.run_metrics(sim, 1.01 * v)
    assert m["nrmse"] == pytest.approx(0.01, rel=1e-9)
    assert m["peak_error_mps"] == pytest.approx(0.002, rel=1e-3)
    assert m["recovery_ms"] is None and m["recovery_steps"] == 0


def _transient_time(a, sigma, tau, win_s):
    """Analytic recovery of e = noise(sigma) + a exp(-t/tau) with band 2 sigma: the trailing-window
    mean of a^2 exp(-2u/tau) is a^2 exp(-2t/tau) (exp(2w/tau) - 1) / (2w/tau); it crosses
    (2 sigma)^2 - sigma^2 = 3 sigma^2."""
    gain = (math.exp(2 * win_s / tau) - 1) / (2 * win_s / tau)
    return tau * math.log(a * math.sqrt(gain) / (math.sqrt(3) * sigma))


def test_recovery_single_step_exponential():
    rng = np.random.default_rng(2)
    t = np.arange(0, 30, DT)
    sigma, a, tau = 1e-3, 0.1, 0.05
    e = rng.normal(0, sigma, len(t))
    s = 15000
    e[s:] += a * np.exp(-(t[s:] - t[s]) / tau)
    rec, how = matrix.recovery_after_steps(t, e, [s])
    assert how == "single step"
    assert rec == pytest.approx(1000 * _transient_time(a, sigma, tau, 0.02), abs=10)


def test_recovery_switching_steps_exponential():
    rng = np.random.default_rng(3)
    t = np.arange(0, 30, DT)
    sigma, a, tau = 1e-3, 0.05, 0.03
    e = rng.normal(0, sigma, len(t))
    steps = list(range(1000, 30000, 1000))
    for s in steps:
        e[s:s + 1000] += a * np.exp(-(t[s:s + 1000] - t[s]) / tau)
    rec, how = matrix.recovery_after_steps(t, e, steps)
    assert how.startswith("step-triggered average of 29")
    assert rec == pytest.approx(1000 * _transient_time(a, sigma, tau, 0.02), abs=10)
    # and without transients the same noise gives no recovery time at all
    rec0, _ = matrix.recovery_after_steps(t, rng.normal(0, sigma, len(t)), steps)
    assert rec0 < 20


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench-quick")
    res = matrix.run_matrix(True, out / "m.json", out)
    return res, out


def test_quick_structure(quick):
    res, out = quick
    import json
    on_disk = json.loads((out / "m.json").read_text())
    assert on_disk["accuracy"] == json.loads(json.dumps(res["accuracy"]))
    # a bar's verdict is a JSON boolean for the readers of the file (not numpy's bool as 0.0/1.0)
    assert on_disk["bars"] and all(isinstance(b["pass"], bool) for b in on_disk["bars"])
    acc = res["accuracy"]
    assert len(acc) == len(matrix.QUICK) * len(matrix.ESTIMATORS)
    for a in acc:
        assert {"scenario", "plant", "estimator", "nrmse", "rms_error_mps", "peak_error_mps",
                "recovery_ms"} <= set(a)
        assert a["estimator"] in ("ts", "ekf", "ekf-b", "hpf")
        assert math.isfinite(a["nrmse"]) and a["nrmse"] > 0
        assert a["peak_error_mps"] >= a["rms_error_mps"] > 0
    for p in res["figures"]:
        assert Path(p).stat().st_size > 10000
    assert {"paper-2hz-high", "paper-4hz-low"} <= {Path(p).stem.split("_", 1)[1] for p in res["figures"]
                                                   if Path(p).name.startswith("fig")}
    assert res["host"]["steps_per_s"] > 1e5


def test_quick_mcu_counts(quick):
    res, _ = quick
    mcu = res["mcu"]
    assert "error" not in mcu, mcu.get("error")
    assert mcu["target"] == "cortex-m4f"
    for e in ("ts", "ekf", "ekf-b", "hpf"):
        ips = mcu["estimators"][e]["instructions_per_step"]
        assert 0 < ips["median"] <= ips["max"]
        assert mcu["estimators"][e]["calls"] == mcu["samples"]
        assert mcu["estimators"][e]["flash_bytes"] > 0 and mcu["estimators"][e]["ram_bytes"] > 0
    # the HPF is two first-order sections: far cheaper than either model-based filter
    assert mcu["estimators"]["hpf"]["instructions_per_step"]["max"] < \
        mcu["estimators"]["ekf"]["instructions_per_step"]["median"]


def _row(res, scenario, plant, est):
    return next(a for a in res["accuracy"] if (a["scenario"], a["plant"], a["estimator"]) == (scenario, plant, est))


def test_quick_reference_properties(quick):
    res, _ = quick
    # shared/notes reference point: a plain EKF reaches 0.8-1.4 % on the paper tests
    for sc in ("paper-2hz-high", "paper-4hz-low"):
        assert _row(res, sc, "bouc-wen", "ekf")["nrmse"] < 0.02
    # hpf vs its transfer function: |1 - H| = 7.5 % at 2 Hz, 3.7 % at 4 Hz for a pure sine; the
    # start-up transient of the suspension adds low-frequency content (error grows, not shrinks)
    h2 = _row(res, "paper-2hz-high", "bouc-wen", "hpf")["nrmse"]
    h4 = _row(res, "paper-4hz-low", "bouc-wen", "hpf")["nrmse"]
    assert 0.07 < h2 < 0.15 and 0.035 < h4 < 0.12
    # the bias state removes what the plain EKF cannot: 0.1 m/s^2 on a_s - a_u (harsh set)
    assert _row(res, "iso-B-15", "bouc-wen-mass1.15", "ekf-b")["nrmse"] < \
        0.5 * _row(res, "iso-B-15", "bouc-wen-mass1.15", "ekf")["nrmse"]
    # the HPF does not depend on the current: a current step is no event for it
    iso = _row(res, "iso-B-15", "bouc-wen-mass1.15", "hpf")
    assert iso["recovery_ms"] is not None and iso["recovery_ms"] < 20


def test_missing_build_is_one_line_exit_2(tmp_path):
    import os
    import subprocess
    env = dict(os.environ, MROBS_BUILD_DIR=str(tmp_path / "nothing"))
    res = subprocess.run([sys.executable, str(Path(matrix.__file__)), "--quick", "--no-figures", "--out-dir",
                          str(tmp_path / "out")], capture_output=True, text=True, env=env)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert lines[-1].startswith("mrobs bench matrix: error: ") and "mrobs-sim" in lines[-1]
    assert "missing" in lines[-1]


def test_markdown_section_from_result(quick):
    res, _ = quick
    md = matrix.format_markdown(res)
    assert res["date"] in md and res["machine"] in md
    assert md.count("| nominal | bouc-wen | paper-2hz-high |") == 1
    assert "instructions/step" in md


def test_quick_reports_the_start_up_bias_estimate(quick):
    """Every ts run carries the core's start-up bias estimate as mrobs-bench-run printed it, and
    the record is consistent with observer.h's rule: applied only when |t| exceeds MROBS_BIAS_LS_T
    . Without a sensor bias (nominal set) it must not be applied; with the harsh set's
    0.1 m/s^2 on a_s - a_u a missed bar names it in its detail."""
    res, _ = quick
    import re
    header = Path(__file__).resolve().parents[2] / "firmware" / "core" / "include" / "mrobs" / "observer.h"
    t_crit = float(re.search(r"#define MROBS_BIAS_LS_T ([0-9.]+)f", header.read_text()).group(1))
    for a in res["accuracy"]:
        if a["estimator"] != "ts":
            assert "bias_estimate" not in a
            continue
        b = a["bias_estimate"]
        assert math.isfinite(b["delta_mps2"]) and math.isfinite(b["t"])
        if b["applied"]:
            assert abs(b["t"]) > t_crit, a
        if a["sensors"] == "nominal":
            assert not b["applied"], a
    for bar in res["bars"]:
        if not bar["pass"] and " harsh:" in bar["bar"] and not bar["bar"].startswith("perfect"):
            assert "start-up bias estimate" in bar["detail"], bar
