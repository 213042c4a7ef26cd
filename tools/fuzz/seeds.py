"""Seed inputs of the libFuzzer targets (test/fuzz/README.md), written from the input formats the
targets document in their headers. `mrobs_fuzz.py --seed` writes them into a corpus folder; the
committed corpora started from these and grew by `mrobs_fuzz.py --merge`.
Standard library only."""
from __future__ import annotations

import math
import struct

def _f(x: float) -> bytes:
    return struct.pack("<f", x)


def _u(x: int) -> bytes:
    return struct.pack("<I", x & 0xFFFFFFFF)


def observer_step() -> dict[str, bytes]:
    s: dict[str, bytes] = {}
    # scaled records (tag bit 0), 64 steps each: a 2 Hz-like sine of the relative acceleration
    recs = b""
    for k in range(80):                                       # 5120 steps: past a 3000-step warm-up
        a = int(8000 * math.sin(2 * math.pi * k / 16))
        recs += bytes([1 | (63 << 2)]) + struct.pack("<hhhhB", a, -a // 3, 9000, 0, 0)
    s["sine_past_warmup"] = b"\x00" + recs
    s["sine_robust"] = b"\x03" + recs[: 40 * 10]
    # raw bit patterns: NaN, Inf, -0, denormal, huge, flags off, measured current
    pats = [float("nan"), float("inf"), -float("inf"), -0.0, 1e-45, 3.4e38, 155.9, -156.1, 0.5]
    raw = b""
    for i, p in enumerate(pats):
        raw += bytes([(i % 2) << 1]) + _f(p) + _f(-p if p == p else 0.0) + _f(0.3) + _f(p) + _u(0xF)
    s["raw_specials"] = b"\x00" + raw
    # all rejected for > invalid_after_samples (50) steps, then clean data: INVALID, REINIT
    bad = bytes([1 | (60 << 2)]) + struct.pack("<hhhhB", 0, 0, 0, 0, 7)
    good = bytes([1 | (20 << 2)]) + struct.pack("<hhhhB", 100, 50, 4000, 0, 0)
    s["invalid_then_reinit"] = b"\x00" + good + bad + good + bad + bad + good
    s["meas_current"] = b"\x00" + bytes([1 | (30 << 2)]) + struct.pack("<hhhhB", 300, -200, 20000, 15000, 0x08)
    s["corrupt_table"] = bytes([0x1C, 17, 0x40]) + _f(1.0) * 4 + _u(7)
    return s


def gain_table() -> dict[str, bytes]:
    """Mode byte + blob (test/fuzz/fuzz_gain_table.c). XOR-mode seeds are short patterns on
    gains/default, so they do not depend on the table layout."""
    s: dict[str, bytes] = {}
    s["default_as_is"] = b"\x01"                              # XOR nothing: the default table
    s["default_via_loader"] = b"\x05"
    for off in (24, 60, 72, 100, 150, 200):                   # one float field nudged, CRC fixed
        s[f"nudge_{off}_crc_fixed"] = b"\x03" + bytes(off) + b"\x01\x00\x80"
    s["schema_wrong"] = b"\x01\x02"
    s["form_wrong"] = b"\x01" + bytes(4) + b"\x03"
    s["crc_wrong"] = b"\x01" + bytes(30) + b"\x10"
    s["truncated"] = b"\x04" + bytes(100)
    s["oversized"] = b"\x04" + bytes(400)
    s["empty"] = b"\x00"
    return s


def replay_csv() -> dict[str, bytes]:
    s: dict[str, bytes] = {}
    hdr = "t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A"

    def rows(n: int, t0: float = 0.0, extra=lambda k: "") -> str:
        out = []
        for k in range(n):
            a = 2.0 * math.sin(2 * math.pi * 2.0 * k / 1000)
            out.append(f"{t0 + k / 1000:.3f},{a:.5f},{-a / 4:.5f},{0.5 if k > n // 2 else 0.0}{extra(k)}")
        return "\n".join(out) + "\n"

    s["basic"] = b"\x00" + (hdr + "\n" + rows(40)).encode()
    s["cmd_applied_crlf"] = b"\x01" + (hdr + "\r\n" + rows(20).replace("\n", "\r\n")).encode()
    s["meas_column_reordered"] = b"\x00" + (
        "current_meas_A, current_cmd_A ,t_s,accel_unsprung_mps2,accel_sprung_mps2,notes\n"
        + "".join(f"0.1,0.2,{k / 1000:.3f},0.5,-1.25,x{k}\n" for k in range(12))).encode()
    s["nan_rows_trailing_blank"] = b"\x00" + (
        hdr + "\n0.000,1,2,0.1\n0.001,nan,NaN,nan\n0.002,inf,-inf,0.2\n0.003,1e9,2,0.3\n\n\n").encode()
    s["irregular_dt"] = b"\x00" + (hdr + "\n0.000,1,2,0.1\n0.0015,1,2,0.1\n").encode()
    s["missing_column"] = b"\x00" + b"t_s,accel_sprung_mps2,current_cmd_A\n0,1,2\n"
    s["blank_inside"] = b"\x00" + (hdr + "\n0.000,1,2,0.1\n\n0.001,1,2,0.1\n").encode()
    s["not_a_number"] = b"\x00" + (hdr + "\n0.000,1,2,0.1\n0.001,1,2x,0.1\n").encode()
    s["hex_and_exp"] = b"\x00" + (hdr + "\n0x0p+0,1e-3,-2E-2,0.25\n1e-3,0x1p-1,0,0.25\n").encode()
    return s


def can_rx() -> dict[str, bytes]:
    s: dict[str, bytes] = {}
    cfg_default = bytes(16)                                   # all 0: every field out of range -> defaults
    near_wrap = _u(0xFFFFFF00 - 3_000_000)
    clean = b"".join(bytes([3 | (63 << 2)]) + struct.pack("<hhH", 400 + 50 * k, -900 + 30 * k, 5000)
                     for k in range(60))                      # 60 * 64 clean cycles: past a 3000-step warm-up
    s["clean_past_warmup_wrap"] = cfg_default + near_wrap + b"\x00" + clean
    # frames on wrong ids, wrong lengths, repeated/jumped counters, CRC flips, unknown ids, timeouts
    ops = b""
    ops += bytes([3 | (10 << 2)]) + struct.pack("<hhH", 100, 100, 100)
    ops += bytes([1 | 0x04]) + bytes([0]) + struct.pack("<H", 1234) + bytes([0x00]) + bytes([5])   # wrong id
    ops += bytes([1 | 0x08]) + bytes([1]) + struct.pack("<H", 1234) + bytes([0x80]) + bytes([5])   # wrong len
    ops += bytes([1 | 0x10]) + bytes([2]) + struct.pack("<H", 1234) + bytes([0x0F]) + bytes([5])   # counter 15
    ops += bytes([1 | 0x20]) + bytes([0]) + struct.pack("<H", 1234) + bytes([0x06]) + bytes([5])   # CRC flip
    ops += bytes([2, 100])
    ops += bytes([0]) + bytes([4]) + bytes([32]) + bytes(range(32)) + bytes([3])                   # diag id
    ops += bytes([0 | 0x04]) + bytes([7]) + struct.pack("<H", 0x123) + bytes([15]) + bytes(64) + bytes([1])
    ops += bytes([0]) + bytes([0]) + bytes([200]) + bytes(64) + bytes([1])                          # len 200
    ops += bytes([2, 255, 2, 255])                                                                 # timeouts
    ops += bytes([1]) + bytes([0]) + struct.pack("<H", 0x7FFF) + bytes([0x10]) + bytes([5])       # saturated
    ops += bytes([1]) + bytes([1]) + struct.pack("<H", 3) + bytes([0x20]) + bytes([5])            # FAULT status
    ops += bytes([2, 100])
    s["faults"] = struct.pack("<IIII", 1500, 0, 16, 3) + _u(0) + b"\x00" + ops
    s["null_cfg"] = cfg_default + _u(12345) + b"\x01" + ops
    s["config_fault"] = cfg_default + _u(0) + b"\x02\x07" + ops[:40]
    return s


def repro_can_valid_with_current_invalid(clean_cycles: int = 64 * 60) -> bytes:
    """Regression input of test/fuzz/README.md's can_rx finding: clean 1 ms cycles past the
    warm-up, then the accelerometers go on alone, so the current command times out (10 ms) in a
    step whose core still ran on the command in effect: the output must not be VALID."""
    out = bytes(16) + _u(1_000_000) + b"\x00"
    for k in range(clean_cycles // 64):
        out += bytes([3 | (63 << 2)]) + struct.pack("<hhH", 300 + 20 * k, -500, 5000)
    for _ in range(14):                                       # accel frames only, 1 ms apart
        out += bytes([1, 0]) + struct.pack("<H", 250) + b"\x00\x00"
        out += bytes([1, 1]) + struct.pack("<H", 0xFFF0) + b"\x00\x00"
        out += bytes([2, 100])                                # step after 1000 us
    return out


def all_seeds() -> dict[str, dict[str, bytes]]:
    return {"can_rx": can_rx(), "gain_table": gain_table(), "replay_csv": replay_csv(),
            "observer_step": observer_step()}
