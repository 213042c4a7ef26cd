#!/usr/bin/env python3
"""Meta-test helper: run a command and pass only if it exits with exactly the expected code.

    expect_exit.py --code N [--output-contains TEXT]... -- COMMAND [ARGS...]

Proves that a harness does not swallow failures: the wrapped command (a runner on a deliberately
failing image, a guard on a library that allocates, ctest on a failing test) must fail in the
expected way. The command's stdout/stderr are echoed; exit 0 if the code (and every TEXT, searched
in the combined output) matches, else 1 with a one-line reason. Standard library only.
"""
from __future__ import annotations

import argparse
import subprocess
import sys


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--code", type=int, required=True, help="the exit code the command must return")
    ap.add_argument("--output-contains", action="append", default=[], metavar="TEXT",
                    help="text that must appear in the command's stdout+stderr")
    ap.add_argument("--timeout", type=float, default=240.0)
    ap.add_argument("command", nargs="+")
    ns = ap.parse_args(argv)
    try:
        res = subprocess.run(ns.command, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                             timeout=ns.timeout)
    except FileNotFoundError:
        print(f"expect_exit: FAIL: {ns.command[0]}: not found", flush=True)
        return 1
    except subprocess.TimeoutExpired:
        print(f"expect_exit: FAIL: no exit after {ns.timeout:g} s: {' '.join(ns.command)}", flush=True)
        return 1
    sys.stdout.write(res.stdout)
    sys.stdout.write(res.stderr)
    output = res.stdout + res.stderr
    if res.returncode != ns.code:
        print(f"expect_exit: FAIL: exit {res.returncode}, expected exactly {ns.code}: {' '.join(ns.command)}",
              flush=True)
        return 1
    for text in ns.output_contains:
        if text not in output:
            print(f"expect_exit: FAIL: exit {res.returncode} as expected but output lacks {text!r}", flush=True)
            return 1
    print(f"expect_exit: ok: exit {res.returncode} as expected"
          + (f", output has {ns.output_contains}" if ns.output_contains else ""), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
