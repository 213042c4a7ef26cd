#!/usr/bin/env python3
"""arm.qemu.insn_count_matches_exec_trace: the plugin agrees with QEMU's own execution trace.

Second, independent count of the same run: QEMU with -singlestep -d exec,nochain logs one
"Trace" line per executed instruction (one instruction per translation block, no chaining).
For one call of FUNCTION (compiled C: calls, IT blocks, float ops, semihosting BKPTs):
  inclusive = trace lines from the entry at FUNCTION's start up to (not including) the return
              address, i.e. the instruction after the 4-byte BL that preceded the entry;
  self      = those of them with PC inside FUNCTION's [start, end).
The plugin (count_insns.py) must report exactly the same two numbers.

usage: check_insn_trace.py COUNT_INSNS.py PLUGIN.so QEMU IMAGE.elf FUNCTION OUT_DIR [-- IMAGE ARGS]
"""
import json
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "qemu"))
import count_insns  # noqa: E402
import run_arm_image  # noqa: E402


def main() -> int:
    argv = sys.argv[1:]
    image_args = argv[argv.index("--") + 1:] if "--" in argv else []
    script, plugin, qemu, elf, function, out_dir = argv[:6]
    start, end = count_insns.symbol_range("arm-none-eabi-nm", Path(elf), function)

    log = Path(out_dir) / f"{Path(elf).stem}.exec_trace.log"
    cmd = run_arm_image.qemu_command(qemu, Path(elf), image_args)
    cmd[-2:-2] = ["-singlestep", "-d", "exec,nochain", "-D", str(log)]
    rc = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, timeout=120).returncode
    if rc != 0:
        print(f"check_insn_trace: FAIL: traced run exited {rc}")
        return 1
    pcs = [int(m.group(1), 16) for m in re.finditer(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/", log.read_text(), re.M)]
    try:
        entry = pcs.index(start)
    except ValueError:
        print(f"check_insn_trace: FAIL: {function} ({start:#x}) never executed in the trace")
        return 1
    ret = pcs[entry - 1] + 4  # BL is a 32-bit instruction
    leave = next((k for k in range(entry + 1, len(pcs)) if pcs[k] == ret), None)
    if leave is None:
        print(f"check_insn_trace: FAIL: {function} never returned to {ret:#x} in the trace")
        return 1
    trace_incl = leave - entry
    trace_self = sum(1 for pc in pcs[entry:leave] if start <= pc < end)

    res = subprocess.run([sys.executable, script, "--plugin", plugin, "--qemu", qemu, "--elf", elf,
                          "--function", function, "--", *image_args], capture_output=True, text=True)
    if res.returncode != 0:
        sys.stderr.write(res.stderr)
        print(f"check_insn_trace: FAIL: count_insns.py exit {res.returncode}")
        return 1
    got = json.loads(res.stdout)
    plug_incl, plug_self = got["inclusive"]["per_call"][0], got["self"]["per_call"][0]
    ok = (plug_incl, plug_self) == (trace_incl, trace_self)
    print(f"check_insn_trace: {'ok' if ok else 'FAIL'}: {function} first call: plugin inclusive {plug_incl} "
          f"self {plug_self}; exec trace ({len(pcs)} lines) inclusive {trace_incl} self {trace_self}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
