"""The ECU's stored bias (mrobs-ecu --bias-store, firmware/port/linux/src/retain.h) over a real
vcan0: consecutive drives of the same car with the benchmark's harsh sensors (+0.05 / -0.05 m/s^2
from power-up, 0.1 m/s^2 on a_s - a_u) on the dyno-fitted Spencer plant (model mismatch: the core's
start-up bias estimate is not significant there, tools/bench "start-up bias estimate not applied").

  drive 1 (10 s, seed 1): no record, cold start; at the clean stop the ECU stores its b;
  drive 2 (10 s, seed 2): warm start with exactly that b (bit for bit through the file), better
                          NRMSE than drive 1, and it stores a b nearer the true 0.1;
  drive 3 (2 s, seed 3):  ends inside the warm start's 5 s warm-up (not VALID): the record must
                          stay byte for byte as drive 2 left it (an unlearnt b is never stored).

Measured 2026-12-25 (QEMU guest): drive 1 36.4 % NRMSE, stored b = 0.0685 m/s^2; drive 2 15.8 %,
stored 0.0837. The bounds below are looser than these (half the NRMSE, b moving toward 0.1) and
are what the stored bias must buy whatever the exact numbers; the numbers of the second drive with
the bias of a whole drive are in tools/mrobs warm-start-study.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SOURCE = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SOURCE / "build" / "host-release"))
PARAMS = SOURCE / "test" / "golden" / "harsh_sensors.params"   # the bench's harsh bias
FIT = SOURCE / "gains" / "fit" / "damper_fit.json"
TRUE_BIAS = 0.1


def _drive(out: Path, store: Path, seed: int, duration_s: float) -> dict:
    js = out / "summary.json"
    p = subprocess.run([sys.executable, str(SOURCE / "tools" / "demo" / "mrobs_demo.py"), "--plant", "spencer",
                        "--spencer-fit", str(FIT), "--params", str(PARAMS), "--bias-store", str(store),
                        "--duration", str(duration_s), "--seed", str(seed), "--out", str(out), "--json", str(js),
                        "--no-plot", "--quiet"],
                       capture_output=True, text=True, timeout=600, cwd=SOURCE,
                       env=dict(os.environ, MROBS_SOURCE_DIR=str(SOURCE), MROBS_BUILD_DIR=str(BUILD)))
    sys.stdout.write(p.stdout)
    sys.stderr.write(p.stderr[-2000:])
    # exit 1 = a demo bar missed (the 2 % NRMSE bar is the nominal sensors' and is not this test's)
    assert p.returncode in (0, 1), f"demo run failed (exit {p.returncode}): {p.stderr[-1500:]}"
    s = json.loads(js.read_text())
    assert s["frames"]["lost"] == 0 and s["ecu_status"]["config_fault"] == 0, s["frames"]
    return s


@pytest.fixture(scope="module")
def drives() -> dict:
    base = BUILD / "test" / "integration" / "bias_store"   # in the build tree, as the demo test's
    shutil.rmtree(base, ignore_errors=True)
    base.mkdir(parents=True)
    store = base / "store.bin"
    d1 = _drive(base / "d1", store, 1, 10.0)
    rec1 = store.read_bytes()
    d2 = _drive(base / "d2", store, 2, 10.0)
    rec2 = store.read_bytes()
    d3 = _drive(base / "d3", store, 3, 2.0)
    return {"d1": d1, "d2": d2, "d3": d3, "rec1": rec1, "rec2": rec2, "rec3": store.read_bytes()}


def test_first_drive_starts_cold_and_stores_its_bias(drives):
    bs = drives["d1"]["bias_store"]
    assert bs["enabled"] and not bs["loaded"], bs
    assert bs["written"] and 0.0 < bs["b_written_mps2"] < 1.5 * TRUE_BIAS, bs
    assert len(drives["rec1"]) == 16 and drives["rec1"][:4] == b"MRBS"


def test_second_drive_starts_with_that_bias_and_is_better(drives):
    b1, b2 = drives["d1"]["bias_store"], drives["d2"]["bias_store"]
    assert b2["loaded"] and b2["b_loaded_mps2"] == b1["b_written_mps2"], (b1, b2)   # %.9g: float32 exact
    assert drives["d2"]["nrmse"] < 0.5 * drives["d1"]["nrmse"], (drives["d1"]["nrmse"], drives["d2"]["nrmse"])
    assert b2["written"] and abs(b2["b_written_mps2"] - TRUE_BIAS) < abs(b1["b_written_mps2"] - TRUE_BIAS), (b1, b2)


def test_a_drive_that_ends_before_valid_leaves_the_record(drives):
    b3 = drives["d3"]["bias_store"]
    assert b3["loaded"] and not b3["written"], b3
    assert drives["d3"]["ecu_status"]["valid"] == 0, drives["d3"]["ecu_status"]
    assert drives["rec3"] == drives["rec2"] != drives["rec1"]
