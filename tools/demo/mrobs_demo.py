#!/usr/bin/env python3
"""mrobs demo: the paper's 2 Hz scenario end to end, plant and ECU as two processes over vcan0.

  tools/mrobs demo [--scenario paper-2hz-low] [--duration 30] [--realtime] [--plant bouc-wen|spencer]
                   [--out out/demo] [--json FILE] [--transport auto|host|guest]
                   [--params FILE] [--bias-store FILE]

host_sim (`mrobs-hostsim`: quarter car + MR damper, the accelerometer and damper-current nodes) and
the observer ECU (`mrobs-ecu`) run as separate processes on a real SocketCAN vcan0 (CAN FD),
lock-step by default (deterministic; --realtime for 1 kHz deadlines on both sides), inside the
vcan harness (tools/vcan/mrobs_vcan.py: a private network namespace when this kernel has vcan,
else a QEMU guest with Debian's kernel). candump -l records the bus meanwhile.

Prints the transport, frames sent/received/lost, CRC and counter errors, deadline misses, latency
percentiles (the later accelerometer frame's kernel receive timestamp -> the output frame's send,
measured by the ECU; host_sim's bus-to-bus measurement as a cross-check) and the NRMSE of the
relative-velocity estimate (RMS error / RMS true v, first second skipped), each against its bar:
0 frames lost, 0 deadline misses, p99 latency <= 1000 us, NRMSE <= 2 %. A deadline miss is a
period whose output was not on the bus within 1 ms of its sample (ECU late outputs) or a timer
overrun of either node (real time).
Writes under --out: demo_<scenario>.png (estimate vs actual, error, current: the paper's Fig. 5
layout), demo.lcm (LCM log: MROBS_TRUTH, MROBS_ESTIMATE, MROBS_CAN_STATS), record.csv (host_sim's
record of every frame), candump-*.log, the ECU's and host_sim's stats, summary.json.
--params FILE: host_sim `key = value` overrides (`tools/mrobs sim --dump-params` lists them), e.g.
the benchmark's harsh sensors (`sensor.sprung.bias_mps2 = 0.05`, `sensor.unsprung.bias_mps2 = -0.05`).
--bias-store FILE: the ECU's stored bias record (mrobs-ecu --bias-store, firmware/port/linux/src/
retain.h: the stand-in for its non-volatile memory). Read at start (a valid record warm-starts the
core with the previous drive's bias), written back at the end when the last output was VALID; run
the demo twice with the same FILE for two drives of the same car. The summary's "bias_store" and a
line of the printout say what was loaded and stored.
Exit code: 0 every bar met, 1 a bar missed (named on stderr), 2 the run itself failed.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
sys.path.insert(0, str(ROOT / "tools" / "vcan"))

BARS = {"lost": 0, "deadline_misses": 0, "p99_us": 1000.0, "nrmse": 0.02}
ICOUNT = "-icount shift=0"   # 2^0 ns per guest instruction: an emulated CPU of 1e9 instructions/s


def die(msg: str, code: int = 2) -> "NoReturn":  # noqa: F821
    print(f"mrobs-demo: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def say(msg: str) -> None:
    print(f"mrobs-demo: {msg}", file=sys.stderr, flush=True)


def executables(build: Path, ecu_override: str | None = None) -> tuple[Path, Path]:
    ecu = Path(ecu_override).resolve() if ecu_override else build / "firmware" / "port" / "linux" / "mrobs-ecu"
    hs = build / "host_sim" / "can" / "mrobs-hostsim"
    for exe in (ecu, hs):
        if not exe.exists():
            die(f"{exe} missing: build host-release first (tools/mrobs build)")
    return ecu, hs


def run_session(out: Path, args: argparse.Namespace, build: Path, timeout: float, stream: bool = True):
    """Run demo_session.sh inside the vcan harness; returns the VcanResult."""
    from mrobs_vcan import VcanHarnessError, run_in_vcan

    ecu, hs = executables(build, args.ecu)
    hs_args = ["--scenario", args.scenario, "--plant", args.plant, "--duration", f"{args.duration:g}",
               "--realtime" if args.realtime else "--lockstep", "--seed", str(args.seed),
               "--record", "record.csv", "--stats", "hostsim_stats.json", "--lcm-log", "demo.lcm"]
    if args.design != "none":
        design = Path(args.design).resolve()
        if not design.exists():
            die(f"--design {design}: no such file")
        hs_args += ["--design", str(design)]
    if args.spencer_fit:
        sf = Path(args.spencer_fit).resolve()
        if not sf.exists():
            die(f"--spencer-fit {sf}: no such file")
        hs_args += ["--spencer-fit", str(sf)]
    if args.params:
        pf = Path(args.params).resolve()
        if not pf.is_file():
            die(f"--params {pf}: no such file")
        hs_args += ["--params", str(pf)]
    if args.quiet:
        hs_args += ["--quiet"]
    # validate on this machine first (seconds earlier and a one-line reason, before a guest boots)
    import subprocess

    chk = subprocess.run([str(hs), "--check", *hs_args], capture_output=True, text=True)
    if chk.returncode != 0:
        die((chk.stderr.strip().splitlines() or [f"mrobs-hostsim --check exit {chk.returncode}"])[-1].replace(
            "mrobs-hostsim: error: ", ""))
    run = out / "run"   # the harness's run directory: the only one writable inside the guest
    run.mkdir(parents=True, exist_ok=True)
    env_ecu = ""
    if args.bias_store:
        # the record travels through the run directory (writable in the guest) and back
        store = Path(args.bias_store).resolve()
        staged = run / "bias_store.bin"
        if store.exists():
            shutil.copyfile(store, staged)
        elif staged.exists():
            staged.unlink()
        env_ecu = f"--bias-store {staged}"
        if " " in str(staged):
            die(f"--bias-store: the run directory {run} must not contain spaces")
    os.environ["MROBS_DEMO_ECU_ARGS"] = env_ecu
    cmd = ["sh", str(ROOT / "tools" / "demo" / "demo_session.sh"), str(run), str(ecu), str(hs),
           "realtime" if args.realtime else "lockstep", "--", *hs_args]
    if args.clock == "icount":
        # QEMU guest only (the harness passes MROBS_VCAN_QEMU_EXTRA to qemu-system-x86_64; the host
        # transport ignores it): guest time advances 1 ns per executed guest instruction while the
        # guest runs, so host load cannot stretch the measured latencies.
        os.environ["MROBS_VCAN_QEMU_EXTRA"] = (os.environ.get("MROBS_VCAN_QEMU_EXTRA", "") + " " + ICOUNT).strip()
    try:
        res = run_in_vcan(cmd, timeout=timeout, out_dir=run, cwd=ROOT, transport=args.transport, stream=stream)
    except VcanHarnessError as e:
        die(f"vcan harness: {e}")
    for p in run.iterdir():   # results up into out/, the harness's own files stay in run/vcan-run
        if p.is_file():
            shutil.move(str(p), str(out / p.name))
    return res


def read_record(path: Path) -> dict[str, list]:
    cols: dict[str, list] = {}
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    rows.sort(key=lambda r: int(r["k"]))
    for key in ("k", "t_s", "v_rel_true_mps", "v_rel_est_mps", "current_cmd_A", "current_true_A", "rx", "status"):
        conv = int if key in ("k", "rx", "status") else float
        cols[key] = [conv(r[key]) for r in rows]
    return cols


def nrmse_of(rec: dict[str, list], skip_s: float = 1.0) -> tuple[float, int]:
    """Independent recomputation of host_sim's NRMSE from its record (received samples, t >= skip)."""
    se = sv = 0.0
    n = 0
    for t, v, e, rx in zip(rec["t_s"], rec["v_rel_true_mps"], rec["v_rel_est_mps"], rec["rx"]):
        if rx and t >= skip_s - 1e-9:
            se += (e - v) ** 2
            sv += v * v
            n += 1
    return (math.sqrt(se / sv) if sv > 0 else float("nan")), n


def plot(rec: dict[str, list], png: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = rec["t_s"]
    got = [bool(r) for r in rec["rx"]]
    te = [x for x, g in zip(t, got) if g]
    ve = [x for x, g in zip(rec["v_rel_est_mps"], got) if g]
    vt = [x for x, g in zip(rec["v_rel_true_mps"], got) if g]
    err = [a - b for a, b in zip(ve, vt)]
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True, gridspec_kw={"height_ratios": [2, 1, 1]})
    ax[0].plot(t, rec["v_rel_true_mps"], "k-", lw=1.2, label="actual (host_sim truth)")
    ax[0].plot(te, ve, "r--", lw=1.0, label="estimated (mrobs-ecu over CAN)")
    ax[0].set_ylabel("relative velocity [m/s]")
    ax[0].legend(loc="upper right")
    ax[0].grid(True, alpha=0.3)
    ax[1].plot(te, err, "b-", lw=0.8)
    ax[1].set_ylabel("error [m/s]")
    ax[1].grid(True, alpha=0.3)
    ax[2].plot(t, rec["current_cmd_A"], "g-", lw=1.0, label="command")
    ax[2].plot(t, rec["current_true_A"], "m--", lw=1.0, label="coil current")
    ax[2].set_ylabel("current [A]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(loc="lower right")
    ax[2].grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def summarise(out: Path, transport: str, duration_s: float) -> dict:
    hs = json.loads((out / "hostsim_stats.json").read_text())
    ecu_path = out / "ecu_stats.json"
    ecu = json.loads(ecu_path.read_text()) if ecu_path.exists() else None
    fr = hs["frames"]
    if ecu is None:
        die(f"{ecu_path} missing: mrobs-ecu did not write its statistics (see {out}/ecu.stderr)")
    # Frames on the bus, both directions: host_sim -> ECU (3 per sample) and ECU -> host_sim
    # (ObserverOutput per step + ObserverDiag every 100 steps).
    sent = fr["sent"] + ecu["frames_tx"]
    received = ecu["frames_rx"] + fr["outputs_received"] + fr["diag_frames"]
    lost_in = max(0, fr["sent"] - ecu["frames_rx"]) + ecu["lost"]
    lost_out = fr["outputs_lost"] + fr["output_counter_gaps"]
    lat = ecu["latency_us"]
    summary = {
        "transport": transport,
        "frames": {"sent": sent, "received": received, "lost": lost_in + lost_out,
                   "crc_errors": ecu["crc_errors"] + fr["crc_errors"] + fr["diag_crc_errors"],
                   "counter_errors": ecu["counter_errors"] + fr["counter_errors"],
                   "to_ecu": {"sent": fr["sent"], "received": ecu["frames_rx"], "lost": lost_in},
                   "from_ecu": {"sent": ecu["frames_tx"], "outputs_expected": fr["outputs_expected"],
                                "outputs_received": fr["outputs_received"], "diag_received": fr["diag_frames"],
                                "lost": lost_out},
                   "rx_drops": ecu["rx_drops"] + fr["rx_drops"]},
        "latency_us": {"p50": lat["p50"], "p99": lat["p99"], "p999": lat["p999"], "max": lat["max"],
                       "count": lat["count"], "measured_by": "mrobs-ecu"},
        "latency_bus_us": {k: hs["latency_bus_us"][k] for k in ("p50", "p99", "p999", "max", "n")},
        # A deadline miss is a period whose output was not on the bus within the period: timer
        # overruns of either node (real time) plus outputs sent more than one period after their
        # sample's later accelerometer frame (the ECU's late_outputs; in lock-step, where no timer
        # runs, that is the only way to miss the 1 ms deadline).
        "deadline_misses": ecu["deadline_misses"] + ecu.get("late_outputs", 0) + hs["deadline"]["timer_overruns"],
        "deadline_detail": {"ecu_timer_overruns": ecu["deadline_misses"], "ecu_late_outputs": ecu.get("late_outputs"),
                            "hostsim_timer_overruns": hs["deadline"]["timer_overruns"],
                            "hostsim_late_outputs_bus": hs["deadline"]["late_outputs"]},
        "nrmse": hs["nrmse"],
        "duration_s": hs["duration_s"],
        "mode": hs["mode"],
        "scenario": hs["scenario"],
        "plant": hs["plant"],
        "wall_s": hs["wall_s"],
        "ecu_status": ecu["status"],
        "not_valid_after_warmup": hs["not_valid_after_warmup"],
    }
    if not math.isclose(hs["duration_s"], duration_s, rel_tol=0, abs_tol=1e-6):
        summary["incomplete"] = f"ran {hs['duration_s']:.3f} s of {duration_s:g} s"
    return summary


def bars_missed(s: dict) -> list[str]:
    why = []
    if s["frames"]["lost"] > BARS["lost"]:
        why.append(f"{s['frames']['lost']} frames lost (bar 0)")
    if s["deadline_misses"] > BARS["deadline_misses"]:
        why.append(f"{s['deadline_misses']} deadline misses (bar 0)")
    if s["latency_us"]["p99"] > BARS["p99_us"]:
        why.append(f"p99 latency {s['latency_us']['p99']:.0f} us (bar <= 1000 us)")
    if not (s["nrmse"] >= 0 and s["nrmse"] <= BARS["nrmse"]):
        why.append(f"NRMSE {100 * s['nrmse']:.2f} % (bar <= 2 %)")
    if s["frames"]["crc_errors"] or s["frames"]["counter_errors"]:
        why.append(f"{s['frames']['crc_errors']} CRC / {s['frames']['counter_errors']} counter errors")
    if s.get("incomplete"):
        why.append(s["incomplete"])
    return why


def print_summary(s: dict, out: Path, png: Path | None, candump_frames: int | None) -> None:
    f, l, b = s["frames"], s["latency_us"], s["latency_bus_us"]
    ok = lambda c: "ok" if c else "MISSED"  # noqa: E731
    h = s.get("harness", {})
    print(f"mrobs demo: {s['scenario']}, {s['plant']} plant, {s['mode']}, {s['duration_s']:.1f} s simulated; "
          f"host_sim ran {s['wall_s']:.1f} s of {'guest' if s['transport'].startswith('QEMU') else 'wall'} time; "
          f"harness {h.get('wall_s') or 0:.0f} s host wall" + (f" incl. {h['boot_s']:.0f} s guest boot" if h.get("boot_s") else ""))
    print(f"  transport        {s['transport']}")
    print(f"  timing           {s['timing']}")
    print(f"  frames           sent {f['sent']}, received {f['received']}, lost {f['lost']}   [bar 0: {ok(f['lost'] == 0)}]")
    print(f"                   host_sim->ECU {f['to_ecu']['sent']} sent / {f['to_ecu']['received']} received; "
          f"ECU->host_sim {f['from_ecu']['sent']} sent, outputs {f['from_ecu']['outputs_received']}/"
          f"{f['from_ecu']['outputs_expected']}, diag {f['from_ecu']['diag_received']}"
          + (f"; candump saw {candump_frames}" if candump_frames is not None else ""))
    print(f"  CRC errors       {f['crc_errors']}    counter errors {f['counter_errors']}    socket drops {f['rx_drops']}")
    d = s["deadline_detail"]
    print(f"  deadline misses  {s['deadline_misses']}   [bar 0: {ok(s['deadline_misses'] == 0)}]   (outputs later than "
          f"1 ms: {d['ecu_late_outputs']}; timer overruns ECU {d['ecu_timer_overruns']}, host_sim "
          f"{d['hostsim_timer_overruns']})")
    print(f"  latency (ECU)    p50 {l['p50']:.0f} us, p99 {l['p99']:.0f} us, p99.9 {l['p999']:.0f} us, "
          f"max {l['max']:.0f} us   [bar p99 <= 1000 us: {ok(l['p99'] <= 1000)}]")
    print(f"  latency (bus)    p50 {b['p50']} us, p99 {b['p99']} us, p99.9 {b['p999']} us, max {b['max']} us "
          f"(host_sim: accel frame on the bus -> output frame on the bus)")
    st = s["ecu_status"]
    print(f"  NRMSE            {100 * s['nrmse']:.3f} %   [bar <= 2 %: {ok(0 <= s['nrmse'] <= 0.02)}]   "
          f"(ECU status: valid {st['valid']}, init {st['init']}, degraded {st['degraded']}, "
          f"invalid {st['invalid']}, config_fault {st['config_fault']})")
    bs = s.get("bias_store")
    if bs:
        print(f"  bias store       {bs['file']}: " +
              (f"warm start with b = {bs['b_loaded_mps2']:.5f} m/s^2" if bs["loaded"] else "no valid record, cold start") +
              "; " + (f"stored b = {bs['b_written_mps2']:.5f} m/s^2" if bs["written"] else "record unchanged (last output not VALID)"))
    print(f"  outputs          {out}/ : " + (f"{png.name}, " if png else "") + "demo.lcm, record.csv, candump log, summary.json")


def count_candump(out: Path) -> tuple[int | None, Path | None]:
    logs = sorted(out.glob("candump-*.log"))
    if not logs:
        return None, None
    with open(logs[-1]) as f:
        return sum(1 for ln in f if ln.strip()), logs[-1]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs demo", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 2)[2])
    ap.add_argument("--scenario", default="paper-2hz-low", help="host_sim scenario (default paper-2hz-low)")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds (default 30)")
    ap.add_argument("--realtime", action="store_true", help="1 kHz real-time clocks on both sides instead of lock-step")
    ap.add_argument("--plant", choices=["bouc-wen", "spencer"], default="bouc-wen", help="damper model of the plant")
    ap.add_argument("--design", default=str(ROOT / "gains" / "default" / "design.json"),
                    help="design.json whose vehicle and Bouc-Wen damper the plant uses (default "
                         "gains/default/design.json, the ECU's gain table's design: a matched plant); "
                         "'none': host_sim's built-in reference plant")
    ap.add_argument("--spencer-fit", help="damper_fit.json with a 'spencer' fit for --plant spencer (default: "
                                          "host_sim's built-in Spencer et al. 1997 constants)")
    ap.add_argument("--ecu", help="mrobs-ecu executable (default: the host-release build's)")
    ap.add_argument("--seed", type=int, default=1, help="road/sensor noise seed (default 1)")
    ap.add_argument("--out", default=str(ROOT / "out" / "demo"), help="output directory (default out/demo)")
    ap.add_argument("--json", help="also write the summary as JSON to this file")
    ap.add_argument("--transport", choices=["auto", "host", "guest"], default="auto",
                    help="vcan0 transport (default auto: host namespace if possible, else QEMU guest)")
    ap.add_argument("--clock", choices=["icount", "wall"], default=None,
                    help="time base of the QEMU guest: icount = 1 ns per executed guest instruction (default "
                         "for lock-step: timing numbers independent of the host's load), wall = the host's "
                         "clock (default for --realtime; on a busy host the emulated CPU loses the host CPU "
                         "for ms at a time). Ignored on the host transport (real kernel vcan: wall clock).")
    ap.add_argument("--no-plot", action="store_true", help="skip the figure")
    ap.add_argument("--quiet", action="store_true", help="no progress lines from host_sim")
    ap.add_argument("--params", help="host_sim key = value overrides (sensors, plant), e.g. a sensor bias")
    ap.add_argument("--bias-store", help="the ECU's stored bias record: read at start, written back at the end "
                                         "(mrobs-ecu --bias-store; two runs with one FILE = two drives)")
    args = ap.parse_args(argv)
    if args.clock is None:
        args.clock = "wall" if args.realtime else "icount"
    if not (0 < args.duration <= 3600):
        die(f"--duration {args.duration:g}: want (0, 3600] s")
    if args.seed < 0:
        die(f"--seed {args.seed}: want >= 0")
    out = Path(args.out).resolve()
    if out.exists():
        for p in list(out.glob("candump-*.log")) + [out / n for n in ("record.csv", "demo.lcm", "hostsim_stats.json",
                                                                      "ecu_stats.json", "session.json", "summary.json", "bias_store.bin")]:
            if p.exists():
                p.unlink()
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    # lock-step in the guest: ~1.5 ms (wall clock) to ~3 ms (icount) of host time per sample; boot 10-20 s
    timeout = 120.0 + 8.0 * args.duration
    res = run_session(out, args, BUILD, timeout)
    if res.timed_out:
        die(f"the demo session timed out after {timeout:.0f} s (see {out}/run/vcan-run/console.log)")
    if res.returncode != 0:
        die(f"demo session failed (exit {res.returncode}); see {out}/ecu.stderr and the lines above")
    for need in ("hostsim_stats.json", "record.csv"):
        if not (out / need).exists():
            die(f"{out / need} missing after the run")
    summary = summarise(out, res.transport, args.duration)
    if args.bias_store:
        staged = out / "bias_store.bin"   # moved up from run/ with the other results
        if staged.exists():
            shutil.copyfile(staged, Path(args.bias_store).resolve())
        summary["bias_store"] = dict(json.loads((out / "ecu_stats.json").read_text()).get("bias_store", {}),
                                     file=str(Path(args.bias_store).resolve()))
    guest = res.transport.startswith("QEMU guest")
    summary["timing"] = ("QEMU icount (guest time = 1 ns per executed guest instruction: the latencies are "
                         "instruction-path lengths on a 1e9 instr/s emulated CPU, independent of host load)"
                         if guest and args.clock == "icount" else
                         "wall clock of the QEMU guest under TCG (host load shows up as latency)" if guest else
                         "wall clock (host kernel vcan)")
    rec = read_record(out / "record.csv")
    re_nrmse, n = nrmse_of(rec)
    if summary["nrmse"] >= 0 and not math.isclose(re_nrmse, summary["nrmse"], rel_tol=1e-3, abs_tol=1e-6):
        die(f"record.csv NRMSE {re_nrmse:.6f} disagrees with host_sim's {summary['nrmse']:.6f}")
    ncd, cdlog = count_candump(out)
    summary["candump_frames"] = ncd
    summary["harness"] = {"wall_s": round(res.wall_s, 2), "boot_s": res.boot_s and round(res.boot_s, 2),
                          "cmd_s": res.cmd_s and round(res.cmd_s, 2)}
    png = None
    if not args.no_plot:
        png = out / f"demo_{args.scenario}.png"
        where = summary["transport"].split(",")[0].split(" (")[0]
        plot(rec, png, f"mrobs-ecu over vcan0 ({where}): {args.scenario}, {args.plant} plant, {summary['mode']}, "
                       f"NRMSE {100 * summary['nrmse']:.2f} %")
        summary["figure"] = str(png)
    summary["lcm_log"] = str(out / "demo.lcm") if (out / "demo.lcm").exists() else None
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    print_summary(summary, out, png, ncd)
    missed = bars_missed(summary)
    say(f"total {time.monotonic() - t0:.1f} s wall")
    if missed:
        say("bars missed: " + "; ".join(missed))
        return 1
    say("all bars met")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
