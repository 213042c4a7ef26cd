"""A 1 kHz burst of 10,000 sequence-numbered frames from a C sender arrives complete on vcan0.

The receiver starts first and signals readiness; then it must see every sequence number exactly
once, in order, payload intact, with the kernel's SO_RXQ_OVFL drop counter at 0. The sender paces
with absolute CLOCK_MONOTONIC deadlines; its timing statistics are printed.
"""
from __future__ import annotations

import json

from conftest import BUILD, SOURCE, harness, run_dir

COUNT, RATE_HZ = 10_000, 1000


def test_burst_10000_frames_at_1khz_arrive_complete():
    out = run_dir("burst")
    bins = BUILD / "test" / "vcan"
    p = harness("run", "--timeout", "90", "--out", str(out), "--",
                "sh", str(SOURCE / "test/vcan/burst.sh"), str(bins / "can_burst_rx"), str(bins / "can_burst_tx"),
                str(COUNT), str(RATE_HZ))
    res = {}
    for ln in p.stdout.splitlines():
        d = json.loads(ln)
        res[d["tool"]] = d
    print("tx:", json.dumps(res.get("can_burst_tx")))
    print("rx:", json.dumps(res.get("can_burst_rx")))
    assert p.returncode == 0, f"burst failed (exit {p.returncode}): {p.stdout}{p.stderr[-2000:]}"
    tx, rx = res["can_burst_tx"], res["can_burst_rx"]
    assert tx["sent"] == COUNT and tx["write_errors"] == 0
    assert rx["received"] == COUNT
    assert rx["in_order"] == COUNT
    assert rx["duplicates"] == 0 and rx["missing"] == 0
    assert rx["bad_payload"] == 0 and rx["other_frames"] == 0
    assert rx["rxq_ovfl_drops"] == 0
    # Timing (lateness, inter-arrival) is reported, not asserted: under TCG on a shared host single
    # wake-ups are late by up to 100s of ms, and the absolute-deadline loop then catches up.
