#!/usr/bin/env python3
"""tools/mrobs replay: run the observer core (host build) over a logged drive.

    tools/mrobs replay --in LOG.csv --out EST.csv [--gains DIR] [--cmd-applied] [--flags]

LOG.csv: header with t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A (extra columns
ignored; current_meas_A used if present), one row per 1 ms sample; nan marks an invalid sample
(passed to the core, never dropped); t_s must increase by the gains' Ts (1 ms) +-10 % per row, so
a lost sample is a row of nan, not a gap. EST.csv: t_s,v_rel_est_mps,status, one row per input
row; status VALID, DEGRADED (an input rejected, or the 2 s warm-up after the start and after an
INVALID stretch: the estimate is converging) or INVALID (after the gains' invalid_after_samples
consecutive rejected samples, 50 in gains/default; v = 0). --flags adds two columns: flags, the
step's MROBS_F_* event bits (firmware/core/include/mrobs/observer.h) in hex, e.g. 0x0800 while the
Kalman acquisition runs, 0x0003 for a sample with both accelerations rejected, 0x2000 on the
sample where the start-up bias estimate was applied (observer.h), 0x1000 while the
error an input gap left is predicted above 2 mm/s; and gap_error_sd_mps, that prediction (the
standard deviation of the velocity error the last gap left, 0 when none is tracked).
Command timing: row k's current_cmd_A is taken as the command ISSUED at t_k (held until t_k+1,
as host_sim writes it and an ECU logs it), so the core's step k gets row k-1's command, the one in
effect while row k's accelerations built up; --cmd-applied: the column already holds that.
--gains DIR: a gains/<name>/ folder written by tools/mrobs synth; its design.json table fields
are packed into the gain_table.h byte layout and validated by the core (CRC-32 included).
Default: gains/default/, linked into the binary.

The work is done by the C binary build/host-release/tools/replay/mrobs-replay (MROBS_BUILD_DIR);
this wrapper only resolves the gains. Exit 0 ok, 1 malformed input, 2 usage/gains/IO errors,
with a one-line reason naming the file (and line or field).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))

# gain_table.h field order: (name, struct code, count)
LAYOUT = [("schema_version", "I", 1), ("form", "I", 1), ("n_states", "I", 1), ("n_vertices", "I", 1),
          ("invalid_after_samples", "I", 1), ("acq_samples", "I", 1), ("sprung_fill_max_samples", "I", 1),
          ("Ts_s", "f", 1), ("m_s_kg", "f", 1), ("k_s_N_per_m", "f", 1),
          ("c0a_Ns_per_m", "f", 1), ("c0b_Ns_per_mA", "f", 1), ("k0_N_per_m", "f", 1),
          ("alpha_a_N_per_m", "f", 1), ("alpha_b_N_per_mA", "f", 1), ("A", "f", 1), ("beta_per_m2", "f", 1),
          ("gamma_per_m2", "f", 1), ("current_lag", "f", 1), ("current_max_A", "f", 1),
          ("accel_limit_mps2", "f", 1), ("premise_min", "f", 3), ("premise_max", "f", 3),
          ("state_min", "f", 4), ("state_max", "f", 4), ("gain", "f", 32), ("gain_acq", "f", 32)]
TABLE_BYTES = 400   # schema 3


def die(msg: str, code: int = 2) -> "NoReturn":  # noqa: F821
    print(f"mrobs replay: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def pack_table(design: Path) -> bytes:
    """design.json 'table.fields' -> the struct's bytes, crc32 as recorded (the core re-checks it)."""
    try:
        doc = json.loads(design.read_text())
        tab = doc["table"]
        fields = tab["fields"]
    except FileNotFoundError:
        die(f"{design}: no such file (is the --gains folder a gains/<name>/ written by tools/mrobs synth?)")
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        die(f"{design}: not a synth design record with table.fields ({type(e).__name__}: {e})")
    out = bytearray()
    for name, code, count in LAYOUT:
        if name not in fields:
            die(f"{design}: table.fields.{name} missing")
        v = fields[name]
        flat = [x for row in v for x in row] if name in ("gain", "gain_acq") else (v if count > 1 else [v])
        if len(flat) != count:
            die(f"{design}: table.fields.{name} has {len(flat)} values, want {count}")
        try:
            out += struct.pack(f"<{count}{code}", *[int(x) if code == "I" else float(x) for x in flat])
        except (struct.error, ValueError, TypeError) as e:
            die(f"{design}: table.fields.{name}: {e}")
    crc_text = str(tab.get("crc32", ""))
    try:
        crc = int(crc_text, 16) if crc_text.lower().startswith("0x") else int(crc_text)
    except ValueError:
        die(f"{design}: table.crc32 '{crc_text}' is not a number")
    if zlib.crc32(bytes(out)) & 0xFFFFFFFF != crc:
        die(f"{design}: table.crc32 0x{crc:08X} does not match the packed fields "
            f"(0x{zlib.crc32(bytes(out)) & 0xFFFFFFFF:08X}): the record is corrupt or hand-edited")
    out += struct.pack("<I", crc)
    assert len(out) == TABLE_BYTES
    return bytes(out)


CANDUMP_LINE = re.compile(r"^\(\d+\.\d+\) \S+ [0-9A-Fa-f]+##?[0-9A-Fa-f]")


def is_candump(path: Path) -> bool:
    try:
        with open(path, errors="replace") as f:
            for line in f:
                if line.strip():
                    return bool(CANDUMP_LINE.match(line))
    except OSError as e:
        die(f"{path}: cannot read ({e.strerror})")
    return False


def candump_to_replay_csv(log: Path, out: Path) -> None:
    """Decode a candump -l log with the DBC (tools/demo/candump_to_csv.py) into the replay CSV."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "demo"))
    import candump_to_csv  # noqa: E402  (tools/demo; needs cantools from the venv)
    try:
        rows = candump_to_csv.convert(log)
    except candump_to_csv.ConvertError as e:
        die(str(e))
    with open(out, "w") as f:
        candump_to_csv.write_csv(rows, f)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs replay", description=__doc__.split("\n\n")[0],
                                 epilog="\n\n".join(__doc__.split("\n\n")[2:]),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--in", dest="inp", required=True, type=Path,
                    help="logged drive: CSV, or a `candump -l` log decoded with firmware/can/mrobs.dbc")
    ap.add_argument("--format", choices=["auto", "csv", "candump"], default="auto",
                    help="input format (auto: a candump -l log starts with '(<seconds>) <interface> <id>#')")
    ap.add_argument("--out", required=True, type=Path, help="estimate CSV to write")
    ap.add_argument("--gains", type=Path, help="gains/<name>/ folder (default gains/default, linked in)")
    ap.add_argument("--cmd-applied", action="store_true",
                    help="current_cmd_A of row k is the command in effect over (t_k-1, t_k] (no one-row shift)")
    ap.add_argument("--flags", action="store_true",
                    help="add the columns flags (the MROBS_F_* event bits of each step, observer.h, hex) and "
                         "gap_error_sd_mps (the predicted error an input gap left)")
    ns = ap.parse_args(argv)
    exe = BUILD / "tools" / "replay" / "mrobs-replay"
    if not exe.exists():
        die(f"{exe}: not built (cmake --build {BUILD} --target mrobs-replay)")
    cmd = [str(exe), "--in", str(ns.inp), "--out", str(ns.out)] + (["--cmd-applied"] if ns.cmd_applied else []) + \
        (["--flags"] if ns.flags else [])
    with tempfile.TemporaryDirectory(prefix="mrobs-replay-") as tmp:
        if ns.format == "candump" or (ns.format == "auto" and is_candump(ns.inp)):
            csv_path = Path(tmp) / "candump.csv"
            candump_to_replay_csv(ns.inp, csv_path)
            cmd[cmd.index("--in") + 1] = str(csv_path)
        if ns.gains is not None:
            if not ns.gains.is_dir():
                die(f"{ns.gains}: --gains wants a gains/<name>/ folder")
            blob = Path(tmp) / "table.bin"
            blob.write_bytes(pack_table(ns.gains / "design.json"))
            cmd += ["--table", str(blob)]
        return subprocess.call(cmd)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
