"""Shared helpers of the baseline tests: paths, the runner, gain-table packing, CSV I/O."""
from __future__ import annotations

import json
import os
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
RUNNER = BUILD / "tools" / "bench" / "runner" / "mrobs-bench-run"
SIM = BUILD / "host_sim" / "mrobs-sim"
DESIGN = ROOT / "gains" / "default" / "design.json"

# gain_table.h field order (schema 3): 7 uint32, 14 scalar floats, then the arrays, then crc32.
U32_FIELDS = ["schema_version", "form", "n_states", "n_vertices", "invalid_after_samples", "acq_samples",
              "sprung_fill_max_samples"]
F32_FIELDS = ["Ts_s", "m_s_kg", "k_s_N_per_m", "c0a_Ns_per_m", "c0b_Ns_per_mA", "k0_N_per_m",
              "alpha_a_N_per_m", "alpha_b_N_per_mA", "A", "beta_per_m2", "gamma_per_m2", "current_lag",
              "current_max_A", "accel_limit_mps2"]


def default_fields() -> dict:
    return json.loads(DESIGN.read_text())["table"]["fields"]


def pack_table(fields: dict) -> bytes:
    """Raw mrobs_gain_table_t bytes (little-endian, CRC-32/ISO-HDLC over the bytes before crc32)."""
    b = struct.pack("<7I", *[int(fields[k]) for k in U32_FIELDS])
    b += struct.pack("<14f", *[float(fields[k]) for k in F32_FIELDS])
    for k in ("premise_min", "premise_max", "state_min", "state_max"):
        b += struct.pack(f"<{len(fields[k])}f", *fields[k])
    for k in ("gain", "gain_acq"):
        for row in fields[k]:
            b += struct.pack("<4f", *row)
    assert len(b) == 396, len(b)
    return b + struct.pack("<I", zlib.crc32(b) & 0xFFFFFFFF)


def write_inputs(path: Path, t, a_s, a_u, cmd) -> None:
    arr = np.column_stack([t, a_s, a_u, cmd])
    np.savetxt(path, arr, delimiter=",", fmt=["%.3f", "%.9e", "%.9e", "%.6g"],
               header="t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A", comments="")


def load_csv(path: Path) -> dict:
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def run_estimator(est: str, inp: Path, out: Path, *extra, check=True) -> subprocess.CompletedProcess:
    assert RUNNER.exists(), f"{RUNNER}: build target mrobs-bench-run"
    res = subprocess.run([str(RUNNER), "--estimator", est, "--in", str(inp), "--out", str(out),
                          *[str(e) for e in extra]], capture_output=True, text=True)
    if check:
        assert res.returncode == 0, res.stderr
    return res
