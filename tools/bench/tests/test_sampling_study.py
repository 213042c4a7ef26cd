"""tools/mrobs sampling-study (tools/bench/sampling_study.py): on the pothole the benchmark's
point sampling causes most of ts's error (host_sim/README.md "Sampling floor"). The
integrate-and-dump sensor it uses is host_sim's, tested in tools/sim/tests/test_cli.py."""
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


def test_pothole_error_is_mostly_sampling(tmp_path):
    """On the benchmark's pothole (bench vehicle, nominal sensors, seed 1) the 1 kHz floor moves by
    >= 20 mm/s within 0.1 s on every bar plant, and with interval sampling ts's NRMSE falls to
    <= 3 % (measured 0.34 / 2.73 / 1.46 / 0.95 %, against 7.83 / 6.57 / 6.36 / 11.03 % point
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
