#!/usr/bin/env python3
"""tools/mrobs outage-study: how long may a gap of the sprung accelerometer alone run on the core's
model fill before the observer must report INVALID? (gain_table.h, "Outage limits".)

The core fills a rejected sprung sample with the model's sprung acceleration plus the last trusted
residual, and a rejected unsprung sample with the last trusted one (gain_table.h, "Gap fill").
The unsprung hold is accepted today for invalid_after_samples - 1 samples. This study measures,
with the core itself (mrobs-replay on a table copy with no sprung limit), the largest velocity
error a consumer sees during and up to 200 ms after

  - the reference: an unsprung-only gap of invalid_after_samples - 1 samples (the longest the
    core accepts), and
  - candidates: sprung-only gaps of L samples, L on a grid,

on two plants (bouc-wen = the observer's own model, spencer = phenomenological truth, i.e. model
mismatch) and four roads, with the gap started at several phases of the road. It recommends the
largest L whose worst error is no larger than the reference's on EVERY (plant, road): a sprung gap
of that length is then never worse than what the core already accepts for the unsprung channel.

  tools/mrobs outage-study                      # the full grid (~1-2 min), table + recommendation
  tools/mrobs outage-study --json out/outage_study.json
  tools/mrobs outage-study --check-vehicle      # also fail (exit 1) unless the vehicle file's
                                                # sprung_fill_max_samples meets the criterion
  tools/mrobs outage-study --after-unsprung-gap   # instead: the error left AFTER unsprung gaps of
                                                # 10 and 45 samples (gain_table.h "Gap closure"),
                                                # 24 phases, mean and worst per plant and road
  tools/mrobs outage-study --after-reinit       # instead: the error after the re-initialisation
                                                # that follows a 100 ms unsprung outage (observer.h
                                                # "Restart after an outage"), nominal and harsh
                                                # sensors, 4 phases: largest |error| once VALID again,
                                                # RMS by window after it, and when the error is back
                                                # within the fault campaign's recovery band
  tools/mrobs outage-study --after-reinit --reinit-phases 16   # the same at 16 phases of one road period
  tools/mrobs outage-study --after-blackout     # instead: gaps of EVERY input (vcan0 down: both
                                                # accelerometers and the command) of 5, 20 and 45
                                                # samples, no re-initialisation, 16 phases: largest
                                                # |error| within 200 ms after, the gap-induced error
                                                # 20 ms after (RMS over the phases), and the time back
                                                # within the fault campaign's recovery band
  tools/mrobs outage-study --after-blackout --reinit-phases 48   # the same at 48 phases

Exit: 0 ok, 1 --check-vehicle failed, 2 could not run (one line naming the file or tool).
"""
from __future__ import annotations

import argparse
import functools
import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "synth"))
sys.path.insert(0, str(ROOT / "tools" / "faults"))
import mrobs_faults  # noqa: E402  (the campaign's recovery metric, reused by --after-reinit)
from synthlib import table as T  # noqa: E402  (pins the BLAS first; only the packer is used)
from synthlib import inputs as I  # noqa: E402

BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
if not BUILD.is_absolute():
    BUILD = (Path.cwd() / BUILD).resolve()
SIM = BUILD / "host_sim" / "mrobs-sim"
REPLAY = BUILD / "tools" / "replay" / "mrobs-replay"
DESIGN = ROOT / "gains" / "default" / "design.json"
SPENCER_FIT = ROOT / "gains" / "fit" / "damper_fit.json"
VEHICLE = ROOT / "gains" / "vehicles" / "default.toml"

PLANTS = ("bouc-wen", "spencer")
ROADS = ("paper-2hz-low", "paper-4hz-high", "iso-B-15", "iso-C-25")
GRID = tuple(range(50, 301, 25))          # candidate sprung limits [samples]
PHASES_S = tuple(3.0 + 0.0625 * i for i in range(8))   # gap starts: one 2 Hz period in 8 steps
AFTER_S = 0.2                             # the error counted up to 200 ms after the gap (issue 7)
DURATION_S = 6.0


def die(msg: str) -> "NoReturn":  # noqa: F821
    print(f"mrobs outage-study: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(2)


def table_bytes(fields: dict) -> bytes:
    tab = T.round_table(fields)
    return T.pack(tab) + T.crc32(tab).to_bytes(4, "little")


def simulate(road: str, plant: str, out: Path, duration_s: float = DURATION_S, sensors=()) -> np.ndarray:
    cmd = [str(SIM), road, "--plant", plant, "--design", str(DESIGN), "--spencer-fit", str(SPENCER_FIT),
           "--duration", str(duration_s), "--out", str(out), "--quiet", *sensors]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        die(f"{SIM}: {road} {plant}: exit {r.returncode}: {r.stderr.strip().splitlines()[-1:]}")
    with open(out) as f:
        head = f.readline().strip().split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    cols = {k: data[:, head.index(k)] for k in ("t_s", "accel_sprung_mps2", "accel_unsprung_mps2",
                                                "current_cmd_A", "v_rel_true_mps")}
    return np.column_stack([cols["t_s"], cols["accel_sprung_mps2"], cols["accel_unsprung_mps2"],
                            cols["current_cmd_A"], cols["v_rel_true_mps"]])


def replay(rec: np.ndarray, ch, k0: int, n: int, tbl: Path, work: Path, sd: list | None = None) -> tuple[np.ndarray, list]:
    """The core over rec with channel ch (1 sprung, 2 unsprung, 3 command, or a tuple of them) NaN
    for n samples from k0. sd: if a list, filled with the core's gap_error_sd_mps per sample."""
    x = rec[:, :4].copy()
    for c in ((ch,) if isinstance(ch, int) else ch):
        x[k0:k0 + n, c] = np.nan
    inp, out = work / "in.csv", work / "out.csv"
    np.savetxt(inp, x, delimiter=",", fmt="%.10g", comments="",
               header="t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A")
    r = subprocess.run([str(REPLAY), "--in", str(inp), "--out", str(out), "--table", str(tbl),
                        *(["--flags"] if sd is not None else [])], capture_output=True, text=True)
    if r.returncode != 0:
        die(f"{REPLAY}: exit {r.returncode}: {r.stderr.strip()}")
    v, st = [], []
    with open(out) as f:
        f.readline()
        for line in f:
            p = line.rstrip("\n").split(",")
            v.append(float(p[1]))
            st.append(p[2])
            if sd is not None:
                sd.append(float(p[4]))
    return np.array(v), st


def worst_error(rec, ch, n, tbl, work, ts) -> tuple[float, bool]:
    """Largest |v_hat - v| over [gap start, gap end + 200 ms] over all phases [m/s]; any INVALID."""
    worst, invalid = 0.0, False
    after = int(round(AFTER_S / ts))
    for t0 in PHASES_S:
        k0 = int(round(t0 / ts))
        v, st = replay(rec, ch, k0, n, tbl, work)
        e = np.abs(v - rec[:, 4])[k0:k0 + n + after]
        worst = max(worst, float(np.max(e)))
        invalid |= "INVALID" in st[k0:k0 + n + after]
    return worst, invalid


AFTER_GAPS = (10, 45)                       # unsprung gap lengths of --after-unsprung-gap [samples]
AFTER_PHASES_S = tuple(3.0 + 0.0371 * i for i in range(24))


def after_unsprung_gap(tbl: Path, work: Path, ts: float, roads) -> list[dict]:
    """Largest |v_hat - v| in the 200 ms after an unsprung gap ends, per gap phase: mean and worst."""
    rows = []
    after = int(round(AFTER_S / ts))
    for plant, road in [(p, r) for p in PLANTS for r in roads]:
        rec = simulate(road, plant, work / "sim.csv")
        row = {"plant": plant, "road": road}
        for n in AFTER_GAPS:
            errs = []
            for t0 in AFTER_PHASES_S:
                k1 = int(round(t0 / ts)) + n
                v, _ = replay(rec, 2, k1 - n, n, tbl, work)
                errs.append(float(np.max(np.abs(v - rec[:, 4])[k1:k1 + after])))
            row[str(n)] = {"mean_mps": float(np.mean(errs)), "worst_mps": float(np.max(errs))}
        rows.append(row)
        print(f"{plant:8s} {road:14s} " + "  ".join(
            f"gap {n}: mean {1e3 * row[str(n)]['mean_mps']:6.1f} worst {1e3 * row[str(n)]['worst_mps']:6.1f} mm/s"
            for n in AFTER_GAPS), flush=True)
    return rows


REINIT_GAP = 100                            # samples of the unsprung outage of --after-reinit (> 50: INVALID)
REINIT_PHASES_S = tuple(10.0 + 0.125 * i for i in range(4))   # outage starts: 4 phases of the 2 Hz road
# --reinit-phases N: N outage starts spread over one 0.5 s period of the 2 Hz road instead
# "settled": the fault campaign's recovery criterion (tools/faults/README.md, recovered_ms): the 20 ms
# moving RMS of the error stays within 2 x max(overall RMS, 20 ms moving RMS at the same sample) of the
# same run without the outage (the nominal replay)
SETTLE_WINDOW = mrobs_faults.W_MS   # 20 samples
SETTLE_FACTOR = 2.0
SETTLE_HORIZON_S = 1.0
REINIT_DURATION_S = 21.0
REINIT_WINDOWS_S = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, 10.0))   # after the re-init
SENSORS = {"nominal": (), "harsh": ("--noise-mps2", "0.03", "--bias-mps2", "0.05")}   # as tools/bench


def moving_rms(e: np.ndarray) -> np.ndarray:
    """The campaign's trailing moving RMS (mrobs_faults.moving_rms; inf over the first window)."""
    return np.array(mrobs_faults.moving_rms(e.tolist(), SETTLE_WINDOW))


def nominal_band(rec: np.ndarray, tbl: Path, work: Path, k_from: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The run without the fault: its estimate, the recovery band (SETTLE_FACTOR x max(its RMS error
    from k_from on, its moving RMS at each sample)) and that RMS error [m/s]."""
    v_nom, _ = replay(rec, 2, 0, 0, tbl, work)
    e_nom = v_nom - rec[:, 4]
    mr_nom = moving_rms(e_nom)
    mr_nom[~np.isfinite(mr_nom)] = 0.0
    rms = float(np.sqrt(np.mean(e_nom[k_from:] ** 2)))
    return v_nom, SETTLE_FACTOR * np.maximum(rms, mr_nom), rms


def settle_ms(e: np.ndarray, band: np.ndarray, kc: int, ts: float) -> float:
    """Time from sample kc until the moving RMS of e stays within band for the rest of
    SETTLE_HORIZON_S [ms]; inf if it is outside the band at the end of the horizon."""
    k1 = kc + int(round(SETTLE_HORIZON_S / ts))
    k0 = kc - SETTLE_WINDOW + 1                      # the window ending at kc starts here
    out = np.nonzero(moving_rms(e[k0:k1])[SETTLE_WINDOW - 1:] > band[kc:k1])[0]
    if len(out) and out[-1] == k1 - kc - 1:
        return float("inf")
    return 0.0 if len(out) == 0 else float((out[-1] + 1) * ts * 1e3)


def after_reinit(tbl: Path, work: Path, ts: float, roads, phases_s=REINIT_PHASES_S) -> list[dict]:
    """Per plant, road and sensor set, over the outage phases: the largest |v_hat - v| from the first
    VALID output after the re-initialisation to 9 s after it, the RMS error in windows after it
    (REINIT_WINDOWS_S; median over the phases; 5-10 s is rms_5_10_s_median_mps), and when the error
    is back within the fault campaign's recovery band of the same run without the outage
    (settle_ms, per phase)."""
    rows = []
    for plant, road, sens in [(p, r, s) for p in PLANTS for r in roads for s in SENSORS]:
        rec = simulate(road, plant, work / "sim.csv", REINIT_DURATION_S, SENSORS[sens])
        worst, rms, valid_ms, wins, settle = [], [], [], [], []
        v_nom, band, rms_nom = nominal_band(rec, tbl, work, int(round(phases_s[0] / ts)))
        for t0 in phases_s:
            k0 = int(round(t0 / ts))
            kc = k0 + REINIT_GAP                       # first sample back: the re-initialisation
            v, st = replay(rec, 2, k0, REINIT_GAP, tbl, work)
            e = v - rec[:, 4]
            kv = next((k for k in range(kc, len(st)) if st[k] == "VALID"), None)
            if kv is None:
                die(f"{plant} {road} {sens}: never VALID after the re-initialisation at {kc * ts:.3f} s")
            k9, k5, k10 = kc + int(round(9.0 / ts)), kc + int(round(5.0 / ts)), kc + int(round(10.0 / ts))
            worst.append(float(np.max(np.abs(e[kv:k9]))))
            rms.append(float(np.sqrt(np.mean(e[k5:k10] ** 2))))
            wins.append([float(np.sqrt(np.mean(e[kc + int(round(a / ts)):kc + int(round(b / ts))] ** 2)))
                         for a, b in REINIT_WINDOWS_S])
            valid_ms.append((kv - kc) * ts * 1e3)
            settle.append(settle_ms(e, band, kc, ts))
        row = {"plant": plant, "road": road, "sensors": sens, "worst_valid_mps": max(worst),
               "settle_ms": [x if np.isfinite(x) else None for x in settle],
               "rms_5_10_s_median_mps": float(np.median(rms)), "valid_after_ms": max(valid_ms),
               "rms_windows_median_mps": {f"{a:g}-{b:g} s": float(x) for (a, b), x in
                                          zip(REINIT_WINDOWS_S, np.median(np.array(wins), axis=0))}}
        rows.append(row)
        print(f"{plant:8s} {road:14s} {sens:7s}  VALID after {row['valid_after_ms']:6.0f} ms   largest |error| "
              f"while VALID {1e3 * row['worst_valid_mps']:6.1f} mm/s   RMS 5-10 s "
              f"{1e3 * row['rms_5_10_s_median_mps']:6.2f} mm/s   RMS by window " +
              " ".join(f"{k}: {1e3 * v:.1f}" for k, v in row["rms_windows_median_mps"].items()), flush=True)
        fin = sorted(settle)
        show = lambda x: f"{x:.0f}" if np.isfinite(x) else f">{SETTLE_HORIZON_S * 1e3:.0f}"  # noqa: E731
        print(f"{'':33s} back within 2x the run without the outage (20 ms RMS) {show(fin[0])} / "
              f"{show(fin[len(fin) // 2])} / {show(fin[-1])} ms after the re-init (min / median / max over "
              f"{len(fin)} phases), later than 200 ms at {sum(1 for x in fin if x > 200.0)}", flush=True)
    return rows


BLACKOUT_GAPS = (5, 20, 45)                 # --after-blackout gap lengths [samples] (< invalid_after 50)
BLACKOUT_DURATION_S = 7.0
SD_Z_MAX = 1.5                               # --check-after-blackout: largest RMS(gap error / predicted sd)
SD_Z_GAPS = (5, 20)                          # ... checked on these gap lengths
BLACKOUT_AFTER_S = 2.5                      # the status and VALID error looked at up to here after the gap
GAP_ERROR_AT = 20                           # samples after the gap: the gap-induced error (this run less the
                                            # run without the gap) there, RMS over the phases: what the fill
                                            # left once the closure and its slope correction (2 samples) ran


def after_blackout(tbl: Path, work: Path, ts: float, roads, phases_s) -> list[dict]:
    """A blackout of every input (both accelerometers and the command: vcan0 down, the fault
    campaign's vcan_down_5ms / 20ms) of n samples, shorter than the outage limit (no
    re-initialisation): per plant, road and n, over the gap phases, the largest |v_hat - v| within
    200 ms after the gap and when the error is back within the fault campaign's recovery band of
    the same run without the gap (settle_ms)."""
    rows = []
    after = int(round(AFTER_S / ts))
    for plant, road in [(p, r) for p in PLANTS for r in roads]:
        rec = simulate(road, plant, work / "sim.csv", BLACKOUT_DURATION_S)
        v_nom, band, rms_nom = nominal_band(rec, tbl, work, int(round(phases_s[0] / ts)))
        row = {"plant": plant, "road": road, "nominal_rms_mps": rms_nom}
        for n in BLACKOUT_GAPS:
            worst, settle, inval, wvalid, degr, zrms, de20 = [], [], False, [], [], [], []
            k1s = int(round(BLACKOUT_AFTER_S / ts))
            for t0 in phases_s:
                k0 = int(round(t0 / ts))
                kc = k0 + n
                sd = []
                v, st = replay(rec, (1, 2, 3), k0, n, tbl, work, sd)
                e = v - rec[:, 4]
                # the core's own prediction of the gap's error (observer.h "Settling after a gap")
                # against the gap-induced error (this run less the run without the gap: same noise)
                sdw = np.array(sd[kc:kc + k1s])
                dew = (v - v_nom)[kc:kc + k1s]
                tracked = sdw > 0
                if tracked.any():
                    zrms.append(float(np.sqrt(np.mean((dew[tracked] / sdw[tracked]) ** 2))))
                worst.append(float(np.max(np.abs(e[kc:kc + after]))))
                de20.append(float((v - v_nom)[kc + GAP_ERROR_AT]))
                settle.append(settle_ms(e, band, kc, ts))
                inval |= "INVALID" in st[k0:kc + after]
                ok = np.array([x == "VALID" for x in st[kc:kc + k1s]])
                ev = np.abs(e[kc:kc + k1s])[ok]
                wvalid.append(float(np.max(ev)) if len(ev) else 0.0)
                deg = [k for k in range(kc, kc + k1s) if st[k] != "VALID"]
                degr.append((deg[-1] + 1 - kc) * ts * 1e3 if deg else 0.0)
            fin = sorted(settle)
            row[str(n)] = {"worst_after_mps": max(worst), "mean_after_mps": float(np.mean(worst)),
                           "settle_ms": [x if np.isfinite(x) else None for x in settle], "invalid": inval,
                           "settle_min_median_max_ms": [fin[0], fin[len(fin) // 2], fin[-1]],
                           "worst_valid_after_mps": max(wvalid),
                           "gap_error_20ms_rms_mps": float(np.sqrt(np.mean(np.square(de20)))),
                           "degraded_after_ms_median_max": [float(np.median(degr)), max(degr)],
                           "sd_z_rms_median": float(np.median(zrms)) if zrms else None,
                           "sd_z_rms_max": float(np.max(zrms)) if zrms else None}
        rows.append(row)
        show = lambda x: f"{x:.0f}" if np.isfinite(x) else f">{SETTLE_HORIZON_S * 1e3:.0f}"  # noqa: E731
        print(f"{plant:8s} {road:14s} nominal RMS {1e3 * row['nominal_rms_mps']:5.2f} mm/s | " + " | ".join(
            f"gap {n}: worst {1e3 * row[str(n)]['worst_after_mps']:6.1f} mm/s, gap error "
            f"{GAP_ERROR_AT * ts * 1e3:.0f} ms after RMS {1e3 * row[str(n)]['gap_error_20ms_rms_mps']:.2f} mm/s, back "
            + "/".join(show(x) for x in row[str(n)]["settle_min_median_max_ms"]) + " ms, >200 at "
            + str(sum(1 for x in row[str(n)]["settle_ms"] if x is None or x > 200.0))
            + f", VALID within {BLACKOUT_AFTER_S:g} s after: worst {1e3 * row[str(n)]['worst_valid_after_mps']:.1f} mm/s, DEGRADED "
            + "/".join(f"{x:.0f}" for x in row[str(n)]["degraded_after_ms_median_max"]) + " ms after"
            + (f", error / predicted sd RMS {row[str(n)]['sd_z_rms_median']:.2f} (worst phase "
               f"{row[str(n)]['sd_z_rms_max']:.2f})" if row[str(n)]["sd_z_rms_median"] is not None else "")
            for n in BLACKOUT_GAPS), flush=True)
    return rows


def on_default_table(fields: dict, title: str, study, ts: float, roads) -> list[dict]:
    """Run study(tbl, work, ts, roads) on the linked gains/default table, written to a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="mrobs-outage-") as tmp:
        work = Path(tmp)
        tbl = work / "default.bin"
        tbl.write_bytes(table_bytes(fields))
        print(title, flush=True)
        return study(tbl, work, ts, roads)


def write_json(path: Path | None, obj: dict) -> None:
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(obj, indent=2) + "\n")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs outage-study", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="write the figures and the recommendation here")
    ap.add_argument("--check-vehicle", action="store_true",
                    help=f"exit 1 unless {VEHICLE.relative_to(ROOT)}'s sprung_fill_max_samples meets the criterion")
    ap.add_argument("--quick", action="store_true", help="one plant pair and two roads (a smoke run)")
    ap.add_argument("--after-unsprung-gap", action="store_true",
                    help=f"instead of the study: the largest error in the {int(AFTER_S * 1e3)} ms after unsprung gaps "
                         f"of {' and '.join(map(str, AFTER_GAPS))} samples, {len(AFTER_PHASES_S)} phases, with the "
                         "linked gains/default table (~1 min)")
    ap.add_argument("--after-reinit", action="store_true",
                    help=f"instead of the study: the error after the re-initialisation that follows a "
                         f"{REINIT_GAP}-sample unsprung outage, both sensor sets, {len(REINIT_PHASES_S)} phases (~1 min)")
    ap.add_argument("--after-blackout", action="store_true",
                    help=f"instead of the study: gaps of every input (vcan0 down) of "
                         f"{', '.join(map(str, BLACKOUT_GAPS))} samples at 16 phases (or --reinit-phases N) of "
                         "one 2 Hz period: largest error within 200 ms after, and the time back within the fault "
                         "campaign's recovery band (min / median / max)")
    ap.add_argument("--check-after-blackout", type=float, metavar="MPS",
                    help=f"with --after-blackout: exit 1 if, on the bouc-wen plant, the largest error within "
                         f"200 ms after the {BLACKOUT_GAPS[0]}-sample blackout exceeds MPS on any road (the test "
                         "runs --quick with 0.003: 0.9-1.1 mm/s measured on the paper roads, 2026-12-21)")
    ap.add_argument("--reinit-phases", type=int, metavar="N",
                    help="with --after-reinit: N outage starts over one period of the 2 Hz road (10 to 10.5 s) "
                         f"instead of the {len(REINIT_PHASES_S)} at {REINIT_PHASES_S[0]:g}-{REINIT_PHASES_S[-1]:g} s")
    ap.add_argument("--check-after-reinit", type=float, metavar="MPS",
                    help="with --after-reinit: exit 1 if, on the bouc-wen plant (the observer's own model), the "
                         "largest error once VALID again exceeds MPS on any road and sensor set (the test runs "
                         "0.010: 2.6-5.2 mm/s measured with the bias hold, 18.6-27.4 without it, 2026-12-21)")
    a = ap.parse_args(argv)
    if a.check_after_reinit is not None:
        if not a.after_reinit:
            ap.error("--check-after-reinit needs --after-reinit")
        if not (0.0 < a.check_after_reinit < 10.0):
            ap.error(f"--check-after-reinit: {a.check_after_reinit!r} m/s outside (0, 10)")
    if a.check_after_blackout is not None:
        if not a.after_blackout:
            ap.error("--check-after-blackout needs --after-blackout")
        if not (0.0 < a.check_after_blackout < 10.0):
            ap.error(f"--check-after-blackout: {a.check_after_blackout!r} m/s outside (0, 10)")
    if a.reinit_phases is not None:
        if not (a.after_reinit or a.after_blackout):
            ap.error("--reinit-phases needs --after-reinit or --after-blackout")
        if not (1 <= a.reinit_phases <= 64):
            ap.error(f"--reinit-phases: {a.reinit_phases} outside [1, 64]")
    phases = (REINIT_PHASES_S if a.reinit_phases is None
              else tuple(10.0 + 0.5 * i / a.reinit_phases for i in range(a.reinit_phases)))
    for p in (SIM, REPLAY):
        if not p.exists():
            die(f"{p}: not built (tools/mrobs build)")
    try:
        fields = json.loads(DESIGN.read_text())["table"]["fields"]
        ts = float(fields["Ts_s"])
        n_inv = int(fields["invalid_after_samples"])
    except (OSError, KeyError, ValueError, TypeError) as e:
        die(f"{DESIGN}: table.fields unreadable ({type(e).__name__}: {e})")
    roads = ROADS[:2] if a.quick else ROADS
    t_start = time.monotonic()
    if a.after_blackout:
        nph = a.reinit_phases or 16
        bph = tuple(3.0 + 0.5 * i / nph for i in range(nph))
        rows = on_default_table(
            fields, f"after a gap of every input (both accelerometers and the command) at {nph} phases "
                    f"{bph[0]:g}-{bph[-1]:g} s:", functools.partial(after_blackout, phases_s=bph), ts, roads)
        write_json(a.json, {"schema": "mrobs.outage_study.after_blackout/1", "gaps_samples": list(BLACKOUT_GAPS),
                            "phases_s": list(bph), "settle_factor": SETTLE_FACTOR, "after_s": AFTER_S,
                            "rows": rows})
        print(f"{time.monotonic() - t_start:.0f} s")
        if a.check_after_blackout is not None:
            n0 = str(BLACKOUT_GAPS[0])
            bad = [r for r in rows if r["plant"] == "bouc-wen" and r[n0]["worst_after_mps"] > a.check_after_blackout]
            for r in bad:
                print(f"mrobs outage-study: FAIL {r['plant']} {r['road']}: largest error within "
                      f"{int(AFTER_S * 1e3)} ms after a {n0}-sample blackout {1e3 * r[n0]['worst_after_mps']:.1f} mm/s "
                      f"> {1e3 * a.check_after_blackout:.1f} mm/s", file=sys.stderr)
            # the core's predicted gap error must not be optimistic on its own model: RMS of
            # error / sd (median over phases) <= SD_Z_MAX for the gaps up to SD_Z_GAPS (the 45-sample
            # blackout on the paper roads is 2.1: the random-walk fill model misses a smooth signal's
            # curvature over long gaps, tools/faults/README.md)
            badz = [(r, n) for r in rows for n in map(str, SD_Z_GAPS) if r["plant"] == "bouc-wen" and
                    (r[n]["sd_z_rms_median"] is None or r[n]["sd_z_rms_median"] > SD_Z_MAX)]
            for r, n in badz:
                print(f"mrobs outage-study: FAIL {r['plant']} {r['road']}: {n}-sample blackout: gap error / predicted "
                      f"sd RMS {r[n]['sd_z_rms_median']} > {SD_Z_MAX} (gap_error_sd_mps optimistic)", file=sys.stderr)
            return 1 if (bad or badz) else 0
        return 0
    if a.after_reinit:
        rows = on_default_table(
            fields, f"after a {REINIT_GAP}-sample unsprung outage (INVALID, re-initialisation when it ends) at "
                    f"{phases[0]:g}-{phases[-1]:g} s, worst over {len(phases)} phases "
                    f"(RMS: median):", functools.partial(after_reinit, phases_s=phases), ts, roads)
        write_json(a.json, {"schema": "mrobs.outage_study.after_reinit/1", "gap_samples": REINIT_GAP,
                            "phases_s": list(phases), "settle_factor": SETTLE_FACTOR, "rows": rows})
        print(f"{time.monotonic() - t_start:.0f} s")
        if a.check_after_reinit is not None:
            bad = [r for r in rows if r["plant"] == "bouc-wen" and r["worst_valid_mps"] > a.check_after_reinit]
            for r in bad:
                print(f"mrobs outage-study: FAIL {r['plant']} {r['road']} {r['sensors']}: largest error once VALID "
                      f"again {1e3 * r['worst_valid_mps']:.1f} mm/s > {1e3 * a.check_after_reinit:.1f} mm/s",
                      file=sys.stderr)
            return 1 if bad else 0
        return 0
    if a.after_unsprung_gap:
        rows = on_default_table(
            fields, f"largest |v_hat - v| within {int(AFTER_S * 1e3)} ms after an unsprung gap, "
                    f"{len(AFTER_PHASES_S)} phases at {AFTER_PHASES_S[0]:.3f}-{AFTER_PHASES_S[-1]:.3f} s:",
            after_unsprung_gap, ts, roads)
        write_json(a.json, {"schema": "mrobs.outage_study.after_gap/1", "gaps_samples": list(AFTER_GAPS),
                            "phases_s": list(AFTER_PHASES_S), "after_s": AFTER_S, "rows": rows})
        print(f"{time.monotonic() - t_start:.0f} s")
        return 0
    with tempfile.TemporaryDirectory(prefix="mrobs-outage-") as tmp:
        work = Path(tmp)
        nolimit = dict(copy.deepcopy(fields), sprung_fill_max_samples=1000000)
        tbl = work / "nolimit.bin"
        tbl.write_bytes(table_bytes(nolimit))
        rows = []
        total = len(PLANTS) * len(roads)
        for i, (plant, road) in enumerate([(p, r) for p in PLANTS for r in roads]):
            rec = simulate(road, plant, work / "sim.csv")
            ref, ref_inv = worst_error(rec, 2, n_inv - 1, tbl, work, ts)
            cand = {}
            for L in GRID:
                err, inv = worst_error(rec, 1, L, tbl, work, ts)
                cand[L] = {"max_err_mps": err, "invalid": inv}
            rows.append({"plant": plant, "road": road, "unsprung_ref_samples": n_inv - 1,
                         "unsprung_ref_max_err_mps": ref, "unsprung_ref_invalid": ref_inv,
                         "sprung": {str(L): c for L, c in cand.items()}})
            print(f"[{i + 1}/{total}] {plant:8s} {road:14s} unsprung {n_inv - 1} samples: "
                  f"{1e3 * ref:6.1f} mm/s | sprung " +
                  " ".join(f"{L}:{1e3 * c['max_err_mps']:.1f}" for L, c in cand.items()),
                  file=sys.stderr, flush=True)
    ok = [L for L in GRID if all(r["sprung"][str(L)]["max_err_mps"] <= r["unsprung_ref_max_err_mps"] and
                                 not r["sprung"][str(L)]["invalid"] for r in rows)]
    # the largest L with every shorter grid length also passing (monotone prefix)
    rec_L = n_inv
    for L in GRID:
        if L not in ok:
            break
        rec_L = L
    print(f"\nworst |v_hat - v| over the gap and {int(AFTER_S * 1e3)} ms after it, {len(PHASES_S)} gap phases "
          f"at {PHASES_S[0]:.3f}-{PHASES_S[-1]:.3f} s, sim noise default [mm/s]:")
    hdr = f"{'plant':8s} {'road':14s} {'unsprung ' + str(n_inv - 1):>12s} " + " ".join(f"{'s' + str(L):>7s}" for L in GRID)
    print(hdr)
    for r in rows:
        print(f"{r['plant']:8s} {r['road']:14s} {1e3 * r['unsprung_ref_max_err_mps']:12.1f} " +
              " ".join(f"{1e3 * r['sprung'][str(L)]['max_err_mps']:7.1f}" for L in GRID))
    print(f"\nrecommended sprung_fill_max_samples = {rec_L} (the longest grid gap never worse than the "
          f"unsprung hold of {n_inv - 1} samples on any plant and road; grid {GRID[0]}-{GRID[-1]} step "
          f"{GRID[1] - GRID[0]}); {time.monotonic() - t_start:.0f} s")
    result = {"schema": "mrobs.outage_study/1", "design": str(DESIGN.relative_to(ROOT)),
              "invalid_after_samples": n_inv, "grid_samples": list(GRID), "phases_s": list(PHASES_S),
              "after_s": AFTER_S, "duration_s": DURATION_S, "rows": rows,
              "recommended_sprung_fill_max_samples": rec_L, "quick": a.quick}
    write_json(a.json, result)
    if a.check_vehicle:
        try:
            veh = I.load_vehicle(VEHICLE)
        except I.InputError as e:
            die(str(e))
        have = veh.sprung_fill_max_samples
        if have > rec_L:
            print(f"mrobs outage-study: FAIL {VEHICLE.relative_to(ROOT)}: sprung_fill_max_samples {have} > "
                  f"recommended {rec_L}", file=sys.stderr)
            return 1
        print(f"{VEHICLE.relative_to(ROOT)}: sprung_fill_max_samples {have} <= {rec_L}: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
