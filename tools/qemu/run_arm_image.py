#!/usr/bin/env python3
"""Run a Cortex-M4F test image under qemu-system-arm -M mps2-an386 and return its exit code.

The image (built with mrobs_add_arm_executable, startup in firmware/port/qemu-mps2) exits through
semihosting SYS_EXIT_EXTENDED, so QEMU's exit status is main's return value; the port uses
250..254 for faults. This script adds a wall-clock limit (exit 124 on timeout) and says in one
line what happened, so a ctest log shows it. Standard library only.

usage: run_arm_image.py [--qemu PATH] [--timeout S] [--plugin SPEC] IMAGE.elf [-- ARGS...]
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

EXIT_TIMEOUT = 124
EXIT_NO_QEMU = 127
# Must match firmware/port/qemu-mps2/include/mrobs/qemu_mps2.h.
PORT_CODES = {
    250: "HardFault",
    251: "MemManage/Bus/Usage fault",
    252: "NMI",
    253: "unexpected exception/interrupt",
    254: "main returned a value outside 0..249",
}


def _say(msg: str) -> None:
    print(f"run_arm_image: {msg}", file=sys.stderr, flush=True)


def _qemu_opt_escape(value: str) -> str:
    # QEMU option values: a literal comma is written as two commas.
    return value.replace(",", ",,")


def qemu_command(qemu: str, image: Path, args: list[str], plugins: list[str] | None = None) -> list[str]:
    """The qemu-system-arm command line for an image; args become its semihosting command line."""
    for a in args:
        if not a or any(c.isspace() for c in a):
            raise ValueError(f"image argument {a!r} is empty or has white space (the port splits on spaces)")
    semi = ["enable=on", "target=native", "arg=" + _qemu_opt_escape(image.name)]
    semi += ["arg=" + _qemu_opt_escape(a) for a in args]
    cmd = [qemu, "-M", "mps2-an386", "-nographic", "-semihosting-config", ",".join(semi)]
    for p in plugins or []:
        cmd += ["-plugin", p]
    if plugins:
        cmd += ["-d", "plugin"]  # plugins' qemu_plugin_outs() messages go to QEMU's log (stderr)
    cmd += ["-kernel", str(image)]
    return cmd


def describe(rc: int) -> str:
    if rc == 0:
        return "exit 0 (pass)"
    if rc == EXIT_TIMEOUT:
        return f"exit {rc} (timeout)"
    if rc in PORT_CODES:
        return f"exit {rc} ({PORT_CODES[rc]})"
    if rc > 128 and rc - 128 in {s.value for s in signal.Signals}:
        return f"exit {rc} (QEMU killed by {signal.Signals(rc - 128).name})"
    return f"exit {rc} (main returned {rc})"


def run_image(qemu: str, image: Path, args: list[str], timeout_s: float,
              plugins: list[str] | None = None, quiet: bool = False) -> int:
    """Run the image; return its exit code (124 on timeout, 127 if QEMU is missing)."""
    if not image.is_file():
        _say(f"{image}: no such image")
        return 2
    exe = shutil.which(qemu)
    if exe is None:
        _say(f"{qemu}: not found (install qemu-system-arm: tools/mrobs setup)")
        return EXIT_NO_QEMU
    try:
        cmd = qemu_command(exe, image, args, plugins)
    except ValueError as e:
        _say(str(e))
        return 2
    if not quiet:
        _say("+ " + " ".join(cmd))
    # stdin from /dev/null: -nographic puts the monitor on stdio; QEMU must not wait on a tty.
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        rc = proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        _say(f"{image.name}: no exit after {timeout_s:g} s wall time: killed QEMU, exit {EXIT_TIMEOUT}")
        return EXIT_TIMEOUT
    if rc < 0:
        rc = 128 - rc
    if not quiet:
        _say(f"{image.name}: {describe(rc)}")
    return rc


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--qemu", default="qemu-system-arm", help="qemu-system-arm binary")
    ap.add_argument("--timeout", type=float, default=60.0, help="wall-clock limit in seconds (exit 124)")
    ap.add_argument("--plugin", action="append", default=[], help="-plugin SPEC passed to QEMU")
    ap.add_argument("image", type=Path, help="the .elf image")
    ap.add_argument("args", nargs="*", help="the image's command line (after --)")
    ns = ap.parse_args(argv)
    return run_image(ns.qemu, ns.image, ns.args, ns.timeout, ns.plugin)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
