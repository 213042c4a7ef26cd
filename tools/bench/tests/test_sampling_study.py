"""tools/mrobs sampling-study (tools/bench/sampling_study.py): the interval-sampled variant is
what it says (its trapezoid is the mid-interval truth, analytically), and on the pothole the
benchmark's point sampling causes most of ts's error (host_sim/README.md "Sampling floor")."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[3]))
STUDY = ROOT / "tools" / "bench" / "sampling_study.py"
sys.path.insert(0, str(STUDY.parent))


def test_interval_variant_integrates_to_the_mid_interval_truth():
    """With m_k = (v_k - v_{k-1})/Ts the trapezoid telescopes: v0 + Ts/2 sum (m_j + m_{j-1}) =
    (v_k + v_{k-1})/2 + Ts m_0/2, whatever v is; the noise part of the channel is untouched."""
    import sampling_study as ss

    rng = np.random.default_rng(7)
    n, ts = 3000, 1e-3
    t = np.arange(n) * ts
    v = 0.1 * np.sin(2 * np.pi * 2 * t) + np.cumsum(rng.normal(0, 1e-3, n))   # any signal
    a_s = rng.normal(0, 1.0, n)
    a_u = rng.normal(0, 1.0, n)
    noise = rng.normal(0, 0.02, n)
    sim = {"t_s": t, "v_rel_true_mps": v, "accel_sprung_true_mps2": a_s, "accel_unsprung_true_mps2": a_u,
           "accel_unsprung_mps2": a_u + noise}
    alt = ss.interval_variant(sim, ts)
    arel = a_s - alt["accel_unsprung_true_mps2"]
    trap = v[0] + np.concatenate(([0.0], np.cumsum(0.5 * ts * (arel[1:] + arel[:-1]))))
    v_mid = np.concatenate(([v[0]], 0.5 * (v[1:] + v[:-1])))
    assert np.max(np.abs(trap[1:] - v_mid[1:] - 0.5 * ts * arel[0])) < 1e-12
    np.testing.assert_allclose(alt["accel_unsprung_mps2"] - alt["accel_unsprung_true_mps2"], noise, atol=1e-12)
    assert sim["accel_unsprung_true_mps2"] is a_u   # the input is not modified


def test_pothole_error_is_mostly_sampling(tmp_path):
    """On the benchmark's pothole (bench vehicle, nominal sensors, seed 1) the 1 kHz floor moves by
    >= 20 mm/s within 0.1 s on every bar plant, and with interval sampling ts's NRMSE falls to
    <= 3 % (measured 0.35 / 2.72 / 1.47 / 0.96 %, against 7.83 / 6.57 / 6.36 / 11.03 % point
    sampled): at least 2x lower on every plant. The filtered variant (host_sim's 500 Hz
    anti-alias filter) lies between: below point sampling on every plant (5.35 / 4.51 / 5.70 /
    4.94 %), above interval sampling."""
    js = tmp_path / "s.json"
    env = dict(os.environ, MROBS_SOURCE_DIR=str(ROOT))
    r = subprocess.run([sys.executable, str(STUDY), "--roads", "pothole", "--json", str(js),
                        "--check-interval-ts", "0.03"], capture_output=True, text=True, env=env, timeout=300)
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    runs = json.loads(js.read_text())["runs"]
    assert {x["plant"] for x in runs} == {"bouc-wen", "spencer", "bouc-wen-mass0.85", "bouc-wen-mass1.15"}
    for x in runs:
        assert x["sampling_jump_mps"] >= 0.020, x
        assert x["interval"]["ts"] <= 0.03 and x["point"]["ts"] >= 2.0 * x["interval"]["ts"], x
        assert x["interval"]["ts"] < x["filtered"]["ts"] < x["point"]["ts"], x


@pytest.mark.parametrize("args, want", [
    (["--roads", "nosuch"], "unknown road 'nosuch'"),
    (["--plants", "bouc-wen,nosuch"], "unknown plant 'nosuch'"),
    (["--roads", ","], "--roads: empty list"),
    (["--anti-alias-hz", "0.5"], "--anti-alias-hz: 0.5 outside [1, 1e5) Hz"),
    (["--roads", "bump", "--plants", "bouc-wen", "--json", "/nonexistent-dir/s.json"], "--json /nonexistent-dir/s.json"),
])
def test_bad_arguments_are_one_line(args, want):
    r = subprocess.run([sys.executable, str(STUDY), *args], capture_output=True, text=True,
                       env=dict(os.environ, MROBS_SOURCE_DIR=str(ROOT)), timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and want in r.stderr, r.stderr
