#!/usr/bin/env python3
"""mrobs-ecu on a real vcan0 (run inside tools/vcan/mrobs_vcan.py run --): a small lock-step
simulator written with python-can, the DBC (cantools) and crccheck only — independent of the C
code under test. Exit 0 when every check passed, 1 with a one-line reason otherwise.

  vcan_ecu_check.py --ecu build/host-release/firmware/port/linux/mrobs-ecu [--samples N]
                    [--out DIR]

Protocol (firmware/port/linux/README.md): per sample k the simulator sends DamperCurrentCmd,
AccelSprung, AccelUnsprung, then waits for ObserverOutput before sample k+1 (the core's warm-up
MROBS_WARMUP_S + 100 samples: INIT during the warm-up, VALID after it).
Faults injected: a lost unsprung frame (k=50), a sprung frame with a bad CRC (k=60), a repeated
unsprung frame (k=70), a lost sprung frame (k=80). Checked: one ObserverOutput per sample, its
E2E CRC and counter, SampleCounter echoing the sprung counter, the Invalid/E2eError bits of the
faulty samples and only those, the diag frame every 100 samples, the stats summary after SIGTERM.
Interface errors: missing, down, classic MTU 16 -> exit 3 with one line each.
Then kernel queue drops: the ECU is SIGSTOPped while 3000 frames arrive, SO_RXQ_OVFL must account
for every frame not received (frames_rx + rx_drops == sent), ended by SIGINT.
Also a real-time run of 1.5 s without inputs: steps + deadline misses = the periods of the wall
time (one step per wake-up: after a stall the app runs the samples received meanwhile in order,
firmware/app/README.md), one output per step, input flags set, never VALID.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import cantools
from crccheck.crc import Crc8SaeJ1850

SRC = Path(__file__).resolve().parents[2]
DB = cantools.database.load_file(str(SRC / "firmware" / "can" / "mrobs.dbc"))
M = {m.name: m for m in DB.messages}
FAULTS = {50: "drop_unsprung", 60: "bad_crc_sprung", 70: "repeat_unsprung", 80: "drop_sprung"}


def core_warmup_samples() -> int:
    """The observer core's warm-up (INIT in ObserverOutput): max(MROBS_WARMUP_S of observer.h at
    1 kHz, the default table's acquisition phase acq_samples, gain_table.h step 4)."""
    import re
    text = (SRC / "firmware" / "core" / "include" / "mrobs" / "observer.h").read_text()
    m = re.search(r"#define MROBS_WARMUP_S ([0-9.]+)f", text)
    if not m:
        fail("MROBS_WARMUP_S not found in observer.h")
    try:
        acq = int(json.loads((SRC / "gains" / "default" / "design.json").read_text())["table"]["fields"]["acq_samples"])
    except (OSError, KeyError, ValueError) as e:
        fail(f"gains/default/design.json: table.fields.acq_samples unreadable ({e})")
    return max(round(float(m.group(1)) / 0.001), acq)


def fail(msg: str) -> "NoReturn":  # noqa: F821
    print(f"vcan_ecu_check: FAIL: {msg}", flush=True)
    sys.exit(1)


def did(msg) -> int:
    return int(msg.dbc.attributes["MrobsE2EDataID"].value)


def protect(msg, counter: int, values: dict) -> bytearray:
    raw = bytearray(DB.encode_message(msg.frame_id, {"CRC": 0, "Counter": counter, **values}))
    d = did(msg)
    raw[0] = Crc8SaeJ1850.calc(bytes([d & 0xFF, d >> 8]) + bytes(raw[1:]))
    return raw


def e2e_ok(msg, data: bytes) -> bool:
    d = did(msg)
    return data[0] == Crc8SaeJ1850.calc(bytes([d & 0xFF, d >> 8]) + bytes(data[1:]))


def send(bus, msg, data) -> None:
    bus.send(can.Message(arbitration_id=msg.frame_id, data=bytes(data), is_extended_id=False,
                         is_fd=True, bitrate_switch=True))


def start_ecu(ecu: str, args: list[str]) -> subprocess.Popen:
    p = subprocess.Popen([ecu, "--can", "vcan0", *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    # the ECU says so on stderr once its socket is bound: frames sent before would be lost
    line = ""
    t0 = time.monotonic()
    while time.monotonic() - t0 < 20:
        line = p.stderr.readline()
        if " on vcan0 (CAN FD)" in line or not line:
            break
    if " on vcan0 (CAN FD)" not in line:
        p.kill()
        fail(f"mrobs-ecu did not start: {line.strip()} {p.stderr.read().strip()}")
    p.gains_ok = "gain table OK" in line  # type: ignore[attr-defined]
    return p


def stop_ecu(p: subprocess.Popen) -> tuple[str, str]:
    p.send_signal(signal.SIGTERM)
    try:
        out, err = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        p.kill()
        fail("mrobs-ecu ignored SIGTERM for 20 s")
    if p.returncode != 0:
        fail(f"mrobs-ecu exit code {p.returncode} after SIGTERM: {err.strip()}")
    return out, err


def lockstep_run(ecu: str, n: int, outdir: Path) -> dict:
    stats = outdir / "ecu_lockstep.json"
    bus = can.Bus(interface="socketcan", channel="vcan0", fd=True,
                  can_filters=[{"can_id": M["ObserverOutput"].frame_id, "can_mask": 0x7FF},
                               {"can_id": M["ObserverDiag"].frame_id, "can_mask": 0x7FF}])
    p = start_ecu(ecu, ["--lockstep", "--lockstep-wait-ms", "300", "--stats-json", str(stats)])
    warmup = core_warmup_samples()
    ctr = {"s": 0, "u": 0, "i": 0}
    last_u = None
    out_counter = None
    diag_frames = 0
    sent = 0
    statuses = []
    t_start = time.monotonic()
    for k in range(n):
        fault = FAULTS.get(k)
        a_s = 0.5 * ((k % 20) - 10) / 10.0
        a_u = -3.0 * ((k % 7) - 3) / 3.0
        send(bus, M["DamperCurrentCmd"], protect(M["DamperCurrentCmd"], ctr["i"], {"Current": 0.5}))
        ctr["i"] = (ctr["i"] + 1) % 15
        sent += 1
        s_frame = protect(M["AccelSprung"], ctr["s"], {"SensorStatus": 0, "Accel": a_s})
        sprung_counter = ctr["s"]
        ctr["s"] = (ctr["s"] + 1) % 15
        if fault == "bad_crc_sprung":
            s_frame[0] ^= 0x55
        if fault != "drop_sprung":
            send(bus, M["AccelSprung"], s_frame)
            sent += 1
        u_frame = protect(M["AccelUnsprung"], ctr["u"], {"SensorStatus": 0, "Accel": a_u})
        ctr["u"] = (ctr["u"] + 1) % 15
        if fault == "repeat_unsprung":
            u_frame = last_u
            ctr["u"] = (ctr["u"] - 1) % 15  # the node repeated its previous frame
        if fault != "drop_unsprung":
            send(bus, M["AccelUnsprung"], u_frame)
            sent += 1
        last_u = u_frame
        # wait for this sample's output (diag frames may come in between)
        deadline = time.monotonic() + 5.0
        got = None
        while time.monotonic() < deadline:
            r = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if r is None:
                break
            if r.arbitration_id == M["ObserverDiag"].frame_id:
                diag_frames += 1
                if not e2e_ok(M["ObserverDiag"], r.data):
                    fail(f"sample {k}: ObserverDiag E2E CRC wrong")
                continue
            got = r
            break
        if got is None:
            fail(f"sample {k}: no ObserverOutput within 5 s (the ECU stalled?)")
        if not got.is_fd or len(got.data) != M["ObserverOutput"].length:
            fail(f"sample {k}: ObserverOutput not an FD frame of {M['ObserverOutput'].length} bytes")
        if not e2e_ok(M["ObserverOutput"], got.data):
            fail(f"sample {k}: ObserverOutput E2E CRC wrong: {bytes(got.data).hex()}")
        c = got.data[1] & 0x0F
        if out_counter is not None and c != (out_counter + 1) % 15:
            fail(f"sample {k}: ObserverOutput counter {c} after {out_counter}")
        out_counter = c
        v = DB.decode_message(M["ObserverOutput"].frame_id, got.data, decode_choices=False)
        statuses.append(int(v["Status"]))
        want_counter = 15 if fault in ("drop_sprung", "bad_crc_sprung") else sprung_counter
        if v["SampleCounter"] != want_counter:
            fail(f"sample {k}: SampleCounter {v['SampleCounter']} != {want_counter}")
        bits = {name: int(v[name]) for name in ("SprungInvalid", "UnsprungInvalid",
                                                 "CurrentInvalid", "SprungE2eError",
                                                 "UnsprungE2eError", "CurrentE2eError",
                                                 "SensorFault")}
        want = {name: 0 for name in bits}
        if fault == "drop_unsprung":
            want["UnsprungInvalid"] = 1
        elif fault == "bad_crc_sprung":
            want.update(SprungInvalid=1, SprungE2eError=1)
        elif fault == "repeat_unsprung":
            want.update(UnsprungInvalid=1, UnsprungE2eError=1)
        elif fault == "drop_sprung":
            want["SprungInvalid"] = 1
        if bits != want:
            fail(f"sample {k} ({fault or 'no fault'}): flags {bits}, want {want}")
        if p.gains_ok:
            # DBC Status: 0 INIT (the core's warm-up), 1 VALID, 2 DEGRADED (input rejected)
            want_status = 2 if fault else (0 if k < warmup else 1)
            if int(v["Status"]) != want_status:
                fail(f"sample {k} ({fault or 'no fault'}): Status {int(v['Status'])}, want {want_status}")
        elif int(v["Status"]) != 4:
            fail(f"sample {k}: built without gains, Status {int(v['Status'])} != CONFIG_FAULT")
    wall = time.monotonic() - t_start
    # the diag frame of the last step follows its output frame
    t_end = time.monotonic() + 0.5
    while time.monotonic() < t_end:
        r = bus.recv(timeout=0.1)
        if r is not None and r.arbitration_id == M["ObserverDiag"].frame_id:
            diag_frames += 1
    bus.shutdown()
    out, err = stop_ecu(p)
    print(out.strip())
    st = json.loads(stats.read_text())
    if st["steps"] != n:
        fail(f"ECU stepped {st['steps']} times for {n} samples")
    if st["frames_rx"] != sent:
        fail(f"ECU received {st['frames_rx']} frames, simulator sent {sent}")
    if st["crc_errors"] != 1 or st["counter_errors"] != 1:
        fail(f"ECU counted crc_errors {st['crc_errors']} counter_errors {st['counter_errors']}, want 1/1")
    if st["rx_drops"] != 0:
        fail(f"ECU dropped {st['rx_drops']} frames in its socket queue")
    if st["deadline_misses"] != 0:
        fail(f"lock-step has no periodic deadline, yet deadline_misses = {st['deadline_misses']}")
    if p.gains_ok and not (statuses.count(1) == n - warmup and statuses.count(2) == 4):
        fail(f"status counts {[statuses.count(i) for i in range(5)]}: want {n - warmup} VALID, 4 DEGRADED")
    if st["partial_samples"] != 4:
        fail(f"{st['partial_samples']} samples without both accelerometer frames, want the 4 faults")
    # the 4 faults fall in the warm-up, before the first VALID output: not input gaps of a running core
    if st["longest_input_gap_steps"] != 0:
        fail(f"longest_input_gap_steps {st['longest_input_gap_steps']}: the faults are before the first VALID, want 0")
    if diag_frames != n // 100:
        fail(f"{diag_frames} ObserverDiag frames for {n} samples, want {n // 100}")
    if "mrobs-ecu: mode=lockstep" not in out or "latency_us p50=" not in out:
        fail("stats summary missing from stdout")
    return {"samples": n, "wall_s": round(wall, 2), "gains_ok": p.gains_ok,
            "statuses": sorted(set(statuses)), "ecu": st}


def realtime_run(ecu: str, outdir: Path) -> dict:
    """1.5 s of real-time mode without inputs: every 1 ms period is either a step (one output
    frame) or a counted deadline miss, so steps + misses must account for the wall time even on
    a loaded, emulated CPU; the outputs flag all inputs invalid and are never VALID."""
    stats = outdir / "ecu_realtime.json"
    # bound before the ECU starts: its first outputs must not be missed
    bus = can.Bus(interface="socketcan", channel="vcan0", fd=True,
                  can_filters=[{"can_id": M["ObserverOutput"].frame_id, "can_mask": 0x7FF}])
    p = start_ecu(ecu, ["--duration-s", "1.5", "--stats-json", str(stats)])
    n = 0
    last = None
    t_end = time.monotonic() + 30.0
    while p.poll() is None and time.monotonic() < t_end:
        r = bus.recv(timeout=0.05)
        if r is not None:
            n += 1
            last = r
    while True:  # frames still queued after the ECU exited
        r = bus.recv(timeout=0.05)
        if r is None:
            break
        n += 1
        last = r
    bus.shutdown()
    out, err = p.communicate(timeout=20)
    print(out.strip())
    if p.returncode != 0:
        fail(f"real-time mode exit code {p.returncode}: {err.strip()}")
    if last is None:
        fail("real-time mode sent no ObserverOutput")
    v = DB.decode_message(M["ObserverOutput"].frame_id, last.data, decode_choices=False)
    if not (v["SprungInvalid"] and v["UnsprungInvalid"] and v["CurrentInvalid"]):
        fail(f"real-time mode without inputs: flags not set: {v}")
    if v["Status"] == 1:
        fail("real-time mode without inputs reported VALID")
    st = json.loads(stats.read_text())
    if n != st["steps"]:
        fail(f"received {n} ObserverOutput frames, the ECU stepped {st['steps']} times")
    # one step per wake-up: a stall's missed periods are counted, not stepped (the samples that
    # arrived meanwhile are run by the next step, in order)
    periods = st["steps"] + st["deadline_misses"]
    if not 1400 <= periods <= 1510:
        fail(f"steps {st['steps']} + deadline misses {st['deadline_misses']} = {periods} in 1.5 s "
             f"(want 1400..1510 periods)")
    return {"outputs": n, "periods": periods, "ecu": st}


def drops_run(ecu: str, outdir: Path, n: int = 3000) -> dict:
    """Kernel receive-queue drops are counted (SO_RXQ_OVFL): the ECU is stopped (SIGSTOP) while n
    frames arrive, so its socket queue overflows; after SIGCONT every frame is either received or
    counted as dropped, exactly. Ends with SIGINT (the other clean-stop signal)."""
    stats = outdir / "ecu_drops.json"
    bus = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    # a small queue (the guest's rmem_default is 4 MiB): ~100 frames fit, the rest must drop
    p = start_ecu(ecu, ["--lockstep", "--rcvbuf", "32768", "--stats-json", str(stats)])
    p.send_signal(signal.SIGSTOP)
    msg = M["DamperCurrentCmd"]
    for i in range(n):
        send(bus, msg, protect(msg, i % 15, {"Current": 0.25}))
    p.send_signal(signal.SIGCONT)
    time.sleep(1.0)
    # the kernel stamps its drop count on each frame it queues: frames after the overflow carry it
    extra = 5
    for i in range(extra):
        send(bus, msg, protect(msg, (n + i) % 15, {"Current": 0.25}))
        time.sleep(0.05)
    bus.shutdown()
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        p.kill()
        fail("mrobs-ecu ignored SIGINT for 20 s")
    print(out.strip())
    if p.returncode != 0:
        fail(f"mrobs-ecu exit code {p.returncode} after SIGINT: {err.strip()}")
    st = json.loads(stats.read_text())
    if st["rx_drops"] == 0:
        fail(f"no drops counted although {n} frames hit a stopped process")
    if st["frames_rx"] + st["rx_drops"] != n + extra:
        fail(f"frames_rx {st['frames_rx']} + rx_drops {st['rx_drops']} != {n + extra} frames sent")
    return {"sent": n + extra, "received": st["frames_rx"], "dropped": st["rx_drops"]}


def interface_errors(ecu: str) -> dict:
    """Missing interface, classic-CAN MTU, interface down: exit 3 with one line naming the fix."""
    def one_line(args, needle):
        r = subprocess.run([ecu, *args], capture_output=True, text=True, timeout=20)
        lines = r.stderr.strip().splitlines()
        if r.returncode != 3 or len(lines) != 1 or needle not in lines[0]:
            fail(f"mrobs-ecu {' '.join(args)}: exit {r.returncode}, stderr {r.stderr.strip()!r}; "
                 f"want 3 and one line with {needle!r}")
        return lines[0]
    out = {"missing": one_line(["--can", "vcan9"], "'vcan9' not found")}
    subprocess.run(["ip", "link", "add", "dev", "vcan16", "type", "vcan"], check=True)
    try:
        out["down"] = one_line(["--can", "vcan16"], "is down")
        # vcan's default MTU is 72 (CAN FD) on this kernel: make it a classic-only interface
        subprocess.run(["ip", "link", "set", "vcan16", "mtu", "16"], check=True)
        subprocess.run(["ip", "link", "set", "vcan16", "up"], check=True)
        out["mtu16"] = one_line(["--can", "vcan16"], "has MTU 16, not 72")
    finally:
        subprocess.run(["ip", "link", "del", "dev", "vcan16"], check=False)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ecu", required=True)
    ap.add_argument("--samples", type=int, default=0,
                    help="lock-step samples (default: the core's warm-up + 100)")
    ap.add_argument("--out", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.samples <= 0:
        a.samples = core_warmup_samples() + 100
    res = {"lockstep": lockstep_run(a.ecu, a.samples, a.out), "realtime": realtime_run(a.ecu, a.out),
           "drops": drops_run(a.ecu, a.out), "interface_errors": interface_errors(a.ecu)}
    (a.out / "vcan_ecu_check.json").write_text(json.dumps(res, indent=2) + "\n")
    print("vcan_ecu_check: " + json.dumps(res))
    print("vcan_ecu_check: PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
