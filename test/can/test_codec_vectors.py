"""Codec vectors: the C encoder (cantools-generated pack/encode + the E2E layer) against cantools'
Python encoder + crccheck's CRC-8 SAE J1850, for the same physical values, every DBC message.

The C side runs as test/can/mrobs_can_vector_tool (built in MROBS_BUILD_DIR); see its header for
the line protocol.
"""
from __future__ import annotations

import os
import random
import subprocess
from pathlib import Path

import cantools
import pytest
from cantools.database.can.c_source import camel_to_snake_case
from crccheck.crc import Crc8SaeJ1850

SRC = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SRC / "build" / "host-release"))
DBC = SRC / "firmware" / "can" / "mrobs.dbc"
TOOL = BUILD / "test" / "can" / "mrobs_can_vector_tool"

DB = cantools.database.load_file(str(DBC))
E2E_SIGNALS = ("CRC", "Counter")


def data_id(msg) -> int:
    return int(msg.dbc.attributes["MrobsE2EDataID"].value)


def py_frame(msg, counter: int, values: dict[str, float]) -> bytes:
    """cantools encoding + E2E CRC computed with crccheck (independent of the C code)."""
    raw = bytearray(DB.encode_message(msg.frame_id, {"CRC": 0, "Counter": counter, **values},
                                      scaling=True, strict=True))
    did = data_id(msg)
    raw[0] = Crc8SaeJ1850.calc(bytes([did & 0xFF, did >> 8]) + bytes(raw[1:]))
    return bytes(raw)


class Tool:
    def __init__(self) -> None:
        if not TOOL.exists():
            pytest.fail(f"{TOOL} not built (cmake --build {BUILD} --target mrobs_can_vector_tool)")
        self.p = subprocess.Popen([str(TOOL)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  text=True, bufsize=1)

    def ask(self, line: str) -> str:
        assert self.p.stdin and self.p.stdout
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        out = self.p.stdout.readline().strip()
        assert not out.startswith("ERR"), f"tool: {out} (for: {line})"
        return out

    def close(self) -> None:
        if self.p.stdin:
            self.p.stdin.close()
        self.p.wait(timeout=10)


@pytest.fixture(scope="module")
def tool():
    t = Tool()
    yield t
    t.close()


def data_signals(msg):
    return [s for s in msg.signals if s.name not in E2E_SIGNALS]


def is_tie(sig, value: float) -> bool:
    """value/scale lands exactly on k + 0.5 in double arithmetic (both encoders compute this)."""
    r = (value - sig.offset) / sig.scale
    return (r - int(r)) in (0.5, -0.5)


def value_sets(msg, rng: random.Random, n: int):
    sigs = data_signals(msg)
    # edges: all minimum, all maximum, all zero (if in range)
    yield {s.name: float(s.minimum) for s in sigs}
    yield {s.name: float(s.maximum) for s in sigs}
    yield {s.name: (0.0 if s.minimum <= 0.0 <= s.maximum else float(s.minimum)) for s in sigs}
    for _ in range(n):
        vals = {}
        for s in sigs:
            if s.scale == 1 and s.offset == 0:
                vals[s.name] = float(rng.randint(int(s.minimum), int(s.maximum)))
            else:
                # values off the LSB grid exercise rounding (truncation would differ here)
                v = rng.uniform(float(s.minimum), float(s.maximum))
                vals[s.name] = v
        yield vals


def c_line(msg, counter: int, vals: dict[str, float]) -> str:
    cname = camel_to_snake_case(msg.name)
    fields = " ".join(f"{camel_to_snake_case(k)}={v!r}" for k, v in vals.items())
    return f"E {cname} {counter} {fields}"


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_c_encoder_equals_cantools(tool, msg):
    rng = random.Random(0x5EED ^ msg.frame_id)
    checked = ties = 0
    for vals in value_sets(msg, rng, 300):
        counter = rng.randrange(15)
        want = py_frame(msg, counter, vals)
        got = bytes.fromhex(tool.ask(c_line(msg, counter, vals)))
        if any(is_tie(s, vals[s.name]) for s in data_signals(msg)):
            ties += 1  # exact half-LSB: see test_rounding_ties
            continue
        assert got == want, f"{msg.name} {vals} counter {counter}: C {got.hex()} != py {want.hex()}"
        checked += 1
    assert checked >= 300


def test_rounding_ties_are_the_only_difference(tool):
    """cantools' Python encoder uses round() (half to even); the generated C uses round() from
    libm (half away from zero). They can differ by 1 LSB only on an exact tie, which a sensor
    value practically never is; checked here so the difference is known, not hidden."""
    msg = DB.get_message_by_name("DamperCurrentCmd")
    sig = msg.get_signal_by_name("Current")
    # 0.00025 A / 0.0001 = 2.5 exactly in double? find ties that really are ties in double
    ties = [k * 0.0001 + 0.00005 for k in range(1, 2000)]
    ties = [v for v in ties if is_tie(sig, v)]
    assert ties, "no exact ties found: the check below would be vacuous"
    for v in ties[:50]:
        r = v / sig.scale
        want = py_frame(msg, 0, {"Current": v})
        got = bytes.fromhex(tool.ask(c_line(msg, 0, {"Current": v})))
        py_raw = int.from_bytes(want[2:4], "little")
        c_raw = int.from_bytes(got[2:4], "little")
        assert py_raw == round(r)                       # half to even
        assert c_raw == int(r + 0.5)                     # half away from zero (r > 0)
        assert abs(py_raw - c_raw) <= 1


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_c_decoder_equals_cantools(tool, msg):
    rng = random.Random(0xDEC0 ^ msg.frame_id)
    for vals in value_sets(msg, rng, 100):
        frame = py_frame(msg, rng.randrange(15), vals)
        out = tool.ask(f"D {camel_to_snake_case(msg.name)} {frame.hex()}").split()
        assert out[0] == "INITIAL", f"{msg.name}: E2E check of a crccheck-protected frame: {out[0]}"
        c_vals = dict(kv.split("=") for kv in out[1:])
        py_vals = DB.decode_message(msg.frame_id, frame, decode_choices=False, scaling=True)
        for s in data_signals(msg):
            assert float(c_vals[camel_to_snake_case(s.name)]) == pytest.approx(
                float(py_vals[s.name]), rel=1e-15, abs=1e-15), (msg.name, s.name)


def test_e2e_crc_equals_crccheck(tool):
    rng = random.Random(1234)
    for _ in range(500):
        n = rng.choice([2, 3, 4, 8, 12, 16, 32, 48, 64])
        data = bytes(rng.randrange(256) for _ in range(n))
        did = rng.randrange(65536)
        want = Crc8SaeJ1850.calc(bytes([did & 0xFF, did >> 8]) + data[1:])
        assert int(tool.ask(f"C {did} {data.hex()}"), 16) == want


def test_corrupted_frames_are_rejected(tool):
    """Every single-bit flip of a protected frame fails the C receiver's check (CRC-8 detects all
    1-bit errors); a frame protected with another message's data ID fails too."""
    msg = DB.get_message_by_name("AccelUnsprung")
    frame = py_frame(msg, 3, {"SensorStatus": 0, "Accel": -123.45})
    for bit in range(8 * len(frame)):
        bad = bytearray(frame)
        bad[bit // 8] ^= 1 << (bit % 8)
        status = tool.ask(f"D accel_unsprung {bytes(bad).hex()}").split()[0]
        assert status in ("BAD_CRC", "BAD_COUNTER"), (bit, status)
    other = DB.get_message_by_name("AccelSprung")
    raw = bytearray(frame)
    raw[0] = Crc8SaeJ1850.calc(bytes([data_id(other) & 0xFF, data_id(other) >> 8]) + bytes(raw[1:]))
    assert tool.ask(f"D accel_unsprung {bytes(raw).hex()}").split()[0] == "BAD_CRC"
