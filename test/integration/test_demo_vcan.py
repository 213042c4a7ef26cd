"""The demo path end to end over a real vcan0: mrobs-hostsim (plant) and mrobs-ecu (observer) as two
processes, lock-step, the paper's 2 Hz scenario, shortened to 5 s.

In the QEMU guest the demo's default time base is QEMU icount (1 ns per executed guest
instruction), so the timing bars measure the code's path length, not the CI host's load; the
wall-clock behaviour on a loaded host is documented in tools/demo/README.md.

Checks, each against an independent reference:
  - the demo's bars (0 frames lost, 0 deadline misses, p99 latency <= 1000 us, NRMSE <= 2 %), CRC
    and counter errors 0, from its --json summary;
  - the candump -l capture taken on the bus during the run, read with python-can's
    CanutilsLogReader and decoded with cantools from the DBC, frame by frame against host_sim's
    own record: the same input frames in the same order, byte for byte, with the same kernel
    timestamps; the decoded physical values equal to the values host_sim says it sent; every
    ObserverOutput frame host_sim received, byte for byte, and its decoded RelVelocity equal to
    the estimate host_sim scored; every frame's E2E CRC recomputed with crccheck's Crc8SaeJ1850
    (a second CRC implementation, not the firmware's);
  - the NRMSE recomputed from the record (numpy) against host_sim's;
  - the LCM log: one MROBS_TRUTH and one MROBS_ESTIMATE event per sample, decoded with the
    lcm-gen Python types, equal to the record;
  - tools/demo/candump_to_csv.py on the capture gives host_sim's bus values sample by sample.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from crccheck.crc import Crc8SaeJ1850

SOURCE = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SOURCE / "build" / "host-release"))
DBC = SOURCE / "firmware" / "can" / "mrobs.dbc"
DURATION_S = 5.0
IDS_IN = (0x108, 0x100, 0x101)      # host_sim's send order per sample: command, sprung, unsprung
ID_OUT, ID_DIAG = 0x110, 0x610


HEX_COLS = ("tx_sprung", "tx_unsprung", "tx_cmd", "rx_output")
INT_COLS = ("k", "counter", "rx", "status", "input_flags", "sample_counter", "latency_us", "tx_sprung_ts_ns",
            "tx_unsprung_ts_ns", "tx_cmd_ts_ns", "rx_ts_ns", "gap_error_class")


class Record:
    """host_sim's record.csv, sorted by sample: rec[col] is a numpy array, rec.row(i) a dict."""

    def __init__(self, path: Path) -> None:
        with open(path, newline="") as f:
            rows = sorted(csv.DictReader(f), key=lambda r: int(r["k"]))
        self.cols = {}
        for c in rows[0]:
            vals = [r[c] for r in rows]
            self.cols[c] = (np.array(vals, dtype=object) if c in HEX_COLS else
                            np.array([int(v) for v in vals], dtype=np.int64) if c in INT_COLS else
                            np.array([float(v) for v in vals]))
        self.rows = rows

    def __getitem__(self, c: str) -> np.ndarray:
        return self.cols[c]

    def __len__(self) -> int:
        return len(self.rows)

    def row(self, i: int) -> dict:
        return {c: self.cols[c][i] for c in self.cols}


@pytest.fixture(scope="module")
def run() -> dict:
    out = BUILD / "test" / "integration" / "demo"
    js = out / "result.json"
    if os.environ.get("MROBS_INTEGRATION_REUSE") == "1" and js.exists():
        return _load(out, js)   # developer loop only: re-check the previous run's files
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    p = subprocess.run([sys.executable, str(SOURCE / "tools" / "demo" / "mrobs_demo.py"), "--duration", str(DURATION_S),
                        "--out", str(out), "--json", str(js), "--quiet"],
                       capture_output=True, text=True, timeout=600, cwd=SOURCE,
                       env=dict(os.environ, MROBS_SOURCE_DIR=str(SOURCE), MROBS_BUILD_DIR=str(BUILD)))
    sys.stdout.write(p.stdout)
    sys.stderr.write(p.stderr[-3000:])
    # exit 1 = a bar missed (checked one by one below); anything else is a failed run
    assert p.returncode in (0, 1), f"demo run failed (exit {p.returncode}): {p.stderr[-1500:]}"
    return _load(out, js)


def _load(out: Path, js: Path) -> dict:
    summary = json.loads(js.read_text())
    rec = Record(out / "record.csv")
    logs = sorted(out.glob("candump-*.log"))
    assert len(logs) == 1, f"expected one candump log in {out}, found {logs}"
    return {"out": out, "summary": summary, "rec": rec, "candump": logs[0]}


# ------------------------------------------------------------------------------------------- bars

def test_every_sample_ran_and_json_has_the_documented_keys(run):
    s = run["summary"]
    for key in ("transport", "frames", "latency_us", "deadline_misses", "nrmse", "duration_s"):
        assert key in s, f"summary lacks {key}"
    for key in ("sent", "received", "lost", "crc_errors"):
        assert key in s["frames"]
    for key in ("p50", "p99", "p999", "max"):
        assert key in s["latency_us"]
    assert s["duration_s"] == pytest.approx(DURATION_S, abs=1e-9)
    assert len(run["rec"]) == int(DURATION_S * 1000)
    assert s["ecu_status"]["config_fault"] == 0, "mrobs-ecu ran without a valid gain table"


def test_no_frame_lost_and_no_e2e_error(run):
    f = run["summary"]["frames"]
    assert f["lost"] == 0, f"frames lost: {f}"
    assert f["crc_errors"] == 0 and f["counter_errors"] == 0, f
    assert f["to_ecu"]["received"] == f["to_ecu"]["sent"] == 3 * int(DURATION_S * 1000)
    assert f["from_ecu"]["outputs_received"] == f["from_ecu"]["outputs_expected"]


def test_no_deadline_miss(run):
    assert run["summary"]["deadline_misses"] == 0, run["summary"]["latency_us"]


def test_p99_latency_within_one_period(run):
    lat = run["summary"]["latency_us"]
    assert lat["p99"] <= 1000.0, f"p99 {lat['p99']} us > 1000 us ({lat}; transport {run['summary']['transport']})"


def test_nrmse_within_2_percent(run):
    assert 0 <= run["summary"]["nrmse"] <= 0.02, f"NRMSE {run['summary']['nrmse']:.4f}"


def test_nrmse_recomputed_from_the_record(run):
    r = run["rec"]
    m = (r["rx"] == 1) & (r["t_s"] >= 1.0 - 1e-9)
    e = r["v_rel_est_mps"][m] - r["v_rel_true_mps"][m]
    nrmse = np.sqrt(np.sum(e ** 2) / np.sum(r["v_rel_true_mps"][m] ** 2))
    # host_sim sums in double over the same samples; the CSV keeps 6-9 significant digits
    assert nrmse == pytest.approx(run["summary"]["nrmse"], rel=1e-4, abs=1e-7)


# ------------------------------------------------------------------------------ candump cross-check

def _capture(path: Path) -> list[can.Message]:
    return [m for m in can.CanutilsLogReader(str(path)) if not m.is_error_frame]


def test_candump_inputs_equal_host_sim_record_frame_by_frame(run):
    rec, msgs = run["rec"], _capture(run["candump"])
    db = cantools.database.load_file(str(DBC))
    ins = [m for m in msgs if m.arbitration_id in IDS_IN]
    assert len(ins) == 3 * len(rec), f"candump saw {len(ins)} input frames, host_sim sent {3 * len(rec)}"
    cols = {0x108: ("tx_cmd", "tx_cmd_ts_ns"), 0x100: ("tx_sprung", "tx_sprung_ts_ns"),
            0x101: ("tx_unsprung", "tx_unsprung_ts_ns")}
    for i, m in enumerate(ins):
        row = rec.row(i // 3)
        want_id = IDS_IN[i % 3]
        assert m.arbitration_id == want_id, f"frame {i} (sample {row['k']}): id 0x{m.arbitration_id:X}, want 0x{want_id:X}"
        data_col, ts_col = cols[want_id]
        assert m.is_fd and m.bitrate_switch, f"frame {i}: not a CAN FD frame with BRS"
        assert bytes(m.data).hex().upper() == str(row[data_col]), f"sample {row['k']} 0x{want_id:X}: bytes differ"
        # one skb per frame on vcan: candump's stamp (us) is host_sim's echo stamp (ns) truncated
        assert round(m.timestamp * 1e6) == int(row[ts_col]) // 1000, f"sample {row['k']} 0x{want_id:X}: timestamp"
        sig = db.decode_message(want_id, bytes(m.data), decode_choices=False)
        if want_id == 0x100:
            assert sig["Accel"] == pytest.approx(row["accel_sprung_mps2"], abs=1e-9)
            assert sig["Counter"] == row["counter"]
        elif want_id == 0x101:
            assert sig["Accel"] == pytest.approx(row["accel_unsprung_mps2"], abs=1e-9)
            assert sig["Counter"] == row["counter"]
        else:
            assert sig["Current"] == pytest.approx(row["current_cmd_bus_A"], abs=1e-9)
            assert abs(sig["Current"] - row["current_cmd_A"]) <= 0.5e-4 + 1e-12  # LSB 0.1 mA, rounded


def test_candump_outputs_equal_what_host_sim_scored(run):
    rec, msgs = run["rec"], _capture(run["candump"])
    db = cantools.database.load_file(str(DBC))
    outs = [m for m in msgs if m.arbitration_id == ID_OUT]
    got = [rec.row(i) for i in range(len(rec)) if rec["rx"][i] == 1]
    assert len(outs) == len(got) == len(rec)
    for m, row in zip(outs, got):
        assert bytes(m.data).hex().upper() == str(row["rx_output"]).zfill(16), f"sample {row['k']}: output bytes"
        assert round(m.timestamp * 1e6) == int(row["rx_ts_ns"]) // 1000
        sig = db.decode_message(ID_OUT, bytes(m.data), decode_choices=False)
        assert sig["SampleCounter"] == row["counter"], f"sample {row['k']}: output for another sample"
        assert sig["RelVelocity"] == pytest.approx(row["v_rel_est_mps"], abs=1e-9)
        assert sig["Status"] == row["status"]
        assert sig["GapErrorClass"] == row["gap_error_class"]
    diag = [m for m in msgs if m.arbitration_id == ID_DIAG]
    assert len(diag) == run["summary"]["frames"]["from_ecu"]["diag_received"]


def test_every_captured_frame_has_a_valid_e2e_crc(run):
    db = cantools.database.load_file(str(DBC))
    data_id = {m.frame_id: int(m.dbc.attributes["MrobsE2EDataID"].value) for m in db.messages}
    n = 0
    for m in _capture(run["candump"]):
        d = bytes(m.data)
        did = data_id[m.arbitration_id]
        want = Crc8SaeJ1850.calc(bytes([did & 0xFF, did >> 8]) + d[1:])
        assert d[0] == want, f"0x{m.arbitration_id:X} at {m.timestamp:.6f}: CRC 0x{d[0]:02X}, crccheck says 0x{want:02X}"
        assert (d[1] & 0x0F) <= 14
        n += 1
    assert n == run["summary"]["candump_frames"]


def test_candump_to_csv_gives_the_bus_values(run):
    sys.path.insert(0, str(SOURCE / "tools" / "demo"))
    import candump_to_csv

    rows = candump_to_csv.convert(run["candump"], DBC)
    rec = run["rec"]
    assert len(rows) == len(rec)
    a = np.array(rows)
    np.testing.assert_allclose(a[:, 0], rec["t_s"], atol=1e-9)
    np.testing.assert_allclose(a[:, 1], rec["accel_sprung_mps2"], atol=1e-9)
    np.testing.assert_allclose(a[:, 2], rec["accel_unsprung_mps2"], atol=1e-9)
    np.testing.assert_allclose(a[:, 3], rec["current_cmd_bus_A"], atol=1e-9)


# ------------------------------------------------------------------------------------------- LCM

def test_lcm_log_has_truth_and_estimate_per_sample(run):
    import lcm

    sys.path.insert(0, str(BUILD / "python" / "lcmtypes"))
    from mrobs import can_stats_t, estimate_t, truth_t

    rec = run["rec"]
    truth, est, stats = {}, {}, []
    for ev in lcm.EventLog(str(run["out"] / "demo.lcm"), "r"):
        if ev.channel == "MROBS_TRUTH":
            m = truth_t.decode(ev.data)
            truth[m.sample] = m
        elif ev.channel == "MROBS_ESTIMATE":
            m = estimate_t.decode(ev.data)
            est[m.sample] = m
        elif ev.channel == "MROBS_CAN_STATS":
            stats.append(can_stats_t.decode(ev.data))
    assert sorted(truth) == sorted(est) == list(rec["k"])
    for i in range(0, len(rec), 97):
        row = rec.row(i)
        t, e = truth[int(row["k"])], est[int(row["k"])]
        assert t.v_rel_mps == pytest.approx(row["v_rel_true_mps"], rel=1e-8, abs=1e-12)
        assert t.accel_sprung_mps2 == pytest.approx(row["accel_sprung_mps2"], abs=1e-9)
        assert e.received and e.v_rel_mps == pytest.approx(row["v_rel_est_mps"], abs=1e-9)
    assert stats and stats[-1].samples == len(rec)
    assert stats[-1].nrmse == pytest.approx(run["summary"]["nrmse"], rel=1e-8)  # JSON keeps 9 digits


def test_lcm_watch_summarises_the_log(run):
    """tools/demo/lcm_watch.py --log on the run's LCM log: one count line per channel, and its
    estimate summary (received outputs, status counts, largest GapErrorClass) equal to what the
    record says independently (the record is written by mrobs-hostsim from the frames, the log by
    its LCM publisher)."""
    rec = run["rec"]
    p = subprocess.run([sys.executable, str(SOURCE / "tools" / "demo" / "lcm_watch.py"), "--log",
                        str(run["out"] / "demo.lcm")], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, MROBS_SOURCE_DIR=str(SOURCE), MROBS_BUILD_DIR=str(BUILD)))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    counts = {ln.split()[0]: int(ln.split()[1]) for ln in lines if ln.startswith("MROBS_") and " events " in ln}
    assert counts["MROBS_TRUTH"] == counts["MROBS_ESTIMATE"] == len(rec)
    rx = rec["rx"] == 1
    names = ("INIT", "VALID", "DEGRADED", "INVALID", "CONFIG_FAULT")
    want = f"MROBS_ESTIMATE: {int(rx.sum())} of {len(rec)} samples received ("
    want += ", ".join(f"{names[c]} {int((rec['status'][rx] == c).sum())}"
                      for c in dict.fromkeys(int(x) for x in rec["status"][rx]))
    want += f"); largest GapErrorClass {int(rec['gap_error_class'][rx].max())}"
    summary = [ln for ln in lines if ln.startswith("MROBS_ESTIMATE: ")]
    assert summary and summary[0].startswith(want), (summary, want)


# ------------------------------------------------------------------------------------ determinism

def test_lockstep_is_deterministic(run):
    """A second, shorter lock-step run (new guest boot, new processes) puts exactly the same frames
    on the bus in both directions for every sample they share: lock-step timing varies, the data
    must not (virtual time in the ECU, seeded noise in the plant)."""
    out = BUILD / "test" / "integration" / "demo-repeat"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    p = subprocess.run([sys.executable, str(SOURCE / "tools" / "demo" / "mrobs_demo.py"), "--duration", "2",
                        "--out", str(out), "--quiet", "--no-plot"],
                       capture_output=True, text=True, timeout=600, cwd=SOURCE,
                       env=dict(os.environ, MROBS_SOURCE_DIR=str(SOURCE), MROBS_BUILD_DIR=str(BUILD)))
    assert p.returncode in (0, 1), f"repeat run failed (exit {p.returncode}): {p.stderr[-1500:]}"
    a, b = run["rec"], Record(out / "record.csv")
    assert len(b) == 2000
    for col in ("tx_cmd", "tx_sprung", "tx_unsprung", "rx_output"):
        diff = [i for i in range(len(b)) if a[col][i] != b[col][i]]
        assert not diff, f"{col}: {len(diff)} of {len(b)} samples differ between runs, first at k = {diff[0]}"
