#!/usr/bin/env python3
"""tools/mrobs fit-floor: the in-sample floor of each damper model structure on the dyno data.

For each current, the C++ fitter (the same code, objective and integration as `tools/mrobs fit`)
is trained on ALL the sine tests at that one current (six on this data), the held-out families included. That
removes every constraint a current law imposes and lets the model see the held-out tests. The
NRMSE it then reaches on the held-out families (25 mm/0.25 Hz, 10 mm/1 Hz) is a floor: no
current law and no training subset can take the model's cross-validated error on those families
below it, up to the fitter's local search. Compare it with the bars of `tools/mrobs fit`:
Bouc-Wen 10 %, Spencer 8 %.

Writes --json (default out/fit/model_floor.json) and prints a table. About 2 minutes.
Exit status: 0 ok, 2 fitter missing or failed (one line naming it).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HELDOUT_FAMILIES = ("25mm0x25Hz", "10mm1Hz")   # tools/fit/README.md: the cross-validation split
BLOCKS = (("bouc_wen", "Bouc-Wen (paper, eqs. 1-5)", 0.10), ("spencer", "Spencer 1997", 0.08),
          ("spencer_extended", "Spencer, extended laws", 0.08))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mrobs fit-floor", description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"), help="data folder (default %(default)s)")
    ap.add_argument("--json", default=str(ROOT / "out" / "fit" / "model_floor.json"))
    ap.add_argument("--threads", default="2")
    ap.add_argument("--currents", default="all", help="comma-separated current tags of the file names (0x5A, 1A) or 'all'")
    ap.add_argument("--models", default="bw,spencer,spx", help="fitter --models (default %(default)s; bw is always fitted)")
    ap.add_argument("--starts", default=None, help="fitter --starts / --sp-starts (default: the fitter's)")
    args = ap.parse_args(argv)
    build = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
    exe = build / "tools" / "fit" / "mrobs-fit"
    if not exe.exists():
        print(f"mrobs fit-floor: error: {exe}: fitter not built (run tools/mrobs build)", file=sys.stderr)
        return 2
    sine = Path(args.data) / "mr-dyno-sine"
    files = sorted(p.name for p in sine.glob("*.txt"))
    currents = sorted({f.split("Hz", 1)[1][:-len(".txt")] for f in files}, key=lambda c: float(c[:-1].replace("x", ".")))
    if args.currents != "all":
        want = args.currents.split(",")
        bad = [c for c in want if c not in currents]
        if bad:
            print(f"mrobs fit-floor: error: --currents: {','.join(bad)} not among the files' currents {','.join(currents)}",
                  file=sys.stderr)
            return 2
        currents = want
    if not currents:
        print(f"mrobs fit-floor: error: {sine}: no sine tests", file=sys.stderr)
        return 2
    out = {"schema": "mrobs.fitfloor/1", "what": __doc__.strip().splitlines()[0], "heldout_families": list(HELDOUT_FAMILIES),
           "currents": []}
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="mrobs-fit-floor-") as tmp:
        for k, cur in enumerate(currents):
            train = [f for f in files if f.endswith(f"Hz{cur}.txt")]
            js = Path(tmp) / f"{cur}.json"
            cmd = [str(exe), "--data", args.data, "--json", str(js), "--out", str(Path(tmp) / cur), "--train",
                   ",".join(train), "--heldout", "none", "--nees", "none", "--models", args.models,
                   "--threads", args.threads] + (["--starts", args.starts, "--sp-starts", args.starts] if args.starts else [])
            print(f"mrobs fit-floor: [{k + 1}/{len(currents)}] current {cur}: {len(train)} tests", file=sys.stderr, flush=True)
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode != 0:
                last = (p.stderr.strip().splitlines() or ["no output"])[-1]
                print(f"mrobs fit-floor: error: fitter failed at current {cur}: {last}", file=sys.stderr)
                return 2
            d = json.loads(js.read_text())
            row = {"current": cur, "files": train}
            for b, _, _ in BLOCKS:
                if b not in d:
                    continue
                per = [q for q in d[b]["per_file"] if q["file"].endswith(f"Hz{cur}.txt")]
                ho = [q["force_nrmse"] for q in per if any(h in q["file"] for h in HELDOUT_FAMILIES)]
                row[b] = {"in_sample_mean_nrmse": d[b]["train_force_nrmse"],
                          "heldout_families_nrmse": sum(ho) / len(ho),
                          "per_file": {Path(q["file"]).name: q["force_nrmse"] for q in per}}
            out["currents"].append(row)
    out["seconds"] = time.monotonic() - t0
    print(f"\nin-sample floor per current (trained on every sine test at that current; NRMSE on the held-out families "
          f"{', '.join(HELDOUT_FAMILIES)}):")
    blocks = [x for x in BLOCKS if x[0] in out["currents"][0]]
    print(f"  {'current':>8s} " + " ".join(f"{lab:>26s}" for _, lab, _ in blocks))
    for r in out["currents"]:
        print(f"  {r['current']:>8s} " + " ".join(f"{100 * r[b]['heldout_families_nrmse']:25.1f}%" for b, _, _ in blocks))
    means = {b: sum(r[b]["heldout_families_nrmse"] for r in out["currents"]) / len(out["currents"]) for b, _, _ in blocks}
    out["mean_over_currents"] = means
    print(f"  {'mean':>8s} " + " ".join(f"{100 * means[b]:25.1f}%" for b, _, _ in blocks))
    print(f"  {'bar':>8s} " + " ".join(f"{100 * bar:25.0f}%" for _, _, bar in blocks))
    js = Path(args.json)
    js.parent.mkdir(parents=True, exist_ok=True)
    js.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {js} ({out['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
