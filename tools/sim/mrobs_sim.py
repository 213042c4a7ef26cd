#!/usr/bin/env python3
"""tools/mrobs sim: run host_sim's batch plant (mrobs-sim, C) alone, no CAN, for a scenario.

Thin front for build/host-release/host_sim/mrobs-sim: every option of mrobs-sim passes through
(see `tools/mrobs sim --help`); this wrapper adds
  --gains NAME   take the damper and vehicle from gains/NAME/design.json (default: "default",
                 when gains/default/design.json exists; --gains builtin uses the C defaults),
                 and Spencer's constants from gains/fit/damper_fit.json when it has
                 spencer.params (else mrobs-sim's built-in Spencer 1997 set),
  --lcm          also write the LCM log (mrobs.truth_t on MROBS_TRUTH) beside the CSV (.lcm)
and, when no --out is given, writes out/sim/<scenario>[-<plant>].csv and prints its path.
The C program reads the JSON itself (cJSON), so the demo can launch it without Python.
"""
from __future__ import annotations

import json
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
              "--road-csv", "--noise-mps2", "--bias-mps2", "--mass-scale", "--seed", "--out", "--summary-json", "--lcm-log"}


def has_spencer(path: Path) -> bool:
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return True  # let mrobs-sim report the file's problem in its own words
    return isinstance(d, dict) and isinstance(d.get("spencer"), dict) and "params" in d["spencer"]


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
    want_lcm = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--lcm":
            want_lcm = True
        elif a == "--gains" or a.startswith("--gains="):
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
        print("Wrapper options (tools/mrobs sim):\n"
              "  --gains NAME               damper + vehicle from gains/NAME/design.json (default: default;\n"
              "                             builtin: mrobs-sim's own defaults); with --plant spencer also\n"
              "                             gains/fit/damper_fit.json when it has spencer.params\n"
              "  --lcm                      also write the LCM log beside the CSV (<csv>.lcm)\n"
              "  default --out: out/sim/<scenario>[-<plant>].csv")
        return r.returncode
    plant = None
    for j, a in enumerate(args):
        if a == "--plant" and j + 1 < len(args):
            plant = args[j + 1]
        elif a.startswith("--plant="):
            plant = a.split("=", 1)[1]
    sources = []
    if gains is None and (ROOT / "gains" / "default" / "design.json").exists():
        gains = "default"
    if gains not in (None, "builtin") and not any(a.startswith("--design") for a in args):
        design = ROOT / "gains" / gains / "design.json"
        if not design.exists():
            die(f"--gains {gains}: {design} does not exist")
        args += ["--design", str(design)]
        sources.append(f"damper+vehicle from {design.relative_to(ROOT)}")
    fit = ROOT / "gains" / "fit" / "damper_fit.json"
    if plant == "spencer" and not any(a.startswith("--spencer-fit") for a in args):
        if fit.exists() and has_spencer(fit):
            args += ["--spencer-fit", str(fit)]
            sources.append(f"Spencer from {fit.relative_to(ROOT)}")
        else:
            sources.append("Spencer: built-in Spencer et al. 1997 set")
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
    if sources and "--quiet" not in args and not dump:
        print("mrobs sim: " + "; ".join(sources), file=sys.stderr)
    lcm_path = None
    if want_lcm and not dump:
        if out_path is None:
            j = next((k for k, a in enumerate(args) if a == "--out"), None)
            out_arg = args[j + 1] if j is not None and j + 1 < len(args) else next(
                (a.split("=", 1)[1] for a in args if a.startswith("--out=")), None)
            if out_arg in (None, "-"):
                die("--lcm needs a CSV file (--out FILE) to name the log after")
            lcm_path = Path(out_arg).with_suffix(".lcm")
        else:
            lcm_path = out_path.with_suffix(".lcm")
        args += ["--lcm-log", str(lcm_path)]
    rc = subprocess.call([str(exe), *args])
    if rc == 0:
        for pth in (out_path, lcm_path):
            if pth is not None:
                print(f"mrobs sim: wrote {pth.relative_to(ROOT) if pth.is_relative_to(ROOT) else pth}")
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
