#!/usr/bin/env python3
"""Convert a `candump -l` log of the mrobs bus into the replay CSV (t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A).

  candump_to_csv.py LOG [--dbc firmware/can/mrobs.dbc] [--out FILE] [--skip-bad] [--time-base counter|timestamp]

Frames are read with python-can's CanutilsLogReader and decoded with cantools from the DBC (the
single source of truth of the frame layout). Every AccelSprung / AccelUnsprung / DamperCurrentCmd
frame is E2E-checked first: CRC-8 SAE J1850 (poly 0x1D, init/xorout 0xFF) over the DataID (low,
high byte, the DBC's MrobsE2EDataID attribute) and bytes 1..n-1, and the alive counter (0..14).
A frame that fails is an error naming the log line, unless --skip-bad (then it is dropped and
counted on stderr).

One CSV row per sample: a sample is the pair of accelerometer frames carrying the same alive
counter (sprung and unsprung are sampled together); the current command is the latest one
received before the pair completed (held, as the ECU holds it: the command for [t_k, t_k+1)).
t_s: with --time-base counter (default) the nominal 1 ms cycle of the DBC (GenMsgCycleTime),
advanced by the counter step so that lost samples leave gaps; this is right for lock-step logs,
whose wall-clock stamps are not simulated time. --time-base timestamp uses the later
accelerometer frame's candump timestamp minus the first one's. A sample whose accelerometer
reported SensorStatus other than OK (or the saturation raw codes) gets "nan" for that value, so
that a replay drives the observer's bad-input path as the ECU would.
Exit: 0, or 2 with a one-line reason (file:line) on stderr.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_DBC = ROOT / "firmware" / "can" / "mrobs.dbc"
NAMES = ("AccelSprung", "AccelUnsprung", "DamperCurrentCmd")


class ConvertError(Exception):
    pass


def crc8_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, not reflected, xorout 0xFF (check("123456789") = 0x4B)."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def e2e_crc(data_id: int, payload: bytes) -> int:
    return crc8_j1850(bytes([data_id & 0xFF, (data_id >> 8) & 0xFF]) + bytes(payload[1:]))


def load_dbc(path: Path):
    import cantools

    try:
        db = cantools.database.load_file(str(path))
    except Exception as e:  # cantools raises several types
        raise ConvertError(f"{path}: cannot load DBC ({e})") from None
    msgs = {}
    for n in NAMES:
        try:
            m = db.get_message_by_name(n)
        except KeyError:
            raise ConvertError(f"{path}: DBC has no message {n}") from None
        attrs = m.dbc.attributes if m.dbc else {}
        if "MrobsE2EDataID" not in attrs:
            raise ConvertError(f"{path}: message {n} has no MrobsE2EDataID attribute")
        msgs[m.frame_id] = (n, m, int(attrs["MrobsE2EDataID"].value))
    cycle = db.get_message_by_name("AccelSprung").cycle_time or 1
    return db, msgs, cycle / 1000.0


def read_frames(log: Path):
    """(line number, timestamp s, arbitration id, data bytes) of every data frame in the log."""
    import can

    # CanutilsLogReader does not report line numbers; the reader skips empty lines only, so count
    # the non-empty lines alongside.
    lines = [i + 1 for i, ln in enumerate(log.read_text().splitlines()) if ln.strip()]
    try:
        for idx, msg in enumerate(can.CanutilsLogReader(str(log))):
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            yield (lines[idx] if idx < len(lines) else idx + 1), msg.timestamp, msg.arbitration_id, bytes(msg.data)
    except (ValueError, IndexError) as e:
        raise ConvertError(f"{log}: not a candump -l log ({e})") from None


def convert(log: Path, dbc: Path = DEFAULT_DBC, skip_bad: bool = False, time_base: str = "counter",
            warn=lambda s: print(s, file=sys.stderr)) -> list[tuple[float, float, float, float]]:
    if not log.exists():
        raise ConvertError(f"{log}: no such file")
    _, msgs, cycle_s = load_dbc(dbc)
    rows: list[tuple[float, float, float, float]] = []
    pending: dict[int, dict] = {}      # counter -> {"s": value, "u": value, "ts": latest timestamp}
    cmd = math.nan
    k = -1
    last_ctr = None
    t0 = None
    bad = 0
    n_frames = 0
    for line, ts, fid, data in read_frames(log):
        if fid not in msgs:
            continue
        name, m, data_id = msgs[fid]
        n_frames += 1
        why = None
        if len(data) != m.length:
            why = f"length {len(data)}, DBC says {m.length}"
        elif e2e_crc(data_id, data) != data[0]:
            why = f"E2E CRC 0x{data[0]:02X}, computed 0x{e2e_crc(data_id, data):02X}"
        elif (data[1] & 0x0F) == 15:
            why = "alive counter 15 (invalid)"
        if why:
            if not skip_bad:
                raise ConvertError(f"{log}:{line}: {name} frame {why}")
            bad += 1
            continue
        sig = m.decode(data, decode_choices=False)
        ctr = data[1] & 0x0F
        if name == "DamperCurrentCmd":
            cmd = float(sig["Current"])
            continue
        raw = int.from_bytes(data[2:4], "little", signed=True)
        ok = int(sig["SensorStatus"]) == 0 and raw not in (-32768, 32767)
        val = float(sig["Accel"]) if ok else math.nan
        p = pending.setdefault(ctr, {})
        p["s" if name == "AccelSprung" else "u"] = val
        p["ts"] = ts
        if "s" in p and "u" in p:
            del pending[ctr]
            # stale half-samples of other counters are older than this pair: drop them
            pending.clear()
            if last_ctr is None:
                k = 0
                t0 = ts
            else:
                k += (ctr - last_ctr) % 15 or 15
            last_ctr = ctr
            t = k * cycle_s if time_base == "counter" else ts - t0
            if time_base == "counter" and rows:
                # lost samples become rows of NaN (invalid samples for the core), never a time gap
                k_prev = round(rows[-1][0] / cycle_s)
                for j in range(k_prev + 1, k):
                    rows.append((j * cycle_s, math.nan, math.nan, cmd))
            rows.append((t, p["s"], p["u"], cmd))
    if bad:
        warn(f"candump_to_csv: {log}: {bad} of {n_frames} input frames failed the E2E check and were dropped")
    if not rows:
        raise ConvertError(f"{log}: no complete AccelSprung+AccelUnsprung sample in {n_frames} mrobs frames")
    return rows


def write_csv(rows, out) -> None:
    out.write("t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A\n")
    for t, s, u, c in rows:
        out.write(f"{t:.6f},{s:.6g},{u:.6g},{c:.6g}\n")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="candump_to_csv.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 2)[2])
    ap.add_argument("log", help="candump -l log file")
    ap.add_argument("--dbc", default=str(DEFAULT_DBC), help="DBC (default firmware/can/mrobs.dbc)")
    ap.add_argument("--out", help="CSV output (default stdout)")
    ap.add_argument("--skip-bad", action="store_true", help="drop frames failing the E2E check instead of failing")
    ap.add_argument("--time-base", choices=["counter", "timestamp"], default="counter")
    a = ap.parse_args(argv)
    try:
        rows = convert(Path(a.log), Path(a.dbc), a.skip_bad, a.time_base)
    except ConvertError as e:
        print(f"candump_to_csv: error: {e}", file=sys.stderr)
        return 2
    if a.out:
        with open(a.out, "w") as f:
            write_csv(rows, f)
    else:
        write_csv(rows, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
