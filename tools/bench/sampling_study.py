#!/usr/bin/env python3
"""tools/mrobs sampling-study: how much of an event road's error comes from sampling the
accelerations at the instant?

host_sim's sensor model samples each acceleration at t_k (no anti-alias or decimation filter,
host_sim/README.md "Sampling floor"). An impact shorter than the 1 ms sample period (the pothole's
10 mm edges at 15 m/s: 0.7 ms) is then seen by one sample or none, and the trapezoid of the samples
drifts from the true relative velocity by tens of mm/s: an error every integrating estimator
inherits. This study runs the benchmark's own simulations (tools/bench/matrix.py: the bench
vehicle, plants, seed and nominal sensors) three ways:

  point     the benchmark's data: NRMSE against the true v at t_k, as in the results table;
  interval  the same run with host_sim's integrate-and-dump option on both channels
            (sensor.*.average_over_sample = 1: each sample is the acceleration's mean over
            [t_{k-1}, t_k], exact from the masses' velocity change; same noise stream). The
            trapezoid of such samples is exact up to averaging the interval's two ends, so the
            estimate is scored against v_mid = (v_k + v_{k-1})/2.
  filtered  the same run simulated with host_sim's own anti-alias option on both channels
            (sensor.*.bandwidth_Hz = --anti-alias-hz, a first-order low-pass integrated with the
            plant), scored against the true v at t_k as in the results table: a real sensor,
            whose filter delays every sample (the estimators do not model it).

The difference between point and interval is the share of the error that sampling causes; the
interval column is what a sensor that averages over its sample period would allow, the filtered
one what a first-order anti-alias filter gives without a filter model in the estimator. It is a
study, not a change of the benchmark: the results table keeps point sampling (a sensor-model
change would move every number).

  tools/mrobs sampling-study [--roads pothole,bump,paper-2hz-low] [--plants P,..] [--json FILE]
                             [--anti-alias-hz 500] [--check-interval-ts NRMSE]

--check-interval-ts X: exit 1 unless ts's interval NRMSE is <= X on every run (the test runs the
pothole with 0.03: 0.34-2.73 % measured on the four bar plants, 2026-12-22). Bad arguments or a missing build product end
with exit 2 and one line naming it.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import matrix  # noqa: E402  (the benchmark's own simulation and estimator runs)

EST = ["ts", "ekf", "hpf"]
BAR_PLANTS = ["bouc-wen", "spencer", "bouc-wen-mass0.85", "bouc-wen-mass1.15"]


def run(roads: list[str], plants: list[str], work: Path, bw_hz: float) -> list[dict]:
    noise = matrix._design_noise()
    rows = []
    for road in roads:
        for plant in plants:
            csv = work / f"{road}_{plant}.csv"
            summary = matrix.simulate(road, plant, "nominal", csv, work)
            sim = matrix._load_csv(csv)
            alt_csv = work / f"{road}_{plant}.interval.csv"
            matrix.simulate(road, plant, "nominal", alt_csv, work, extra_params=(
                "sensor.sprung.average_over_sample = 1\nsensor.unsprung.average_over_sample = 1\n"))
            v = sim["v_rel_true_mps"]
            v_mid = np.concatenate(([v[0]], 0.5 * (v[1:] + v[:-1])))
            f_csv = work / f"{road}_{plant}.filtered.csv"
            matrix.simulate(road, plant, "nominal", f_csv, work, extra_params=(
                f"sensor.sprung.bandwidth_Hz = {bw_hz!r}\nsensor.unsprung.bandwidth_Hz = {bw_hz!r}\n"))
            v_f = matrix._load_csv(f_csv)["v_rel_true_mps"]
            r = {"scenario": road, "plant": plant, "sampling_jump_mps": summary["sampling_drift_jump_100ms_mps"],
                 "anti_alias_hz": bw_hz, "point": {}, "interval": {}, "filtered": {}}
            for est in EST:
                for kind, path, ref in (("point", csv, v), ("interval", alt_csv, v_mid), ("filtered", f_csv, v_f)):
                    out = work / f"{path.stem}.{est}.out.csv"
                    matrix.estimate(est, path, out, noise)
                    ve = matrix._load_csv(out)["v_est_mps"]
                    # the benchmark's own metric, with the variant's reference velocity
                    r[kind][est] = matrix.run_metrics({**sim, "v_rel_true_mps": ref}, ve)["nrmse"]
            rows.append(r)
            print(f"{road:14s} {plant:18s} 1 kHz floor {1e3 * r['sampling_jump_mps']:6.2f} mm/s | point: "
                  + " ".join(f"{e} {100 * r['point'][e]:6.2f} %" for e in EST) + " | interval: "
                  + " ".join(f"{e} {100 * r['interval'][e]:6.2f} %" for e in EST) + f" | filtered {bw_hz:g} Hz: "
                  + " ".join(f"{e} {100 * r['filtered'][e]:6.2f} %" for e in EST), flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs sampling-study", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--roads", default="pothole,bump,paper-2hz-low",
                    help="comma-separated benchmark roads (default pothole,bump,paper-2hz-low)")
    ap.add_argument("--plants", default=",".join(BAR_PLANTS),
                    help=f"comma-separated benchmark plants (default {','.join(BAR_PLANTS)})")
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--anti-alias-hz", type=float, default=500.0, metavar="HZ",
                    help="bandwidth of the filtered variant's first-order anti-alias filter (default 500; 1..1e5)")
    ap.add_argument("--check-interval-ts", type=float, metavar="NRMSE",
                    help="exit 1 unless ts's interval-sampled NRMSE is <= NRMSE on every run")
    a = ap.parse_args(argv)
    roads = [r for r in a.roads.split(",") if r]
    plants = [p for p in a.plants.split(",") if p]
    if not (1.0 <= a.anti_alias_hz < 1e5):
        print(f"mrobs sampling-study: error: --anti-alias-hz: {a.anti_alias_hz:g} outside [1, 1e5) Hz", file=sys.stderr)
        return 2
    if not roads or not plants:
        print(f"mrobs sampling-study: error: --{'roads' if not roads else 'plants'}: empty list", file=sys.stderr)
        return 2
    for r in roads:
        if r not in matrix.ROADS:
            print(f"mrobs sampling-study: error: --roads: unknown road '{r}' (one of {', '.join(matrix.ROADS)})",
                  file=sys.stderr)
            return 2
    for p in plants:
        if p not in matrix.PLANTS:
            print(f"mrobs sampling-study: error: --plants: unknown plant '{p}' (one of {', '.join(matrix.PLANTS)})",
                  file=sys.stderr)
            return 2
    try:
        with tempfile.TemporaryDirectory(prefix="mrobs-sampling-") as tmp:
            rows = run(roads, plants, Path(tmp), a.anti_alias_hz)
    except matrix.MatrixError as e:
        print(f"mrobs sampling-study: error: {e}", file=sys.stderr)
        return 2
    if a.json:
        try:
            a.json.write_text(json.dumps({"runs": rows, "estimators": EST, "sensors": "nominal"}, indent=2) + "\n")
        except OSError as e:
            print(f"mrobs sampling-study: error: --json {a.json}: {e.strerror}", file=sys.stderr)
            return 2
    if a.check_interval_ts is not None:
        bad = [f"{r['scenario']} {r['plant']} {100 * r['interval']['ts']:.2f} %" for r in rows
               if not r["interval"]["ts"] <= a.check_interval_ts]
        if bad:
            print(f"mrobs sampling-study: FAIL: ts interval NRMSE > {100 * a.check_interval_ts:.2f} %: "
                  + ", ".join(bad), file=sys.stderr)
            return 1
        print(f"mrobs sampling-study: ts interval NRMSE <= {100 * a.check_interval_ts:.2f} % on every run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
