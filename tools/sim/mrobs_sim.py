#!/usr/bin/env python3
"""tools/mrobs sim: run host_sim's batch plant (mrobs-sim, C) alone, no CAN, for a scenario.

Thin front for build/host-release/host_sim/mrobs-sim: every option of mrobs-sim passes through
(see `tools/mrobs sim --help`); this wrapper adds
  --gains NAME   take the damper and vehicle from gains/NAME/design.json (and, with
                 --plant spencer, Spencer's constants from gains/fit/damper_fit.json if present)
and, when no --out is given, writes out/sim/<scenario>[-<plant>].csv and prints its path.
The C program reads the JSON itself (cJSON), so the demo can launch it without Python.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))


def sim_exe() -> Path:
    return BUILD / "host_sim" / "mrobs-sim"


def die(msg: str) -> "NoReturn":  # noqa: F821
    print(f"mrobs sim: error: {msg}", file=sys.stderr)
    sys.exit(2)


VALUE_OPTS = {"--plant", "--design", "--spencer-fit", "--params", "--duration", "--current", "--speed-mps",
              "--road-csv", "--noise-mps2", "--bias-mps2", "--mass-scale", "--seed", "--out"}


def scenario_of(args: list[str]) -> str | None:
    """The first positional argument of an mrobs-sim command line."""
    skip = False
    for a in args:
        if skip:
            skip = False
        elif a in VALUE_OPTS:
            skip = True
        elif not a.startswith("-"):
            return a
    return None


def main(argv: list[str]) -> int:
    exe = sim_exe()
    if not exe.exists():
        die(f"{exe} not built (cmake --build build/host-release --target mrobs-sim)")
    args: list[str] = []
    gains = None
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--gains" or a.startswith("--gains="):
            if "=" in a:
                gains = a.split("=", 1)[1]
            else:
                if i + 1 >= len(argv):
                    die("--gains needs a name (gains/<name>/design.json)")
                gains = argv[i + 1]
                i += 1
        else:
            args.append(a)
        i += 1
    if any(a in ("--help", "-h") for a in args):
        r = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
        print(r.stdout.rstrip())
        print("Wrapper options (tools/mrobs sim):\n  --gains NAME               gains/NAME/design.json "
              "(+ gains/fit/damper_fit.json for --plant spencer)\n  default --out: out/sim/<scenario>[-<plant>].csv")
        return r.returncode
    plant = None
    for j, a in enumerate(args):
        if a == "--plant" and j + 1 < len(args):
            plant = args[j + 1]
        elif a.startswith("--plant="):
            plant = a.split("=", 1)[1]
    if gains is not None:
        design = ROOT / "gains" / gains / "design.json"
        if not design.exists():
            die(f"--gains {gains}: {design} does not exist")
        args += ["--design", str(design)]
        fit = ROOT / "gains" / "fit" / "damper_fit.json"
        if plant == "spencer" and fit.exists() and not any(a.startswith("--spencer-fit") for a in args):
            args += ["--spencer-fit", str(fit)]
    has_out = any(a == "--out" or a.startswith("--out=") for a in args)
    dump = "--dump-params" in args
    out_path = None
    if not has_out and not dump:
        scen = scenario_of(args)
        if scen is None:
            die("no scenario given (e.g. tools/mrobs sim paper-2hz-low); see --help")
        out_dir = ROOT / "out" / "sim"
        out_dir.mkdir(parents=True, exist_ok=True)
        out_path = out_dir / (scen + (f"-{plant}" if plant else "") + ".csv")
        args += ["--out", str(out_path)]
    rc = subprocess.call([str(exe), *args])
    if rc == 0 and out_path is not None:
        print(f"mrobs sim: wrote {out_path.relative_to(ROOT) if out_path.is_relative_to(ROOT) else out_path}")
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
