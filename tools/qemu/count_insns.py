#!/usr/bin/env python3
"""Count the instructions a Cortex-M4F image executes per call of one function (QEMU TCG plugin).

    count_insns.py --elf X.elf --function f [--out per_call.txt] [--mode inclusive|self]

Reads f's address range from the ELF symbol table (arm-none-eabi-nm -S), runs the image under
qemu-system-arm -M mps2-an386 with libmrobs_insn_count.so (tools/qemu/insn_count.c) and prints
JSON on stdout:
  {"function", "start", "end", "calls", "mode", "median", "max", "min", "mean", "total",
   "per_call": [...], "inclusive": {...stats, "per_call"}, "self": {...}, "image_exit": 0}
inclusive = f and everything it calls; self = instructions with PC inside f only. The median of
an even number of calls is the mean of the middle two. The plugin's per-call file (--out, one
"<inclusive> <self>" line per call) stays for benchmarks. Exit 0 on success; otherwise a
one-line reason on stderr and a non-zero code (the image's own code if it failed).
Standard library only.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_arm_image  # noqa: E402  (same folder)

DEFAULT_PLUGIN_NAME = "libmrobs_insn_count.so"


def fail(msg: str, code: int = 2) -> "NoReturn":  # noqa: F821
    print(f"count_insns: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def symbol_range(nm: str, elf: Path, function: str) -> tuple[int, int]:
    """[start, end) of a function symbol: Thumb bit cleared, end = start + st_size."""
    if shutil.which(nm) is None:
        fail(f"{nm}: not found (install binutils-arm-none-eabi)")
    res = subprocess.run([nm, "-S", "--defined-only", str(elf)], capture_output=True, text=True)
    if res.returncode != 0:
        fail(f"{elf}: {nm} failed: {res.stderr.strip()}")
    found = []
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] == function and parts[2] in "tTwW":
            found.append((int(parts[0], 16), int(parts[1], 16)))
    if not found:
        fail(f"{elf}: no function symbol '{function}' with a size (assembly needs .size; static "
             f"inline functions have no symbol)")
    if len(set(found)) > 1:
        fail(f"{elf}: symbol '{function}' is defined {len(found)} times (local symbols); rename one")
    addr, size = found[0]
    if size == 0:
        fail(f"{elf}: symbol '{function}' has size 0")
    start = addr & ~1
    return start, start + size


def stats(values: list[int]) -> dict:
    if not values:
        return {"median": None, "max": None, "min": None, "mean": None, "total": 0, "per_call": []}
    med = statistics.median(values)
    return {"median": int(med) if float(med).is_integer() else med, "max": max(values), "min": min(values),
            "mean": statistics.fmean(values), "total": sum(values), "per_call": values}


def read_calls(path: Path) -> tuple[list[int], list[int], list[str]]:
    incl, self_, notes = [], [], []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.startswith("#"):
            if line.startswith("# incomplete") or line.startswith("# error"):
                notes.append(line[2:])
            continue
        parts = line.split()
        if len(parts) != 2:
            fail(f"{path}:{n}: expected '<inclusive> <self>', got {line!r}")
        incl.append(int(parts[0]))
        self_.append(int(parts[1]))
    return incl, self_, notes


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--elf", required=True, type=Path, help="the image (.elf)")
    ap.add_argument("--function", required=True, help="function symbol to measure")
    ap.add_argument("--mode", choices=["inclusive", "self"], default="inclusive",
                    help="which count the top-level median/max/per_call report (default inclusive)")
    ap.add_argument("--out", type=Path, help="keep the plugin's per-call file here")
    ap.add_argument("--plugin", type=Path, help=f"path of {DEFAULT_PLUGIN_NAME} (default: $MROBS_INSN_COUNT_PLUGIN)")
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--qemu", default="qemu-system-arm")
    ap.add_argument("--timeout", type=float, default=120.0, help="QEMU wall-clock limit, s")
    ap.add_argument("--expect-exit", type=int, default=0, help="image exit code that counts as success")
    ap.add_argument("args", nargs="*", help="the image's command line (after --)")
    ns = ap.parse_args(argv)

    if not ns.elf.is_file():
        fail(f"{ns.elf}: no such image")
    plugin = ns.plugin or (Path(os.environ["MROBS_INSN_COUNT_PLUGIN"]) if "MROBS_INSN_COUNT_PLUGIN" in os.environ else None)
    if plugin is None or not plugin.is_file():
        fail(f"plugin {plugin or DEFAULT_PLUGIN_NAME} not found: build target mrobs_insn_count_plugin "
             f"in build/cortex-m4f and pass --plugin")
    start, end = symbol_range(ns.nm, ns.elf, ns.function)

    tmp = None
    if ns.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="mrobs_insn_count_")
        out = Path(tmp.name) / "per_call.txt"
    else:
        out = ns.out.resolve()
        out.parent.mkdir(parents=True, exist_ok=True)
    if "," in str(out) or "," in str(plugin):
        fail(f"paths must not contain commas (QEMU -plugin syntax): {out}")
    if out.exists():
        out.unlink()
    spec = f"{plugin.resolve()},start={start:#x},end={end:#x},out={out}"
    rc = run_arm_image.run_image(ns.qemu, ns.elf, ns.args, ns.timeout, [spec], quiet=True)
    if rc != ns.expect_exit:
        fail(f"{ns.elf}: image {run_arm_image.describe(rc)}, expected exit {ns.expect_exit}", rc if rc != 0 else 1)
    if not out.is_file():
        fail(f"{out}: the plugin wrote no per-call file (did QEMU load {plugin}?)")
    incl, self_, notes = read_calls(out)
    if not incl:
        fail(f"{ns.elf}: '{ns.function}' [{start:#x},{end:#x}) was never called")
    result = {"function": ns.function, "elf": str(ns.elf), "start": start, "end": end, "calls": len(incl),
              "mode": ns.mode, "image_exit": rc}
    chosen = stats(incl if ns.mode == "inclusive" else self_)
    result.update(chosen)
    result["inclusive"] = stats(incl)
    result["self"] = stats(self_)
    if notes:
        result["notes"] = notes
    if ns.out is not None:
        result["per_call_file"] = str(out)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
