#!/usr/bin/env python3
"""arm.qemu.insn_count_exact: the instruction counter reports exactly the predicted counts.

Runs tools/qemu/count_insns.py on insn_count.elf for the three hand-written functions of
insn_count_funcs.S (derivations there) and compares every per-call count, inclusive and self.
Call order in insn_count_main.c: loop(1), loop(10), loop(100), outer(5), outer(50), tail(0), tail(7).
mrobs_insn_loop also runs inside outer (bl) and tail (b.w), so its calls are n = 1, 10, 100, 5, 50, 7.

usage: check_insn_count.py COUNT_INSNS.py PLUGIN.so IMAGE.elf OUT_DIR
"""
import json
import subprocess
import sys
from pathlib import Path


def loop(n):  # movs + 3 per iteration + mov, bx
    return 3 * n + 3


EXPECTED = {
    # function: (inclusive per call, self per call)
    "mrobs_insn_loop": ([loop(n) for n in (1, 10, 100, 5, 50, 7)], [loop(n) for n in (1, 10, 100, 5, 50, 7)]),
    "mrobs_insn_outer": ([5 + loop(5), 5 + loop(50)], [5, 5]),
    "mrobs_insn_tail": ([3, 4 + loop(7)], [3, 4]),
}


def main() -> int:
    script, plugin, elf, out_dir = sys.argv[1:5]
    failures = 0
    for fn, (want_incl, want_self) in EXPECTED.items():
        out = Path(out_dir) / f"{fn}.per_call.txt"
        res = subprocess.run([sys.executable, script, "--plugin", plugin, "--elf", elf, "--function", fn,
                              "--out", str(out)], capture_output=True, text=True)
        sys.stderr.write(res.stderr)
        if res.returncode != 0:
            print(f"check_insn_count: FAIL: count_insns.py exit {res.returncode} for {fn}")
            failures += 1
            continue
        got = json.loads(res.stdout)
        gi, gs = got["inclusive"]["per_call"], got["self"]["per_call"]
        ok = gi == want_incl and gs == want_self and got["calls"] == len(want_incl)
        print(f"check_insn_count: {'ok  ' if ok else 'FAIL'} {fn} [{got['start']:#x},{got['end']:#x}): "
              f"calls {got['calls']}, inclusive {gi} (predicted {want_incl}), self {gs} (predicted {want_self}), "
              f"median {got['median']} max {got['max']}")
        failures += 0 if ok else 1
    print("check_insn_count: " + ("all counts exactly as predicted" if failures == 0 else f"{failures} FAILED"))
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
