#!/usr/bin/env python3
"""Compare committed gain sets on the bench harness (tools/bench/matrix.py's simulator runs, metrics
and estimators): the firmware core (`mrobs-bench-run --estimator ts --table SET.bin`) with each set,
next to the `ekf` and `ekf-b` baselines (which run on gains/default's model, as in the matrix).

    bench_gains.py [--sets default,robust] [--sensors nominal,harsh] [--json FILE] [--work DIR]

Scenarios: the matrix's plants (bouc-wen, spencer, bouc-wen mass x0.85 / x1.15) x the six paper
tests, ISO 8608 B/C at 15/25 m/s (switching current) and bump/pothole; seed 1, as the matrix.
Prints one row per run (NRMSE %, recovery ms of ts) and a bar summary per set:
  perfect model paper tests: ts <= 2 %, ts/ekf <= 1.25 (nominal), ts/ekf-b <= 1.25 (harsh);
  mismatch (paper + ISO roads): ts <= 5 %; paper-test recovery <= 100 ms.
Exit 0 = done (bars are reported, not gated), 2 = something missing (one-line reason).
Environment: MROBS_BUILD_DIR (host tree, default build/host-release).
"""
from __future__ import annotations

import argparse
import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", HERE.parent.parent)).resolve()
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tools" / "bench"))

ISO = ["iso-B-15", "iso-B-25", "iso-C-15", "iso-C-25"]
EXTRA = ["bump", "pothole"]
MISMATCH = ["spencer", "bouc-wen-mass0.85", "bouc-wen-mass1.15"]


def table_bin(design: Path, out: Path) -> Path:
    """The raw mrobs_gain_table_t (260 bytes + CRC) of a set, from its design.json fields."""
    from synthlib import table as T
    tab = json.loads(design.read_text())["table"]["fields"]
    b = T.pack(tab)
    crc = zlib.crc32(b) & 0xFFFFFFFF
    rec_crc = int(json.loads(design.read_text())["table"]["crc32"], 16)
    if crc != rec_crc:
        raise SystemExit(f"bench_gains: error: {design}: table CRC 0x{crc:08X} != recorded {rec_crc:#010x}")
    out.write_bytes(b + struct.pack("<I", crc))
    return out


def main(argv: list[str]) -> int:
    import matrix as M

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", default="default,robust",
                    help="gain sets: NAME (gains/NAME/) or a folder path with a design.json")
    ap.add_argument("--design", default=None,
                    help="design.json whose vehicle and damper the plants use and whose table the ekf/ekf-b "
                         "baselines run on (default: the first set's)")
    ap.add_argument("--sensors", default="nominal,harsh")
    ap.add_argument("--json", default=None)
    ap.add_argument("--work", default=str(ROOT / "out" / "bench-gains"))
    a = ap.parse_args(argv)
    work = Path(a.work)
    (work / "sim").mkdir(parents=True, exist_ok=True)
    sets = [s for s in a.sets.split(",") if s]
    sensors = [s for s in a.sensors.split(",") if s]
    for s in sensors:
        if s not in M.SENSORS:
            print(f"bench_gains: error: --sensors: unknown set '{s}' (have {', '.join(M.SENSORS)})", file=sys.stderr)
            return 2
    cols = []
    designs = []
    for s in sets:
        d = (Path(s) if "/" in s else ROOT / "gains" / s) / "design.json"
        if not d.exists():
            print(f"bench_gains: error: {d}: missing (no gain set '{s}')", file=sys.stderr)
            return 2
        designs.append(d)
        cols.append((s, "ts", table_bin(d, work / f"{Path(s).name}.bin")))
    plant_design = Path(a.design) if a.design else designs[0]
    M.DESIGN = plant_design   # the plants' vehicle + Bouc-Wen damper, and the EKF's noise design
    base_tab = table_bin(plant_design, work / "baseline_model.bin")
    cols = [("ekf", "ekf", base_tab), ("ekf-b", "ekf-b", base_tab)] + cols
    sets = [s for s in sets]
    runner = M.HOST / "tools" / "bench" / "runner" / "mrobs-bench-run"
    noise = M._design_noise()
    runs = [(r, p, s) for s in sensors for p in ["bouc-wen"] + MISMATCH for r in M.PAPER + ISO + EXTRA]
    res = []
    try:
        for road, plant, sen in runs:
            csv = work / "sim" / f"{road}_{plant}_{sen}.csv"
            if not csv.exists():
                M.simulate(road, plant, sen, csv, work)
            sim = M._load_csv(csv)
            row = {"scenario": road, "plant": plant, "sensors": sen}
            for lab, est, tb in cols:
                out = work / "est.csv"
                cmd = [M._need(runner, "build target mrobs-bench-run"), "--estimator", est, "--in", csv, "--out", out,
                       "--noise-sprung-mps2", noise, "--noise-unsprung-mps2", noise]
                if tb is not None:
                    cmd += ["--table", tb]
                M._run(cmd, f"mrobs-bench-run {lab} {csv.name}")
                row[lab] = M.run_metrics(sim, M._load_csv(out)["v_est_mps"])
            res.append(row)
            print(f"{sen:7} {plant:18} {road:15} | " + " ".join(f"{lab}={100 * row[lab]['nrmse']:6.2f}" for lab, _, _ in cols)
                  + " | rec " + " ".join(f"{row[s]['recovery_ms'] if row[s]['recovery_ms'] is not None else float('nan'):4.0f}"
                                         for s in sets), flush=True)
    except M.MatrixError as e:
        print(f"bench_gains: error: {e}", file=sys.stderr)
        return 2
    print()
    for s in sets:
        def worst(f):
            v = [(r[s]["nrmse"], r) for r in res if f(r)]
            if not v:
                return "-"
            m, r = max(v, key=lambda t: t[0])
            n_over = sum(1 for x, _ in v if x > 0.05) if "mism" in str(f) else None
            return f"{100 * m:.2f} % ({r['scenario']}, {r['plant']}, {r['sensors']})"
        for sen in sensors:
            pp = [r for r in res if r["plant"] == "bouc-wen" and r["scenario"] in M.PAPER and r["sensors"] == sen]
            mm = [r for r in res if r["plant"] in MISMATCH and r["scenario"] in M.PAPER + ISO and r["sensors"] == sen]
            ref = "ekf" if sen == "nominal" else "ekf-b"
            rat = max(r[s]["nrmse"] / r[ref]["nrmse"] for r in pp)
            over = sum(1 for r in mm if r[s]["nrmse"] > 0.05)
            rec = [r[s]["recovery_ms"] for r in res if r["scenario"] in M.PAPER and r["sensors"] == sen
                   and r[s]["recovery_ms"] is not None]
            print(f"{s:8} {sen:7}: perfect-model paper max {100 * max(r[s]['nrmse'] for r in pp):.2f} % (bar 2), "
                  f"ts/{ref} max {rat:.2f} (bar 1.25); mismatch paper+ISO max "
                  f"{100 * max(r[s]['nrmse'] for r in mm):.2f} % (bar 5; {over}/{len(mm)} runs over); "
                  f"ekf there {100 * max(r['ekf']['nrmse'] for r in mm):.2f} %, ekf-b {100 * max(r['ekf-b']['nrmse'] for r in mm):.2f} %; "
                  f"bump/pothole max {100 * max(r[s]['nrmse'] for r in res if r['scenario'] in EXTRA and r['sensors'] == sen):.2f} %; "
                  f"paper recovery max {max(rec):.0f} ms (bar 100)")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
