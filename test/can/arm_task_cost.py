#!/usr/bin/env python3
"""Instructions per call of bench_task() (one complete 1 kHz ECU task) on the Cortex-M4F, counted
from QEMU's single-step execution trace (-singlestep -d exec,nochain): every executed instruction
from the entry of bench_task to the return address of its call, including everything it calls
(libgcc's software double arithmetic, libm's round, memcpy).

  arm_task_cost.py --qemu qemu-system-arm --elf bench_app_task.elf --nm arm-none-eabi-nm
                   [--budget 40000] [--json out.json]

Exit 1 (one line) if the image fails or the worst call exceeds --budget instructions. The budget
is 40,000 instructions: half of the 80,000 cycles of one 1 ms period at 80 MHz if every
instruction took one cycle; flash wait states and pipeline refills make the real cycle count
higher, which is why the budget leaves a factor of two.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--qemu", default="qemu-system-arm")
    ap.add_argument("--elf", type=Path, required=True)
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--budget", type=int, default=40000)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()

    def fail(msg: str) -> int:
        print(f"arm_task_cost: error: {a.elf}: {msg}", file=sys.stderr)
        return 1

    syms = subprocess.run([a.nm, str(a.elf)], capture_output=True, text=True, check=True).stdout
    start = next((int(ln.split()[0], 16) for ln in syms.splitlines()
                  if ln.endswith(" bench_task")), None)
    if start is None:
        return fail("no symbol bench_task")
    start &= ~1
    with tempfile.TemporaryDirectory() as td:
        log = Path(td) / "trace.log"
        r = subprocess.run([a.qemu, "-M", "mps2-an386", "-nographic", "-semihosting-config",
                            "enable=on,target=native", "-kernel", str(a.elf), "-singlestep",
                            "-d", "exec,nochain", "-D", str(log)],
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            return fail(f"image exit code {r.returncode}")
        counts = []
        prev_pc = None
        ret = None
        n = 0
        with open(log) as f:
            for line in f:
                if not line.startswith("Trace"):
                    continue
                pc = int(line.split("[", 1)[1].split("/", 2)[1], 16)
                if ret is None:
                    if pc == start and prev_pc is not None:
                        ret = prev_pc + 4  # the BL before the entry is 32 bits
                        n = 1
                elif pc == ret:
                    counts.append(n)
                    ret = None
                else:
                    n += 1
                prev_pc = pc
    if len(counts) < 100:
        return fail(f"only {len(counts)} complete calls of bench_task traced")
    res = {"calls": len(counts), "median": statistics.median(counts), "max": max(counts),
           "min": min(counts), "budget": a.budget}
    res["late_burst"] = counts[-1]
    print(f"arm_task_cost: bench_task (one 1 kHz task: 3 frames in, 1 step, output out): "
          f"median {res['median']:.0f}, max {res['max']}, min {res['min']} instructions over "
          f"{res['calls']} calls; the last call (16 late frames, 8 core steps re-run from the "
          f"snapshot) {res['late_burst']} (budget {a.budget})")
    if a.json:
        a.json.write_text(json.dumps(res) + "\n")
    if res["max"] > a.budget:
        return fail(f"worst call {res['max']} instructions > budget {a.budget}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
