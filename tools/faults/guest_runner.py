#!/usr/bin/env python3
"""Fault campaign session: runs INSIDE the vcan0 harness (tools/vcan/mrobs_vcan.py: QEMU guest or
host network namespace), started by tools/faults/mrobs_faults.py. Standard library only.

    guest_runner.py PLAN.json OUTDIR

For each case of the plan, in order (one guest boot for the whole batch):
  1. mrobs-ecu --can vcan0 [--lockstep --lockstep-wait-ms W] [case's ECU args], SCHED_FIFO 50 when
     allowed (as in tools/demo/demo_session.sh), waited for its start line;
  2. mrobs-hostsim --can vcan0 [case's args] in a scratch dir on the guest's tmpfs (no 9p writes
     during the run); --exec-at commands may restart the ECU (restart_ecu.sh below);
  3. SIGTERM to the ECU (it writes its stats), results copied to OUTDIR/<case>/.
Prints one progress line per case on stderr; exit 0 when every case ran (the verdicts are the
caller's), 1 when a case could not be run (named).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

# Under QEMU's icount with sleep=off (tools/faults/mrobs_faults.py) guest time jumps to the next
# timer deadline whenever the guest idles -- also while it waits for the host's 9p file server.
# With no other timer pending that deadline can be the harness's `timeout` (or, in a lock-step
# run, the ECU's 100 ms poll / its half-sample wait): a 1 ms ticker keeps every jump <= 1 ms.
# Paused while a real-time case runs: the ECU's and host_sim's own 1 kHz timers bound the jumps
# then, and the case's timing stays undisturbed.
_TICK = threading.Event()


def _ticker() -> None:
    while True:
        _TICK.wait()
        time.sleep(0.001)


def say(msg: str) -> None:
    print(f"faults-session: {msg}", file=sys.stderr, flush=True)


def can_rt() -> bool:
    return os.geteuid() == 0 and subprocess.run(["chrt", "-f", "50", "true"], capture_output=True).returncode == 0


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # a zombie child of ours counts as gone
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def start_ecu(work: Path, ecu: str, args: list[str], tag: str, rt: bool) -> subprocess.Popen:
    cmd = (["chrt", "-f", "50"] if rt else []) + [ecu, "--can", "vcan0", *args]
    out = open(work / f"ecu{tag}.stdout", "w")
    err = open(work / f"ecu{tag}.stderr", "w")
    p = subprocess.Popen(cmd, stdout=out, stderr=err, cwd=work)
    t_end = time.monotonic() + 20.0
    while time.monotonic() < t_end:
        txt = (work / f"ecu{tag}.stderr").read_text(errors="replace")
        if " on vcan0" in txt:
            return p
        if p.poll() is not None:
            raise RuntimeError(f"mrobs-ecu exited at start ({p.returncode}): {txt.strip().splitlines()[-1:]}")
        time.sleep(0.02)
    p.kill()
    raise RuntimeError("mrobs-ecu did not start within 20 s")


def stop_pid(pid: int, timeout: float = 10.0) -> None:
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and pid_alive(pid):
        time.sleep(0.02)
    if pid_alive(pid):
        os.kill(pid, signal.SIGKILL)


def run_case(case: dict, plan: dict, outdir: Path, rt: bool) -> dict:
    name = case["name"]
    work = Path(tempfile.mkdtemp(prefix=f"mrobs-fault-{name}."))
    ecu, hostsim = plan["ecu"], plan["hostsim"]
    ecu_args = ["--stats-json", str(work / "ecu_stats.json")]
    if case["mode"] == "lockstep":
        ecu_args += ["--lockstep", "--lockstep-wait-ms", str(plan.get("lockstep_wait_ms", 300))]
    ecu_args += case.get("ecu_args", [])
    hs_args = ["--can", "vcan0", "--quiet", "--record", "record.csv", "--stats", "hostsim_stats.json",
               *case["hostsim_args"]]
    t0 = time.monotonic()
    info: dict = {"name": name}
    p = start_ecu(work, ecu, ecu_args, "", rt)
    (work / "ecu.pid").write_text(f"{p.pid}\n")
    if case.get("restart"):
        # restart_ecu.sh: SIGKILL the running ECU (no clean shutdown: a crash or watchdog reset),
        # start a new one after `down_s`; host_sim runs it at the case's --exec-at time
        r = case["restart"]
        script = work / "restart_ecu.sh"
        rt_prefix = "chrt -f 50 " if rt else ""
        script.write_text(
            "#!/bin/sh\n"
            f"cd {work}\n"
            "kill -KILL $(cat ecu.pid)\n"
            "echo $(cut -d' ' -f1 /proc/uptime) > restart_kill.t\n"
            f"sleep {r['down_s']}\n"
            f"{rt_prefix}{ecu} --can vcan0 --stats-json {work}/ecu2_stats.json {' '.join(case.get('ecu_args', []))}"
            " >ecu2.stdout 2>ecu2.stderr &\n"
            "echo $! > ecu.pid\n"
            "echo $(cut -d' ' -f1 /proc/uptime) > restart_start.t\n")
        hs_args += ["--exec-at", f"{r['at_s']}:sh {script}"]
    if case["mode"] == "realtime":
        _TICK.clear()
    try:
        hs = subprocess.run([hostsim, *hs_args], cwd=work, capture_output=True, text=True,
                            timeout=case.get("timeout_s", 3600))
    finally:
        _TICK.set()
    (work / "hostsim.stderr").write_text(hs.stderr)
    info["hostsim_rc"] = hs.returncode
    # the ECU now running (the restarted one, if any)
    try:
        cur = int((work / "ecu.pid").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        cur = p.pid
    stop_pid(cur)
    if cur != p.pid:
        p.wait(timeout=5)   # the first one was SIGKILLed: reap it
    else:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
    info["ecu_rc"] = p.returncode
    info["wall_s"] = round(time.monotonic() - t0, 2)
    dst = outdir / name
    dst.mkdir(parents=True, exist_ok=True)
    for f in work.iterdir():
        if f.is_file() and f.suffix != ".sh":
            shutil.copy(f, dst / f.name)
    (dst / "session.json").write_text(json.dumps(info) + "\n")
    shutil.rmtree(work, ignore_errors=True)
    return info


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: guest_runner.py PLAN.json OUTDIR", file=sys.stderr)
        return 2
    _TICK.set()
    threading.Thread(target=_ticker, daemon=True).start()
    plan = json.loads(Path(argv[0]).read_text())
    outdir = Path(argv[1])
    rt = can_rt()
    if os.environ.get("MROBS_VCAN_TRANSPORT", "").startswith("QEMU guest") and rt:
        # as in tools/demo/demo_session.sh: frame delivery deferred to ksoftirqd must not queue
        # behind the CFS tasks in our own single-CPU VM
        for pid in subprocess.run(["pgrep", "ksoftirqd"], capture_output=True, text=True).stdout.split():
            subprocess.run(["chrt", "-f", "-p", "60", pid], capture_output=True)
    # page the executables and their libraries in once (the guest's root is 9p)
    ldd = subprocess.run(["ldd", plan["ecu"], plan["hostsim"]], capture_output=True, text=True).stdout
    for exe in [plan["ecu"], plan["hostsim"]] + [w for w in ldd.split() if w.startswith("/")]:
        try:
            Path(exe).read_bytes()
        except OSError:
            pass
    failed = []
    n = len(plan["cases"])
    for i, case in enumerate(plan["cases"], 1):
        try:
            info = run_case(case, plan, outdir, rt)
        except (RuntimeError, subprocess.TimeoutExpired, OSError) as e:
            say(f"[{i}/{n}] {case['name']}: could not run: {e}")
            failed.append(case["name"])
            continue
        say(f"[{i}/{n}] {case['name']}: ran in {info['wall_s']:.1f} s (host_sim exit {info['hostsim_rc']}, "
            f"ecu exit {info['ecu_rc']})")
    if failed:
        say("cases not run: " + ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
