#!/usr/bin/env python3
"""tools/mrobs bench: the observer core's MCU figures and accuracy, measured, with their budgets.

    tools/mrobs bench [--core-only] [--quick] [--no-figures] [--json FILE] [--table FILE.bin]

Prints, from the built trees (host: MROBS_BUILD_DIR, default build/host-release; ARM:
MROBS_ARM_BUILD_DIR, default build/cortex-m4f; both must be built, `tools/mrobs build --all`):
  - accuracy: NRMSE on the six golden paper sine tests (host core, default gains; budget <= 2 %)
  - reference agreement: max |v_core - v_ref| against the C++/Eigen double reference (<= 1e-4 m/s)
  - Cortex-M4F: golden traces bit-identical to the host under QEMU; instructions per
    mrobs_observer_step over a golden trace (QEMU TCG plugin; median <= 1000, max <= 1500);
    flash of core + default gains (arm-none-eabi-size of the archives, <= 8 KiB); observer state
    RAM (sizeof on the target, <= 1 KiB); stack of one step (-fstack-usage and measured by stack
    painting under QEMU); external symbols of the core (no libm)
  - host throughput, steps per second on one core.
Writes the core figures to out/bench/core_figures.json and everything (accuracy, mcu, host) to --json
(default out/bench/mrobs_bench.json). Then, unless --core-only, the
scenario matrix of tools/bench/matrix.py (the core next to the EKF and HPF baselines over plants,
roads and sensor sets; --quick: its 4-run subset, --no-figures: no PNGs). Exit 0 when every budget
and bar holds, 1 when one fails, 2 when something needed is missing (one-line reason).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
HOST = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
ARM = Path(os.environ.get("MROBS_ARM_BUILD_DIR", ROOT / "build" / "cortex-m4f"))
TRACES = ["paper-2hz-low", "paper-2hz-high", "paper-3hz-low", "paper-3hz-high", "paper-4hz-low", "paper-4hz-high"]
INSN_TRACE = "paper-2hz-high"
BUDGET = {"nrmse_percent": 2.0, "ref_max_dv_mps": 1e-4, "insn_median": 1000, "insn_max": 1500,
          "flash_bytes": 8192, "state_bytes": 1024}


def die(msg: str) -> "NoReturn":  # noqa: F821
    print(f"mrobs bench: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(2)


def need(p: Path, what: str) -> Path:
    if not p.exists():
        die(f"{p}: missing ({what})")
    return p


def run(cmd: list[str], cwd: Path | None = None, ok=(0, 1)) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd)
    if res.returncode not in ok:
        tail = (res.stderr.strip() or res.stdout.strip()).splitlines()[-1:] or [""]
        die(f"{' '.join(str(c) for c in cmd)}: exit {res.returncode}: {tail[0]}")
    return res


def archive_size(size_tool: str, lib: Path) -> dict:
    out = run([size_tool, "-t", str(lib)], ok=(0,)).stdout.splitlines()
    total = out[-1].split()  # text data bss dec hex (TOTALS)
    return {"text": int(total[0]), "data": int(total[1]), "bss": int(total[2]),
            "flash": int(total[0]) + int(total[1])}


def linked_bytes(map_file: Path, archives: tuple[str, ...]) -> dict:
    """Flash bytes (.text*/.rodata*/.data* input sections kept by --gc-sections) that each archive
    contributes to a linked image, from the GNU ld map file."""
    out = {a: 0 for a in archives}
    text = map_file.read_text()
    text = text[text.find("Linker script and memory map"):]
    pending = None
    for line in text.splitlines():
        m = re.match(r"^ (\.\S+)?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)$", line)
        if m is None:
            m1 = re.match(r"^ (\.\S+)\s*$", line)
            pending = m1.group(1) if m1 else None
            continue
        name = m.group(1) or pending
        pending = None
        if not name or not re.match(r"\.(text|rodata|data)", name):
            continue
        for a in archives:
            if f"{a}(" in m.group(4):
                out[a] += int(m.group(3), 16)
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs bench", description=__doc__.split("\n\n")[0],
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, default=ROOT / "out" / "bench" / "mrobs_bench.json",
                    help="combined JSON (accuracy, mcu, host; default out/bench/mrobs_bench.json)")
    ap.add_argument("--table", type=Path, help="raw gain table instead of the linked gains/default (development)")
    ap.add_argument("--core-only", action="store_true", help="only the core's figures, not the scenario matrix")
    ap.add_argument("--quick", action="store_true", help="the matrix's quick subset")
    ap.add_argument("--no-figures", action="store_true", help="matrix without PNG figures")
    ap.add_argument("--readme", action="store_true",
                    help="write the matrix's results section into README.md (between the mrobs-bench markers)")
    ns = ap.parse_args(argv)
    ns.core_json = ROOT / "out" / "bench" / "core_figures.json"
    rc = core_figures(ns)
    matrix_py = ROOT / "tools" / "bench" / "matrix.py"
    if ns.core_only or not matrix_py.exists():
        return rc
    print("", flush=True)
    sys.path.insert(0, str(matrix_py.parent))
    import matrix  # noqa: E402  (tools/bench/matrix.py, the scenario matrix)
    md = ROOT / "out" / "bench" / "results.md"
    mjson = ROOT / "out" / "bench" / ("matrix-quick.json" if ns.quick else "matrix.json")
    mrc = matrix.main((["--quick"] if ns.quick else []) + (["--no-figures"] if ns.no_figures else [])
                      + ["--markdown", str(md), "--json", str(mjson)])
    write_combined(ns.json, json.loads(ns.core_json.read_text()),
                   json.loads(mjson.read_text()) if mjson.exists() else None)
    if ns.readme:
        write_readme_section(md, fig_json=ns.core_json)
    return max(rc, mrc)


def write_combined(path: Path, core: dict, mat: dict | None) -> None:
    """The one JSON of issue 6: {"accuracy": [...], "mcu": {"target", "estimators", "flash_bytes",
    "ram_bytes"}, "host": {"steps_per_s"}}; flash/RAM are the `ts` core plus default gains, host
    steps/s the core's; the matrix's details and the core's budgets ride along ("core", "bars")."""
    out = {"accuracy": [], "mcu": {"target": "cortex-m4f", "estimators": {}}, "host": {}}
    if mat:
        out.update({k: v for k, v in mat.items() if k not in ("mcu", "host")})
        out["mcu"].update(mat.get("mcu", {}))
        out["host"].update(mat.get("host", {}))
    out["mcu"]["flash_bytes"] = core["flash_bytes"]["total"]
    out["mcu"]["ram_bytes"] = core["state_bytes"]
    out["mcu"].setdefault("estimators", {}).setdefault("ts", {})["instructions_per_step"] = {
        "median": core["insns_per_step"]["median"], "max": core["insns_per_step"]["max"]}
    out["host"]["steps_per_s"] = core["host_steps_per_s"]
    out["core"] = core
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=float) + "\n")
    print(f"mrobs bench: wrote {path}", flush=True)


README_BEGIN = "<!-- mrobs-bench:begin (generated by `tools/mrobs bench --readme`; do not edit) -->"
README_END = "<!-- mrobs-bench:end -->"


def write_readme_section(md: Path, fig_json: Path) -> None:
    """Replace the README's results section with this run's tables (measured, never typed)."""
    readme = ROOT / "README.md"
    text = readme.read_text()
    if README_BEGIN not in text or README_END not in text:
        die(f"{readme}: no results markers ({README_BEGIN} ... {README_END})")
    core = json.loads(fig_json.read_text()) if fig_json.exists() else {}
    lines = [README_BEGIN, ""]
    if core:
        lines += ["Core figures (`tools/mrobs bench`, from `" + str(fig_json.relative_to(ROOT)) + "`):", "",
                  "| figure | value | budget |", "| --- | --- | --- |"]
        for k, v in core.items():
            if k == "budgets":
                continue
            b = core.get("budgets", {}).get(k, "")
            lines.append(f"| `{k}` | {json.dumps(v)[:160]} | {json.dumps(b) if b != '' else ''} |")
        lines.append("")
    lines += [md.read_text().rstrip(), "", README_END]
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    readme.write_text(head + "\n".join(lines) + tail)
    print(f"mrobs bench: wrote the results section of {readme}", flush=True)


def core_figures(ns: argparse.Namespace) -> int:
    tab = ["--table", str(ns.table.resolve())] if ns.table else []
    fig: dict = {"budgets": BUDGET}
    fails: list[str] = []

    for t in TRACES:
        need(HOST / "test" / "golden" / "traces" / f"{t}.exp", "golden traces: configure the host tree")
    host_traces = [HOST / "test" / "golden" / "traces" / t for t in TRACES]
    # ---- accuracy (host core) and reference agreement
    res = run([need(HOST / "test" / "golden" / "mrobs_golden_check", "build target mrobs_golden_check"), *tab,
               *host_traces])
    nrmse = {m.group(1): float(m.group(2)) for m in re.finditer(r"golden (\S+): \w+ .*?NRMSE ([0-9.]+) %",
                                                                res.stdout)}
    host_bits = {m.group(1): m.group(2) == "yes" for m in re.finditer(r"golden (\S+): \w+ \d+ samples, "
                                                                      r"bit-identical (\w+)", res.stdout)}
    if len(nrmse) != 6:
        die(f"mrobs_golden_check printed {len(nrmse)} NRMSE figures: {res.stdout.strip()[:300]}")
    fig["nrmse_percent"] = nrmse
    fig["host_golden_bit_identical"] = host_bits
    res = run([need(HOST / "test" / "reference" / "mrobs_reference_check", "build target mrobs_reference_check"),
               *tab, *host_traces])
    ref = {m.group(1): float(m.group(2)) for m in re.finditer(r"reference (\S+): \w+ max \|v_core - v_ref\| "
                                                              r"(\S+) m/s", res.stdout)}
    if len(ref) != 6:
        die(f"mrobs_reference_check printed {len(ref)} figures: {res.stdout.strip()[:300]}")
    fig["ref_max_dv_mps"] = ref

    # ---- Cortex-M4F
    arm_golden = ARM / "test" / "golden"
    elf = need(arm_golden / "mrobs_golden_check_arm.elf", "build the cortex-m4f tree (tools/mrobs build --all)")
    runner = ROOT / "tools" / "qemu" / "run_arm_image.py"
    tab_arm = []
    if ns.table:
        (arm_golden / "bench_table.bin").write_bytes(ns.table.read_bytes())
        tab_arm = ["--table", "bench_table.bin"]
    res = run([sys.executable, runner, elf, "--", *tab_arm, *[f"traces/{t}" for t in TRACES]], cwd=arm_golden)
    text = res.stdout + res.stderr
    arm_bits = {m.group(1): m.group(2) == "yes" for m in re.finditer(r"golden (\S+): \w+ \d+ samples, "
                                                                     r"bit-identical (\w+)", text)}
    arm_dv = {m.group(1): float(m.group(2)) for m in re.finditer(r"golden (\S+): .*?max \|dv\| (\S+) m/s", text)}
    m = re.search(r"sizeof\(mrobs_observer_t\) = (\d+) B, sizeof\(mrobs_gain_table_t\) = (\d+) B, measured stack "
                  r"of one mrobs_observer_step = (\d+) B", text)
    if len(arm_bits) != 6 or m is None:
        die(f"ARM golden image output not understood: {text.strip()[-300:]}")
    res = run([sys.executable, runner, elf, "--", *tab_arm, "traces/paper-2hz-high-faults"], cwd=arm_golden)
    mf = re.search(r"golden paper-2hz-high-faults: \w+ \d+ samples, bit-identical (\w+)", res.stdout + res.stderr)
    fig["arm_fault_trace_bit_identical"] = bool(mf and mf.group(1) == "yes")
    fig["arm_golden_bit_identical"] = arm_bits
    fig["arm_max_dv_mps"] = arm_dv
    fig["state_bytes"] = int(m.group(1))
    fig["table_bytes"] = int(m.group(2))
    fig["stack_measured_bytes"] = int(m.group(3))

    insn_json = arm_golden / "bench_insns.json"
    res = run([sys.executable, ROOT / "test" / "golden" / "check_insns.py",
               "--count-script", ROOT / "tools" / "qemu" / "count_insns.py",
               "--plugin", need(ARM / "tools" / "qemu" / "libmrobs_insn_count.so", "build target mrobs_insn_count_plugin"),
               "--elf", elf, "--json", insn_json, "--median-max", BUDGET["insn_median"],
               "--max-max", BUDGET["insn_max"], "--", *tab_arm, f"traces/{INSN_TRACE}"], cwd=arm_golden)
    ins = json.loads(insn_json.read_text())
    insf_json = arm_golden / "bench_insns_faults.json"
    run([sys.executable, ROOT / "test" / "golden" / "check_insns.py",
         "--count-script", ROOT / "tools" / "qemu" / "count_insns.py",
         "--plugin", ARM / "tools" / "qemu" / "libmrobs_insn_count.so",
         "--elf", elf, "--json", insf_json, "--median-max", BUDGET["insn_median"],
         "--max-max", BUDGET["insn_max"], "--", *tab_arm, "traces/paper-2hz-high-faults"], cwd=arm_golden)
    insf = json.loads(insf_json.read_text())
    fig["insns_per_step_fault_trace"] = {k: insf[k] for k in ("calls", "median", "max", "min", "mean")}
    fig["insns_per_step"] = {k: ins[k] for k in ("calls", "median", "max", "min", "mean")}
    fig["insns_per_step"]["trace"] = INSN_TRACE

    core_lib = need(ARM / "firmware" / "core" / "libmrobs_core.a", "cortex-m4f mrobs_core")
    gains_libs = sorted(ARM.glob("gains/**/libmrobs_gains_default.a"))
    if not gains_libs and not ns.table:
        die(f"{ARM}/gains/default/libmrobs_gains_default.a: missing (tools/mrobs synth, then build cortex-m4f)")
    core_sz = archive_size("arm-none-eabi-size", core_lib)
    gains_sz = archive_size("arm-none-eabi-size", gains_libs[0]) if gains_libs else {"flash": fig["table_bytes"]}
    fig["flash_bytes"] = {"core": core_sz["flash"], "default_gains": gains_sz["flash"],
                          "total": core_sz["flash"] + gains_sz["flash"], "core_bss": core_sz["bss"]}
    linked = linked_bytes(need(arm_golden / "mrobs_golden_check_arm.map", "map file of the golden image"),
                          ("libmrobs_core.a", "libmrobs_gains_default.a"))
    fig["flash_linked_bytes"] = {"core": linked["libmrobs_core.a"], "default_gains": linked["libmrobs_gains_default.a"],
                                 "total": sum(linked.values()), "image": "mrobs_golden_check_arm.elf"}
    su = need(ARM / "firmware" / "core" / "CMakeFiles" / "mrobs_core.dir" / "src" / "observer.c.su",
              "-fstack-usage output of mrobs_core")
    m = re.search(r":mrobs_observer_step\s+(\d+)\s+(\w+)", su.read_text())
    fig["stack_su_bytes"] = {"mrobs_observer_step": int(m.group(1)), "qualifier": m.group(2)} if m else None
    undef = [ln.split()[-1] for ln in run(["arm-none-eabi-nm", "-u", core_lib], ok=(0,)).stdout.splitlines()
             if ln.strip().startswith("U ")]
    fig["core_external_symbols"] = undef

    # ---- host throughput
    res = run([need(HOST / "tools" / "bench" / "mrobs-bench-core", "build target mrobs-bench-core"), *tab,
               "--repeat", "10", str(host_traces[1]) + ".in"], ok=(0,))
    m = re.search(r"= (\S+) steps/s.*?\((\S+) ns/step.*?one hour .*? in (\S+) ms", res.stdout)
    fig["host_steps_per_s"] = float(m.group(1))
    fig["host_ns_per_step"] = float(m.group(2))
    fig["host_ms_per_hour_of_data"] = float(m.group(3))

    # ---- report
    def check(ok: bool, what: str) -> str:
        if not ok:
            fails.append(what)
        return "PASS" if ok else "FAIL"

    print("mrobs bench — observer core (MROBS_FORM_DMVT_BLENDED), default gains" + (" [--table]" if ns.table else ""))
    print("accuracy, NRMSE on the paper sine tests (0.02 m/s^2 RMS noise, perfect plant, t >= 1 s):")
    for t in TRACES:
        print(f"  {t:<16s} {nrmse[t]:6.3f} %   {check(nrmse[t] <= BUDGET['nrmse_percent'], f'NRMSE {t}')}"
              f" (<= {BUDGET['nrmse_percent']:g} %)")
    worst_ref = max(ref.values())
    print(f"reference agreement (C++/Eigen double): max |v_core - v_ref| {worst_ref:.3g} m/s over the six traces   "
          f"{check(worst_ref <= BUDGET['ref_max_dv_mps'], 'reference agreement')} (<= 1e-4)")
    print(f"host golden outputs bit-identical to the stored expected: {sum(host_bits.values())}/6   "
          f"{check(all(host_bits.values()), 'host golden')}")
    print(f"Cortex-M4F (QEMU mps2-an386) outputs bit-identical to the host: {sum(arm_bits.values())}/6 traces, "
          f"max |dv| {max(arm_dv.values()):.3g} m/s   {check(all(arm_bits.values()), 'ARM bit-identity')}")
    print(f"Cortex-M4F bit-identical on the fault-injection trace (NaN/Inf/out-of-range/bit patterns, INVALID, "
          f"re-init): {'yes' if fig['arm_fault_trace_bit_identical'] else 'NO'}   "
          f"{check(fig['arm_fault_trace_bit_identical'], 'ARM fault trace')}")
    i = fig["insns_per_step"]
    print(f"instructions per step (Cortex-M4F, {i['calls']} steps of {INSN_TRACE}): median {i['median']}, "
          f"max {i['max']}, min {i['min']}   "
          f"{check(i['median'] <= BUDGET['insn_median'] and i['max'] <= BUDGET['insn_max'], 'instructions')}"
          f" (median <= 1000, max <= 1500)")
    f = fig["insns_per_step_fault_trace"]
    print(f"instructions per step over the fault-injection trace (rejections, INVALID, re-init): median "
          f"{f['median']}, max {f['max']}, min {f['min']}   "
          f"{check(f['median'] <= BUDGET['insn_median'] and f['max'] <= BUDGET['insn_max'], 'instructions (faults)')}")
    fb = fig["flash_bytes"]
    print(f"flash: core {fb['core']} B + default gains {fb['default_gains']} B = {fb['total']} B   "
          f"{check(fb['total'] <= BUDGET['flash_bytes'], 'flash')} (<= 8192 B; archive text+data, an upper bound); "
          f"linked into the golden image: {fig['flash_linked_bytes']['core']} + "
          f"{fig['flash_linked_bytes']['default_gains']} = {fig['flash_linked_bytes']['total']} B")
    print(f"RAM: observer state sizeof(mrobs_observer_t) = {fig['state_bytes']} B on the target, core .bss/.data "
          f"{core_sz['bss']}/{core_sz['data']} B   {check(fig['state_bytes'] <= BUDGET['state_bytes'], 'RAM')} (<= 1024 B)")
    s = fig["stack_su_bytes"]
    print(f"stack of one step: -fstack-usage {s['mrobs_observer_step'] if s else '?'} B ({s['qualifier'] if s else '?'}), "
          f"measured {fig['stack_measured_bytes']} B (stack painting under QEMU); callees: {', '.join(undef) or 'none'}")
    libm = [u for u in undef if u not in ("memcpy", "memset")]
    print(f"external symbols of the core: {', '.join(undef) or 'none'}   {check(not libm, 'no libm')} (no libm)")
    print(f"host throughput: {fig['host_steps_per_s']:.3g} steps/s on one core ({fig['host_ns_per_step']:.1f} ns/step); "
          f"one hour of 1 kHz data in {fig['host_ms_per_hour_of_data']:.0f} ms")
    fig["failed"] = fails
    ns.core_json.parent.mkdir(parents=True, exist_ok=True)
    ns.core_json.write_text(json.dumps(fig, indent=2) + "\n")
    print(f"figures: {ns.core_json}" + (f"; FAILED: {', '.join(fails)}" if fails else "; all budgets hold"))
    if ns.core_only:
        write_combined(ns.json, fig, None)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
