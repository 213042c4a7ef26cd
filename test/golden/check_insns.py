#!/usr/bin/env python3
"""Instructions per mrobs_observer_step on the Cortex-M4F (QEMU TCG plugin), over a golden trace.

    check_insns.py --count-script tools/qemu/count_insns.py --plugin libmrobs_insn_count.so \
        --elf mrobs_golden_check_arm.elf --json out.json --median-max 1000 --max-max 1500 -- TRACE...

Runs the golden image (which also checks the trace bit for bit) under the counter, prints one
line with calls/median/max/min/mean (inclusive: the step and everything it calls), writes the
summary JSON (without the per-call list) for tools/bench, and exits 1 if the median or the max
exceeds its budget. Standard library only.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--count-script", required=True, type=Path)
    ap.add_argument("--plugin", required=True, type=Path)
    ap.add_argument("--elf", required=True, type=Path)
    ap.add_argument("--json", required=True, type=Path)
    ap.add_argument("--median-max", type=float, required=True)
    ap.add_argument("--max-max", type=float, required=True)
    ap.add_argument("args", nargs="*")
    ns = ap.parse_args()
    cmd = [sys.executable, str(ns.count_script), "--plugin", str(ns.plugin), "--elf", str(ns.elf),
           "--function", "mrobs_observer_step", "--timeout", "150", "--", *ns.args]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        print(f"check_insns: error: {' '.join(cmd)} exited {res.returncode}: "
              f"{res.stderr.strip().splitlines()[-1] if res.stderr.strip() else ''}", file=sys.stderr)
        return 1
    r = json.loads(res.stdout)
    summary = {k: r[k] for k in ("function", "calls", "median", "max", "min", "mean")}
    summary["self"] = {k: r["self"][k] for k in ("median", "max", "min", "mean")}
    summary["trace"] = ns.args
    ns.json.write_text(json.dumps(summary, indent=2) + "\n")
    ok = r["median"] <= ns.median_max and r["max"] <= ns.max_max
    print(f"insns per mrobs_observer_step (Cortex-M4F, {r['calls']} calls over {' '.join(ns.args)}): "
          f"median {r['median']}, max {r['max']}, min {r['min']}, mean {r['mean']:.1f} "
          f"(budget median <= {ns.median_max:g}, max <= {ns.max_max:g}): {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
