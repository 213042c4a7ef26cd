"""host.soak.60s: the 60-second soak (tools/mrobs soak --minutes 1) with the 10-minute soak's bars:
mrobs-hostsim and mrobs-ecu in real-time 1 kHz operation over vcan0 (QEMU guest, icount clock),
0 frames lost, 0 deadline misses, every output INIT/VALID, memory of both processes flat after a
10 s warm-up. The tool's exit code is the verdict; the raw files it read are re-checked here
independently (frame counts against 3 inputs per cycle, memory rows against the summary).

In the ASan+UBSan tree (asan.soak.15s) the run is a 15 s memory-safety soak: a sanitizer report aborts
the process (-fno-sanitize-recover=all), which the soak reports as a failed run (exit 2), and every
input frame must still reach the ECU; the real-time and memory bars are reported, not judged. With
icount the guest clock is the instruction count, so the sanitizer's instrumentation and allocator
are what gets timed and measured, not the product (measured in three runs: 9-14 ECU timer overruns,
0-1 lost output frames, and host_sim's RSS growing by 4.9 MB once as ASan's quarantine fills; the
release tree has 0, 0 and flat memory)."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
CYCLES_RELEASE = 60000
CYCLES_ASAN = 15000    # a memory-safety soak needs the paths, not the minute (0.25 min: mrobs_soak minimum)


def sanitized_tree(build: Path) -> bool:
    cache = build / "CMakeCache.txt"
    return cache.exists() and "-fsanitize=address" in cache.read_text(errors="replace")


def test_soak_60s():
    out = BUILD / "test-out" / "soak-60s"
    js = out / "soak.json"
    js.unlink(missing_ok=True)
    timing_judged = not sanitized_tree(BUILD)
    CYCLES = CYCLES_RELEASE if timing_judged else CYCLES_ASAN
    cmd = [sys.executable, str(ROOT / "tools" / "soak" / "mrobs_soak.py"), "--minutes", f"{CYCLES / 60000:.6g}",
           "--clock", "icount", *([] if timing_judged else ["--sample-s", "5"]),
           "--out", str(out), "--json", str(js)]
    p = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=1000,
                       env=dict(os.environ, MROBS_SOURCE_DIR=str(ROOT), MROBS_BUILD_DIR=str(BUILD)))
    print(p.stdout)
    s = json.loads(js.read_text())
    if timing_judged:
        assert p.returncode == 0, p.stdout.strip().splitlines()[-1]
        assert s["pass"] and s["missed"] == []
    else:
        assert p.returncode in (0, 1), (p.returncode, p.stdout.strip().splitlines()[-1])
        print("asan tree: real-time and memory bars reported, not judged:", s["missed"] or "all met")
    progress = [ln for ln in p.stdout.splitlines() if ln.startswith("soak: ")]
    assert len(progress) >= CYCLES // 10000, "expected a progress line every 10 s"

    hs = json.loads((out / "hostsim_stats.json").read_text())
    ecu = json.loads((out / "ecu_stats.json").read_text())
    # every cycle: 3 input frames on the bus and all received by the ECU, one output back
    assert hs["samples"] == CYCLES and hs["frames"]["sent"] == 3 * CYCLES == ecu["frames_rx"]
    assert ecu["steps"] >= CYCLES
    if not timing_judged:
        return
    assert hs["frames"]["outputs_received"] == CYCLES and hs["latency_bus_us"]["n"] == CYCLES
    assert ecu["latency_us"]["count"] == CYCLES
    # the ECU stepped through the whole run (it also runs before host_sim starts and after it ends)
    assert ecu["deadline_misses"] == 0 and hs["deadline"]["timer_overruns"] == 0
    # no output later than a period, from either side's clock
    assert ecu["latency_us"]["max"] < 1000.0 and hs["latency_bus_us"]["max"] < 1000

    rows = list(csv.DictReader(open(out / "memory.csv")))
    for proc, key in (("ecu", "ecu"), ("hostsim", "hostsim")):
        mine = [r for r in rows if r["proc"].removesuffix("_end") == proc]
        after = [r for r in mine if int(r["t_s"]) >= 10]
        assert len(after) >= 5, f"{proc}: {len(after)} memory samples after the warm-up"
        rss = [int(r["rss_kB"]) for r in after]
        assert max(rss) == rss[0] >= rss[-1] > 0, f"{proc}: RSS {rss}"
        assert len({r["vmdata_kB"] for r in after}) == 1 and len({r["vmhwm_kB"] for r in after}) == 1
        m = s["memory"][key]
        assert m["flat"] and m["start"]["rss_kB"] == rss[0] and m["end"]["rss_kB"] == rss[-1]
        # the columns hold what they say: two readers of RSS (smaps_rollup's page-table walk, status's
        # counters, which lag by up to 64 page faults on kernel 6.1) within a factor 1.5, anon <= RSS
        for r in after:
            assert 2 * int(r["rss_kB"]) <= 3 * int(r["vmrss_kB"]) and 2 * int(r["vmrss_kB"]) <= 3 * int(r["rss_kB"]), r
            assert int(r["anon_kB"]) <= int(r["rss_kB"]) and int(r["vmhwm_kB"]) >= int(r["vmrss_kB"]), r
    # the ECU's last sample is after host_sim exited (the run's end), not before
    assert rows[-1]["proc"] == "ecu_end" and int(rows[-1]["t_s"]) >= 60
