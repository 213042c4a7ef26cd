"""The DBC's bus load and design choices, checked against independent references:

- the classic-CAN worst-case frame length of busload.py against the published values of
  Davis et al. 2007 (55 + 10 n bits for 11-bit identifiers, n = 0..8);
- its worst-case dynamic stuff-bit counts against a bit-level encoder written here (real CRC-15 for
  classic frames, exhaustively over all 2048 identifiers for n = 0; random frames otherwise;
  random bits for CAN FD), which must never need more stuff bits than the formula allows;
- the total load from the DBC below 50 % (busload.py exits 0 and says so);
- the signal ranges and resolutions stated in the DBC comments (unsprung +-30 g, ...);
- gen_can.py refusing a DBC whose E2E layout is broken, with a one-line reason.
"""
from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

SRC = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SRC / "build" / "host-release"))
DBC = SRC / "firmware" / "can" / "mrobs.dbc"
sys.path.insert(0, str(SRC / "firmware" / "can"))
sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import busload  # noqa: E402

G = 9.80665


def stuff_count(bits: list[int]) -> int:
    """Stuff bits a CAN transmitter inserts into `bits` (after 5 equal bits, the complement;
    the inserted bit starts the next run)."""
    count, run, last = 0, 0, None
    for b in bits:
        if b == last:
            run += 1
        else:
            run, last = 1, b
        if run == 5:
            count += 1
            last, run = 1 - b, 1
    return count


def crc15(bits: list[int]) -> list[int]:
    crc = 0
    for b in bits:
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return [(crc >> (14 - i)) & 1 for i in range(15)]


def to_bits(value: int, n: int) -> list[int]:
    return [(value >> (n - 1 - i)) & 1 for i in range(n)]


def classic_frame_bits(ident: int, data: bytes) -> list[int]:
    head = [0] + to_bits(ident, 11) + [0, 0, 0] + to_bits(len(data), 4)
    for byte in data:
        head += to_bits(byte, 8)
    return head + crc15(head)


def test_classic_formula_matches_davis_2007():
    for n in range(9):
        assert busload.classic_bits_worst(n) == 55 + 10 * n


def test_classic_stuffing_never_exceeds_the_bound():
    # exhaustive over the identifier for an empty frame: the CRC is real, so is the worst case
    worst0 = max(stuff_count(classic_frame_bits(i, b"")) for i in range(2048))
    assert worst0 <= (34 - 1) // 4
    rng = random.Random(7)
    for n in range(1, 9):
        bound = (34 + 8 * n - 1) // 4
        for _ in range(3000):
            data = bytes(rng.choice([0x00, 0xFF, 0x0F, 0xF0, rng.randrange(256)]) for _ in range(n))
            assert stuff_count(classic_frame_bits(rng.randrange(2048), data)) <= bound


def test_fd_stuffing_never_exceeds_the_bound():
    rng = random.Random(11)
    for n in (0, 4, 8, 12, 16, 32, 64):
        dlc = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64].index(n)
        bound = (22 + 8 * n - 1) // 4
        nominal, data_bits = busload.fd_bits_worst(n)
        crc_field = (4 + 17 + 6) if n <= 16 else (4 + 21 + 7)
        assert nominal + data_bits == 17 + 5 + 8 * n + bound + crc_field + 13
        for _ in range(2000):
            bits = [0] + to_bits(rng.randrange(2048), 11) + [0, 0, 1, 0, 1, 0] + to_bits(dlc, 4)
            for _ in range(n):
                bits += to_bits(rng.choice([0x00, 0xFF, 0x0F, 0xF0, rng.randrange(256)]), 8)
            assert len(bits) == 22 + 8 * n
            assert stuff_count(bits) <= bound


def test_total_load_below_half_of_the_bus(tmp_path):
    out = tmp_path / "load.json"
    r = subprocess.run([sys.executable, str(SRC / "firmware" / "can" / "busload.py"),
                        "--dbc", str(DBC), "--limit", "50", "--json", str(out)],
                       capture_output=True, text=True)
    print(r.stdout)
    assert r.returncode == 0, r.stderr
    t = json.loads(out.read_text())
    assert 0 < t["total_percent"] < 50.0
    # classic CAN at the same nominal rate could not carry this traffic under 50 %: why FD
    assert t["classic_equivalent_percent"] > 50.0
    # hand check of one row: a 4-byte FD frame = 34 nominal bits at 2 us + 73 data bits at 0.5 us
    row = next(m for m in t["messages"] if m["name"] == "AccelSprung")
    assert row["frame_us"] == pytest.approx(34 * 2.0 + 73 * 0.5)
    assert "total worst-case load" in r.stdout


def test_dbc_rates_ranges_and_resolution():
    db = cantools.database.load_file(str(DBC))
    by = {m.name: m for m in db.messages}
    assert len({m.frame_id for m in db.messages}) == len(db.messages)
    for name in ("AccelSprung", "AccelUnsprung", "DamperCurrentCmd", "ObserverOutput"):
        assert by[name].cycle_time == 1
    assert 10 <= 1000 / by["ObserverDiag"].cycle_time <= 100
    # the input frames outrank the output frame, diagnostics come last
    assert by["AccelSprung"].frame_id < by["ObserverOutput"].frame_id < by["ObserverDiag"].frame_id
    au = by["AccelUnsprung"].get_signal_by_name("Accel")
    assert au.minimum <= -30 * G and au.maximum >= 30 * G  # pothole impacts
    assert au.scale <= 0.01
    sp = by["AccelSprung"].get_signal_by_name("Accel")
    assert sp.minimum <= -6 * G and sp.maximum >= 6 * G
    # quantisation noise (LSB / sqrt 12) well below a 0.02 m/s^2 RMS MEMS noise floor
    for s in (au, sp):
        assert s.scale / 12 ** 0.5 <= 0.2 * 0.02
    v = by["ObserverOutput"].get_signal_by_name("RelVelocity")
    assert v.scale <= 1e-4 and v.maximum >= 3.0
    i = by["DamperCurrentCmd"].get_signal_by_name("Current")
    assert i.minimum == 0 and i.maximum >= 5.0


def test_gen_can_rejects_broken_e2e_layout(tmp_path):
    text = DBC.read_text().replace(" SG_ Counter : 8|4@1+ (1,0) [0|14] \"\" MROBS_ECU\n"
                                   " SG_ SensorStatus : 12|2@1+",
                                   " SG_ Counter : 12|4@1+ (1,0) [0|14] \"\" MROBS_ECU\n"
                                   " SG_ SensorStatus : 8|2@1+", 1)
    assert text != DBC.read_text()
    bad = tmp_path / "bad.dbc"
    bad.write_text(text)
    r = subprocess.run([sys.executable, str(SRC / "firmware" / "can" / "gen_can.py"), "--dbc",
                        str(bad), "--out-dir", str(tmp_path / "gen")], capture_output=True, text=True)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "AccelSprung" in lines[0] and "Counter" in lines[0], r.stderr
