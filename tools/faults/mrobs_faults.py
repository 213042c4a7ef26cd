#!/usr/bin/env python3
"""mrobs fault-injection campaign: one fault per run of the ECU over vcan0, checked from its output frames.

  tools/mrobs faults [--quick] [--case NAME ...] [--json FILE] [--out DIR] [--list] [--transport auto|host|guest]
                     [--boots N]

mrobs-hostsim (host_sim/can: plant + sensor and damper-controller nodes) injects the fault into the
frames it sends (--fault, host_sim/can/README.md); mrobs-ecu (firmware/port/linux) runs the
observer; both run in ONE boot of the vcan harness's QEMU guest for the whole batch
(tools/faults/guest_runner.py), lock-step for the content faults (deterministic), real time for the
timing faults. The guest runs QEMU's instruction-count clock with sleep=off
(-icount shift=0,sleep=off): guest time advances 1 ns per executed instruction and jumps over idle
time, so "real time" runs are reproducible and independent of the host's load. The replay case
runs tools/replay's binary on the host (no CAN); the gain-table cases give the ECU a corrupted
table blob (--gains-file).

For each case (table in tools/faults/README.md, with each bound's reason) the campaign checks,
from host_sim's record of every ObserverOutput frame:
  detected      the expected Status / input-flag bits appear, within the detection bound;
  nan_outputs   output frames carrying a non-finite estimate (the app maps NaN/Inf to 0 with
                OutputClipped set; the replay case reads the estimates themselves): must be 0;
  max error     |v_est - v_true| over the samples a consumer could use (VALID/DEGRADED) from the
                fault start to recovery: within the case's bound; INVALID outputs must be exactly 0;
  recovered_ms  first time after the fault cleared from which the 20 ms moving RMS error (W_MS) stays within
                2x the fault-free run's (same scenario, seed, mode): <= 200 ms.
Reported, not judged: gap_error_class_max, the largest ObserverOutput.GapErrorClass from the fault
on (the core's predicted error an input gap left, log2 classes: 0 <= 2 mm/s, c <= 2^(c+1) mm/s),
and max_err_valid_class0_mps, the largest error of a VALID class-0 output from the fault's end to
recovery (what a controller trusting VALID + class 0 would have used).
Prints a table with progress, writes --json FILE as {"cases": [...]}, exits 0 when every case
passed, 1 when one failed (one line per failed case naming it and the reason), 2 when the
campaign could not run.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release")).resolve()
sys.path.insert(0, str(ROOT / "tools" / "vcan"))

DESIGN = ROOT / "gains" / "default" / "design.json"
QEMU_CLOCK = "-icount shift=0,sleep=off"
DT_MS = 1.0
W_MS = 20                 # moving-RMS window of the recovery metric (as tools/bench/matrix.py)
RECOVERY_BAR_MS = 200.0   # issue 7: back within 2x nominal within 200 ms of the fault clearing
STATUS = {0: "INIT", 1: "VALID", 2: "DEGRADED", 3: "INVALID", 4: "CONFIG_FAULT"}
F_SPRUNG_INV, F_UNSPRUNG_INV, F_CURRENT_INV = 1, 2, 4
F_SPRUNG_E2E, F_UNSPRUNG_E2E, F_CURRENT_E2E, F_SENSOR, F_CLIPPED = 8, 16, 32, 64, 128
INVALID_AFTER = 50        # gains/default invalid_after_samples (checked against design.json below)
SPRUNG_FILL_MAX = 175     # gains/default sprung_fill_max_samples: a sprung-only gap's limit (checked too)
BIAS_AFTER_S = 3.5        # bias_step_sprung and its still-car reference run this long after the step
STUCK_AFTER = 20          # firmware/app mrobs_app_default_config() stuck_after_samples (the ECU's default)
E2E_TIMEOUT_ACCEL_MS, E2E_TIMEOUT_CMD_MS, E2E_TIMEOUT_OUT_MS = 5, 10, 5   # firmware/can/mrobs.dbc


def die(msg: str, code: int = 2) -> "NoReturn":  # noqa: F821
    print(f"mrobs-faults: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def say(msg: str) -> None:
    print(f"mrobs-faults: {msg}", file=sys.stderr, flush=True)


OBSERVER_H = ROOT / "firmware" / "core" / "include" / "mrobs" / "observer.h"


def observer_h_seconds(name: str) -> float:
    """A `#define NAME <float>f` constant [s] of observer.h; missing or unreadable: exit 2 naming it."""
    try:
        text = OBSERVER_H.read_text()
    except OSError as e:
        die(f"{OBSERVER_H}: unreadable ({e.strerror or e})")
    m = re.search(rf"#define {name} ([0-9.]+)f", text)
    if not m:
        die(f"{OBSERVER_H}: {name} not found")
    return float(m.group(1))


def core_warmup_samples() -> int:
    """The observer core's warm-up after every (re)initialisation (INIT in ObserverOutput):
    max(round(MROBS_WARMUP_S / Ts) of observer.h, the default table's acquisition phase acq_samples,
    gain_table.h step 4), read as test/can/vcan_ecu_check.py core_warmup_samples() does. A missing
    or unreadable value ends the campaign (exit 2) naming the file and field."""
    warmup_s = observer_h_seconds("MROBS_WARMUP_S")
    try:
        d = json.loads(DESIGN.read_text())
    except (OSError, ValueError) as e:
        die(f"{DESIGN}: unreadable ({getattr(e, 'strerror', None) or e})")
    try:
        acq = int(d["table"]["fields"]["acq_samples"])
    except (KeyError, TypeError, ValueError) as e:
        die(f"{DESIGN}: table.fields.acq_samples unreadable ({type(e).__name__}: {e})")
    try:
        ts = float(d["Ts_s"])
    except (KeyError, TypeError, ValueError) as e:
        die(f"{DESIGN}: Ts_s unreadable ({type(e).__name__}: {e})")
    if acq < 0:
        die(f"{DESIGN}: table.fields.acq_samples {acq} < 0")
    if abs(ts - DT_MS / 1000.0) > 1e-9:
        die(f"{DESIGN}: Ts_s {ts:g} != {DT_MS / 1000.0:g} s assumed here (the campaign indexes samples at 1 kHz)")
    return max(round(warmup_s / ts), acq)


def core_restart_hold_s() -> float:
    """MROBS_RESTART_HOLD_S of observer.h: after an outage of a running estimate (INVALID, then data
    back) the core re-initialises with b kept and held this long, and its warm-up (INIT) lasts
    max(W, hold) ("Restart after an outage"). A missing value ends the campaign (exit 2)."""
    return observer_h_seconds("MROBS_RESTART_HOLD_S")


def core_warmup_s() -> float:
    """W [s]: the core's warm-up, max(MROBS_WARMUP_S, acq_samples Ts); every case time below derives from it."""
    return core_warmup_samples() * DT_MS / 1000.0


def fault_t0(mode: str, warmup_s: float) -> float:
    """When a run's fault starts [s]: lock-step W + 0.5 s, real time W + 1.0 s (see cases())."""
    return round(warmup_s + (1.0 if mode == RT else 0.5), 3)


# ----------------------------------------------------------------------------- the cases
# t0/dur: fault window [s of simulated time]. W = the core's warm-up, max(MROBS_WARMUP_S,
# acq_samples Ts) (core_warmup_s(): 2.0 s with MROBS_WARMUP_S = 2 s and acq_samples = 0).
# Lock-step runs: INIT (warm-up) ends at W, faults at W + 0.5 s. Real-time runs: the ECU is up
# before host_sim's first sample, so it starts INVALID and re-initialises at t = 0; faults at
# W + 1.0 s. Run lengths keep today's margin after the fault (the numbers in the comments are
# those at W = 2 s); a case that re-initialises the core (gap > invalid_after_samples, ECU
# restart) also keeps its margin after the re-init's own warm-up W.
LS, RT = "lockstep", "realtime"
RESTART_DOWN_S = 0.05     # ecu_restart: the new ECU process starts 50 ms after the kill
RESTART_USABLE_S = 1.95   # ecu_restart: run length after kill + 50 ms + the new process's warm-up W


def _s(x: float) -> str:
    """A time in a --fault spec, as the literals had it: 2.5, 3.0, 5.5."""
    return repr(float(round(x, 3)))


def C(name, mode, fault=None, *, t0, dur=0.0, duration=None, expect, quick=False, **kw):
    d = dict(name=name, mode=mode, fault=fault, t0=t0, dur=dur, expect=expect, quick=quick, **kw)
    # runs end 1 s after the fault window (recovery is searched up to the end) unless a case needs longer
    d["duration"] = duration or round(t0 + dur + 1.0, 3)
    return d


def E(detect, status=None, flags=0, detect_ms=None, err="hold", recover=True, why="", **kw):
    """expected: detect (bool), status names expected while detected, flag bits expected, the
    detection bound [ms], the error-bound model, whether recovery is checked, and why."""
    return dict(detect=detect, status=status or [], flags=flags, detect_ms=detect_ms, err=err, recover=recover,
                why=why, **kw)


def cases(warmup_s: float | None = None) -> list[dict]:
    W = core_warmup_s() if warmup_s is None else warmup_s
    WR = max(W, core_restart_hold_s())            # the warm-up after an outage re-initialisation (5 s)
    ls, rt = fault_t0(LS, W), fault_t0(RT, W)   # 2.5 s, 3.0 s at W = 2 s
    L = []
    L.append(C("loss_random_1pct", LS, f"drop,ch=accel,p=0.01,t0={_s(ls)},dur=0.5", t0=ls, dur=0.5, quick=True,
               expect=E(True, ["DEGRADED"], F_SPRUNG_INV | F_UNSPRUNG_INV, 0,
                        why="a step without a fresh frame marks the channel invalid in that same output")))
    for ch, bit, lim in (("sprung", F_SPRUNG_INV, SPRUNG_FILL_MAX), ("unsprung", F_UNSPRUNG_INV, INVALID_AFTER)):
        for ms in (5, 20, 100):
            L.append(C(f"loss_burst_{ms}ms_{ch}", LS, f"drop,ch={ch},t0={_s(ls)},dur={ms / 1000:g}", t0=ls,
                       dur=ms / 1000,
                       # in --quick; with the dyno-fit gains (small certified gains, ~6 s time
                       # constant) even a 5 ms gap misses the 200 ms recovery bar (README, results)
                       # 20 ms unsprung: the quick test's case for ObserverOutput.GapErrorClass
                       quick=(ms == 5 and ch == "sprung") or (ms == 20 and ch == "unsprung"),
                       # INVALID beyond the channel's limit (gain_table.h, outage limits: a sprung-only
                       # gap runs on the model fill for SPRUNG_FILL_MAX samples): a re-init, whose
                       # warm-up WR (the outage restart's, observer.h) must fit in the run too
                       duration=round(ls + WR + 1.5, 3) if ms > lim else None,   # 9.0 s at WR = 5 s
                       expect=E(True, ["DEGRADED", "INVALID"] if ms > lim else ["DEGRADED"], bit, 0,
                                limit_samples=lim,
                                why="missing frame: the same step's output flags it; INVALID after "
                                    f"{lim} consecutive rejected samples" if ms > lim else
                                    "missing frame: the same step's output flags it" +
                                    (f"; a sprung-only gap runs on the model fill up to {lim} samples"
                                     if ch == "sprung" and ms > INVALID_AFTER else ""))))
    L.append(C("loss_cmd_50ms", LS, f"drop,ch=cmd,t0={_s(ls)},dur=0.05", t0=ls, dur=0.05, quick=True,
               expect=E(True, ["DEGRADED"], F_CURRENT_INV, E2E_TIMEOUT_CMD_MS + 1, err="cmd",
                        why="a command is a held value: invalid only after its 10 ms E2E timeout (DBC)")))
    L.append(C("crc_corruption_20ms", LS, f"crc,ch=sprung,t0={_s(ls)},dur=0.02", t0=ls, dur=0.02,
               expect=E(True, ["DEGRADED"], F_SPRUNG_INV | F_SPRUNG_E2E, 0,
                        why="CRC-8 check fails on receipt: the frame is rejected in the step it belongs to")))
    L.append(C("crc_random_2pct", LS, f"crc,ch=accel,p=0.02,t0={_s(ls)},dur=0.5", t0=ls, dur=0.5, quick=True,
               expect=E(True, ["DEGRADED"], F_SPRUNG_E2E | F_UNSPRUNG_E2E, 0,
                        why="each corrupted frame fails its CRC-8 in its own step")))
    L.append(C("frozen_counter_20ms", LS, f"freeze,ch=sprung,t0={_s(ls)},dur=0.02", t0=ls, dur=0.02,
               expect=E(True, ["DEGRADED"], F_SPRUNG_INV | F_SPRUNG_E2E, 1,
                        why="the first frozen frame still has counter +1 (accepted); from the second on the "
                            "counter delta is 0 (REPEATED, rejected); the jump after the window is one more "
                            "WRONG_SEQUENCE rejection")))
    L.append(C("wrong_data_id_20ms", LS, f"dataid,ch=unsprung,t0={_s(ls)},dur=0.02", t0=ls, dur=0.02,
               expect=E(True, ["DEGRADED"], F_UNSPRUNG_INV | F_UNSPRUNG_E2E, 0,
                        why="the DataID is in the CRC, not on the wire: a frame protected with another "
                            "message's DataID fails the CRC check at once")))
    L.append(C("stuck_sprung_200ms", LS, f"stuck,ch=sprung,t0={_s(ls)},dur=0.2", t0=ls, dur=0.2,
               duration=round(ls + WR + 1.5, 3),   # a re-init: as loss_burst_100ms (9.0 s at WR = 5 s)
               expect=E(True, ["DEGRADED", "INVALID"], F_SPRUNG_INV | F_SENSOR, STUCK_AFTER,
                        limit_samples=SPRUNG_FILL_MAX,
                        why=f"the ECU's stuck monitor (app.h stuck_after_samples = {STUCK_AFTER}): valid frames "
                            f"(good CRC, counter, SensorStatus OK) whose value is bit-identical "
                            f"{STUCK_AFTER} times in a row; from the {STUCK_AFTER}th on SensorFault + "
                            f"SprungInvalid, INVALID after {SPRUNG_FILL_MAX} rejected samples (sprung-only "
                            f"limit: {200 - STUCK_AFTER + 1} are rejected)")))
    L.append(C("saturation_unsprung_20ms", LS, f"sat,ch=unsprung,t0={_s(ls)},dur=0.02", t0=ls, dur=0.02,
               expect=E(True, ["DEGRADED"], F_UNSPRUNG_INV | F_SENSOR, 0,
                        why="the raw saturation code (+-32767) is decoded as SensorStatus SATURATED in the "
                            "same step")))
    L.append(C("bias_step_sprung", LS, f"bias,ch=sprung,value=0.5,t0={_s(ls)}", t0=ls,
               duration=round(ls + BIAS_AFTER_S, 3),   # 6.0 s at W = 2 s
               expect=E(False, err="bias", recover="adapt", bias_mps2=0.5,
                        why="a constant offset in a valid signal is not a detectable fault; the observer's "
                            "bias state b (gain_table.h) absorbs it")))
    # real time (timing faults)
    L.append(C("delay_5ms", RT, f"delay,ch=accel,delay_ms=5,t0={_s(rt)},dur=0.5", t0=rt, dur=0.5,
               duration=round(rt + 1.5, 3),   # 4.5 s at W = 2 s
               expect=E(True, ["DEGRADED"], F_SPRUNG_INV | F_UNSPRUNG_INV, 0, err="delay", delay_ms=5,
                        steady_after_ms=10,
                        why="onset only: its first 5 periods have no frame (flagged predictions at once); "
                            "the steady delay is NOT detected: frames carry no time stamp and arrive in order "
                            "at 1 kHz, so the app re-runs the late samples and then follows them D behind "
                            "(firmware/app, the sample timeline)")))
    L.append(C("jitter_0_3ms", RT, f"delay,ch=accel,delay_ms=0,jitter_ms=3,t0={_s(rt)},dur=0.5", t0=rt, dur=0.5,
               duration=round(rt + 1.5, 3),   # 4.5 s at W = 2 s
               expect=E(True, ["DEGRADED"], F_SPRUNG_INV | F_UNSPRUNG_INV, 3, err="jitter", delay_ms=3,
                        why="a period whose frame is late runs a flagged prediction; the late frame is "
                            "re-run in order when it comes (firmware/app, the sample timeline); the first "
                            "late frame can be up to 3 ms late")))
    L.append(C("duplicate_sprung_100ms", RT, f"dup,ch=sprung,t0={_s(rt)},dur=0.1", t0=rt, dur=0.1, quick=True,
               expect=E(True, ["VALID"], F_SPRUNG_E2E, 0, err="nominal",
                        why="the copy has the same counter (REPEATED, rejected) but the original was "
                            "accepted: the sample is good, so VALID with SprungE2eError set")))
    L.append(C("reorder_sprung_100ms", RT, f"reorder,ch=sprung,t0={_s(rt)},dur=0.1", t0=rt, dur=0.1,
               expect=E(True, ["DEGRADED"], F_SPRUNG_INV | F_SPRUNG_E2E, 0,
                        why="the held-back frame leaves its period without a frame (flagged in that step); "
                            "arriving after its successor it is a counter jump back (WRONG_SEQUENCE)")))
    for ms in (5, 20, 100):
        L.append(C(f"vcan_down_{ms}ms", RT, f"linkdown,t0={_s(rt)},dur={ms / 1000:g}", t0=rt, dur=ms / 1000,
                   # 100 ms: a re-init, whose warm-up WR must fit in the run too (10.0 s at WR = 5 s)
                   quick=(ms == 5), duration=round(rt + WR + 2.0, 3) if ms > INVALID_AFTER else None,
                   expect=E(True, ["INIT"] if ms > INVALID_AFTER else [], 0, E2E_TIMEOUT_OUT_MS + 1, err="linkdown",
                            consumer=True,
                            why="no frame reaches anyone: the damper controller (host_sim) sees ObserverOutput "
                                "time out (5 ms, DBC); the ECU's outputs after the link is up show the "
                                "gap (DEGRADED, or INVALID + re-init beyond 50 samples)")))
    # the new process is usable after its own warm-up W: the run ends RESTART_USABLE_S after
    # kill + 50 ms + W (7.0 s at W = 2 s)
    L.append(C("ecu_restart", RT, None, t0=rt, dur=0.0, restart={"at_s": rt, "down_s": RESTART_DOWN_S},
               duration=round(rt + RESTART_DOWN_S + WR + RESTART_USABLE_S, 3),
               expect=E(True, ["INIT"], 0, E2E_TIMEOUT_OUT_MS + 1, err="restart", consumer=True,
                        why="the killed ECU sends nothing: ObserverOutput times out at the consumer (5 ms); "
                            "the new process warm-starts from the retained bias record (--retain, "
                            f"retain.h): x = 0 with b held, INIT for its {WR:g} s warm-up")))
    L.append(C("gain_table_crc", LS, None, duration=0.5, t0=0.0, gains="crc", quick=True,
               expect=E(True, ["CONFIG_FAULT"], 0, 0, err="config", recover=False,
                        why="the table's CRC-32 is checked at init: every output is CONFIG_FAULT with 0 "
                            "estimates from the first step")))
    L.append(C("gain_table_nan", LS, None, duration=0.5, t0=0.0, gains="nan",
               expect=E(True, ["CONFIG_FAULT"], 0, 0, err="config", recover=False,
                        why="a NaN entry with a correct CRC-32 fails the finite-entries check at init")))
    L.append(C("replay_nan_garbage", "replay", None, t0=ls, dur=0.35, quick=True,
               expect=E(True, ["DEGRADED"], 0, 0, err="hold",
                        why="NaN/Inf/out-of-range samples (one every 50 ms, each channel) are rejected by the "
                            "core's input check in their own step; a non-numeric field is a malformed file: "
                            "exit 1 naming FILE:LINE")))
    return L


# ----------------------------------------------------------------------------- helpers
def executables() -> dict:
    ex = {"ecu": BUILD / "firmware" / "port" / "linux" / "mrobs-ecu",
          "hostsim": BUILD / "host_sim" / "can" / "mrobs-hostsim",
          "replay": BUILD / "tools" / "replay" / "mrobs-replay"}
    for k, p in ex.items():
        if not p.exists():
            die(f"{p} missing: build host-release first (tools/mrobs build)")
    return ex


def gain_blob(kind: str, path: Path) -> None:
    """gains/default as the raw table bytes, corrupted (tools/faults/gainblob.c, built from the
    struct itself): 'crc' flips one bit of a gain (CRC-32 no longer matches), 'nan' writes NaN
    into a gain and fixes the CRC. The helper checks the core's verdict on the bytes it wrote."""
    exe = BUILD / "tools" / "faults" / "mrobs-fault-gainblob"
    if not exe.exists():
        die(f"{exe} missing: build host-release first (tools/mrobs build)")
    p = subprocess.run([str(exe), kind, str(path)], capture_output=True, text=True)
    if p.returncode != 0:
        die(f"{exe.name} {kind}: exit {p.returncode}: {(p.stderr or p.stdout).strip()}")


def hostsim_args(case: dict, duration: float, seed: int) -> list[str]:
    a = ["--realtime" if case["mode"] == RT else "--lockstep", "--scenario", "paper-2hz-low",
         "--duration", f"{duration:g}", "--design", str(DESIGN), "--seed", str(seed), "--fault-seed", str(seed)]
    if case.get("fault"):
        a += ["--fault", case["fault"]]
    if case["mode"] == LS:
        a += ["--reply-timeout-ms", "400"]   # > the ECU's 300 ms half-sample wait (guest_runner.py)
    return a


def read_record(path: Path) -> dict:
    with open(path, newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: int(r["k"]))
    ints = ("k", "rx", "status", "input_flags", "sample_counter", "fault_flags", "rx_ts_ns", "tick_ns",
            "gap_error_class")
    cols = ["k", "t_s", "rx", "status", "input_flags", "sample_counter", "v_rel_true_mps", "v_rel_est_mps",
            "x_rel_est_m", "fault_flags", "rx_ts_ns", "tick_ns", "accel_sprung_mps2", "accel_unsprung_mps2",
            "gap_error_class"]
    if rows and "gap_error_class" not in rows[0]:
        die(f"{path}: no gap_error_class column (a record of an older mrobs-hostsim: rebuild, run again)")
    rec = {c: [int(r[c]) if c in ints else float(r[c]) for r in rows] for c in cols}
    return rec


def now_error(rec: dict, realtime: bool) -> list:
    """Per sample k: the error a consumer sees. Lock-step: the output of sample k vs v_true(t_k).
    Real time: the output that arrived while sample k was current (after host_sim started sample k,
    before k+1) vs v_true(t_k) -- so a delayed estimate counts as the error it causes."""
    n = len(rec["k"])
    err = [None] * n
    est = [None] * n
    if not realtime:
        for i in range(n):
            if rec["rx"][i]:
                est[i] = (rec["v_rel_est_mps"][i], rec["status"][i], rec["input_flags"][i], rec["x_rel_est_m"][i])
                err[i] = rec["v_rel_est_mps"][i] - rec["v_rel_true_mps"][i]
        return err, est
    import bisect
    ticks = rec["tick_ns"]
    for i in range(n):
        if not rec["rx"][i]:
            continue
        j = bisect.bisect_right(ticks, rec["rx_ts_ns"][i]) - 1
        if 0 <= j < n and (est[j] is None or i > est[j][4]):
            est[j] = (rec["v_rel_est_mps"][i], rec["status"][i], rec["input_flags"][i], rec["x_rel_est_m"][i], i)
    for j in range(n):
        if est[j] is not None:
            err[j] = est[j][0] - rec["v_rel_true_mps"][j]
    return err, est


def held_error(rec: dict, est: list) -> list:
    """The error of the value a consumer has at sample k: the latest estimate received up to k
    (held through missing outputs; inf before the first one)."""
    out, last = [], None
    for k in range(len(rec["k"])):
        if est[k] is not None:
            last = est[k][0]
        out.append(math.inf if last is None else last - rec["v_rel_true_mps"][k])
    return out


def moving_rms(err: list, w: int) -> list:
    """Trailing w-sample RMS (inf while fewer than w samples or any inf inside)."""
    out, acc, bad = [], 0.0, 0
    for k, e in enumerate(err):
        if math.isinf(e):
            bad += 1
        else:
            acc += e * e
        if k >= w:
            o = err[k - w]
            if math.isinf(o):
                bad -= 1
            else:
                acc -= o * o
        out.append(math.inf if (k < w - 1 or bad) else math.sqrt(max(acc, 0.0) / w))
    return out


class Nominal:
    """The fault-free run of the same mode, scenario and seed: the reference of every bound."""

    def __init__(self, rec: dict, realtime: bool, skip_s: float):
        self.rec = rec
        self.err, self.est = now_error(rec, realtime)
        self.held = held_error(rec, self.est)
        ks = [i for i, t in enumerate(rec["t_s"]) if t >= skip_s - 1e-9]
        v = [rec["v_rel_true_mps"][i] for i in ks]
        self.v_rms = math.sqrt(sum(x * x for x in v) / len(v))
        e = [self.err[i] for i in ks if self.err[i] is not None]
        self.nrmse = math.sqrt(sum(x * x for x in e) / len(e)) / self.v_rms
        self.e_max = max(abs(x) for x in e)
        vt = rec["v_rel_true_mps"]
        k_a = ks[0]   # derivatives over the evaluated span (the plant's start-up transient excluded)
        a = [(vt[i + 1] - vt[i - 1]) / 2e-3 for i in range(k_a, len(vt) - 1)]
        self.a_max = max(abs(x) for x in a)
        jerk = [(a[i + 1] - a[i - 1]) / 2e-3 for i in range(1, len(a) - 1)]
        self.j_max = max(abs(x) for x in jerk)
        # measured relative acceleration noise: bus (a_s - a_u) - true dv/dt
        am = [rec["accel_sprung_mps2"][i] - rec["accel_unsprung_mps2"][i] for i in range(k_a, len(vt) - 1)]
        d = [am[i] - a[i] for i in range(len(a))]
        mu = sum(d) / len(d)
        self.noise_sigma = math.sqrt(sum((x - mu) ** 2 for x in d) / len(d))
        self.v_max = max(abs(x) for x in vt)
        # "within 2x nominal" band at sample k: 2 x the fault-free run's 20 ms moving RMS error at
        # the same k (same scenario, seed and mode: the same point of the road's cycle), floored at
        # 2 x its overall RMS error. Pointwise, because on the periodic road the steady error has a
        # pattern whose 20 ms RMS peaks at 2.5-3x the overall RMS every cycle (tools/bench/matrix.py)
        self.mr = moving_rms(self.held, W_MS)
        self.rms_err = math.sqrt(sum(x * x for x in e) / len(e))

    def band(self, k: int) -> float:
        m = self.mr[k] if k < len(self.mr) else math.inf
        return 2.0 * max(self.rms_err, 0.0 if math.isinf(m) else m)


def recovered_after(herr: list, nom: Nominal, k_clear: int, k_end: int):
    """First k >= k_clear after the last sample whose 20 ms moving RMS of the consumer's error exceeds
    the nominal band (k_clear if none); None when it still exceeds it in the last 100 ms of the run."""
    mr = moving_rms(herr, W_MS)
    last_bad = None
    for j in range(k_clear, k_end):
        if mr[j] > nom.band(j):
            last_bad = j
    if last_bad is None:
        return k_clear
    if last_bad >= k_end - 100:
        return None
    return last_bad + 1


def nan_outputs(rec: dict) -> int:
    """Output frames whose estimate was non-finite in the ECU: the app clips NaN/Inf to 0 and sets
    OutputClipped (firmware/app/src/app.c clip()); a finite value clipped sits at the range end."""
    n = 0
    for i in range(len(rec["k"])):
        if rec["rx"][i] and (rec["input_flags"][i] & F_CLIPPED) and abs(rec["v_rel_est_mps"][i]) < 3.2767 \
                and abs(rec["x_rel_est_m"][i]) < 0.32767:
            n += 1
        if rec["rx"][i] and not (math.isfinite(rec["v_rel_est_mps"][i]) and math.isfinite(rec["x_rel_est_m"][i])):
            n += 1
    return n


def clusters(flags: list, mask: int) -> list:
    out, start = [], None
    for i, f in enumerate(flags + [0]):
        if f & mask and start is None:
            start = i
        elif not (f & mask) and start is not None:
            out.append((start, i))
            start = None
    return out


# ----------------------------------------------------------------------------- evaluation
def error_bound(case: dict, nom: Nominal, gap_ms: float, design: dict) -> tuple[float, str]:
    ex = case["expect"]
    m = ex["err"]
    T = gap_ms / 1000.0
    base = nom.e_max
    if m in ("hold", "linkdown"):
        T = min(T, ex.get("limit_samples", INVALID_AFTER) * DT_MS / 1000.0)
        b = 1.5 * (base + 0.5 * nom.j_max * T * T + 4 * nom.noise_sigma * T)
        return b, (f"1.5 x (nominal max {base * 1e3:.2f} + jerk {nom.j_max:.0f} m/s^3 x T^2/2 + 4 sigma "
                   f"{nom.noise_sigma:.3f} m/s^2 x T), T = {T * 1e3:.0f} ms held input")
    if m == "cmd":
        return 1.5 * base + 0.002, "1.5 x nominal max + 2 mm/s (command held: the driver-lag model keeps i)"
    if m == "nominal":
        return 1.5 * base, "1.5 x nominal max (the samples are good)"
    if m in ("delay", "jitter"):
        D = ex["delay_ms"] / 1000.0
        return 1.5 * (base + nom.a_max * D), (f"1.5 x (nominal max + a_max {nom.a_max:.2f} m/s^2 x "
                                              f"{ex['delay_ms']} ms): |v(t) - v(t - D)| <= a_max D")
    if m == "clamp":
        smax = max(abs(design["state_min"][1]), abs(design["state_max"][1]))
        return nom.v_max + smax, f"|v| max {nom.v_max:.3f} + state clamp {smax:g} m/s (no detection: only the clamp bounds it)"
    if m == "bias":
        b = ex["bias_mps2"]
        still = still_bias_response(b, case["t0"])
        return base + 1.5 * still, (f"nominal max + 1.5 x {still * 1e3:.1f} mm/s: the same core's response to a "
                                    f"{b} m/s^2 step on a car at rest (mrobs-replay), x 1.5 for the premise "
                                    f"blend of a moving damper (other vertex gains)")
    if m == "restart":
        return 1.5 * base, "1.5 x nominal max before the kill (after it: INIT, not usable)"
    return 0.0, "estimates exactly 0"


def evaluate(case: dict, rec: dict, nom: Nominal, design: dict, extra: dict | None = None) -> dict:
    ex = case["expect"]
    rt = case["mode"] == RT
    err, est = now_error(rec, rt)
    herr = held_error(rec, est)
    n = len(rec["k"])
    k0 = int(round(case["t0"] * 1000))
    ff = rec["fault_flags"]
    affected = [f & (2 | 4 | 8 | 16) for f in ff]
    res = {"name": case["name"], "mode": case["mode"], "fault": case.get("fault") or case.get("gains") or
           ("restart" if case.get("restart") else "replay"), "expected": expected_text(case)}
    # when the fault is active / clears
    if case.get("restart"):
        # the kill: the first sample without output after at_s; clear: the first output after the gap
        gap = [i for i in range(k0, n) if est[i] is None]
        kf = gap[0] if gap else k0
        back = [i for i in range(kf, n) if est[i] is not None]
        k_clear = back[0] if back else n
        res["outage_ms"] = (k_clear - kf) * DT_MS
        k_fault = kf
    elif case.get("gains"):
        k_fault, k_clear = 0, n
    else:
        k_fault = k0
        k_clear = int(round((case["t0"] + case["dur"]) * 1000)) if case["dur"] > 0 else n
    # detection
    detected, detect_ms = False, None
    if ex.get("consumer"):
        # consumer-side: ObserverOutput missing for the DBC timeout
        miss = 0
        for i in range(k_fault, min(n, k_fault + 1000)):
            miss = miss + 1 if est[i] is None else 0
            if miss >= E2E_TIMEOUT_OUT_MS:
                detected, detect_ms = True, (i + 1 - k_fault) * DT_MS
                break
        after = [est[i][1] for i in range(k_clear, min(n, k_clear + 100)) if est[i] is not None]
        res["status_after"] = sorted({STATUS.get(s, str(s)) for s in after})
        if ex["status"] and not any(s in ex["status"] for s in res["status_after"]):
            detected = False
    else:
        want_status = {k for k, v in STATUS.items() if v in ex["status"]}

        def hit(i):
            if est[i] is None:
                return False
            st, fl = est[i][1], est[i][2]
            if case.get("gains"):
                return st in want_status
            ok_status = (st in want_status) if want_status else st != 1
            return ok_status and (fl & ex["flags"] if ex["flags"] else True)

        if case.get("gains"):
            detected = all(hit(i) for i in range(n) if est[i] is not None)
            detect_ms = 0.0 if detected and est[0] is not None else None
        elif ex["detect"]:
            cl = clusters(affected, 2 | 4 | 8 | 16) if any(affected) else [(k_fault, k_clear)]
            worst, missed = 0.0, 0
            bound = ex["detect_ms"]
            for a, b in cl:
                found = next((i for i in range(a, min(n, b + (bound or 0) + 20)) if hit(i)), None)
                if found is None:
                    missed += 1
                    continue
                worst = max(worst, (found - a) * DT_MS)
            detected = missed == 0 and len(cl) > 0
            detect_ms = worst if detected else None
            res["events"] = len(cl)
            res["events_missed"] = missed
        else:
            # expected undetected: any flag or non-VALID status in the window that the fault-free run lacks?
            flagged = sum(1 for i in range(k_fault, min(k_clear, n)) if est[i] is not None and
                          (est[i][1] != 1 or est[i][2] & 0x7F))
            nom_flagged = sum(1 for i in range(k_fault, min(k_clear, n)) if nom.est[i] is not None and
                              (nom.est[i][1] != 1 or nom.est[i][2] & 0x7F))
            res["flagged_samples"] = flagged
            res["flagged_samples_nominal"] = nom_flagged
            detected = flagged > nom_flagged
            first = next((i for i in range(k_fault, min(k_clear, n)) if est[i] is not None and
                          (est[i][1] != 1 or est[i][2] & 0x7F)), None)
            detect_ms = (first - k_fault) * DT_MS if (detected and first is not None) else None
    if ex.get("steady_after_ms") is not None:
        a = k_fault + ex["steady_after_ms"]

        def flagged(e):
            return e is not None and (e[1] != 1 or e[2] & 0x7F)
        res["steady_flagged"] = sum(1 for i in range(a, min(k_clear, n)) if flagged(est[i]))
        res["steady_flagged_nominal"] = sum(1 for i in range(a, min(k_clear, n)) if flagged(nom.est[i]))
    res["detected"] = bool(detected)
    res["detect_ms"] = detect_ms
    res["nan_outputs"] = nan_outputs(rec) + (extra or {}).get("nan_outputs", 0)
    # INVALID / CONFIG_FAULT outputs must carry exactly 0
    res["nonzero_invalid"] = sum(1 for i in range(n) if est[i] is not None and est[i][1] in (3, 4) and
                                 (est[i][0] != 0.0 or est[i][3] != 0.0))
    # recovery
    k_end = n
    rec_k = None
    if ex["recover"] is True:
        rec_k = recovered_after(herr, nom, k_clear, k_end) if k_clear < n else None
        res["recovered_ms"] = None if rec_k is None else (rec_k - k_clear) * DT_MS
    elif ex["recover"] == "adapt":
        rec_k = recovered_after(herr, nom, k_fault, k_end)
        res["recovered_ms"] = None if rec_k is None else (rec_k - k_fault) * DT_MS
    else:
        res["recovered_ms"] = None
    # error while degraded: usable outputs (VALID/DEGRADED) from the fault to recovery
    k_stop = rec_k if rec_k is not None else k_end
    k_from = k_fault
    if ex["err"] == "restart":
        k_from, k_stop = k_clear, k_end   # the new process: its outputs once usable (after INIT)
    usable = [abs(err[i]) for i in range(k_from, k_stop) if err[i] is not None and est[i][1] in (1, 2)]
    res["max_err_degraded_mps"] = max(usable) if usable else 0.0
    # what the bus told the consumer about the error an input gap left (ObserverOutput.GapErrorClass,
    # firmware/can/mrobs.dbc): the largest class from the fault on, and the largest error of a VALID
    # output with class 0 ("settled": predicted <= 2 mm/s) from the fault's end to recovery
    gcls = rec.get("gap_error_class")
    if gcls is not None:
        def row_of(j):
            return est[j][4] if len(est[j]) > 4 else j
        cls_seen = [gcls[row_of(j)] for j in range(k_fault, n) if est[j] is not None]
        res["gap_error_class_max"] = max(cls_seen) if cls_seen else 0
        settled = [abs(err[j]) for j in range(min(k_clear, n), k_stop) if err[j] is not None and est[j][1] == 1
                   and gcls[row_of(j)] == 0]
        res["max_err_valid_class0_mps"] = max(settled) if settled else 0.0
    gap_ms = max((b - a for a, b in clusters(affected, 2 | 4 | 8 | 16)), default=max(1, k_clear - k_fault))
    if ex["err"] == "linkdown":
        gap_ms = (k_clear - k_fault)
    if ex["err"] in ("hold", "linkdown"):
        # T is the held-input time: longer when the ECU's own count of consecutive steps without both
        # accelerometer samples says so (a burst's first frame after it fails the counter-jump check;
        # where a link-down falls in the ECU's step phase varies by boot)
        gap_ms = max(gap_ms, (extra or {}).get("ecu_gap_ms") or 0)
    bound, why = error_bound(case, nom, gap_ms, design)
    res["err_bound_mps"] = bound
    res["err_bound_reason"] = why
    # VALID samples from the fault start on with an error beyond the bound (status honesty)
    res["valid_beyond_bound"] = sum(1 for i in range(k_fault, n) if err[i] is not None and est[i][1] == 1 and
                                    abs(err[i]) > bound)
    res["samples"] = n
    if extra:
        res.update({k: v for k, v in extra.items() if k != "nan_outputs"})
    verdict(case, res)
    return res


def expected_text(case: dict) -> str:
    ex = case["expect"]
    if not ex["detect"]:
        return "not detected"
    s = "/".join(ex["status"]) if ex["status"] else "flagged"
    return f"{s} <= {ex['detect_ms']:g} ms" if ex["detect_ms"] is not None else s


def verdict(case: dict, res: dict) -> None:
    ex = case["expect"]
    why = []
    if res["detected"] != ex["detect"]:
        why.append("detected" if res["detected"] else "not detected")
    elif ex["detect"] and ex["detect_ms"] is not None and (res["detect_ms"] is None or res["detect_ms"] > ex["detect_ms"]):
        why.append(f"detected after {res['detect_ms']} ms > {ex['detect_ms']} ms")
    if res["nan_outputs"]:
        why.append(f"{res['nan_outputs']} non-finite outputs")
    if res["nonzero_invalid"]:
        why.append(f"{res['nonzero_invalid']} INVALID/CONFIG_FAULT outputs with a non-zero estimate")
    if res["max_err_degraded_mps"] > res["err_bound_mps"] + 1e-12 and ex["err"] != "config":
        why.append(f"error {res['max_err_degraded_mps'] * 1e3:.2f} mm/s > bound {res['err_bound_mps'] * 1e3:.2f} mm/s")
    if ex["detect"] and ex["err"] not in ("delay", "jitter", "config") and res["valid_beyond_bound"]:
        why.append(f"{res['valid_beyond_bound']} VALID outputs with an error beyond the bound")
    if ex["recover"] is True:
        if res["recovered_ms"] is None:
            why.append("not recovered by the end of the run")
        elif res["recovered_ms"] > RECOVERY_BAR_MS:
            why.append(f"recovered after {res['recovered_ms']:.0f} ms > {RECOVERY_BAR_MS:.0f} ms")
    if res.get("steady_flagged", 0) > res.get("steady_flagged_nominal", 0):
        why.append(f"{res['steady_flagged']} samples flagged during the steady delay (nominal "
                   f"{res['steady_flagged_nominal']}): it was expected to be invisible")
    for k in ("replay_problems",):
        if res.get(k):
            why.extend(res[k])
    res["pass"] = not why
    res["reason"] = "; ".join(why)


def still_bias_response(bias: float, t0: float, duration: float | None = None) -> float:
    """max |v_est| of the core (mrobs-replay) on a car at rest whose sprung accelerometer steps by
    bias at t0 (after the core's warm-up W): the error a bias step causes without the premise
    variation of a moving damper. The CSV runs BIAS_AFTER_S past the step unless duration is given
    (6.0 s with the step at 2.5 s at W = 2 s)."""
    if duration is None:
        duration = round(t0 + BIAS_AFTER_S, 3)
    import tempfile

    tmp = tempfile.TemporaryDirectory(prefix="mrobs-faults-still.")
    out = Path(tmp.name)
    csvp, est = out / "still.csv", out / "still_est.csv"
    n = int(round(duration * 1000))
    k0 = int(round(t0 * 1000))
    with open(csvp, "w") as f:
        f.write("t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A\n")
        for k in range(n):
            f.write(f"{k / 1000:.3f},{bias if k >= k0 else 0.0:g},0,0\n")
    p = subprocess.run([str(executables()["replay"]), "--in", str(csvp), "--out", str(est)], capture_output=True,
                       text=True)
    if p.returncode != 0:
        die(f"mrobs-replay on {csvp}: exit {p.returncode}: {p.stderr.strip()}")
    with open(est, newline="") as f:
        v = [abs(float(r["v_rel_est_mps"])) for i, r in enumerate(csv.DictReader(f)) if i >= k0]
    return max(v)


# ----------------------------------------------------------------------------- replay case
def run_replay_case(case: dict, nominal_rec: Path, out: Path, exe: Path) -> tuple[dict, dict, dict]:
    """Offline: host_sim's lock-step nominal record as a replay CSV; the faulty copy has NaN, +Inf,
    -Inf, 1e30 (beyond accel_limit) and an empty-looking 'nan' cell in a 20 ms window on the sprung
    channel; a third copy has a garbage token and must be refused with FILE:LINE."""
    out.mkdir(parents=True, exist_ok=True)
    with open(nominal_rec, newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: int(r["k"]))
    k0 = int(round(case["t0"] * 1000))
    k1 = k0 + int(round(case["dur"] * 1000))
    # one bad value every 50 ms in [k0, k1): NaN, +-Inf, beyond accel_limit, alternating channels
    bad = ["nan", "inf", "-inf", "1e30", "NaN", "-1e30", "INF"]
    bad_at = {k0 + 50 * j: (j % 2, bad[j % len(bad)]) for j in range((k1 - k0 + 49) // 50)}

    def write(path: Path, fault: bool, garbage_line: int | None = None) -> None:
        with open(path, "w") as f:
            f.write("t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A\n")
            for i, r in enumerate(rows):
                a_s, a_u = r["accel_sprung_mps2"], r["accel_unsprung_mps2"]
                if fault and i in bad_at:
                    ch, tok = bad_at[i]
                    a_s, a_u = (tok, a_u) if ch == 0 else (a_s, tok)
                cmd = r["current_cmd_A"]
                if garbage_line is not None and i + 2 == garbage_line:
                    cmd = "0.0x5"
                f.write(f"{r['t_s']},{a_s},{a_u},{cmd}\n")

    problems = []
    clean, faulty, garb = out / "clean.csv", out / "faulty.csv", out / "garbage.csv"
    write(clean, False)
    write(faulty, True)
    write(garb, False, garbage_line=k0 + 7)
    recs = {}
    for name, path in (("clean", clean), ("faulty", faulty)):
        est = out / f"{name}_est.csv"
        p = subprocess.run([str(exe), "--in", str(path), "--out", str(est)], capture_output=True, text=True)
        if p.returncode != 0:
            problems.append(f"replay of the {name} CSV exited {p.returncode}: {p.stderr.strip()}")
            continue
        recs[name] = est
    p = subprocess.run([str(exe), "--in", str(garb), "--out", str(out / "garbage_est.csv")], capture_output=True,
                       text=True)
    lines = p.stderr.strip().splitlines()
    if p.returncode != 1 or len(lines) != 1 or f"{garb}:{k0 + 7}:" not in lines[0]:
        problems.append(f"garbage CSV: want exit 1 and one line naming {garb.name}:{k0 + 7}, got exit "
                        f"{p.returncode}: {p.stderr.strip()[:200]}")
    if (out / "garbage_est.csv").exists():
        problems.append("garbage CSV left an output file")
    extra = {"replay_garbage_rc": p.returncode, "replay_garbage_msg": lines[0] if lines else "",
             "replay_problems": problems}
    code = {"VALID": 1, "DEGRADED": 2, "INVALID": 3}

    def as_record(est_path: Path) -> dict:
        with open(est_path, newline="") as f:
            er = list(csv.DictReader(f))
        nan = sum(1 for r in er if not math.isfinite(float(r["v_rel_est_mps"])))
        rec = {"k": [int(r["k"]) for r in rows], "t_s": [float(r["t_s"]) for r in rows],
               "rx": [1] * len(rows), "status": [code[r["status"]] for r in er],
               "input_flags": [0] * len(rows), "sample_counter": [0] * len(rows),
               "v_rel_true_mps": [float(r["v_rel_true_mps"]) for r in rows],
               "v_rel_est_mps": [float(r["v_rel_est_mps"]) if math.isfinite(float(r["v_rel_est_mps"])) else 0.0
                                 for r in er],
               "x_rel_est_m": [0.0] * len(rows),
               "fault_flags": [(1 | 2) if i in bad_at else 0 for i in range(len(rows))],
               "rx_ts_ns": [0] * len(rows), "tick_ns": [0] * len(rows),
               "accel_sprung_mps2": [float(r["accel_sprung_mps2"]) for r in rows],
               "accel_unsprung_mps2": [float(r["accel_unsprung_mps2"]) for r in rows]}
        # the replay reports no flag bits: DEGRADED is the detection; INIT is reported as DEGRADED
        # during the warm-up W by the core, so the first W s are not compared (the fault and the
        # nominal reference start at W + 0.5 s, Nominal's skip)
        return rec, nan

    if "clean" not in recs or "faulty" not in recs:
        extra["nan_outputs"] = 0
        return None, None, extra
    nrec, _ = as_record(recs["clean"])
    frec, nan = as_record(recs["faulty"])
    extra["nan_outputs"] = nan
    return nrec, frec, extra


# ----------------------------------------------------------------------------- main
def plan_cases(selected: list[dict], seed: int, out: Path) -> dict:
    ex = executables()
    plan = {"ecu": str(ex["ecu"]), "hostsim": str(ex["hostsim"]), "lockstep_wait_ms": 300, "cases": []}
    need = {c["mode"] for c in selected if c["mode"] in (LS, RT)} | (
        {LS} if any(c["mode"] == "replay" for c in selected) else set())
    # at least 1 s past the fault start (3.5 s / 4.0 s at W = 2 s): Nominal evaluates from there
    W = core_warmup_s()
    durations = {LS: max([c["duration"] for c in selected if c["mode"] in (LS, "replay") and not c.get("gains")]
                         + [round(fault_t0(LS, W) + 1.0, 3)]),
                 RT: max([c["duration"] for c in selected if c["mode"] == RT] + [round(fault_t0(RT, W) + 1.0, 3)])}
    for mode in sorted(need):
        plan["cases"].append({"name": f"nominal_{mode}", "mode": mode,
                              "hostsim_args": hostsim_args({"mode": mode}, durations[mode], seed)})
    for c in selected:
        if c["mode"] == "replay":
            continue
        e = {"name": c["name"], "mode": c["mode"], "hostsim_args": hostsim_args(c, c["duration"], seed)}
        if c.get("gains"):
            blob = out / f"{c['name']}.bin"
            gain_blob(c["gains"], blob)
            e["ecu_args"] = ["--gains-file", str(blob)]
            e["hostsim_args"] = hostsim_args(c, c["duration"], seed)
        if c.get("restart"):
            e["restart"] = c["restart"]
            # the retained bias record (firmware/port/linux/src/retain.h), in the case's own work
            # directory (the ECU's cwd): the killed process leaves it valid, the new one warm-starts
            e["ecu_args"] = e.get("ecu_args", []) + ["--retain", "retain.bin"]
        plan["cases"].append(e)
    return plan


def fmt(v, unit="", scale=1.0, nd=0):
    if v is None:
        return "-"
    return f"{v * scale:.{nd}f}{unit}"


def print_table(results: list[dict]) -> None:
    hdr = ("case", "expected", "detected", "detect_ms", "nan_outputs", "recovered_ms", "max err degraded", "bound",
           "gap class", "VALID class-0 err", "pass")
    rows = [(r["name"], r["expected"], "yes" if r["detected"] else "no", fmt(r["detect_ms"]), str(r["nan_outputs"]),
             fmt(r["recovered_ms"]), fmt(r["max_err_degraded_mps"], " mm/s", 1e3, 2),
             fmt(r["err_bound_mps"], " mm/s", 1e3, 2), fmt(r.get("gap_error_class_max")),
             fmt(r.get("max_err_valid_class0_mps"), " mm/s", 1e3, 2), "PASS" if r["pass"] else "FAIL")
            for r in results]
    w = [max(len(h), *(len(x[i]) for x in rows)) for i, h in enumerate(hdr)]
    line = lambda x: "  ".join(s.ljust(w[i]) for i, s in enumerate(x))  # noqa: E731
    print(line(hdr))
    print("  ".join("-" * n for n in w))
    for x in rows:
        print(line(x))


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs faults", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("--quick", action="store_true", help="the quick subset (the ctest host.faults.quick)")
    ap.add_argument("--case", action="append", default=[], metavar="NAME", help="run only this case (repeatable)")
    ap.add_argument("--json", help="write the results as JSON to this file")
    ap.add_argument("--out", default=str(ROOT / "out" / "faults"), help="run directory (default out/faults)")
    ap.add_argument("--seed", type=int, default=1, help="road/sensor noise and fault seed (default 1)")
    ap.add_argument("--transport", choices=["auto", "host", "guest"], default="auto", help="vcan0 transport")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--evaluate-only", action="store_true",
                    help="no new runs: evaluate the session already in --out (after changing a bound)")
    ap.add_argument("--boots", type=int, default=1, metavar="N",
                    help="run the selection in N guest boots (--out/boot-<i>) and report each case's spread; "
                         "a case passes only when it passed in every boot (default 1)")
    args = ap.parse_args(argv)
    if args.boots < 1:
        die(f"--boots {args.boots}: want >= 1")
    if args.boots > 1:
        if args.evaluate_only:
            die("--boots with --evaluate-only: evaluate each boot-<i> folder on its own")
        return run_boots(argv, args)
    W = core_warmup_s()
    allc = cases(W)
    if args.list:
        for c in allc:
            print(f"{c['name']:28s} {c['mode']:9s} {'quick' if c['quick'] else '     '} {expected_text(c)}")
        return 0
    names = {c["name"] for c in allc}
    for n in args.case:
        if n not in names:
            die(f"--case {n}: unknown (see --list)")
    sel = [c for c in allc if (not args.case or c["name"] in args.case) and (not args.quick or c["quick"])]
    if args.seed < 0:
        die(f"--seed {args.seed}: want >= 0")
    design = json.loads(DESIGN.read_text())["table"]["fields"]
    if design["invalid_after_samples"] != INVALID_AFTER:
        die(f"{DESIGN}: invalid_after_samples {design['invalid_after_samples']} != {INVALID_AFTER} assumed here")
    if design.get("sprung_fill_max_samples") != SPRUNG_FILL_MAX:
        die(f"{DESIGN}: sprung_fill_max_samples {design.get('sprung_fill_max_samples')} != {SPRUNG_FILL_MAX} "
            "assumed here")
    app_c = ROOT / "firmware" / "app" / "src" / "app.c"
    m = re.search(r"#define DEFAULT_STUCK_AFTER_SAMPLES (\d+)u", app_c.read_text())
    if m is None or int(m.group(1)) != STUCK_AFTER:
        die(f"{app_c}: DEFAULT_STUCK_AFTER_SAMPLES {m.group(1) if m else 'missing'} != {STUCK_AFTER} assumed here")
    out = Path(args.out).resolve()
    run = out / "run"
    t_start = time.monotonic()
    if args.evaluate_only:
        if not (out / "session.json").exists():
            die(f"--evaluate-only: {out}/session.json missing (no finished session in --out)")
        sess = json.loads((out / "session.json").read_text())
        transport = sess["transport"]
        # sessions written before the warm-up was read from the sources ran with W = 2 s
        if abs(sess.get("core_warmup_s", 2.0) - W) > 1e-9:
            die(f"--evaluate-only: {out}/session.json was recorded with the core warm-up W = "
                f"{sess.get('core_warmup_s', 2.0):g} s, the sources now give {W:g} s: run the campaign again")
    else:
        if out.exists():
            shutil.rmtree(out)
        out.mkdir(parents=True)
        plan = plan_cases(sel, args.seed, out)
        (out / "plan.json").write_text(json.dumps(plan, indent=1) + "\n")
        say(f"{len(sel)} case(s), {len(plan['cases'])} ECU run(s) in one vcan session (guest clock: {QEMU_CLOCK}); "
            f"core warm-up W = {W:g} s: faults at {fault_t0(LS, W):g} s lock-step, {fault_t0(RT, W):g} s real time")
        from mrobs_vcan import VcanHarnessError, run_in_vcan

        os.environ["MROBS_VCAN_QEMU_EXTRA"] = (os.environ.get("MROBS_VCAN_QEMU_EXTRA", "") + " " +
                                               QEMU_CLOCK).strip()
        run.mkdir()
        # guest time is virtual (jumps over idle time), so the harness's in-guest timeout is generous
        timeout = 600.0 + 60.0 * len(plan["cases"])
        try:
            res = run_in_vcan([str(Path(sys.executable)), str(ROOT / "tools" / "faults" / "guest_runner.py"),
                               str(out / "plan.json"), str(run)], timeout=timeout, out_dir=run, cwd=ROOT,
                              transport=args.transport, stream=True)
        except VcanHarnessError as e:
            die(f"vcan harness: {e}")
        if res.returncode != 0:
            die(f"fault session failed (exit {res.returncode}); see {run}/vcan-run/cmd.stderr")
        transport = res.transport
        (out / "session.json").write_text(json.dumps({"transport": transport, "wall_s": res.wall_s,
                                                      "boot_s": res.boot_s, "core_warmup_s": W}) + "\n")
        say(f"session done in {res.wall_s:.1f} s ({transport.split(' (')[0]}); evaluating")
    results = []
    noms = {}
    for mode in (LS, RT):
        p = run / f"nominal_{mode}" / "record.csv"
        if p.exists():
            noms[mode] = Nominal(read_record(p), mode == RT, fault_t0(mode, W))
    for c in sel:
        if c["mode"] == "replay":
            nrec, frec, extra = run_replay_case(c, run / f"nominal_{LS}" / "record.csv", out / c["name"],
                                                executables()["replay"])
            if nrec is None:
                r = {"name": c["name"], "mode": "replay", "expected": expected_text(c), "detected": False,
                     "detect_ms": None, "nan_outputs": extra["nan_outputs"], "recovered_ms": None,
                     "max_err_degraded_mps": 0.0, "err_bound_mps": 0.0, "pass": False,
                     "reason": "; ".join(extra["replay_problems"])}
            else:
                r = evaluate(c, frec, Nominal(nrec, False, c["t0"]), design, extra)
        else:
            p = run / c["name"] / "record.csv"
            if not p.exists():
                r = {"name": c["name"], "mode": c["mode"], "expected": expected_text(c), "detected": False,
                     "detect_ms": None, "nan_outputs": 0, "recovered_ms": None, "max_err_degraded_mps": 0.0,
                     "err_bound_mps": 0.0, "pass": False, "reason": f"no record ({p} missing)"}
            else:
                es = run / c["name"] / "ecu_stats.json"
                gap = json.loads(es.read_text()).get("longest_input_gap_steps") if es.exists() else None
                r = evaluate(c, read_record(p), noms[c["mode"]], design,
                             {"ecu_gap_ms": None if gap is None else gap * DT_MS})
                hs = json.loads((run / c["name"] / "hostsim_stats.json").read_text())
                r["ecu_diag"] = hs.get("ecu_diag")
                r["hostsim_fault"] = hs.get("fault")
        r["why_expected"] = c["expect"]["why"]
        results.append(r)
        say(f"[{len(results)}/{len(sel)}] {c['name']}: {'PASS' if r['pass'] else 'FAIL ' + r['reason']}")
    print_table(results)
    wall = time.monotonic() - t_start
    summary = {"cases": results, "nominal": {m: {"nrmse": n.nrmse, "e_max_mps": n.e_max, "a_max_mps2": n.a_max,
                                                 "j_max_mps3": n.j_max, "noise_sigma_mps2": n.noise_sigma}
                                             for m, n in noms.items()},
               "core_warmup_s": W, "guest_clock": QEMU_CLOCK, "transport": transport, "wall_s": round(wall, 1), "seed": args.seed}
    write_summary(summary, out / "results.json", args.json)
    failed = [r for r in results if not r["pass"]]
    say(f"{len(results) - len(failed)}/{len(results)} passed in {wall:.0f} s wall")
    for r in failed:
        print(f"mrobs-faults: FAIL {r['name']}: {r['reason']}", file=sys.stderr)
    return 1 if failed else 0


def write_summary(summary: dict, *paths) -> None:
    """The run's JSON to its --out file and to --json when given (None is skipped)."""
    for p in paths:
        if p:
            Path(p).write_text(json.dumps(summary, indent=1) + "\n")


# ----------------------------------------------------------------------------- several boots
def spread(boots: list[dict]) -> list[dict]:
    """Per case over the boots' result JSONs (same selection): how many boots it passed, its
    recovered_ms and max error in each, the distinct failure reasons; pass = passed in every boot."""
    names = [c["name"] for c in boots[0]["cases"]]
    out = []
    for name in names:
        rs = [next(c for c in b["cases"] if c["name"] == name) for b in boots]
        out.append({"name": name, "boots": len(rs), "passed": sum(1 for r in rs if r["pass"]),
                    "recovered_ms": [r.get("recovered_ms") for r in rs],
                    "max_err_degraded_mps": [r.get("max_err_degraded_mps") for r in rs],
                    "err_bound_mps": [r.get("err_bound_mps") for r in rs],
                    "reasons": sorted({r["reason"] for r in rs if not r["pass"]}),
                    "pass": all(r["pass"] for r in rs)})
    return out


def run_boots(argv: list[str], args) -> int:
    """--boots N: this command N times (each its own guest boot, so the real-time cases meet N
    different phases between the ECU's and host_sim's timers), then the spread table."""
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    rest, skip = [], False
    for a in argv:   # drop --boots/--out/--json (and their values): set per boot below
        if skip:
            skip = False
            continue
        if a in ("--boots", "--out", "--json"):
            skip = True
            continue
        if a.startswith(("--boots=", "--out=", "--json=")):
            continue
        rest.append(a)
    t0 = time.monotonic()
    boots = []
    for i in range(1, args.boots + 1):
        d = out / f"boot-{i}"
        say(f"boot {i}/{args.boots}: {d}")
        p = subprocess.run([sys.executable, str(Path(__file__).resolve()), *rest, "--out", str(d),
                            "--json", str(d / "result.json")])
        if p.returncode not in (0, 1):
            die(f"boot {i}: the campaign could not run (exit {p.returncode}); see {d}")
        boots.append(json.loads((d / "result.json").read_text()))
    sp = spread(boots)
    print(f"{'case':26s} {'passed':>7s}  {'recovered_ms per boot':28s} {'max err per boot [mm/s]'}")
    for c in sp:
        rec = ", ".join("-" if x is None else f"{x:.0f}" for x in c["recovered_ms"])
        err = ", ".join(f"{1e3 * x:.2f}" for x in c["max_err_degraded_mps"] if x is not None)
        print(f"{c['name']:26s} {c['passed']:>3d}/{c['boots']:<3d}  {rec:28s} {err}")
    summary = {"boots": args.boots, "cases": sp, "wall_s": round(time.monotonic() - t0, 1)}
    write_summary(summary, out / "spread.json", args.json)
    failed = [c for c in sp if not c["pass"]]
    say(f"{len(sp) - len(failed)}/{len(sp)} passed in all {args.boots} boots, {summary['wall_s']:.0f} s wall")
    for c in failed:
        print(f"mrobs-faults: FAIL {c['name']}: passed in {c['passed']} of {c['boots']} boots: "
              f"{' | '.join(c['reasons'])}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
