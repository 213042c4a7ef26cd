#!/usr/bin/env python3
"""tools/mrobs bench, scenario matrix: ts (the core), ekf and hpf side by side on the same runs.

    matrix.py [--quick] [--json FILE] [--out-dir DIR] [--no-figures]

For every plant x road x sensor set, host_sim (mrobs-sim) writes one CSV at 1 kHz and
mrobs-bench-run steps each estimator over it (same inputs, same step, all C). Metrics per run,
over t >= 1 s: NRMSE = RMS(v_est - v_true) / RMS(v_true), RMS and peak error [m/s], and the
recovery time after each step of the current command (exact definition: recovery_after_steps,
tools/bench/runner/README.md). Cost: instructions per step on the Cortex-M4F (QEMU TCG plugin,
count_insns.py over a paper-2hz-high trace), flash/RAM of each estimator, host steps per second.

Output: a table on stdout, PNG figures under DIR (paper-style Fig. 5-10 for the six paper tests,
NRMSE bar charts), and JSON (default DIR/matrix.json):
  {"accuracy": [{"scenario", "plant", "sensors", "estimator", "nrmse", "nrmse_percent",
                 "rms_error_mps", "peak_error_mps", "recovery_ms", "recovery_steps",
                 "sampling_jump_mps" (host_sim's sampling floor: the largest change within 0.1 s of
                 the trapezoid of the true sampled accelerations less the true v, m/s)}],
   "mcu": {"target": "cortex-m4f", "trace", "estimators": {"ts": {"instructions_per_step":
           {"median", "max"}, "flash_bytes", "ram_bytes"}, "ekf": {...}, "hpf": {...}}},
   "host": {"steps_per_s", "estimators": {"ts": .., "ekf": .., "hpf": ..}},
   "bars": [{"bar", "pass", "detail"}], "machine", "date", "elapsed_s"}
Environment: MROBS_SOURCE_DIR, MROBS_BUILD_DIR (host tree, default build/host-release),
MROBS_ARM_BUILD_DIR (default build/cortex-m4f). Exit 0 when every bar holds, 1 when one is
missed (the table shows which), 2 when something needed is missing (one-line reason).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import os
import platform
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
HOST = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
ARM = Path(os.environ.get("MROBS_ARM_BUILD_DIR", ROOT / "build" / "cortex-m4f"))
DESIGN = ROOT / "gains" / "default" / "design.json"

# ekf: the plain 3-state EKF the bars compare against; ekf-b: the same EKF with the core's 4th
# state (relative-acceleration bias), the like-for-like comparison on the biased sensor set.
ESTIMATORS = ["ts", "ekf", "ekf-b", "hpf"]
PAPER = ["paper-2hz-low", "paper-2hz-high", "paper-3hz-low", "paper-3hz-high", "paper-4hz-low",
         "paper-4hz-high"]
# ISO 8608 roads get a switching current: 0 <-> 1 A every second (the full range of the default
# gain table), so every run also measures recovery after current steps.
SWITCHING = "pwm:2:0.5:0:1"
ROADS = PAPER + ["iso-B-15", "iso-B-25", "iso-C-15", "iso-C-25", "bump", "pothole"]
FIT = ROOT / "gains" / "fit" / "damper_fit.json"
# name -> mrobs-sim options. Every plant is the vehicle of gains/default/design.json (--design).
# bouc-wen: that design's own damper (the perfect-model case); spencer: Spencer's phenomenological
# model FITTED TO THE SAME DYNO DATA (gains/fit/damper_fit.json, spencer.params): the same damper
# described by a different model structure, which is the mismatch the paper validated against.
# spencer-1997: Spencer et al.'s published constants, a different (smaller, seismic) damper: shown
# for information, outside the bars (it is a different device, not a model error).
PLANTS = {
    "bouc-wen": ["--plant", "bouc-wen"],
    "spencer": ["--plant", "spencer", "--spencer-fit", FIT],
    "bouc-wen-mass0.85": ["--plant", "bouc-wen", "--mass-scale", "0.85"],
    "bouc-wen-mass1.15": ["--plant", "bouc-wen", "--mass-scale", "1.15"],
    "spencer-1997": ["--plant", "spencer"],
}
INFO_PLANTS = {"spencer-1997"}  # reported, not in the bars
# Sensor sets. "harsh": the biases have opposite signs so that they add up in a_s - a_u
# (0.1 m/s^2 on the relative acceleration: the worst case of +-0.05 m/s^2 per channel).
SENSORS = {
    "nominal": {"noise": 0.02, "params": ""},
    "harsh": {"noise": 0.03, "params": "sensor.sprung.bias_mps2 = 0.05\nsensor.unsprung.bias_mps2 = -0.05\n"},
}
QUICK = [  # (road, plant, sensors): one of each kind, < 60 s with the MCU counts
    ("paper-2hz-high", "bouc-wen", "nominal"),
    ("paper-4hz-low", "bouc-wen", "nominal"),
    ("paper-2hz-high", "spencer", "nominal"),
    ("iso-B-15", "bouc-wen-mass1.15", "harsh"),
]
SKIP_S = 1.0            # metrics skip the first second (initial transient)
RECOVERY_WINDOW_S = 0.02  # moving-RMS window of the recovery metric
RECOVERY_SETTLED_S = 0.5  # steady RMS after a step: from step + this to the next step (or end)
RECOVERY_SEARCH_S = 1.0   # recovery searched within this span after the step
INSN_TRACE = ("paper-2hz-high", "bouc-wen", "nominal")
BARS = {"paper_ts_nrmse": 0.02, "paper_ts_over_ekf": 1.25, "mismatch_ts_nrmse": 0.05,
        "paper_hpf_over_ts": 3.0, "recovery_ms": 100.0}


class MatrixError(RuntimeError):
    """Something needed is missing or a tool failed (one-line reason)."""


def _need(p: Path, what: str) -> Path:
    if not p.exists():
        raise MatrixError(f"{p}: missing ({what})")
    return p


def _run(cmd: list, what: str) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if res.returncode != 0:
        tail = (res.stderr.strip() or res.stdout.strip()).splitlines()[-1:] or [""]
        raise MatrixError(f"{what}: {Path(str(cmd[0])).name} exit {res.returncode}: {tail[0]}")
    return res


def _design_noise() -> float:
    """The sensor noise the default gains were designed for: the EKF is tuned with the same."""
    try:
        d = json.loads(DESIGN.read_text())
        return float(d["sensors"]["noise_rms_mps2"])
    except (OSError, KeyError, ValueError, TypeError) as e:
        raise MatrixError(f"{DESIGN}: sensors.noise_rms_mps2 unreadable ({e})") from e


def _load_csv(path: Path) -> dict:
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


# ----------------------------------------------------------------------------- metrics

def moving_rms(e: np.ndarray, n: int) -> np.ndarray:
    """RMS over the trailing n samples (shorter at the start)."""
    c = np.concatenate([[0.0], np.cumsum(e * e)])
    k = np.arange(1, len(e) + 1)
    lo = np.maximum(k - n, 0)
    return np.sqrt((c[k] - c[lo]) / (k - lo))


def current_steps(t: np.ndarray, cmd: np.ndarray) -> list[int]:
    """Indices where the current command changes by more than 1 mA, after the skipped second."""
    idx = np.nonzero(np.abs(np.diff(cmd)) > 1e-3)[0] + 1
    return [int(i) for i in idx if t[i] >= SKIP_S]


def recovery_after_steps(t: np.ndarray, err: np.ndarray, steps: list[int]) -> tuple[float | None, str]:
    """Recovery time [ms] after the current steps of a run, and how it was measured.

    The error must stay within its steady band: band = max(2 x steady RMS, largest steady 20 ms
    moving RMS). The second term matters on periodic roads, whose steady error has a pattern
    whose 20 ms RMS peaks at 2.5-3x the overall RMS every cycle ("within 2x" would never hold).
    - one step (paper tests): steady = [step + 0.5 s or midway to the end, end]; the 20 ms moving
      RMS of the error is searched from the step for 1 s (or up to the steady stretch);
    - several steps (switching current): the error is averaged over all steps first (step-
      triggered mean square, aligned at each step, span = shortest gap, <= 1 s), so that road
      events that happen to follow one step do not count as its transient; steady = second half
      of the span, searched over the first half.
    recovery = time from the step to the last exceedance of the band (0 if none). A step that
    never settles gets the whole search span."""
    if not steps:
        return None, "no current step"
    dt = float(np.median(np.diff(t)))
    win = max(1, int(round(RECOVERY_WINDOW_S / dt)))
    n = len(t)
    if len(steps) == 1:
        s = steps[0]
        s_settled = max(s + int(round(RECOVERY_SETTLED_S / dt)), (s + n) // 2)
        if n - s_settled < win:
            return None, "no steady stretch after the step"
        mr = moving_rms(err, win)
        steady = float(np.sqrt(np.mean(err[s_settled:] ** 2)))
        band = max(2.0 * steady, float(np.max(mr[s_settled:])))
        seg = mr[s:min(s_settled, s + int(round(RECOVERY_SEARCH_S / dt)))]
        how = "single step"
    else:
        gaps = np.diff(steps + [n])
        span = int(min(int(np.min(gaps)), int(round(RECOVERY_SEARCH_S / dt))))
        use = [s for s in steps if s + span <= n]
        if span < 4 * win or len(use) < 2:
            return None, "steps too close together"
        ms = np.mean([err[s:s + span] ** 2 for s in use], axis=0)
        c = np.concatenate([[0.0], np.cumsum(ms)])
        k = np.arange(1, span + 1)
        lo = np.maximum(k - win, 0)
        prof = np.sqrt((c[k] - c[lo]) / (k - lo))
        half = span // 2
        steady = float(np.sqrt(np.mean(ms[half:])))
        band = max(2.0 * steady, float(np.max(prof[half:])))
        seg = prof[:half]
        how = f"step-triggered average of {len(use)} steps"
    above = np.nonzero(seg > band)[0]
    rec = 0.0 if len(above) == 0 else (above[-1] + 1) * dt
    return 1000.0 * rec, how


def run_metrics(sim: dict, v_est: np.ndarray) -> dict:
    t = sim["t_s"]
    v = sim["v_rel_true_mps"]
    m = t >= SKIP_S
    e = v_est - v
    rms_v = float(np.sqrt(np.mean(v[m] ** 2)))
    rms_e = float(np.sqrt(np.mean(e[m] ** 2)))
    steps = current_steps(t, sim["current_cmd_A"])
    rec, how = recovery_after_steps(t, e, steps)
    return {"nrmse": rms_e / rms_v if rms_v > 0 else float("inf"), "rms_error_mps": rms_e,
            "peak_error_mps": float(np.max(np.abs(e[m]))), "recovery_ms": rec,
            "recovery_steps": len(steps), "recovery_method": how}


# ----------------------------------------------------------------------------- runs

_progress_open = False  # a progress line without its newline is on stderr


def _progress(i: int, n: int, label: str, t0: float) -> None:
    global _progress_open
    if not sys.stderr.isatty() and os.environ.get("MROBS_PROGRESS", "1") == "0":
        return
    _progress_open = i < n
    w = 30
    done = int(w * i / n)
    el = time.monotonic() - t0
    eta = el / i * (n - i) if i else 0.0
    sys.stderr.write(f"\r[{'#' * done}{'.' * (w - done)}] {i}/{n} {el:5.0f} s (eta {eta:4.0f} s) {label:<44.44}")
    if i == n:
        sys.stderr.write("\n")
    sys.stderr.flush()


def simulate(road: str, plant: str, sensors: str, path: Path, work: Path, extra_params: str = "") -> dict:
    """One host_sim run to path; returns its --summary-json (host_sim/README.md), which carries
    the run's sampling floor: how far the trapezoid of the true accelerations at the 1 kHz
    samples drifts from the true v (every integrating estimator inherits it). extra_params:
    more `key = value` lines after the sensor set's (a study's variant, e.g. a sensor filter)."""
    sim = _need(HOST / "host_sim" / "mrobs-sim", "host_sim: build the host-release tree")
    s = SENSORS[sensors]
    summary = path.with_suffix(".summary.json")
    cmd = [sim, road, "--design", _need(DESIGN, "gains/default design record"), *PLANTS[plant],
           "--noise-mps2", s["noise"], "--seed", "1", "--quiet", "--out", path, "--summary-json", summary]
    if road.startswith("iso-"):
        cmd += ["--current", SWITCHING]
    text = s["params"] + extra_params
    if text:
        tag = hashlib.sha256(text.encode()).hexdigest()[:12] if extra_params else ""
        pf = work / f"{sensors}{'-' + tag if tag else ''}.params"
        if not pf.exists():
            pf.write_text(text)
        cmd += ["--params", pf]
    _run(cmd, f"mrobs-sim {road} {plant} {sensors}")
    try:
        return json.loads(summary.read_text())
    except (OSError, ValueError) as e:
        raise MatrixError(f"{summary}: mrobs-sim summary unreadable: {e}") from e


_BIAS_LINE = re.compile(r"ts: start-up bias estimate (\S+) m/s\^2, t = (\S+), (applied|not applied)")


def estimate(est: str, sim_csv: Path, out_csv: Path, noise: float, time_repeat: int = 0) -> tuple[float, dict | None]:
    """One estimator over a sim record. Returns (host steps/s or 0, the ts core's start-up bias
    estimate {"delta_mps2", "t", "applied"} as mrobs-bench-run reports it, None for the others)."""
    runner = _need(HOST / "tools" / "bench" / "runner" / "mrobs-bench-run", "build target mrobs-bench-run")
    cmd = [runner, "--estimator", est, "--in", sim_csv, "--out", out_csv,
           "--noise-sprung-mps2", noise, "--noise-unsprung-mps2", noise]
    if time_repeat:
        cmd += ["--time-repeat", time_repeat]
    res = _run(cmd, f"mrobs-bench-run {est} {sim_csv.name}")
    m = re.search(r"([0-9.]+) steps/s", res.stderr)
    rate = float(m.group(1)) if m else 0.0
    if est != "ts":
        return rate, None
    b = _BIAS_LINE.search(res.stderr)
    if b is None:  # the runner and this parser disagree: say so rather than report nothing
        raise MatrixError(f"mrobs-bench-run ts {sim_csv.name}: no start-up bias estimate line on stderr")
    return rate, {"delta_mps2": float(b.group(1)), "t": float(b.group(2)), "applied": b.group(3) == "applied"}


# ----------------------------------------------------------------------------- MCU figures

def _arm_size(lib: Path, members: list[str]) -> int:
    size = shutil.which("arm-none-eabi-size")
    if size is None:
        raise MatrixError("arm-none-eabi-size: not found (tools/mrobs setup)")
    out = _run([size, str(lib)], f"arm-none-eabi-size {lib.name}").stdout.splitlines()
    total = 0
    for line in out[1:]:
        p = line.split()
        # "text data bss dec hex member.c.obj (ex lib.a)"
        if len(p) >= 6 and p[0].isdigit() and any(p[5].startswith(mb) for mb in members):
            total += int(p[0]) + int(p[1])  # text + data
    return total


def mcu_figures(sim_csv: Path, work: Path) -> dict:
    elf = _need(ARM / "tools" / "bench" / "runner" / "mrobs_bench_steps.elf",
                "Cortex-M4F bench image: build the cortex-m4f tree")
    plugin = _need(ARM / "tools" / "qemu" / "libmrobs_insn_count.so", "QEMU instruction-count plugin")
    script = _need(ROOT / "tools" / "qemu" / "count_insns.py", "count_insns.py")
    sim = _load_csv(sim_csv)
    rows = np.stack([sim["accel_sprung_mps2"], sim["accel_unsprung_mps2"], sim["current_cmd_A"]], axis=1)
    trace = work / "insn_trace.mrbt"
    with open(trace, "wb") as f:
        f.write(b"MRBT0001" + struct.pack("<I", rows.shape[0]))
        f.write(rows.astype("<f4").tobytes())
    fn = {"ts": "mrobs_observer_step", "ekf": "mrobs_ekf_step", "ekf-b": "mrobs_ekf_step", "hpf": "mrobs_hpf_step"}
    est_out: dict = {}
    ram: dict = {}
    for est in ESTIMATORS:
        res = _run([sys.executable, script, "--plugin", plugin, "--elf", elf, "--function", fn[est],
                    "--out", work / f"{est}.per_call.txt", "--", est, str(trace)],
                   f"count_insns {fn[est]}")
        j = json.loads(res.stdout)
        est_out[est] = {"function": fn[est], "calls": j["calls"],
                        "instructions_per_step": {"median": j["median"], "max": j["max"]}}
        m = re.search(r"state_bytes ts (\d+) ekf (\d+) hpf (\d+)", res.stderr)
        if m:
            ram = {"ts": int(m.group(1)), "ekf": int(m.group(2)), "ekf-b": int(m.group(2)), "hpf": int(m.group(3))}
    core = _need(ARM / "firmware" / "core" / "libmrobs_core.a", "core archive (cortex-m4f)")
    bl = _need(ARM / "firmware" / "baselines" / "libmrobs_baselines.a", "baselines archive (cortex-m4f)")
    gains = _need(ARM / "gains" / "default" / "libmrobs_gains_default.a", "default gains archive")
    core_b = _arm_size(core, ["observer"])
    gains_b = _arm_size(gains, ["mrobs_gains_default"])
    flash = {"ts": core_b + gains_b, "ekf": _arm_size(bl, ["ekf"]), "ekf-b": _arm_size(bl, ["ekf"]),
             "hpf": _arm_size(bl, ["hpf"])}
    for est in ESTIMATORS:
        est_out[est]["flash_bytes"] = flash[est]
        est_out[est]["ram_bytes"] = ram.get(est)
    return {"target": "cortex-m4f", "trace": "-".join(INSN_TRACE), "samples": int(rows.shape[0]),
            "estimators": est_out,
            "flash_note": "ts: core + default gain table; ekf/hpf: their object only (they read the model "
                          "from the same table and call mrobs_table_check of the core at init)",
            "ram_note": "sizeof of the estimator's caller-owned state on the target"}


# ----------------------------------------------------------------------------- figures

def _fig_paper(road: str, sim: dict, ests: dict, out_dir: Path, fig_no: int) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = sim["t_s"]
    v = sim["v_rel_true_mps"]
    col = {"ts": "tab:blue", "ekf": "tab:green", "ekf-b": "tab:purple", "hpf": "tab:orange"}
    fig, ax = plt.subplots(5, 1, figsize=(10, 12), constrained_layout=True)
    ax[0].plot(t, v, "k", lw=0.8, label="actual")
    for e, ve in ests.items():
        ax[0].plot(t, ve, color=col[e], lw=0.6, label=e)
    ax[0].set_ylabel("v_rel [m/s]")
    ax[0].legend(loc="upper right", ncol=4)
    ax[0].set_title(f"Fig. {fig_no} (paper style): {road}, bouc-wen plant, nominal sensors")
    z = (t >= 14.5) & (t <= 16.5)
    ax[1].plot(t[z], v[z], "k", lw=1.2, label="actual")
    for e, ve in ests.items():
        ax[1].plot(t[z], ve[z], color=col[e], lw=0.9, label=e)
    ax[1].set_ylabel("v_rel [m/s]")
    ax[1].set_title("around the current step")
    for e, ve in ests.items():
        ax[2].plot(t, ve - v, color=col[e], lw=0.5, label=e)
    ax[2].set_ylabel("error [m/s]")
    ax[2].legend(loc="upper right", ncol=3)
    for e, ve in ests.items():
        if e != "hpf":
            ax[3].plot(t, ve - v, color=col[e], lw=0.5, label=e)
    ax[3].set_ylabel("error [m/s]")
    ax[3].set_title("error of the model-based estimators (ts, ekf)")
    ax[3].legend(loc="upper right", ncol=2)
    ax[4].plot(t, sim["current_cmd_A"], "k--", lw=0.8, label="command")
    if "current_true_A" in sim:
        ax[4].plot(t, sim["current_true_A"], "r", lw=0.8, label="coil (plant)")
    ax[4].set_ylabel("current [A]")
    ax[4].set_xlabel("t [s]")
    ax[4].legend(loc="lower right")
    p = out_dir / f"fig{fig_no}_{road}.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def _fig_bars(acc: list[dict], out_dir: Path) -> list[Path]:
    """One figure per sensor set: a row of grouped bars (roads x estimators) per plant."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    for sensors in SENSORS:
        rows = [a for a in acc if a["sensors"] == sensors]
        if not rows:
            continue
        plants = [p for p in PLANTS if any(a["plant"] == p for a in rows)]
        val = {(a["plant"], a["scenario"], a["estimator"]): a["nrmse"] for a in rows}
        fig, axes = plt.subplots(len(plants), 1, figsize=(14, 3.2 * len(plants)), constrained_layout=True,
                                 squeeze=False)
        w = 0.8 / len(ESTIMATORS)
        for ax, plant in zip(axes[:, 0], plants):
            roads = [r for r in ROADS if any((plant, r, e) in val for e in ESTIMATORS)]
            x = np.arange(len(roads))
            for j, e in enumerate(ESTIMATORS):
                ax.bar(x + (j - (len(ESTIMATORS) - 1) / 2) * w, [100 * val.get((plant, r, e), np.nan) for r in roads],
                       w, label=e)
            ax.set_yscale("log")
            ax.axhline(2.0, color="k", lw=0.6, ls="--")
            ax.axhline(5.0, color="r", lw=0.6, ls="--")
            ax.set_xticks(x)
            ax.set_xticklabels(roads, fontsize=8)
            ax.set_ylabel("NRMSE [%] (log)")
            ax.set_title(f"plant {plant}, {sensors} sensors", fontsize=10)
            ax.grid(axis="y", which="both", lw=0.3, alpha=0.5)
        axes[0, 0].legend(ncol=len(ESTIMATORS), loc="upper left")
        fig.suptitle("NRMSE per scenario and estimator (dashed: the 2 % and 5 % bars)")
        p = out_dir / f"nrmse_bars_{sensors}.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths


# ----------------------------------------------------------------------------- bars, table

def evaluate_bars(acc: list[dict]) -> list[dict]:
    def get(sc, pl, se, e):
        for a in acc:
            if (a["scenario"], a["plant"], a["sensors"], a["estimator"]) == (sc, pl, se, e):
                return a
        return None

    bars = []
    paper_runs = sorted({(a["scenario"], a["sensors"]) for a in acc
                         if a["scenario"] in PAPER and a["plant"] == "bouc-wen"})
    for sc, se in paper_runs:
        ts, ekf, ekfb, hpf = (get(sc, "bouc-wen", se, e) for e in ("ts", "ekf", "ekf-b", "hpf"))
        if ts:
            bars.append({"bar": f"perfect model {sc} {se}: ts NRMSE <= 2 %",
                         "pass": bool(ts["nrmse"] <= BARS["paper_ts_nrmse"]),
                         "detail": f"{100 * ts['nrmse']:.2f} %"})
        if ts and ekf:
            r = ts["nrmse"] / ekf["nrmse"]
            bars.append({"bar": f"perfect model {sc} {se}: ts/ekf <= 1.25", "pass": bool(r <= BARS["paper_ts_over_ekf"]),
                         "detail": f"{r:.2f}"})
        if ts and ekfb and se != "nominal":
            # with biased sensors the plain EKF fails for want of a bias state: the like-for-like
            # ratio is against ekf-b (an extra bar, stricter than the brief's, never a replacement)
            r = ts["nrmse"] / ekfb["nrmse"]
            bars.append({"bar": f"perfect model {sc} {se}: ts/ekf-b <= 1.25", "pass": bool(r <= BARS["paper_ts_over_ekf"]),
                         "detail": f"{r:.2f}"})
        if ts and hpf:
            r = hpf["nrmse"] / ts["nrmse"]
            bars.append({"bar": f"perfect model {sc} {se}: hpf/ts >= 3", "pass": bool(r >= BARS["paper_hpf_over_ts"]),
                         "detail": f"{r:.2f}"})
    def why(a):
        # what the run itself says about a miss: with biased sensors, whether the core's start-up
        # bias estimate (observer.h) took the power-up bias out; the run's 1 kHz sampling floor
        b = a.get("bias_estimate")
        txt = ""
        if b is not None and a["sensors"] != "nominal":
            txt += (f"; start-up bias estimate {'applied' if b['applied'] else 'not applied'}, "
                    f"d = {b['delta_mps2']:.3f} m/s^2, t = {b['t']:.1f}")
        fl = a.get("sampling_jump_mps")
        if fl is not None and fl >= a["rms_error_mps"]:  # the samples alone drift more than the error
            txt += (f"; 1 kHz sampling floor {1e3 * fl:.1f} mm/s (largest 0.1 s drift) > RMS error "
                    f"{1e3 * a['rms_error_mps']:.1f} mm/s")
        return txt

    for a in acc:
        if a["estimator"] == "ts" and a["plant"] != "bouc-wen" and a["plant"] not in INFO_PLANTS:
            ok = bool(a["nrmse"] <= BARS["mismatch_ts_nrmse"])
            bars.append({"bar": f"mismatch {a['plant']} {a['scenario']} {a['sensors']}: ts NRMSE <= 5 %",
                         "pass": ok, "detail": f"{100 * a['nrmse']:.2f} %" + ("" if ok else why(a))})
    for a in acc:
        if a["estimator"] == "ts" and a["scenario"] in PAPER and a["recovery_ms"] is not None \
                and a["plant"] not in INFO_PLANTS:
            ok = bool(a["recovery_ms"] <= BARS["recovery_ms"])
            bars.append({"bar": f"recovery {a['plant']} {a['scenario']} {a['sensors']}: ts <= 100 ms",
                         "pass": ok, "detail": f"{a['recovery_ms']:.0f} ms" + ("" if ok else why(a))})
    return bars


def format_table(res: dict) -> str:
    acc = res["accuracy"]
    keyset = sorted({(a["sensors"], a["plant"], a["scenario"]) for a in acc},
                    key=lambda k: (list(SENSORS).index(k[0]), list(PLANTS).index(k[1]), ROADS.index(k[2])))
    val = {(a["sensors"], a["plant"], a["scenario"], a["estimator"]): a for a in acc}
    hdr = (f"{'sensors':8} {'plant':18} {'scenario':15} | {'NRMSE % ts':>10} {'ekf':>7} {'ekf-b':>7} {'hpf':>7} | "
           f"{'ts/ekf':>6} {'/ekf-b':>6} {'hpf/ts':>6} | {'peak ts':>7} {'ekf':>7} m/s | {'rec ms ts':>9} {'ekf':>5} {'ekf-b':>5}")
    lines = [hdr, "-" * len(hdr)]

    def f(x, fmt):
        return format(x, fmt) if x is not None else "-"

    for k in keyset:
        ts, ekf, ekfb, hpf = (val.get((*k, e)) for e in ("ts", "ekf", "ekf-b", "hpf"))
        if not (ts and ekf and ekfb and hpf):
            continue
        flag = ""
        if k[1] == "bouc-wen" and k[2] in PAPER:
            if ts["nrmse"] > BARS["paper_ts_nrmse"] or ts["nrmse"] / ekf["nrmse"] > BARS["paper_ts_over_ekf"] \
                    or hpf["nrmse"] / ts["nrmse"] < BARS["paper_hpf_over_ts"] \
                    or (k[0] != "nominal" and ts["nrmse"] / ekfb["nrmse"] > BARS["paper_ts_over_ekf"]):
                flag = "  <- bar missed"
        elif k[1] in INFO_PLANTS:
            flag = "  (other damper: information, no bar)"
        elif k[1] != "bouc-wen" and ts["nrmse"] > BARS["mismatch_ts_nrmse"]:
            flag = "  <- bar missed (> 5 %)"
        if k[2] in PAPER and ts["recovery_ms"] is not None and ts["recovery_ms"] > BARS["recovery_ms"]:
            flag += "  <- recovery > 100 ms"
        lines.append(
            f"{k[0]:8} {k[1]:18} {k[2]:15} | {100 * ts['nrmse']:10.2f} {100 * ekf['nrmse']:7.2f} "
            f"{100 * ekfb['nrmse']:7.2f} {100 * hpf['nrmse']:7.2f} | {ts['nrmse'] / ekf['nrmse']:6.2f} "
            f"{ts['nrmse'] / ekfb['nrmse']:6.2f} {hpf['nrmse'] / ts['nrmse']:6.2f} | {ts['peak_error_mps']:7.4f} {ekf['peak_error_mps']:7.4f}     | "
            f"{f(ts['recovery_ms'], '9.0f')} {f(ekf['recovery_ms'], '5.0f')} {f(ekfb['recovery_ms'], '5.0f')}{flag}")
    mcu = res.get("mcu", {})
    if "estimators" in mcu:
        lines.append("")
        lines.append(f"Cortex-M4F (QEMU, {mcu['trace']}, {mcu['samples']} steps): instructions per step median/max, "
                     f"flash, RAM")
        for e, m in mcu["estimators"].items():
            ips = m["instructions_per_step"]
            lines.append(f"  {e:4} {ips['median']:>7.0f} / {ips['max']:<7.0f} flash {m['flash_bytes']:6d} B  "
                         f"RAM {m['ram_bytes']} B")
    elif "error" in mcu:
        lines.append(f"Cortex-M4F: not measured: {mcu['error']}")
    host = res.get("host", {})
    if host.get("estimators"):
        lines.append("host steps/s (one core): " + ", ".join(f"{e} {v:.3g}" for e, v in host["estimators"].items()))
    bars = res.get("bars", [])
    missed = [b for b in bars if not b["pass"]]
    lines.append("")
    lines.append(f"bars: {len(bars) - len(missed)}/{len(bars)} hold")
    groups: dict = {}
    for b in missed:  # "<kind> <plant|scenario> ...: <rule>" -> one line per kind, plant and rule
        head, rule = b["bar"].split(": ", 1)
        words = head.split()
        key = (words[0], words[1] if words[0] != "perfect" else "bouc-wen", words[-1], rule)
        groups.setdefault(key, []).append(f"{words[-2]} {b['detail']}")
    for (kind, plant, sensors, rule), items in groups.items():
        lines.append(f"  MISSED {kind} {plant} {sensors}: {rule}: " + ", ".join(items))
    return "\n".join(lines)


def format_markdown(res: dict) -> str:
    """A README results section from a run's result dict (tools/mrobs bench writes it; not typed)."""
    acc = res["accuracy"]
    val = {(a["sensors"], a["plant"], a["scenario"], a["estimator"]): a for a in acc}
    keys = sorted({(a["sensors"], a["plant"], a["scenario"]) for a in acc},
                  key=lambda k: (list(SENSORS).index(k[0]), list(PLANTS).index(k[1]), ROADS.index(k[2])))
    out = [f"Measured {res['date']} on {res['machine']} by `tools/bench/matrix.py`"
           f"{' --quick' if res.get('quick') else ''} ({res['elapsed_s']} s).", "",
           "Last column: the error the 1 kHz samples themselves bring, the largest change within 0.1 s of "
           "the trapezoid of the true sampled accelerations less the true v (mrobs-sim "
           "`sampling_drift_jump_100ms_mps`, host_sim/README.md \"Sampling floor\"): every estimator "
           "integrates it and must remove it.", "",
           "| sensors | plant | scenario | NRMSE ts | ekf | ekf-b | hpf | ts/ekf | peak ts [m/s] | recovery ts [ms] "
           "| 1 kHz floor [mm/s] |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for k in keys:
        r = {e: val.get((*k, e)) for e in ESTIMATORS}
        if not all(r.values()):
            continue
        rec = r["ts"]["recovery_ms"]
        fl = r["ts"].get("sampling_jump_mps")
        fl_txt = "-" if fl is None else f"{1e3 * fl:.2f}"
        out.append(f"| {k[0]} | {k[1]} | {k[2]} | {100 * r['ts']['nrmse']:.2f} % | {100 * r['ekf']['nrmse']:.2f} % | "
                   f"{100 * r['ekf-b']['nrmse']:.2f} % | {100 * r['hpf']['nrmse']:.2f} % | "
                   f"{r['ts']['nrmse'] / r['ekf']['nrmse']:.2f} | {r['ts']['peak_error_mps']:.4f} | "
                   f"{'-' if rec is None else f'{rec:.0f}'} | {fl_txt} |")
    mcu = res.get("mcu", {})
    if "estimators" in mcu:
        out += ["", f"Cortex-M4F (QEMU instruction count over {mcu['samples']} steps of {mcu['trace']}):", "",
                "| estimator | instructions/step median | max | flash [B] | RAM [B] |", "| --- | --- | --- | --- | --- |"]
        for e, m in mcu["estimators"].items():
            ips = m["instructions_per_step"]
            out.append(f"| {e} | {ips['median']:.0f} | {ips['max']:.0f} | {m['flash_bytes']} | {m['ram_bytes']} |")
    if res.get("host", {}).get("estimators"):
        out += ["", "Host steps per second (one core): " +
                ", ".join(f"{e} {v:.3g}" for e, v in res["host"]["estimators"].items()) + "."]
    bars = res.get("bars", [])
    missed = [b for b in bars if not b["pass"]]
    out += ["", f"Bars: {len(bars) - len(missed)} of {len(bars)} hold."]
    for b in missed:
        out.append(f"- missed: {b['bar']} ({b['detail']})")
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------- driver

def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}"


def run_matrix(quick: bool, json_path, out_dir, figures: bool = True, mcu: bool = True) -> dict:
    """Run the matrix (or the --quick subset); write JSON and figures; return the result dict.
    Raises MatrixError with a one-line reason when a tool or build product is missing."""
    t_start = time.monotonic()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    noise_design = _design_noise()
    if quick:
        runs = list(QUICK)
    else:
        runs = [(r, p, s) for s in SENSORS for p in PLANTS for r in ROADS]
    acc: list[dict] = []
    paper_traces: dict = {}
    host_rate: dict = {}
    with tempfile.TemporaryDirectory(prefix="mrobs-matrix-", dir=out_dir) as tmp:
        work = Path(tmp)
        t0 = time.monotonic()
        for i, (road, plant, sensors) in enumerate(runs):
            _progress(i, len(runs), f"{road} {plant} {sensors}", t0)
            sim_csv = work / f"{road}_{plant}_{sensors}.csv"
            floor = simulate(road, plant, sensors, sim_csv, work)["sampling_drift_jump_100ms_mps"]
            sim = _load_csv(sim_csv)
            ests = {}
            for est in ESTIMATORS:
                est_csv = work / f"{road}_{plant}_{sensors}.{est}.csv"
                timing = (road, plant, sensors) == INSN_TRACE
                rate, bias = estimate(est, sim_csv, est_csv, noise_design, time_repeat=5 if timing else 0)
                if timing:
                    host_rate[est] = rate
                ve = _load_csv(est_csv)["v_est_mps"]
                if len(ve) != len(sim["t_s"]):
                    raise MatrixError(f"{est_csv}: {len(ve)} rows, sim has {len(sim['t_s'])}")
                ests[est] = ve
                m = run_metrics(sim, ve)
                row = {"scenario": road, "plant": plant, "sensors": sensors, "estimator": est,
                       "nrmse_percent": 100.0 * m["nrmse"], **m, "sampling_jump_mps": floor}
                if bias is not None:
                    row["bias_estimate"] = bias
                acc.append(row)
            if plant == "bouc-wen" and sensors == "nominal" and road in PAPER:
                paper_traces[road] = (sim, ests)
            if (road, plant, sensors) == INSN_TRACE and mcu:
                insn_csv = out_dir / "insn_trace.csv"
                shutil.copyfile(sim_csv, insn_csv)
        _progress(len(runs), len(runs), "done", t0)

    res: dict = {"accuracy": acc}
    if mcu:
        try:
            with tempfile.TemporaryDirectory(prefix="mrobs-mcu-", dir=out_dir) as tmp:
                res["mcu"] = mcu_figures(out_dir / "insn_trace.csv", Path(tmp))
        except MatrixError as e:
            res["mcu"] = {"target": "cortex-m4f", "error": str(e)}
    res["host"] = {"steps_per_s": host_rate.get("ts"), "estimators": host_rate,
                   "trace": "-".join(INSN_TRACE)}
    res["bars"] = evaluate_bars(acc)
    res["ekf_tuning_noise_mps2"] = noise_design
    res["machine"] = _machine()
    res["date"] = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    res["quick"] = bool(quick)
    if figures:
        figs = []
        for n, road in enumerate(PAPER):
            if road in paper_traces:
                figs.append(str(_fig_paper(road, *paper_traces[road], out_dir, 5 + n)))
        figs += [str(p) for p in _fig_bars(acc, out_dir)]
        res["figures"] = figs
    res["elapsed_s"] = round(time.monotonic() - t_start, 1)
    if json_path is not None:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(res, indent=1, default=float) + "\n")
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="tools/bench/matrix.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the test-suite subset (4 runs)")
    ap.add_argument("--out-dir", type=Path, default=ROOT / "out" / "bench")
    ap.add_argument("--json", type=Path, default=None, help="JSON output (default OUT_DIR/matrix.json)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--no-mcu", action="store_true", help="skip the Cortex-M4F counts")
    ap.add_argument("--markdown", type=Path, help="also write a README results section (Markdown) here")
    ns = ap.parse_args(argv)
    json_path = ns.json or ns.out_dir / ("matrix-quick.json" if ns.quick else "matrix.json")
    try:
        res = run_matrix(ns.quick, json_path, ns.out_dir, figures=not ns.no_figures, mcu=not ns.no_mcu)
    except MatrixError as e:
        if _progress_open:
            sys.stderr.write("\n")
        print(f"mrobs bench matrix: error: {e}", file=sys.stderr)
        return 2
    print(format_table(res))
    if ns.markdown:
        ns.markdown.parent.mkdir(parents=True, exist_ok=True)
        ns.markdown.write_text(format_markdown(res))
    print(f"json: {json_path}  figures: {ns.out_dir}  ({res['elapsed_s']} s)")
    if "error" in res.get("mcu", {}):
        return 2
    return 0 if all(b["pass"] for b in res["bars"]) else 1


if __name__ == "__main__":
    sys.exit(main())
