"""host.soak.bars: the soak's bars and flat-memory criterion (tools/soak/mrobs_soak.py) on the
statistics of a recorded 30 s real-time run (fixtures/: mrobs-hostsim --stats, mrobs-ecu
--stats-json and soak_session.sh's memory.csv, as written by the tools), each bar perturbed by the
smallest amount that must fail it. No CAN needed."""
from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(ROOT / "tools" / "soak"))
import mrobs_soak as soak  # noqa: E402

FIX = Path(__file__).resolve().parent / "fixtures"
DURATION_S = 30.0
WARMUP_S = 5.0          # the memory warm-up (--warmup-s); the INIT bar is the core's warm-up + margin
REC_INIT = 2000         # INIT outputs in the recording: the core's warm-up then (2 s, acq_samples 0)


@pytest.fixture()
def stats():
    hs = json.loads((FIX / "hostsim_stats.json").read_text())
    ecu = json.loads((FIX / "ecu_stats.json").read_text())
    mem = soak.read_memory_csv(FIX / "memory.csv")
    return hs, ecu, mem


def verdict(hs, ecu, mem):
    s = soak.summarise(hs, ecu, mem, DURATION_S, WARMUP_S)
    return s, soak.bars_missed(s)


def test_recorded_run_meets_every_bar(stats):
    s, missed = verdict(*stats)
    assert missed == []
    # the figures the summary is built from, recomputed from the raw fixture files
    hs, ecu, _ = stats
    assert s["cycles"] == 30000 == hs["samples"]
    assert s["frames"]["to_ecu"]["sent"] == 3 * 30000 == ecu["frames_rx"]
    assert s["frames"]["from_ecu"]["outputs_received"] == 30000
    assert s["latency_us"]["ecu"]["max"] == ecu["latency_us"]["max"]
    assert s["latency_us"]["bus"]["p999"] == hs["latency_bus_us"]["p999"]
    rows = list(csv.DictReader(open(FIX / "memory.csv")))
    ecu_rows = [r for r in rows if r["proc"].startswith("ecu")]
    m = s["memory"]["ecu"]
    assert m["end"]["t_s"] == int(ecu_rows[-1]["t_s"]) and ecu_rows[-1]["proc"] == "ecu_end"
    assert m["start"]["t_s"] == 10   # first sample at or after the 5 s warm-up
    assert m["rss_growth_kB"] == int(ecu_rows[-1]["rss_kB"]) - int(ecu_rows[1]["rss_kB"])
    # host_sim's RSS grows from a few kB (exec) to its working set before the warm-up: allowed
    assert s["memory"]["hostsim"]["first"]["rss_kB"] < s["memory"]["hostsim"]["start"]["rss_kB"]


def one_missed(hs, ecu, mem, must_contain):
    _, missed = verdict(hs, ecu, mem)
    assert len(missed) == 1, missed
    assert must_contain in missed[0], missed
    return missed[0]


def test_one_frame_lost_to_the_ecu_fails(stats):
    hs, ecu, mem = stats
    ecu["frames_rx"] -= 1
    one_missed(hs, ecu, mem, "1 frames lost (to ECU 1")


def test_one_counter_gap_seen_by_the_ecu_fails(stats):
    hs, ecu, mem = stats
    ecu["lost"] = 1
    one_missed(hs, ecu, mem, "1 frames lost")


def test_one_output_lost_fails(stats):
    hs, ecu, mem = stats
    hs["frames"]["outputs_lost"] = 1
    hs["samples"] = 30000
    msg = one_missed(hs, ecu, mem, "1 frames lost")
    assert "outputs 1" in msg


def test_socket_drop_fails(stats):
    hs, ecu, mem = stats
    ecu["rx_drops"] = 1
    one_missed(hs, ecu, mem, "socket drops ECU 1")


@pytest.mark.parametrize("who,key", [("ecu", "deadline_misses"), ("ecu", "late_outputs"),
                                     ("hs", "timer_overruns"), ("hs", "late_outputs")])
def test_each_kind_of_deadline_miss_fails(stats, who, key):
    hs, ecu, mem = stats
    if who == "ecu":
        ecu[key] = 1
    else:
        hs["deadline"][key] = 1
    one_missed(hs, ecu, mem, "1 deadline misses")


def test_short_run_fails(stats):
    hs, ecu, mem = stats
    hs["samples"] = 29999
    one_missed(hs, ecu, mem, "ran 29999 of 30000 cycles")


def test_degraded_output_fails(stats):
    hs, ecu, mem = stats
    hs["status_counts"]["DEGRADED"] = 1
    one_missed(hs, ecu, mem, "DEGRADED")


def core_warmup_samples_here(design: Path = ROOT / "gains" / "default" / "design.json") -> int:
    """The core's warm-up as the sources give it, derived here independently of the tool."""
    import re
    m = re.search(r"#define MROBS_WARMUP_S ([0-9.]+)f",
                  (ROOT / "firmware" / "core" / "include" / "mrobs" / "observer.h").read_text())
    d = json.loads(design.read_text())
    return max(round(float(m.group(1)) / d["Ts_s"]), int(d["table"]["fields"]["acq_samples"]))


def test_init_bar_is_the_core_warmup_plus_margin(stats):
    s, _ = verdict(*stats)
    assert s["observer_warmup_samples"] == core_warmup_samples_here() >= REC_INIT
    assert s["init_allowed"] == s["observer_warmup_samples"] + int(soak.INIT_MARGIN_S * 1000)


def test_observer_still_init_after_warmup_fails(stats):
    hs, ecu, mem = stats
    s, _ = verdict(hs, ecu, mem)
    hs["status_counts"]["INIT"] = s["init_allowed"] + 1
    msg = one_missed(hs, ecu, mem, "did not converge")
    assert f"{s['init_allowed'] + 1} outputs INIT" in msg


def test_init_for_the_allowed_outputs_passes(stats):
    hs, ecu, mem = stats
    s, _ = verdict(hs, ecu, mem)
    hs["status_counts"]["INIT"] = s["init_allowed"]
    _, missed = verdict(hs, ecu, mem)
    assert missed == []


@pytest.mark.parametrize("acq", [0, 5000])
def test_a_longer_core_warmup_moves_the_init_bar(stats, tmp_path, acq):
    # e.g. a 5 s acquisition phase: INIT for exactly the core's warm-up passes even with a memory
    # warm-up shorter than it (the 15 s ASan soak's default is 2.5 s); one more INIT output beyond
    # warm-up + margin fails
    d = json.loads((ROOT / "gains" / "default" / "design.json").read_text())
    d["table"]["fields"]["acq_samples"] = acq
    design = tmp_path / "design.json"
    design.write_text(json.dumps(d))
    w = soak.core_warmup_samples(design=design)
    assert w == core_warmup_samples_here(design) >= acq
    hs, ecu, mem = stats
    hs["status_counts"]["INIT"] = w
    s = soak.summarise(hs, ecu, mem, DURATION_S, 2.5, observer_warmup_samples=w)
    assert soak.bars_missed(s) == []
    hs["status_counts"]["INIT"] = w + int(soak.INIT_MARGIN_S * 1000) + 1
    s = soak.summarise(hs, ecu, mem, DURATION_S, 2.5, observer_warmup_samples=w)
    missed = soak.bars_missed(s)
    assert len(missed) == 1 and "did not converge" in missed[0], missed


def test_unreadable_warmup_source_names_file_and_field(tmp_path):
    d = json.loads((ROOT / "gains" / "default" / "design.json").read_text())
    del d["table"]["fields"]["acq_samples"]
    design = tmp_path / "design.json"
    design.write_text(json.dumps(d))
    with pytest.raises(soak.SoakError, match=r"design.json: table.fields.acq_samples unreadable"):
        soak.core_warmup_samples(design=design)
    with pytest.raises(soak.SoakError, match=r"nope.h: unreadable"):
        soak.core_warmup_samples(observer_h=tmp_path / "nope.h")


def test_rss_growth_of_one_page_after_warmup_fails(stats):
    hs, ecu, mem = stats
    start = [r for r in mem["ecu"] if r["t_s"] >= WARMUP_S][0]["rss_kB"]
    end = mem["ecu"][-1]
    end["rss_kB"] += 4
    end["vmhwm_kB"] += 4
    msg = one_missed(hs, ecu, mem, "memory of mrobs-ecu not flat")
    assert f"RSS {start} kB at 10 s -> {start + 4} kB at {end['t_s']} s" in msg and "VmHWM +4 kB" in msg


def test_rss_excursion_between_start_and_end_fails(stats):
    hs, ecu, mem = stats
    mid = [r for r in mem["hostsim"] if r["t_s"] == 20][0]
    rss = mid["rss_kB"]
    mid["rss_kB"] += 4   # back down by the end: end - start = 0, still not flat
    one_missed(hs, ecu, mem, f"memory of mrobs-hostsim not flat: RSS {rss} kB at 10 s -> {rss + 4} kB at 20 s")


def test_peak_between_samples_fails(stats):
    hs, ecu, mem = stats
    mem["hostsim"][-1]["vmhwm_kB"] += 4   # RSS back down when sampled, the peak remains in VmHWM
    one_missed(hs, ecu, mem, "VmHWM +4 kB")


def test_heap_growth_fails(stats):
    hs, ecu, mem = stats
    mem["ecu"][-1]["vmdata_kB"] += 132   # one malloc arena extension, pages not yet touched
    one_missed(hs, ecu, mem, "VmData +132 kB")


def test_growth_during_warmup_is_allowed(stats):
    hs, ecu, mem = stats
    mem["hostsim"][0]["rss_kB"] = 100
    _, missed = verdict(hs, ecu, mem)
    assert missed == []


def test_rss_shrinking_is_flat(stats):
    hs, ecu, mem = stats
    mem["ecu"][-1]["rss_kB"] -= 8   # a page reclaimed: never a leak
    _, missed = verdict(hs, ecu, mem)
    assert missed == []


def test_too_few_samples_after_warmup_fails(stats):
    hs, ecu, mem = stats
    s = soak.summarise(hs, ecu, mem, DURATION_S, 31.0)
    missed = [m for m in soak.bars_missed(s) if "memory" in m]
    assert len(missed) == 2 and "only 1 memory samples at or after the 31 s warm-up" in missed[0]


def test_memory_csv_errors_name_file_and_line(tmp_path):
    bad = tmp_path / "memory.csv"
    bad.write_text("t_s,proc,vmrss_kB\n0,ecu,1\n")
    with pytest.raises(soak.SoakError, match="memory.csv: header"):
        soak.read_memory_csv(bad)
    lines = (FIX / "memory.csv").read_text().splitlines()
    row = lines[2].split(",")   # file line 3: "0,<proc>,<rss>,..."
    lines[2] = ",".join(row[:2] + ["x"] + row[3:])
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(soak.SoakError, match=r"memory.csv:3: not an integer row"):
        soak.read_memory_csv(bad)
    lines = (FIX / "memory.csv").read_text().splitlines()
    row = lines[4].split(",")   # file line 5: "10,<proc>,..."
    lines[4] = ",".join(row[:1] + ["candump"] + row[2:])
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(soak.SoakError, match=r"memory.csv:5: unknown process 'candump'"):
        soak.read_memory_csv(bad)


def test_cli_rejects_bad_options(capsys):
    for argv, why in ((["--minutes", "0"], "--minutes 0: want"), (["--minutes", "1", "--warmup-s", "55"], "--warmup-s 55"),
                      (["--sample-s", "0"], "--sample-s 0")):
        with pytest.raises(SystemExit) as e:
            soak.main(argv)
        assert e.value.code == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("mrobs-soak: error: ") and why in err[0], err
