#!/usr/bin/env python3
"""Regenerate (or check) the golden traces of the observer core: the paper's six sine tests.

    test/golden/regenerate.py            rewrite test/golden/data/golden_{inputs,expected}.tar.gz
    test/golden/regenerate.py --check    regenerate into a temp dir and compare with the committed
                                         archives (exit 1 naming the first member that differs)

Each trace: host_sim (build/host-release/host_sim/mrobs-sim) runs the scenario paper-<f>-<lvl> with
the plant parameters of gains/default/design.json (perfect plant model: the plant is the model the
gains were designed on), accelerometer noise 0.02 m/s^2 RMS per channel, seed fixed per trace; the
sensor columns become the observer inputs (float32; the command column shifted by one row, see
current_cmd_A in observer.h) and v_rel_true the accuracy reference
(<name>.in, golden_inputs.tar.gz), and the host build of the core (test/golden/mrobs_golden_check
--emit) writes the expected outputs (<name>.exp, golden_expected.tar.gz, with manifest.json). A
seventh, paper-2hz-high-harsh, is paper-2hz-high through the harsh sensors (0.03 m/s^2 noise, a
+0.05 / -0.05 m/s^2 accelerometer bias from power-up: harsh_sensors.params; it pins the start-up bias
estimate, observer.h); an eighth trace, paper-2hz-high-faults, is paper-2hz-high with the deterministic sensor faults of
golden_faults() (golden_trace.c: NaN, Inf, out-of-range, bit patterns, long dropouts) applied while
reading: it pins the rejection, INVALID and re-initialisation paths host vs Cortex-M4F; its
accuracy is not judged. Layout: golden_trace.h.

Paper current levels: the paper's damper ran 0 A -> 1.06 A ("low") or 2.12 A ("high") at 15 s. The
default damper's range is 0..1 A (design.json current_max_A), so the levels map linearly with the
paper's maximum onto ours: i = I_paper * (1.0 A / 2.12 A) -> low 0.5 A, high 1.0 A (same 1:2 ratio,
high = full current). host_sim's paper-* scenarios implement exactly these levels.

The archive is deterministic (sorted members, mtime 0, gzip mtime 0), so --check compares bytes.
A changed golden is committed with its reason (gains, plant or core change). Standard library only.
Environment: MROBS_BUILD_DIR (default build/host-release).
"""
from __future__ import annotations

import argparse
import csv
import gzip
import hashlib
import io
import json
import os
import re
import struct
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "test" / "golden" / "data"
ARCHIVES = {"inputs": DATA / "golden_inputs.tar.gz", "expected": DATA / "golden_expected.tar.gz"}
SCENARIOS = [  # (name, road, paper current, our current), seed = index + 1
    ("paper-2hz-low", "2 Hz / 14.8 mm", "0 -> 1.06 A", "0 -> 0.5 A"),
    ("paper-2hz-high", "2 Hz / 14.8 mm", "0 -> 2.12 A", "0 -> 1.0 A"),
    ("paper-3hz-low", "3 Hz / 10 mm", "0 -> 1.06 A", "0 -> 0.5 A"),
    ("paper-3hz-high", "3 Hz / 10 mm", "0 -> 2.12 A", "0 -> 1.0 A"),
    ("paper-4hz-low", "4 Hz / 8.2 mm", "0 -> 1.06 A", "0 -> 0.5 A"),
    ("paper-4hz-high", "4 Hz / 8.2 mm", "0 -> 2.12 A", "0 -> 1.0 A"),
]
NOISE_MPS2 = 0.02
# the eighth trace: paper-2hz-high through the harsh sensors (0.03 m/s^2 RMS noise, a
# +0.05 / -0.05 m/s^2 bias on the sprung / unsprung accelerometer from power-up), seed 7; it pins
# the start-up bias estimate (observer.h) host vs Cortex-M4F vs the reference, and is judged
HARSH = {"name": "paper-2hz-high-harsh", "road": "paper-2hz-high", "noise": 0.03, "seed": 7,
         "params": ROOT / "test" / "golden" / "harsh_sensors.params"}
HEADER = struct.Struct("<8sIIfIII")  # golden_trace.h (.in and .exp)
COLUMNS = ["accel_sprung_mps2", "accel_unsprung_mps2", "current_cmd_A", "v_rel_true_mps"]


def fail(msg: str) -> "NoReturn":  # noqa: F821
    print(f"regenerate: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(1)


def f32(x: float) -> bytes:
    return struct.pack("<f", x)


def sim_to_trace(sim: Path, design: Path, name: str, seed: int, out: Path, noise: float = NOISE_MPS2,
                 params: Path | None = None) -> list[str]:
    csv_path = out.with_suffix(".csv")
    cmd = [str(sim), name, "--design", str(design), "--noise-mps2", repr(noise), "--seed", str(seed),
           *(["--params", str(params)] if params else []), "--quiet", "--out", str(csv_path)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        fail(f"{' '.join(cmd)}: exit {res.returncode}: {res.stderr.strip().splitlines()[-1:]}")
    rows = bytearray()
    n = 0
    prev_issued = 0.0
    with open(csv_path, newline="") as fh:
        rd = csv.reader(fh)
        head = next(rd)
        try:
            idx = [head.index(c) for c in COLUMNS] + [head.index("t_s")]
        except ValueError as e:
            fail(f"{csv_path}: missing column ({e})")
        for line_no, rec in enumerate(rd, start=2):
            t = float(rec[idx[4]])
            if abs(t - n * 1e-3) > 1e-6:
                fail(f"{csv_path}:{line_no}: t_s {t} is not sample {n} at 1 kHz")
            vals = [float(rec[i]) for i in idx[:4]]
            # observer input timing (observer.h current_cmd_A): the command in effect over
            # (t_{k-1}, t_k] is the one host_sim issued at t_{k-1}
            issued = vals[2]
            vals[2] = issued if n == 0 else prev_issued
            prev_issued = issued
            rows += b"".join(f32(v) for v in vals)
            n += 1
    csv_path.unlink()
    out.write_bytes(HEADER.pack(b"MRGI0001", n, 4, 1e-3, 0, 0, 0) + bytes(rows))
    # the command as a user would type it from the repository root (no temp paths, and the build
    # tree as the placeholder BUILD: the asan tree's --check regenerates with its own mrobs-sim)
    shown = ["BUILD/host_sim/mrobs-sim", *cmd[1:-1], f"{out.stem}.csv"]
    shown[shown.index("--design") + 1] = _rel(design)
    if params:
        shown[shown.index("--params") + 1] = _rel(params)
    return shown


def _rel(p: Path) -> str:
    try:
        return str(Path(p).resolve().relative_to(ROOT))
    except ValueError:
        return Path(p).name


FAULT_BASE = "paper-2hz-high"


def build(build_dir: Path, table: Path | None, design: Path, outdir: Path) -> dict:
    sim = build_dir / "host_sim" / "mrobs-sim"
    check = build_dir / "test" / "golden" / "mrobs_golden_check"
    for p, what in ((sim, "host_sim binary (cmake --build build/host-release --target mrobs-sim)"),
                    (check, "golden checker (cmake --build build/host-release --target mrobs_golden_check)"),
                    (design, "default gain design record (tools/mrobs synth)")):
        if not p.exists():
            fail(f"{p}: missing {what}")
    raw = outdir / "raw"
    emit = outdir / "emit"
    raw.mkdir()
    emit.mkdir()
    manifest = {
        "format": "test/golden/golden_trace.h: <name>.in (MRGI0001, float32 rows accel_sprung_mps2, "
                  "accel_unsprung_mps2, current_cmd_A, v_rel_true_mps) in golden_inputs.tar.gz, <name>.exp "
                  "(MRGE0001, float32 v_rel_expected_mps, gains/out/in CRC-32) in golden_expected.tar.gz",
        "regenerate": "test/golden/regenerate.py",
        "plant": f"host_sim mrobs-sim, Bouc-Wen plant, parameters from {_rel(design)}",
        "noise_rms_mps2": NOISE_MPS2,
        "current_mapping": "paper 1.06 A / 2.12 A -> 0.5 A / 1.0 A: i = I_paper * 1.0 A / 2.12 A "
                           "(default damper range 0..1 A; ratio 1:2 kept, high = full current)",
        "nrmse": "RMS(v_hat - v_true) / RMS(v_true) over t >= 1 s",
        "traces": [],
    }
    for k, (name, road, paper_i, our_i) in enumerate(SCENARIOS):
        cmd = sim_to_trace(sim, design, name, k + 1, raw / f"{name}.in")
        manifest["traces"].append({"file": f"{name}.exp", "inputs": f"{name}.in", "scenario": name, "road": road,
                                   "current_paper": paper_i, "current": our_i, "seed": k + 1,
                                   "sim_command": cmd})
    if not HARSH["params"].exists():
        fail(f"{HARSH['params']}: missing (the harsh sensor set's host_sim parameters)")
    cmd = sim_to_trace(sim, design, HARSH["road"], HARSH["seed"], raw / f"{HARSH['name']}.in", HARSH["noise"],
                       HARSH["params"])
    manifest["traces"].append({"file": f"{HARSH['name']}.exp", "inputs": f"{HARSH['name']}.in",
                               "scenario": f"{HARSH['road']}, harsh sensors", "road": SCENARIOS[1][1],
                               "current_paper": SCENARIOS[1][2], "current": SCENARIOS[1][3],
                               "noise_rms_mps2": HARSH["noise"], "sensor_bias_mps2": {"sprung": 0.05, "unsprung": -0.05},
                               "seed": HARSH["seed"], "sim_command": cmd})
    manifest["traces"].append({"file": f"{FAULT_BASE}-faults.exp", "scenario": f"{FAULT_BASE} with injected faults",
                               "inputs": f"{FAULT_BASE}.in with golden_faults() of test/golden/golden_trace.c",
                               "accuracy": "not judged (dropouts); pins host/ARM identity of the "
                                           "DEGRADED/INVALID/re-init paths"})
    cmd = [str(check)] + (["--table", str(table)] if table else []) + ["--emit", str(emit)] + \
          [str(raw / t["file"].removesuffix(".exp")) for t in manifest["traces"]]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        fail(f"mrobs_golden_check --emit failed (exit {res.returncode}): {res.stdout.strip()} {res.stderr.strip()}")
    lines = {m.group(1): m for m in re.finditer(
        r"golden (\S+): emitted (\d+) samples, out crc (0x[0-9a-f]+), NRMSE ([0-9.]+) %", res.stdout)}
    for t in manifest["traces"]:
        data = (emit / t["file"]).read_bytes()
        hdr = HEADER.unpack_from(data)
        m = lines.get(t["file"].removesuffix(".exp"))
        if m is None:
            fail(f"no emit line for {t['file']} in: {res.stdout.strip()}")
        t.update({"n_samples": hdr[1], "gains_crc32": f"0x{hdr[4]:08X}", "out_crc32": f"0x{hdr[5]:08X}",
                  "in_crc32": f"0x{hdr[6]:08X}",
                  "nrmse_percent_at_generation": float(m.group(4)),
                  "sha256": hashlib.sha256(data).hexdigest()})
        print(f"regenerate: {t['file']}: {t['n_samples']} samples, NRMSE {m.group(4)} %, gains {t['gains_crc32']}, "
              f"out crc {t['out_crc32']}")
    return manifest


def pack(files: list[tuple[str, bytes]]) -> bytes:
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0, compresslevel=9) as gz:
        with tarfile.open(fileobj=gz, mode="w", format=tarfile.USTAR_FORMAT) as tar:
            for name, data in sorted(files):
                info = tarfile.TarInfo(name)
                info.size = len(data)
                info.mtime = 0
                info.mode = 0o644
                info.uid = info.gid = 0
                info.uname = info.gname = ""
                tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def archives(outdir: Path, manifest: dict) -> dict[str, bytes]:
    ins = [(p.name, p.read_bytes()) for p in sorted((outdir / "raw").glob("*.in"))]
    exps = [(t["file"], (outdir / "emit" / t["file"]).read_bytes()) for t in manifest["traces"]]
    exps.append(("manifest.json", (json.dumps(manifest, indent=2) + "\n").encode()))
    return {"inputs": pack(ins), "expected": pack(exps)}


def members(blob: bytes) -> dict[str, bytes]:
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
        return {m.name: tar.extractfile(m).read() for m in tar.getmembers() if m.isfile()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare a fresh regeneration with the committed archive")
    ap.add_argument("--table", type=Path, help="raw gain table bytes instead of the linked mrobs_gains_default")
    ap.add_argument("--design", type=Path, default=ROOT / "gains" / "default" / "design.json",
                    help="plant parameters for host_sim (default: the default gains' design record)")
    ap.add_argument("--build-dir", type=Path,
                    default=Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release")))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mrobs-golden-") as tmp:
        manifest = build(args.build_dir, args.table, args.design, Path(tmp))
        blobs = archives(Path(tmp), manifest)
    if args.check:
        for key, path in ARCHIVES.items():
            if not path.exists():
                fail(f"{path.relative_to(ROOT)}: missing; run test/golden/regenerate.py")
            old, new = members(path.read_bytes()), members(blobs[key])
            for name in sorted(set(old) | set(new)):
                if old.get(name) != new.get(name):
                    fail(f"{path.relative_to(ROOT)}: member {name} differs from a fresh regeneration "
                         f"(plant, gains or core changed): run test/golden/regenerate.py and commit with the reason")
        print(f"regenerate: {', '.join(str(p.relative_to(ROOT)) for p in ARCHIVES.values())} match a fresh regeneration")
        return 0
    DATA.mkdir(parents=True, exist_ok=True)
    for key, path in ARCHIVES.items():
        path.write_bytes(blobs[key])
        print(f"regenerate: wrote {path.relative_to(ROOT)} ({len(blobs[key])} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
