"""tools/mrobs replay: round trip against the golden core outputs and the bad-input cases.

Runs tools/replay/mrobs_replay.py (the front door's delegate) on CSVs made from a golden trace
(test/golden, extracted into the build tree): the replay of a clean log must reproduce the
golden expected outputs bit for bit (9 significant digits round-trip binary32), NaN rows must
come out as DEGRADED/INVALID rows (never dropped), and every malformed file must exit non-zero
with one line naming the file and line.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[3]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
WRAPPER = ROOT / "tools" / "replay" / "mrobs_replay.py"
TRACE = BUILD / "test" / "golden" / "traces" / "paper-2hz-high"
HEADER = "t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A"
# samples reported DEGRADED after init: max(MROBS_WARMUP_S = 2 s at 1 kHz, the table's acquisition
# phase acq_samples) (firmware/core/include/mrobs/observer.h, gain_table.h step 4)
WARMUP = max(2000, int(json.loads((ROOT / "gains" / "default" / "design.json").read_text())
                       ["table"]["fields"]["acq_samples"]))
# after an outage of a running estimate: max(WARMUP, MROBS_RESTART_HOLD_S at 1 kHz) (observer.h,
# "Restart after an outage")
_HOLD = re.search(r"#define MROBS_RESTART_HOLD_S ([0-9.]+)f",
                  (ROOT / "firmware" / "core" / "include" / "mrobs" / "observer.h").read_text())
RESTART_WARMUP = max(WARMUP, round(float(_HOLD.group(1)) * 1000.0))


def read_trace(name: Path, n: int | None = None):
    """Rows (accel_sprung, accel_unsprung, current_cmd, v_true, v_expected) of a golden trace
    (test/golden/golden_trace.h: <name>.in and <name>.exp)."""
    din = Path(str(name) + ".in").read_bytes()
    dex = Path(str(name) + ".exp").read_bytes()
    _, count, _, ts, *_ = struct.unpack_from("<8sIIfIII", din)
    count = count if n is None else min(n, count)
    rows = [struct.unpack_from("<4f", din, 32 + 16 * k) + struct.unpack_from("<f", dex, 32 + 4 * k)
            for k in range(count)]
    return ts, rows


def write_csv(path: Path, rows, header=HEADER, t0_ms: int = 0) -> None:
    """A log in the default convention: row k holds the command ISSUED at t_k. The golden inputs
    hold the command in effect over (t_{k-1}, t_k] (observer.h), so row k gets input k+1's command
    (the last row repeats its own; input 0 == input 1 in every golden trace)."""
    lines = [header]
    for k, r in enumerate(rows):
        issued = rows[k + 1][2] if k + 1 < len(rows) else r[2]
        lines.append(f"{(t0_ms + k) / 1000:.3f},{r[0]:.9g},{r[1]:.9g},{issued:.9g}")
    path.write_text("\n".join(lines) + "\n")


def replay(inp: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(WRAPPER), "--in", str(inp), "--out", str(out), *extra],
                          capture_output=True, text=True, env=dict(os.environ, MROBS_BUILD_DIR=str(BUILD)))


def read_out(path: Path):
    lines = path.read_text().splitlines()
    assert lines[0] == "t_s,v_rel_est_mps,status"
    return [ln.split(",") for ln in lines[1:]]


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


@pytest.fixture(scope="module")
def trace():
    if not Path(str(TRACE) + ".exp").exists():
        pytest.fail(f"{TRACE}: golden traces not extracted (configure the build tree)")
    return read_trace(TRACE)


def test_round_trip_reproduces_golden_outputs(tmp_path, trace):
    _, rows = trace
    log = tmp_path / "drive.csv"
    write_csv(log, rows)
    res = replay(log, tmp_path / "est.csv")
    assert res.returncode == 0, res.stderr
    out = read_out(tmp_path / "est.csv")
    assert len(out) == len(rows)
    bad = [k for k, (o, r) in enumerate(zip(out, rows)) if f32(float(o[1])) != r[4]]
    assert not bad, f"{len(bad)} rows differ from the golden core output, first at {bad[0]}"
    # the core reports its warm-up after init as DEGRADED (MROBS_WARMUP_S), then VALID
    assert [o[2] for o in out[:WARMUP]] == ["DEGRADED"] * WARMUP and {o[2] for o in out[WARMUP:]} == {"VALID"}
    assert [o[0] for o in out[:3]] == ["0.000", "0.001", "0.002"]


def test_nan_rows_are_passed_as_invalid_samples(tmp_path, trace):
    _, rows = trace
    n = WARMUP + 1080 + RESTART_WARMUP + 500
    rows = [list(r) for r in rows[:n]]
    a = WARMUP + 500                      # short dropout of the body accelerometer
    for k in range(a, a + 10):
        rows[k][0] = float("nan")
    b = WARMUP + 1000                     # long dropout of the wheel accelerometer: INVALID after 50
    for k in range(b, b + 80):
        rows[k][1] = float("nan")
    log = tmp_path / "nan.csv"
    write_csv(log, rows)
    res = replay(log, tmp_path / "est.csv")
    assert res.returncode == 0, res.stderr
    out = read_out(tmp_path / "est.csv")
    assert len(out) == n
    status = [o[2] for o in out]
    assert status[a:a + 10] == ["DEGRADED"] * 10
    assert status[a - 1] == "VALID" and status[a + 10] == "VALID"
    first_invalid = status.index("INVALID")
    assert first_invalid == b + 50 - 1         # invalid_after_samples = 50 (gains/default)
    assert status[first_invalid:b + 80] == ["INVALID"] * (b + 80 - first_invalid)
    assert all(float(o[1]) == 0.0 for o in out[first_invalid:b + 80])
    # clean re-initialisation when data returns, then the outage restart's warm-up (DEGRADED)
    c = b + 80
    assert status[c:c + RESTART_WARMUP] == ["DEGRADED"] * RESTART_WARMUP and status[c + RESTART_WARMUP] == "VALID"
    assert all(o[1] not in ("nan", "inf", "-inf") for o in out)


def test_flags_column_names_the_events(tmp_path, trace):
    """--flags: a fourth column with the step's MROBS_F_* bits, read from observer.h (not copied):
    no REINIT (init is not a re-initialisation, and no outage here), WARMUP through the warm-up, ACQUIRING for the Kalman acquisition's
    MROBS_ACQ_S, REJ_SPRUNG and REJ_UNSPRUNG exactly on the rows with a NaN in that channel."""
    hdr = (ROOT / "firmware" / "core" / "include" / "mrobs" / "observer.h").read_text()
    bit = {m.group(1): 1 << int(m.group(2)) for m in
           re.finditer(r"#define MROBS_F_(\w+) \(\(uint32_t\)1u << (\d+)\)", hdr)}
    acq = round(float(re.search(r"#define MROBS_ACQ_S ([0-9.]+)f", hdr).group(1)) * 1000.0)
    _, rows = trace
    rows = [list(r) for r in rows[:WARMUP + 300]]
    a = WARMUP + 100
    for k in range(a, a + 3):
        rows[k][0] = float("nan")
    rows[a + 1][1] = float("nan")
    log = tmp_path / "drive.csv"
    write_csv(log, rows)
    res = replay(log, tmp_path / "est.csv", "--flags")
    assert res.returncode == 0, res.stderr
    lines = (tmp_path / "est.csv").read_text().splitlines()
    assert lines[0] == "t_s,v_rel_est_mps,status,flags,gap_error_sd_mps"
    fl = [int(ln.split(",")[3], 16) for ln in lines[1:]]
    sd = [float(ln.split(",")[4]) for ln in lines[1:]]
    # the gap's error is tracked from its first sample on, and 0 before it
    assert all(x == 0.0 for x in sd[:a]) and sd[a] > 0.0 and all(x >= 0.0 for x in sd)
    assert len(fl) == len(rows) and all(ln.split(",")[3].startswith("0x") for ln in lines[1:])
    assert not any(f & bit["REINIT"] for f in fl)
    assert all(f & bit["WARMUP"] for f in fl[:WARMUP]) and not any(f & bit["WARMUP"] for f in fl[WARMUP:])
    assert [bool(f & bit["ACQUIRING"]) for f in fl] == [k < acq for k in range(len(fl))]
    assert [k for k, f in enumerate(fl) if f & bit["REJ_SPRUNG"]] == [a, a + 1, a + 2]
    assert [k for k, f in enumerate(fl) if f & bit["REJ_UNSPRUNG"]] == [a + 1]
    # the estimate column is the one written without --flags
    res = replay(log, tmp_path / "plain.csv")
    assert res.returncode == 0, res.stderr
    assert [o[1] for o in read_out(tmp_path / "plain.csv")] == [ln.split(",")[1] for ln in lines[1:]]


def test_command_timing_applied_column(tmp_path, trace):
    # --cmd-applied: the column already holds the command in effect (the golden inputs as they are)
    _, rows = trace
    log = tmp_path / "applied.csv"
    lines = [HEADER] + [f"{k / 1000:.3f},{r[0]:.9g},{r[1]:.9g},{r[2]:.9g}" for k, r in enumerate(rows)]
    log.write_text("\n".join(lines) + "\n")
    res = replay(log, tmp_path / "est.csv", "--cmd-applied")
    assert res.returncode == 0, res.stderr
    out = read_out(tmp_path / "est.csv")
    assert all(f32(float(o[1])) == r[4] for o, r in zip(out, rows))
    # without the flag the same file is read as issued commands: the current step at 15 s comes
    # one sample late, so the outputs differ right after the step and not before it
    res = replay(log, tmp_path / "late.csv")
    assert res.returncode == 0, res.stderr
    late = read_out(tmp_path / "late.csv")
    diff = [k for k, (o, r) in enumerate(zip(late, rows)) if f32(float(o[1])) != r[4]]
    assert diff and diff[0] == 15001, diff[:3]


def test_columns_in_any_order_and_extra_columns_ignored(tmp_path, trace):
    _, rows = trace
    rows = rows[:500]
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    write_csv(a, rows)
    lines = ["note,current_cmd_A,t_s,accel_unsprung_mps2,accel_sprung_mps2"]
    lines += [f"x{k},{(rows[k + 1] if k + 1 < len(rows) else r)[2]:.9g},{k / 1000:.3f},{r[1]:.9g},{r[0]:.9g}"
              for k, r in enumerate(rows)]
    b.write_text("\n".join(lines) + "\n")
    assert replay(a, tmp_path / "ea.csv").returncode == 0
    assert replay(b, tmp_path / "eb.csv").returncode == 0
    assert (tmp_path / "ea.csv").read_text() == (tmp_path / "eb.csv").read_text()


def _malformed(tmp_path, text: str, want_line: int, want: str):
    log = tmp_path / "LOG.csv"
    log.write_text(text)
    out = tmp_path / "EST.csv"
    res = replay(log, out)
    assert res.returncode == 1, (res.returncode, res.stderr)
    err = res.stderr.strip().splitlines()
    assert len(err) == 1, err
    assert f"LOG.csv:{want_line}:" in err[0] and want in err[0], err[0]
    assert not out.exists() and not Path(str(out) + ".tmp").exists(), "partial output left behind"


def _good_lines(n: int = 20):
    return [HEADER] + [f"{k / 1000:.3f},0.1,-0.2,0.5" for k in range(n)]


def test_missing_column(tmp_path):
    lines = ["t_s,accel_sprung_mps2,accel_unsprung_mps2"] + [f"{k / 1000:.3f},0.1,0.2" for k in range(5)]
    _malformed(tmp_path, "\n".join(lines) + "\n", 1, "current_cmd_A")


def test_non_numeric_field(tmp_path):
    lines = _good_lines()
    lines[6] = "0.005,0.1,abc,0.5"
    _malformed(tmp_path, "\n".join(lines) + "\n", 7, "accel_unsprung_mps2")


def test_empty_field(tmp_path):
    lines = _good_lines()
    lines[4] = "0.003,0.1,,0.5"
    _malformed(tmp_path, "\n".join(lines) + "\n", 5, "not a number")


def test_non_monotonic_time(tmp_path):
    lines = _good_lines()
    lines[10] = "0.008,0.1,-0.2,0.5"  # line 11 repeats t = 0.008
    _malformed(tmp_path, "\n".join(lines) + "\n", 11, "does not increase")


def test_irregular_time_step(tmp_path):
    lines = _good_lines()
    del lines[12]                       # t = 0.011 lost without a NaN row: dt = 2 ms at file line 13
    _malformed(tmp_path, "\n".join(lines) + "\n", 13, "irregular time step")


def test_wrong_field_count(tmp_path):
    lines = _good_lines()
    lines[5] = lines[5] + ",7"
    _malformed(tmp_path, "\n".join(lines) + "\n", 6, "fields")


def test_nan_time(tmp_path):
    lines = _good_lines()
    lines[3] = "nan,0.1,-0.2,0.5"
    _malformed(tmp_path, "\n".join(lines) + "\n", 4, "t_s")


def test_empty_file(tmp_path):
    _malformed(tmp_path, "", 1, "empty file")


def test_blank_line_inside_data(tmp_path):
    lines = _good_lines()
    lines.insert(8, "")
    _malformed(tmp_path, "\n".join(lines) + "\n", 9, "empty line")


def test_missing_input_file(tmp_path):
    res = replay(tmp_path / "nope.csv", tmp_path / "e.csv")
    assert res.returncode == 2 and "nope.csv" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_gains_folder(tmp_path, trace):
    _, rows = trace
    log = tmp_path / "d.csv"
    write_csv(log, rows[:2000])
    default = ROOT / "gains" / "default"
    ok = tmp_path / "copy"
    ok.mkdir()
    shutil.copy(default / "design.json", ok / "design.json")
    assert replay(log, tmp_path / "e0.csv").returncode == 0
    res = replay(log, tmp_path / "e1.csv", "--gains", str(ok))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "e0.csv").read_text() == (tmp_path / "e1.csv").read_text()

    doc = json.loads((ok / "design.json").read_text())
    doc["table"]["fields"]["gain"][3][1] *= 1.5      # hand edit without a new CRC
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "design.json").write_text(json.dumps(doc))
    res = replay(log, tmp_path / "e2.csv", "--gains", str(bad))
    assert res.returncode == 2 and "design.json" in res.stderr and "crc32" in res.stderr
    assert not (tmp_path / "e2.csv").exists()

    res = replay(log, tmp_path / "e3.csv", "--gains", str(tmp_path / "empty-nonexistent"))
    assert res.returncode == 2 and "empty-nonexistent" in res.stderr


def test_measured_current_column(tmp_path, trace):
    """current_meas_A is optional: nan = not available (lag model, no rejection); an implausible
    reading (beyond 1.5 x the current range) is rejected and flagged DEGRADED; a plausible one is used."""
    _, rows = trace
    rows = rows[: WARMUP + 500]
    lines = [HEADER + ",current_meas_A"]
    for k, r in enumerate(rows):
        meas = "nan"
        if WARMUP + 100 <= k < WARMUP + 105:
            meas = "5.0"                        # implausible for a 0..1 A driver
        lines.append(f"{k / 1000:.3f},{r[0]:.9g},{r[1]:.9g},{r[2]:.9g},{meas}")
    # (commands as in the golden inputs; --cmd-applied keeps them there)
    log = tmp_path / "meas.csv"
    log.write_text("\n".join(lines) + "\n")
    res = replay(log, tmp_path / "est.csv", "--cmd-applied")
    assert res.returncode == 0, res.stderr
    status = [o[2] for o in read_out(tmp_path / "est.csv")]
    assert status[WARMUP + 100:WARMUP + 105] == ["DEGRADED"] * 5
    assert status[WARMUP:WARMUP + 100] == ["VALID"] * 100 and status[WARMUP + 105] == "VALID"
    # with every measurement missing the result equals the log without the column
    plain = tmp_path / "plain.csv"
    write_csv(plain, rows)
    lines = [HEADER + ",current_meas_A"] + [f"{k / 1000:.3f},{r[0]:.9g},{r[1]:.9g},"
                                            f"{(rows[k + 1] if k + 1 < len(rows) else r)[2]:.9g},nan"
                                            for k, r in enumerate(rows)]
    log.write_text("\n".join(lines) + "\n")
    assert replay(log, tmp_path / "e1.csv").returncode == 0
    assert replay(plain, tmp_path / "e2.csv").returncode == 0
    assert (tmp_path / "e1.csv").read_text() == (tmp_path / "e2.csv").read_text()


def test_host_sim_log_replays_to_the_golden_outputs(tmp_path, trace):
    """End to end: the host_sim CSV of the golden paper-2hz-high run (the manifest's own command),
    replayed with the default command timing, gives the golden expected outputs bit for bit."""
    manifest = json.loads((TRACE.parent / "manifest.json").read_text())
    entry = next(t for t in manifest["traces"] if t["file"] == "paper-2hz-high.exp")
    cmd = list(entry["sim_command"])
    cmd[0] = str(BUILD / "host_sim" / "mrobs-sim")
    cmd[cmd.index("--design") + 1] = str(ROOT / cmd[cmd.index("--design") + 1])
    cmd[-1] = str(tmp_path / "sim.csv")
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    res = replay(tmp_path / "sim.csv", tmp_path / "est.csv")
    assert res.returncode == 0, res.stderr
    out = read_out(tmp_path / "est.csv")
    _, rows = trace
    assert len(out) == len(rows)
    bad = [k for k, (o, r) in enumerate(zip(out, rows)) if f32(float(o[1])) != r[4]]
    assert not bad, f"{len(bad)} samples differ from the golden outputs, first at {bad[0]} (host_sim changed? " \
                    f"run test/golden/regenerate.py)"


def test_candump_log_replays_like_the_csv(tmp_path, trace):
    """A `candump -l` log (frames encoded with cantools from the DBC, CRC from crccheck) is detected,
    decoded and replayed; a lost sample becomes an invalid (DEGRADED) row, not a gap; the estimate
    stays within the DBC quantisation's effect of the golden output (accels at 2 and 10 mm/s^2:
    a few 1e-4 m/s after integration; 2e-3 m/s bound)."""
    import cantools
    from crccheck.crc import Crc8SaeJ1850
    db = cantools.database.load_file(str(ROOT / "firmware" / "can" / "mrobs.dbc"))

    def frame(name, counter, **sig):
        m = db.get_message_by_name(name)
        vals = {x.name: 0 for x in m.signals}
        vals.update(sig, Counter=counter, CRC=0)
        data = bytearray(m.encode(vals, scaling=True, strict=True))
        did = int(m.dbc.attributes["MrobsE2EDataID"].value)
        data[0] = Crc8SaeJ1850.calc(bytes([did & 0xFF, did >> 8]) + bytes(data[1:]))
        return f"{m.frame_id:03X}##1{bytes(data).hex().upper()}"

    _, rows = trace
    n = WARMUP + 1000
    lost = WARMUP + 500      # one lost sample after the warm-up
    lines = []
    for k in range(n):
        if k == lost:
            continue
        t = 1000.0 + k / 1000
        issued = rows[k + 1][2]  # row k's frame carries the command issued at t_k (see write_csv)
        lines.append(f"({t:.6f}) vcan0 {frame('DamperCurrentCmd', k % 15, Current=issued)}")
        lines.append(f"({t + 1e-5:.6f}) vcan0 {frame('AccelSprung', k % 15, Accel=rows[k][0])}")
        lines.append(f"({t + 2e-5:.6f}) vcan0 {frame('AccelUnsprung', k % 15, Accel=rows[k][1])}")
    log = tmp_path / "drive.log"
    log.write_text("\n".join(lines) + "\n")
    res = replay(log, tmp_path / "est.csv")
    assert res.returncode == 0, res.stderr
    out = read_out(tmp_path / "est.csv")
    assert len(out) == n
    assert out[lost][2] == "DEGRADED" and out[lost - 1][2] == "VALID" and out[lost + 1][2] == "VALID"
    err = max(abs(float(out[k][1]) - rows[k][4]) for k in range(WARMUP, n))
    assert err < 2e-3, f"candump replay differs from the golden output by {err} m/s"


def test_candump_bad_crc_names_the_line(tmp_path):
    log = tmp_path / "bad.log"
    log.write_text("(1000.000000) vcan0 100##10000000000000000\n")
    res = replay(log, tmp_path / "est.csv")
    assert res.returncode != 0
    assert "bad.log:1:" in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
