"""tools/demo/candump_to_csv.py on synthetic candump -l logs (no CAN needed): frames encoded with
cantools from the DBC and protected with crccheck's CRC-8 SAE J1850 (independent of the
converter's own CRC code), then decoded back: values, the counter time base with gaps, the
timestamp time base, held current, sensor faults, and one-line errors naming the log line."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import cantools
import pytest
from crccheck.crc import Crc8SaeJ1850

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parents[2]
DBC = SOURCE / "firmware" / "can" / "mrobs.dbc"
sys.path.insert(0, str(HERE.parent))
import candump_to_csv as c2c  # noqa: E402

DB = cantools.database.load_file(str(DBC))


def frame(name: str, counter: int, **sig) -> str:
    m = DB.get_message_by_name(name)
    vals = {s.name: 0 for s in m.signals}
    vals.update(sig, Counter=counter, CRC=0)
    data = bytearray(m.encode(vals, scaling=True, strict=True))
    did = int(m.dbc.attributes["MrobsE2EDataID"].value)
    data[0] = Crc8SaeJ1850.calc(bytes([did & 0xFF, did >> 8]) + bytes(data[1:]))
    return f"{m.frame_id:03X}##1{bytes(data).hex().upper()}"


def log(tmp_path: Path, samples, extra=()) -> Path:
    """samples: (t, counter, a_s, a_u, cmd or None, sprung_status)."""
    lines = []
    for t, ctr, a_s, a_u, cmd, st in samples:
        if cmd is not None:
            lines.append(f"({t:.6f}) vcan0 {frame('DamperCurrentCmd', ctr, Current=cmd)}")
        lines.append(f"({t + 1e-5:.6f}) vcan0 {frame('AccelSprung', ctr, Accel=a_s, SensorStatus=st)}")
        lines.append(f"({t + 2e-5:.6f}) vcan0 {frame('AccelUnsprung', ctr, Accel=a_u)}")
        lines.append(f"({t + 5e-5:.6f}) vcan0 110##10000000000000000")  # ObserverOutput: ignored
    lines += list(extra)
    p = tmp_path / "candump-test.log"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_values_counter_gaps_and_held_current(tmp_path):
    # counters 13, 14, 0 (wrap), then 2 (sample with counter 1 lost): t = 0, 1, 2, 4 ms
    s = [(100.0, 13, 1.234, -20.5, 0.5, 0), (100.003, 14, -0.002, 0.01, None, 0),
         (100.004, 0, 65.0, 300.0, 1.25, 0), (100.010, 2, 0.0, -300.0, None, 0)]
    rows = c2c.convert(log(tmp_path, s), DBC)
    # the lost sample (t = 3 ms) is a row of NaN accelerations: an invalid sample, never a time gap
    assert [r[0] for r in rows] == pytest.approx([0.0, 0.001, 0.002, 0.003, 0.004], abs=1e-12)
    assert math.isnan(rows[3][1]) and math.isnan(rows[3][2])
    rows = rows[:3] + rows[4:]
    assert [r[1] for r in rows] == pytest.approx([1.234, -0.002, 65.0, 0.0], abs=1e-9)
    assert [r[2] for r in rows] == pytest.approx([-20.5, 0.01, 300.0, -300.0], abs=1e-9)
    assert [r[3] for r in rows] == pytest.approx([0.5, 0.5, 1.25, 1.25], abs=1e-9)  # held between commands
    ts = c2c.convert(log(tmp_path, s), DBC, time_base="timestamp")
    assert [r[0] for r in ts] == pytest.approx([0.0, 0.003, 0.004, 0.010], abs=1e-9)


def test_sensor_fault_gives_nan(tmp_path):
    rows = c2c.convert(log(tmp_path, [(1.0, 0, 2.0, 3.0, 0.0, 2), (1.001, 1, 2.0, 3.0, None, 0)]), DBC)
    assert math.isnan(rows[0][1]) and rows[0][2] == pytest.approx(3.0)
    assert rows[1][1] == pytest.approx(2.0)


def test_bad_crc_is_an_error_naming_the_line_or_skipped(tmp_path):
    s = [(1.0, 0, 1.0, 1.0, 0.0, 0), (1.001, 1, 1.0, 1.0, None, 0), (1.002, 2, 1.0, 1.0, None, 0)]
    p = log(tmp_path, s)
    lines = p.read_text().splitlines()
    bad = lines[5]  # sample 1's AccelUnsprung (line 6 of the file)
    assert " 101##" in bad
    flipped = bad[:-1] + ("0" if bad[-1] != "0" else "1")
    lines[5] = flipped
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(c2c.ConvertError, match=r"candump-test\.log:6: AccelUnsprung frame E2E CRC"):
        c2c.convert(p, DBC)
    warned = []
    rows = c2c.convert(p, DBC, skip_bad=True, warn=warned.append)
    assert len(rows) == 3 and "1 of 7 input frames" in warned[0]  # 3 + 2 + 2 mrobs input frames
    assert [r[0] for r in rows] == pytest.approx([0.0, 0.001, 0.002])  # sample 1 incomplete: NaN row
    assert math.isnan(rows[1][1]) and math.isnan(rows[1][2])


def test_cli_one_line_errors(tmp_path):
    junk = tmp_path / "junk.log"
    junk.write_text("this is not candump\n")
    for args, want in (([str(tmp_path / "none.log")], "no such file"), ([str(junk)], "junk.log")):
        p = subprocess.run([sys.executable, str(HERE.parent / "candump_to_csv.py"), *args],
                           capture_output=True, text=True)
        assert p.returncode == 2
        assert len(p.stderr.strip().splitlines()) == 1 and want in p.stderr, p.stderr


def test_cli_writes_the_replay_csv(tmp_path):
    src = log(tmp_path, [(5.0, 3, 0.5, -0.5, 0.75, 0), (5.001, 4, 0.25, -0.25, None, 0)])
    out = tmp_path / "replay.csv"
    p = subprocess.run([sys.executable, str(HERE.parent / "candump_to_csv.py"), str(src), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert out.read_text().splitlines() == ["t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A",
                                            "0.000000,0.5,-0.5,0.75", "0.001000,0.25,-0.25,0.75"]
