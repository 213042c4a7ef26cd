#!/usr/bin/env python3
"""mrobs soak: host_sim and the observer ECU in real-time 1 kHz operation over vcan0 for N minutes.

  tools/mrobs soak [--minutes 10] [--clock icount|wall] [--json FILE] [--out out/soak]
                   [--warmup-s S] [--sample-s 10] [--scenario iso-B-20] [--current pwm:2:0.5:0:1]

mrobs-hostsim (plant, sensor and damper-controller nodes) and mrobs-ecu (the observer ECU) run as two
processes on one real SocketCAN vcan0, both on 1 kHz absolute CLOCK_MONOTONIC timers (host_sim sends
at whole ms + 600 us, the ECU steps at whole ms), for N minutes = N * 60,000 cycles, inside the vcan
harness (tools/vcan: a network namespace when this kernel has vcan, else a QEMU TCG guest). A sampler
in the same namespace/guest reads /proc/<pid>/status of both processes every --sample-s seconds and
prints a progress line.

Bars (exit 1 with a one-line reason naming every bar missed):
  frames lost 0        host_sim -> ECU: sent - received by the ECU + counter gaps the ECU saw;
                       ECU -> host_sim: outputs lost + output counter gaps; no TX failure, no socket
                       drop (SO_RXQ_OVFL), no CRC/counter error
  deadline misses 0    timer overruns of either node (timerfd expirations > 1) and outputs on the bus
                       more than one period after their sample (late outputs, ECU's and host_sim's)
  complete             every cycle ran and every cycle's output arrived
  valid                every output host_sim received is INIT (observer converging: at most the
                       core's warm-up W = max(MROBS_WARMUP_S, acq_samples Ts) + 3 s of outputs; W
                       from observer.h and gains/default/design.json, independent of --warmup-s)
                       or VALID: none DEGRADED, INVALID or CONFIG_FAULT
  memory flat          per process, from the first sample at or after --warmup-s to the end:
                       RSS (/proc/<pid>/smaps_rollup, exact) never above its warm-up value
                       (end - start <= 0 kB), VmHWM unchanged (no peak between samples) and VmData
                       unchanged (no heap or mapping growth)
Latency p50/p99/p99.9/max is reported, from the ECU (later accelerometer frame's kernel receive stamp
-> output frame sent) and from host_sim (bus to bus: accelerometer frame's stamp -> output's stamp).

Clock (QEMU guest only; the host transport is the real wall clock):
  icount (default)  -icount shift=0,sleep=off: guest time = 1 ns per executed guest instruction, and
                    an idle guest jumps straight to its next timer. "Real time" is then the guest's
                    own time line: every deadline is met or missed by the instruction path lengths of
                    the kernel's CAN stack and the two processes on an emulated 1e9 instr/s CPU,
                    independent of host scheduling. The required bars apply to this mode.
  wall              the host's clock: TCG emulation on the shared host, whose scheduling of the
                    emulator shows up as missed deadlines and lost outputs (measured and reported).
Exit: 0 every bar met, 1 a bar missed, 2 the run failed (usage, harness, a process crashed).
"""
from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
sys.path.insert(0, str(ROOT / "tools" / "vcan"))

# sleep=off: an idle guest's virtual clock jumps to its next timer instead of waiting for the host's
# real time to pass, so host scheduling cannot reach the guest's clock at all (with sleep=on the
# idle stretches are timed by the host, and a late host wake-up becomes a late guest timer).
ICOUNT = "-icount shift=0,sleep=off"
CYCLES_PER_S = 1000
MEMORY_TOLERANCE_KB = 0
OBSERVER_H = ROOT / "firmware" / "core" / "include" / "mrobs" / "observer.h"
ECU_DESIGN = ROOT / "gains" / "default" / "design.json"   # the ECU's compiled-in gain table's design
# INIT outputs allowed beyond the core's warm-up: the core reports INIT for exactly its warm-up
# after the re-init on the ECU's first sample (a later re-init would show INVALID first); the
# margin only absorbs a core whose warm-up the sources below do not describe exactly
INIT_MARGIN_S = 3.0


class SoakError(Exception):
    """The run itself failed (exit 2)."""


def die(msg: str, code: int = 2) -> "NoReturn":  # noqa: F821
    print(f"mrobs-soak: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def say(msg: str) -> None:
    print(f"mrobs-soak: {msg}", file=sys.stderr, flush=True)


def core_warmup_samples(observer_h: Path = OBSERVER_H, design: Path = ECU_DESIGN) -> int:
    """The observer core's warm-up after every (re)initialisation (INIT in ObserverOutput):
    max(round(MROBS_WARMUP_S / Ts) of observer.h, the table's acquisition phase acq_samples,
    gain_table.h step 4), as test/can/vcan_ecu_check.py core_warmup_samples(). SoakError naming
    the file and field when one is missing or unreadable."""
    import re
    try:
        m = re.search(r"#define MROBS_WARMUP_S ([0-9.]+)f", observer_h.read_text())
    except OSError as e:
        raise SoakError(f"{observer_h}: unreadable ({e.strerror or e})") from None
    if not m:
        raise SoakError(f"{observer_h}: MROBS_WARMUP_S not found")
    try:
        d = json.loads(design.read_text())
    except (OSError, ValueError) as e:
        raise SoakError(f"{design}: unreadable ({getattr(e, 'strerror', None) or e})") from None
    try:
        acq = int(d["table"]["fields"]["acq_samples"])
    except (KeyError, TypeError, ValueError) as e:
        raise SoakError(f"{design}: table.fields.acq_samples unreadable ({type(e).__name__}: {e})") from None
    try:
        ts = float(d["Ts_s"])
        if not ts > 0:
            raise ValueError(f"{ts} <= 0")
    except (KeyError, TypeError, ValueError) as e:
        raise SoakError(f"{design}: Ts_s unreadable ({type(e).__name__}: {e})") from None
    return max(round(float(m.group(1)) / ts), acq)


# ----------------------------------------------------------------------------- memory

# rss_kB, anon_kB: /proc/<pid>/smaps_rollup (exact, page-table walk); the rest /proc/<pid>/status,
# whose VmRSS/VmHWM/RssAnon/RssFile lag by up to 64 page faults per task on kernels < 6.2
MEM_FIELDS = ("rss_kB", "anon_kB", "vmrss_kB", "vmhwm_kB", "vmsize_kB", "vmdata_kB", "rssanon_kB", "rssfile_kB")


def read_memory_csv(path: Path) -> dict[str, list[dict]]:
    """memory.csv of soak_session.sh -> {"ecu": [...], "hostsim": [...]}, rows sorted by time.

    Row "ecu_end" (the ECU after host_sim exited, before SIGTERM) is the ECU's last sample."""
    procs: dict[str, list[dict]] = {"ecu": [], "hostsim": []}
    with open(path, newline="") as f:
        rd = csv.DictReader(f)
        want = ["t_s", "proc", *MEM_FIELDS]
        if rd.fieldnames != want:
            raise SoakError(f"{path}: header {rd.fieldnames} is not {want}")
        for n, row in enumerate(rd, 2):
            proc = row["proc"].removesuffix("_end")
            if proc not in procs:
                raise SoakError(f"{path}:{n}: unknown process '{row['proc']}'")
            try:
                rec = {"t_s": int(row["t_s"]), **{k: int(row[k]) for k in MEM_FIELDS}}
            except (TypeError, ValueError):
                raise SoakError(f"{path}:{n}: not an integer row: {row}") from None
            procs[proc].append(rec)
    for rows in procs.values():
        rows.sort(key=lambda r: r["t_s"])
    return procs


def memory_verdict(rows: list[dict], warmup_s: float) -> dict:
    """Flat-memory criterion for one process (see the module docstring)."""
    after = [r for r in rows if r["t_s"] >= warmup_s]
    v: dict = {"samples": len(rows), "samples_after_warmup": len(after), "warmup_s": warmup_s}
    if rows:
        v["first"] = rows[0]
    if len(after) < 2 or after[-1]["t_s"] <= after[0]["t_s"]:
        v.update(flat=False, why=f"only {len(after)} memory samples at or after the {warmup_s:g} s warm-up")
        return v
    start, end = after[0], after[-1]
    peak = max(after, key=lambda r: r["rss_kB"])
    v.update(start=start, end=end,
             rss_growth_kB=end["rss_kB"] - start["rss_kB"],
             rss_peak_growth_kB=peak["rss_kB"] - start["rss_kB"], rss_peak_t_s=peak["t_s"],
             hwm_growth_kB=end["vmhwm_kB"] - start["vmhwm_kB"],
             data_growth_kB=max(r["vmdata_kB"] for r in after) - start["vmdata_kB"],
             size_growth_kB=max(r["vmsize_kB"] for r in after) - start["vmsize_kB"])
    why = []
    tol = MEMORY_TOLERANCE_KB
    if v["rss_peak_growth_kB"] > tol:
        why.append(f"RSS {start['rss_kB']} kB at {start['t_s']} s -> {peak['rss_kB']} kB at {peak['t_s']} s")
    if v["hwm_growth_kB"] > tol:
        why.append(f"VmHWM +{v['hwm_growth_kB']} kB")
    if v["data_growth_kB"] > tol:
        why.append(f"VmData +{v['data_growth_kB']} kB")
    v["flat"] = not why
    if why:
        v["why"] = ", ".join(why)
    return v


# ----------------------------------------------------------------------------- summary and bars

def summarise(hs: dict, ecu: dict, mem: dict[str, list[dict]], duration_s: float, warmup_s: float,
              observer_warmup_samples: int | None = None) -> dict:
    """The soak's figures from host_sim's --stats, the ECU's --stats-json and memory.csv.
    warmup_s: the memory warm-up; observer_warmup_samples: the core's warm-up (default: read from
    the sources, core_warmup_samples()), the INIT bar's base."""
    if observer_warmup_samples is None:
        observer_warmup_samples = core_warmup_samples()
    fr = hs["frames"]
    cycles = int(round(duration_s * CYCLES_PER_S))
    lost_in = max(0, fr["sent"] - ecu["frames_rx"]) + ecu["lost"]
    lost_out = fr["outputs_lost"] + fr["output_counter_gaps"]
    lat = ecu["latency_us"]
    bus = hs["latency_bus_us"]
    dl = hs["deadline"]
    return {
        "cycles": cycles,
        "samples": hs["samples"],
        "duration_s": hs["duration_s"],
        "guest_wall_s": hs["wall_s"],
        "frames": {
            "lost": lost_in + lost_out,
            "to_ecu": {"sent": fr["sent"], "received": ecu["frames_rx"], "counter_gaps": ecu["lost"],
                       "lost": lost_in, "tx_failed": fr["tx_failed"]},
            "from_ecu": {"sent": ecu["frames_tx"], "outputs_expected": fr["outputs_expected"],
                         "outputs_received": fr["outputs_received"], "outputs_lost": fr["outputs_lost"],
                         "output_counter_gaps": fr["output_counter_gaps"], "diag_received": fr["diag_frames"],
                         "lost": lost_out, "tx_errors": ecu["tx_errors"]},
            "rx_drops": {"ecu": ecu["rx_drops"], "hostsim": fr["rx_drops"]},
            "crc_errors": ecu["crc_errors"] + fr["crc_errors"] + fr["diag_crc_errors"],
            "counter_errors": ecu["counter_errors"] + fr["counter_errors"],
        },
        "deadline": {
            "misses": ecu["deadline_misses"] + dl["timer_overruns"] + ecu["late_outputs"] + dl["late_outputs"],
            "ecu_timer_overruns": ecu["deadline_misses"], "hostsim_timer_overruns": dl["timer_overruns"],
            "ecu_late_outputs": ecu["late_outputs"], "hostsim_late_outputs": dl["late_outputs"],
            # how far past its 1 ms deadline the latest output was (0: none late); outputs more than
            # 15 periods late are not matched by host_sim any more and count as lost instead
            "worst_lateness_us": max(0.0, lat["max"] - dl["period_us"]),
        },
        "latency_us": {
            "ecu": {"p50": lat["p50"], "p99": lat["p99"], "p999": lat["p999"], "max": lat["max"],
                    "n": lat["count"]},
            "bus": {k: bus[k] for k in ("p50", "p99", "p999", "max", "min", "mean", "n")},
        },
        "memory": {
            "criterion": (f"per process, samples at t >= {warmup_s:g} s (warm-up): RSS (smaps_rollup) never "
                          f"above the first such sample (end - start <= {MEMORY_TOLERANCE_KB} kB), VmHWM and "
                          f"VmData unchanged"),
            "ecu": memory_verdict(mem["ecu"], warmup_s),
            "hostsim": memory_verdict(mem["hostsim"], warmup_s),
        },
        "warmup_s": warmup_s,
        "observer_warmup_samples": observer_warmup_samples,
        "init_allowed": observer_warmup_samples + int(round(INIT_MARGIN_S * CYCLES_PER_S)),
        "not_valid_after_warmup": hs["not_valid_after_warmup"],
        "status_counts": hs["status_counts"],
        "ecu_status": ecu["status"],
        "nrmse": hs["nrmse"],
    }


def bars_missed(s: dict) -> list[str]:
    why = []
    f, d = s["frames"], s["deadline"]
    if s["samples"] != s["cycles"]:
        why.append(f"ran {s['samples']} of {s['cycles']} cycles")
    if f["lost"]:
        why.append(f"{f['lost']} frames lost (to ECU {f['to_ecu']['lost']}, outputs {f['from_ecu']['lost']}; bar 0)")
    if f["to_ecu"]["tx_failed"] or f["from_ecu"]["tx_errors"]:
        why.append(f"TX failures host_sim {f['to_ecu']['tx_failed']}, ECU {f['from_ecu']['tx_errors']}")
    if f["rx_drops"]["ecu"] or f["rx_drops"]["hostsim"]:
        why.append(f"socket drops ECU {f['rx_drops']['ecu']}, host_sim {f['rx_drops']['hostsim']}")
    if f["crc_errors"] or f["counter_errors"]:
        why.append(f"{f['crc_errors']} CRC / {f['counter_errors']} counter errors")
    if d["misses"]:
        why.append(f"{d['misses']} deadline misses (timer overruns ECU {d['ecu_timer_overruns']}, host_sim "
                   f"{d['hostsim_timer_overruns']}; late outputs ECU {d['ecu_late_outputs']}, host_sim "
                   f"{d['hostsim_late_outputs']}; worst output latency {s['latency_us']['ecu']['max']:.0f} us; bar 0)")
    sc = s["status_counts"]
    bad = sc["DEGRADED"] + sc["INVALID"] + sc["CONFIG_FAULT"]
    if bad:
        why.append(f"{bad} outputs DEGRADED/INVALID/CONFIG_FAULT (bar 0)")
    if sc["INIT"] > s["init_allowed"]:
        why.append(f"{sc['INIT']} outputs INIT: the observer did not converge within its "
                   f"{s['observer_warmup_samples'] / CYCLES_PER_S:g} s warm-up + {INIT_MARGIN_S:g} s "
                   f"({s['init_allowed']} outputs)")
    for proc in ("ecu", "hostsim"):
        m = s["memory"][proc]
        if not m["flat"]:
            why.append(f"memory of {'mrobs-ecu' if proc == 'ecu' else 'mrobs-hostsim'} not flat: {m['why']}")
    return why


def machine_info() -> dict:
    model = ""
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("model name"):
                model = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"host": platform.node(), "cpu": model, "cores": os.cpu_count(), "kernel": platform.release(),
            "loadavg": list(os.getloadavg())}


def print_summary(s: dict) -> None:
    f, d, le, lb = s["frames"], s["deadline"], s["latency_us"]["ecu"], s["latency_us"]["bus"]
    ok = lambda c: "ok" if c else "MISSED"  # noqa: E731
    print(f"mrobs soak: {s['cycles']} cycles ({s['duration_s']:.0f} s) of real-time 1 kHz over vcan0; "
          f"clock {s['clock']}; {s['transport']}")
    print(f"  timing           {s['timing']}")
    print(f"  cycles           {s['samples']} of {s['cycles']} run, outputs {f['from_ecu']['outputs_received']}/"
          f"{f['from_ecu']['outputs_expected']}   [{ok(s['samples'] == s['cycles'])}]")
    print(f"  frames lost      {f['lost']}   [bar 0: {ok(f['lost'] == 0)}]   host_sim->ECU {f['to_ecu']['sent']} sent / "
          f"{f['to_ecu']['received']} received, counter gaps {f['to_ecu']['counter_gaps']}; ECU->host_sim "
          f"{f['from_ecu']['sent']} sent, outputs lost {f['from_ecu']['outputs_lost']}, counter gaps "
          f"{f['from_ecu']['output_counter_gaps']}, diag {f['from_ecu']['diag_received']}")
    print(f"  errors           CRC {f['crc_errors']}, counter {f['counter_errors']}, socket drops ECU "
          f"{f['rx_drops']['ecu']} / host_sim {f['rx_drops']['hostsim']}, TX failures "
          f"{f['to_ecu']['tx_failed'] + f['from_ecu']['tx_errors']}")
    print(f"  deadline misses  {d['misses']}   [bar 0: {ok(d['misses'] == 0)}]   timer overruns ECU "
          f"{d['ecu_timer_overruns']}, host_sim {d['hostsim_timer_overruns']}; outputs later than 1 ms: ECU "
          f"{d['ecu_late_outputs']}, host_sim {d['hostsim_late_outputs']}; worst lateness {d['worst_lateness_us']:.0f} us")
    print(f"  latency (ECU)    p50 {le['p50']:.0f} us, p99 {le['p99']:.0f} us, p99.9 {le['p999']:.0f} us, "
          f"max {le['max']:.1f} us (n {le['n']}; accel frame received -> output sent)")
    print(f"  latency (bus)    p50 {lb['p50']} us, p99 {lb['p99']} us, p99.9 {lb['p999']} us, max {lb['max']} us "
          f"(n {lb['n']}; host_sim: accel frame on the bus -> output frame on the bus)")
    for proc, name in (("ecu", "mrobs-ecu"), ("hostsim", "mrobs-hostsim")):
        m = s["memory"][proc]
        if "start" in m:
            st, en = m["start"], m["end"]
            print(f"  memory {name:<13} RSS {st['rss_kB']} kB at {st['t_s']} s -> {en['rss_kB']} kB at "
                  f"{en['t_s']} s ({m['rss_growth_kB']:+d} kB), VmHWM {st['vmhwm_kB']} -> {en['vmhwm_kB']} kB, "
                  f"VmData {st['vmdata_kB']} kB ({m['data_growth_kB']:+d}); first sample {m['first']['rss_kB']} kB "
                  f"at {m['first']['t_s']} s   [flat: {ok(m['flat'])}]")
        else:
            print(f"  memory {name:<13} {m.get('why')}   [flat: MISSED]")
    sc = s["status_counts"]
    bad = sc["DEGRADED"] + sc["INVALID"] + sc["CONFIG_FAULT"]
    print(f"  observer         outputs INIT {sc['INIT']}, VALID {sc['VALID']}, DEGRADED {sc['DEGRADED']}, INVALID "
          f"{sc['INVALID']}, CONFIG_FAULT {sc['CONFIG_FAULT']}   [{ok(bad == 0 and sc['INIT'] <= s['init_allowed'])}]; "
          f"NRMSE {100 * s['nrmse']:.2f} % (reported, no bar)")


# ----------------------------------------------------------------------------- run

def run_session(out: Path, args: argparse.Namespace, duration_s: float):
    from mrobs_vcan import VcanHarnessError, run_in_vcan

    ecu = Path(args.ecu).resolve() if args.ecu else BUILD / "firmware" / "port" / "linux" / "mrobs-ecu"
    hs = BUILD / "host_sim" / "can" / "mrobs-hostsim"
    for exe in (ecu, hs):
        if not exe.exists():
            raise SoakError(f"{exe} missing: build host-release first (tools/mrobs build)")
    hs_args = ["--realtime", "--scenario", args.scenario, "--duration", f"{duration_s:g}", "--seed", str(args.seed),
               "--stats", "hostsim_stats.json"]
    if args.current:
        hs_args += ["--current", args.current]
    if args.design != "none":
        design = Path(args.design).resolve()
        if not design.exists():
            raise SoakError(f"--design {design}: no such file")
        hs_args += ["--design", str(design)]
    chk = subprocess.run([str(hs), "--can", "vcan0", "--check", *hs_args], capture_output=True, text=True)
    if chk.returncode != 0:
        raise SoakError((chk.stderr.strip().splitlines() or [f"mrobs-hostsim --check exit {chk.returncode}"])[-1]
                        .replace("mrobs-hostsim: error: ", ""))
    run = out / "run"
    run.mkdir(parents=True, exist_ok=True)
    cmd = ["sh", str(ROOT / "tools" / "soak" / "soak_session.sh"), str(run), str(ecu), str(hs),
           str(args.sample_s), "--", *hs_args]
    extra = os.environ.get("MROBS_VCAN_QEMU_EXTRA", "")
    if args.clock == "icount":
        os.environ["MROBS_VCAN_QEMU_EXTRA"] = (extra + " " + ICOUNT).strip()
    # The guest's wall time is the emulation speed of this host, which varies: the 60 s CI soak took
    # 125 s, 213 s and 294 s of wall time in three CI runs on 2026-12-20 (boot 10-11 s each), i.e. up
    # to ~4.7x its guest time; the margin below is ~2x that worst case (the bars are guest-time
    # figures, so a slow host only makes the run longer, not different)
    timeout = 300.0 + 10.0 * duration_s
    try:
        res = run_in_vcan(cmd, timeout=timeout, out_dir=run, cwd=ROOT, transport=args.transport, stream=True)
    except VcanHarnessError as e:
        raise SoakError(f"vcan harness: {e}") from None
    finally:
        os.environ["MROBS_VCAN_QEMU_EXTRA"] = extra
    if res.timed_out:
        raise SoakError(f"the soak session timed out after {timeout:.0f} s (see {run}/vcan-run/console.log)")
    if res.returncode != 0:
        raise SoakError(f"soak session failed (exit {res.returncode}); see {out}/ecu.stderr, {out}/hostsim.stderr")
    for p in run.iterdir():
        if p.is_file():
            shutil.move(str(p), str(out / p.name))
    return res


def load_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise SoakError(f"{path} missing after the run") from None
    except json.JSONDecodeError as e:
        raise SoakError(f"{path}:{e.lineno}: not valid JSON ({e.msg})") from None


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs soak", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 2)[2])
    ap.add_argument("--minutes", type=float, default=10.0, help="soak length in minutes (default 10 = 600,000 cycles)")
    ap.add_argument("--clock", choices=["icount", "wall"], default="icount",
                    help="time base of the QEMU guest (default icount; ignored on the host transport)")
    ap.add_argument("--json", help="also write the summary as JSON to this file")
    ap.add_argument("--out", default=str(ROOT / "out" / "soak"), help="output directory (default out/soak)")
    ap.add_argument("--warmup-s", type=float, default=None,
                    help="memory warm-up in seconds (default 60, or a sixth of a run shorter than 6 min)")
    ap.add_argument("--sample-s", type=int, default=10, help="memory sample and progress period, s (default 10)")
    ap.add_argument("--scenario", default="iso-B-20", help="host_sim road (default iso-B-20: ISO 8608 class B at 20 m/s)")
    ap.add_argument("--current", default="pwm:2:0.5:0:1",
                    help="host_sim current command (default pwm:2:0.5:0:1: 0 A / 1 A square wave, 2 s period)")
    ap.add_argument("--design", default=str(ROOT / "gains" / "default" / "design.json"),
                    help="design.json whose vehicle and damper the plant uses (default: the ECU's gain table's)")
    ap.add_argument("--seed", type=int, default=1, help="road/sensor noise seed (default 1)")
    ap.add_argument("--transport", choices=["auto", "host", "guest"], default="auto", help="vcan0 transport")
    ap.add_argument("--ecu", help="mrobs-ecu executable (default: the host-release build's)")
    args = ap.parse_args(argv)
    duration_s = args.minutes * 60.0
    if not (0.25 <= args.minutes <= 600):
        die(f"--minutes {args.minutes:g}: want 0.25..600")
    if abs(duration_s * CYCLES_PER_S - round(duration_s * CYCLES_PER_S)) > 1e-6:
        die(f"--minutes {args.minutes:g}: not a whole number of 1 ms cycles")
    if not (1 <= args.sample_s <= 600):
        die(f"--sample-s {args.sample_s}: want 1..600")
    warmup_s = args.warmup_s if args.warmup_s is not None else min(60.0, duration_s / 6.0)
    if not (0 <= warmup_s <= duration_s - 2 * args.sample_s):
        die(f"--warmup-s {warmup_s:g}: want 0..{duration_s - 2 * args.sample_s:g} (two samples after it)")
    try:
        observer_warmup = core_warmup_samples()   # before the run: an unreadable source fails at once
    except SoakError as e:
        die(str(e))
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    for n in ("hostsim_stats.json", "ecu_stats.json", "memory.csv", "summary.json", "hostsim.stderr",
              "ecu.stderr", "ecu.stdout"):
        (out / n).unlink(missing_ok=True)
    started = dt.datetime.now(dt.timezone.utc)
    machine = machine_info()
    t0 = time.monotonic()
    say(f"{args.minutes:g} min = {int(round(duration_s * CYCLES_PER_S))} cycles, clock {args.clock}, "
        f"progress every {args.sample_s} s")
    try:
        res = run_session(out, args, duration_s)
        summary = summarise(load_json(out / "hostsim_stats.json"), load_json(out / "ecu_stats.json"),
                            read_memory_csv(out / "memory.csv"), duration_s, warmup_s, observer_warmup)
    except SoakError as e:
        die(str(e))
    guest = res.transport.startswith("QEMU guest")
    summary["clock"] = args.clock if guest else "wall (host kernel vcan)"
    summary["timing"] = (f"QEMU {ICOUNT}: guest time = 1 ns per executed guest instruction, idle jumps to the next "
                         "timer; latencies and deadlines are instruction-path lengths on a 1e9 instr/s emulated "
                         "CPU, independent of host load" if guest and args.clock == "icount" else
                         "wall clock of the QEMU TCG guest on the shared host (host scheduling of the emulator "
                         "shows up as lateness)" if guest else "wall clock (host kernel vcan)")
    summary.update(tool="mrobs-soak", date=started.isoformat(timespec="seconds"), transport=res.transport,
                   machine=machine, scenario=args.scenario, current=args.current, seed=args.seed,
                   harness={"wall_s": round(res.wall_s, 1), "boot_s": res.boot_s and round(res.boot_s, 1),
                            "cmd_s": res.cmd_s and round(res.cmd_s, 1),
                            "host_loadavg_end": list(os.getloadavg())})
    missed = bars_missed(summary)
    summary["pass"] = not missed
    summary["missed"] = missed
    text = json.dumps(summary, indent=2) + "\n"
    (out / "summary.json").write_text(text)
    if args.json:
        Path(args.json).write_text(text)
    print_summary(summary)
    say(f"total {time.monotonic() - t0:.0f} s host wall; results in {out}")
    if missed:
        print("mrobs-soak: FAIL: " + "; ".join(missed), file=sys.stderr, flush=True)
        return 1
    say("all bars met")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
