"""mrobs-ecu needs no privilege beyond its CAN socket (issue 7, "Security").

Through the vcan harness (QEMU guest on CI; test/security/unpriv_session.sh inside it):
  - started as uid/gid 65534 by setpriv with no groups, empty capability sets and no-new-privs,
    mrobs-ecu binds vcan0 and serves mrobs-hostsim in lock-step: every sample gets its
    ObserverOutput, E2E-clean, and the estimate becomes VALID;
  - started as root with --run-as 65534:65534 it runs as 65534 with no capabilities and
    NoNewPrivs once its socket is bound (/proc/PID/status), and serves the same run;
  - control: root without --run-as is seen as uid 0 with capabilities (the check can fail);
  - uid 65534 asking --run-as 1000, and root asking --run-as 0, are refused: exit 4, one line.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

SRC = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SRC / "build" / "host-release"))
ECU = BUILD / "firmware" / "port" / "linux" / "mrobs-ecu"
HOSTSIM = BUILD / "host_sim" / "can" / "mrobs-hostsim"


def core_warmup_s() -> float:
    """The outputs are INIT that long after init: max(MROBS_WARMUP_S of observer.h, the default
    table's acquisition phase, gain_table.h step 4)."""
    import json
    import re
    m = re.search(r"#define MROBS_WARMUP_S ([0-9.]+)f",
                  (SRC / "firmware" / "core" / "include" / "mrobs" / "observer.h").read_text())
    assert m, "MROBS_WARMUP_S not found in observer.h"
    fields = json.loads((SRC / "gains" / "default" / "design.json").read_text())["table"]["fields"]
    return max(float(m.group(1)), fields["acq_samples"] * fields["Ts_s"])


DURATION_S = round(core_warmup_s() + 0.3, 3)  # lock-step samples past the warm-up: VALID outputs appear


def proc_status(path: Path) -> dict[str, str]:
    d = {}
    for line in path.read_text().splitlines():
        k, _, v = line.partition(":")
        d[k] = v.strip()
    return d


def test_ecu_runs_unprivileged():
    assert ECU.exists(), f"{ECU} not built"
    assert HOSTSIM.exists(), f"{HOSTSIM} not built"
    out = BUILD / "test" / "security" / "runs" / "ecu_unprivileged"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    p = subprocess.run([sys.executable, str(SRC / "tools" / "vcan" / "mrobs_vcan.py"), "run", "--timeout", "240",
                        "--out", str(out), "--", "sh", str(SRC / "test" / "security" / "unpriv_session.sh"), str(out),
                        str(ECU), str(HOSTSIM), str(DURATION_S)],
                       capture_output=True, text=True, timeout=300, cwd=SRC)
    sys.stdout.write(p.stdout)
    sys.stderr.write(p.stderr)
    assert p.returncode == 0, (p.stderr.strip().splitlines() or ["(no output)"])[-1]

    for case in ("unpriv", "runas"):
        st = proc_status(out / f"{case}.proc")
        assert st["Uid"].split() == ["65534"] * 4, f"{case}: Uid {st['Uid']}"
        assert st["Gid"].split() == ["65534"] * 4, f"{case}: Gid {st['Gid']}"
        assert st["Groups"] == "", f"{case}: supplementary groups {st['Groups']}"
        for cap in ("CapInh", "CapPrm", "CapEff", "CapAmb"):
            assert int(st[cap], 16) == 0, f"{case}: {cap} {st[cap]}"
        assert st["NoNewPrivs"] == "1", f"{case}: NoNewPrivs {st['NoNewPrivs']}"
        assert (out / f"{case}.ecu_rc").read_text().strip() == "0", \
            f"{case}: ECU exit {(out / f'{case}.ecu_rc').read_text().strip()}: {(out / f'{case}.ecu.stderr').read_text()}"
        assert (out / f"{case}.hostsim_rc").read_text().strip() == "0", (out / f"{case}.hostsim.stderr").read_text()
        hs = json.loads((out / f"{case}.hostsim.json").read_text())
        fr = hs["frames"]
        assert hs["samples"] == round(DURATION_S * 1000), f"{case}: samples {hs['samples']}"
        assert fr["outputs_received"] == hs["samples"] and fr["outputs_lost"] == 0, f"{case}: {fr}"
        assert fr["crc_errors"] == 0 and fr["counter_errors"] == 0 and fr["length_errors"] == 0, f"{case}: {fr}"
        assert hs["status_counts"]["VALID"] >= 250 and hs["status_counts"]["CONFIG_FAULT"] == 0, hs["status_counts"]
        ecu = json.loads((out / f"{case}.ecu.json").read_text())
        assert ecu["steps"] == hs["samples"] and ecu["crc_errors"] == 0, f"{case}: ECU stats {ecu}"

    root = proc_status(out / "root.proc")
    assert root["Uid"].split()[1] == "0" and int(root["CapEff"], 16) != 0, f"control run not root: {root}"
    assert (out / "badrun.ecu_rc").read_text().strip() == "4"
    err = (out / "badrun.ecu.stderr").read_text().strip().splitlines()
    assert len(err) == 1 and "--run-as 1000" in err[0] and "cannot switch" in err[0], err
    assert (out / "badspec.ecu_rc").read_text().strip() == "4"
    err = (out / "badspec.ecu.stderr").read_text().strip().splitlines()
    assert len(err) == 1 and "--run-as '0': want UID or UID:GID" in err[0], err
