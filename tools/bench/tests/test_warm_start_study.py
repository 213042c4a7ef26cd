"""tools/mrobs warm-start-study (tools/bench/warm_start_study.py): a relative-acceleration bias
stored from the previous drive, handed to the core's warm start, takes out the harsh sensor set's
power-up bias where the cold start's start-up estimate is not significant (model mismatch)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[3]))
STUDY = ROOT / "tools" / "bench" / "warm_start_study.py"
RUNNER = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release")) / "tools" / "bench" / "runner" \
    / "mrobs-bench-run"


def test_stored_bias_takes_out_the_power_up_bias_under_mismatch(tmp_path):
    """Spencer plant (mismatch), harsh sensors (0.1 m/s^2 on a_s - a_u from power-up), paper 2 Hz
    low and ISO B 15: cold, the start-up estimate is not applied (t = 2.2 and 4.7 < 4.78) and ts
    leaves 27.7 / 54.4 % NRMSE; the cold drive ends with b within 5 % of the true 0.1 (0.0975 /
    0.0979 measured), and the second drive warm-started with it reaches the 5 % mismatch bar
    (2.94 / 3.10 % measured 2026-12-25). Fails if the warm start dropped the bias (it would be
    the cold figure again) or if b did not converge over the cold drive."""
    js = tmp_path / "w.json"
    r = subprocess.run([sys.executable, str(STUDY), "--plants", "spencer", "--roads", "paper-2hz-low,iso-B-15",
                        "--json", str(js), "--check-warm-ts", "0.05"], capture_output=True, text=True,
                       env=dict(os.environ, MROBS_PROGRESS="0"), timeout=300)
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads(js.read_text())["rows"]
    assert [x["scenario"] for x in rows] == ["paper-2hz-low", "iso-B-15"]
    for x in rows:
        assert x["b_end_cold_mps2"] == pytest.approx(0.1, rel=0.05), x
        assert x["cold"]["nrmse"] > 0.15 and x["warm"]["nrmse"] <= 0.05, x
        # the warm drive keeps b where it was handed over (held, then the same sensors)
        assert x["b_end_warm_mps2"] == pytest.approx(x["b_end_cold_mps2"], rel=0.05), x


@pytest.mark.parametrize("args, want", [
    (["--estimator", "ekf", "--warm-start-bias-mps2", "0.1"], "only for --estimator ts"),
    (["--estimator", "ts", "--warm-start-bias-mps2", "nan"], "--warm-start-bias-mps2: 'nan' is not a finite number"),
    (["--estimator", "ts", "--warm-start-bias-mps2", "1e9"], "--warm-start-bias-mps2 1e+09: refused by the core"),
])
def test_warm_start_option_bad_values_are_one_line(tmp_path, args, want):
    csv = tmp_path / "s.csv"
    csv.write_text("t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A\n0,0,0,0\n")
    r = subprocess.run([str(RUNNER), *args, "--in", str(csv)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and want in r.stderr, r.stderr


@pytest.mark.parametrize("args, want", [
    (["--roads", "nosuch"], "--roads: nosuch not among"),
    (["--plants", ","], "--plants: (empty)"),
    (["--plants", "spencer", "--roads", "paper-2hz-low", "--json", "/nonexistent-dir/w.json"], "--json /nonexistent-dir/w.json"),
])
def test_bad_arguments_are_one_line(args, want):
    r = subprocess.run([sys.executable, str(STUDY), *args], capture_output=True, text=True,
                       env=dict(os.environ, MROBS_PROGRESS="0"), timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and want in r.stderr, r.stderr
