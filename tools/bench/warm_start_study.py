#!/usr/bin/env python3
"""tools/mrobs warm-start-study: what a relative-acceleration bias stored from the previous drive
buys on the benchmark's biased-sensor runs.

The results table starts every run cold (power-up, b = 0), as the issue's harsh sensor set
prescribes: a bias of +-0.05 m/s^2 per channel, 0.1 m/s^2 on a_s - a_u, present from power-up.
The core's start-up bias estimate (observer.h) takes it out in the first second where the fit is
significant; under model mismatch it often is not (|t| < 4.78), and the certified gains then
learn b at their ~0.1 /s rate, which leaves 20-50 % NRMSE over a 30 s run. An ECU does not have
to start cold: a bias is a property of the sensors, and the core's warm start
(mrobs_observer_warm_start: b kept and held for MROBS_RESTART_HOLD_S, no start-up estimate) can
begin a drive with the b its previous drive ended with. This study measures that, per run:

  cold   the benchmark's own run (tools/bench/matrix.py: vehicle, plants, roads, seed 1, sensors);
  warm   the same sensors on a second drive (the same road simulated with seed 2: other road
         and noise streams, the same sensor biases), warm-started with the b the cold drive
         ended with (mrobs-bench-run --warm-start-bias-mps2, which prints that final b).

Metrics as in the results table (NRMSE from 1 s, recovery after the current step). It is a
study, not a change of the benchmark: the table keeps the cold start, which is the issue's case.

  tools/mrobs warm-start-study [--sensors harsh,nominal] [--plants P,..] [--roads R,..] [--json FILE]
                               [--check-warm-ts NRMSE]

--check-warm-ts X: exit 1 unless every warm run's ts NRMSE is <= X (bar plants and the paper
roads). Bad arguments or a missing build product end with exit 2 and one line naming it.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import matrix  # noqa: E402  (the benchmark's own simulation and estimator runs)

BAR_PLANTS = ["spencer", "bouc-wen-mass0.85", "bouc-wen-mass1.15"]
FINAL_B = re.compile(r"ts: bias state at the end b = (\S+) m/s\^2")


def _ts(sim_csv: Path, out_csv: Path, noise: float, warm_bias: float | None) -> float:
    """Run the core over sim_csv; return the final b it printed."""
    runner = matrix._need(matrix.HOST / "tools" / "bench" / "runner" / "mrobs-bench-run",
                          "build target mrobs-bench-run")
    cmd = [runner, "--estimator", "ts", "--in", sim_csv, "--out", out_csv,
           "--noise-sprung-mps2", noise, "--noise-unsprung-mps2", noise]
    if warm_bias is not None:
        cmd += ["--warm-start-bias-mps2", f"{warm_bias:.6g}"]
    res = matrix._run(cmd, f"mrobs-bench-run ts {sim_csv.name}")
    m = FINAL_B.search(res.stderr)
    if m is None:
        raise matrix.MatrixError(f"mrobs-bench-run ts {sim_csv.name}: no final bias line on stderr")
    return float(m.group(1))


def _second_drive(road: str, plant: str, sensors: str, path: Path, work: Path) -> None:
    """matrix.simulate with seed 2 (the matrix's seed is 1): the next drive of the same car."""
    sim = matrix._need(matrix.HOST / "host_sim" / "mrobs-sim", "host_sim: build the host-release tree")
    s = matrix.SENSORS[sensors]
    cmd = [sim, road, "--design", matrix.DESIGN, *matrix.PLANTS[plant], "--noise-mps2", s["noise"],
           "--seed", "2", "--quiet", "--out", path]
    if road.startswith("iso-"):
        cmd += ["--current", matrix.SWITCHING]
    if s["params"]:
        pf = work / f"{sensors}.params"
        pf.write_text(s["params"])
        cmd += ["--params", pf]
    matrix._run(cmd, f"mrobs-sim {road} {plant} {sensors} seed 2")


def run(sensors: list[str], plants: list[str], roads: list[str], work: Path) -> list[dict]:
    noise = matrix._design_noise()
    rows = []
    jobs = [(se, pl, ro) for se in sensors for pl in plants for ro in roads]
    t0 = time.monotonic()
    for i, (se, pl, ro) in enumerate(jobs):
        matrix._progress(i, len(jobs), f"{ro} {pl} {se}", t0)
        cold_csv, warm_csv = work / f"{ro}_{pl}_{se}.csv", work / f"{ro}_{pl}_{se}.2.csv"
        matrix.simulate(ro, pl, se, cold_csv, work)
        _second_drive(ro, pl, se, warm_csv, work)
        b_end = _ts(cold_csv, work / "cold.est.csv", noise, None)
        cold = matrix.run_metrics(matrix._load_csv(cold_csv), matrix._load_csv(work / "cold.est.csv")["v_est_mps"])
        b2 = _ts(warm_csv, work / "warm.est.csv", noise, b_end)
        warm = matrix.run_metrics(matrix._load_csv(warm_csv), matrix._load_csv(work / "warm.est.csv")["v_est_mps"])
        rows.append({"sensors": se, "plant": pl, "scenario": ro, "b_end_cold_mps2": b_end, "b_end_warm_mps2": b2,
                     "cold": {"nrmse": cold["nrmse"], "recovery_ms": cold["recovery_ms"]},
                     "warm": {"nrmse": warm["nrmse"], "recovery_ms": warm["recovery_ms"]}})
    matrix._progress(len(jobs), len(jobs), "done", t0)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="mrobs warm-start-study", description=__doc__.splitlines()[0])
    ap.add_argument("--sensors", default="harsh", help="comma-separated sensor sets (default %(default)s)")
    ap.add_argument("--plants", default=",".join(BAR_PLANTS), help="default: the mismatch bar plants")
    ap.add_argument("--roads", default=",".join(matrix.PAPER), help="default: the six paper tests")
    ap.add_argument("--json", default=None, help="write the rows as JSON")
    ap.add_argument("--check-warm-ts", type=float, default=None, metavar="NRMSE")
    a = ap.parse_args(argv)
    want = {"sensors": (a.sensors, matrix.SENSORS), "plants": (a.plants, matrix.PLANTS),
            "roads": (a.roads, matrix.ROADS)}
    sel = {}
    for k, (txt, known) in want.items():
        sel[k] = [x for x in txt.split(",") if x]
        bad = [x for x in sel[k] if x not in known]
        if bad or not sel[k]:
            print(f"mrobs warm-start-study: error: --{k}: {','.join(bad) or '(empty)'} not among "
                  f"{','.join(known)}", file=sys.stderr)
            return 2
    try:
        with tempfile.TemporaryDirectory(prefix="mrobs-warm-") as tmp:
            rows = run(sel["sensors"], sel["plants"], sel["roads"], Path(tmp))
    except matrix.MatrixError as e:
        print(f"mrobs warm-start-study: error: {e}", file=sys.stderr)
        return 2
    print(f"{'sensors':8} {'plant':18} {'scenario':15} | {'b end cold':>10} | {'NRMSE cold':>10} {'warm':>7} | "
          f"{'rec ms cold':>11} {'warm':>5}")

    def ms(x):
        return "-" if x is None else f"{x:.0f}"
    for r in rows:
        print(f"{r['sensors']:8} {r['plant']:18} {r['scenario']:15} | {r['b_end_cold_mps2']:10.4f} | "
              f"{100 * r['cold']['nrmse']:9.2f}% {100 * r['warm']['nrmse']:6.2f}% | "
              f"{ms(r['cold']['recovery_ms']):>11} {ms(r['warm']['recovery_ms']):>5}")
    if a.json:
        try:
            Path(a.json).write_text(json.dumps({"schema": "mrobs.warmstudy/1", "rows": rows}, indent=1) + "\n")
        except OSError as e:
            print(f"mrobs warm-start-study: error: --json {a.json}: {e.strerror}", file=sys.stderr)
            return 2
    if a.check_warm_ts is not None:
        bad = [r for r in rows if r["warm"]["nrmse"] > a.check_warm_ts]
        for r in bad:
            print(f"mrobs warm-start-study: FAIL {r['sensors']} {r['plant']} {r['scenario']}: warm ts NRMSE "
                  f"{100 * r['warm']['nrmse']:.2f} % > {100 * a.check_warm_ts:.2f} %", file=sys.stderr)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
