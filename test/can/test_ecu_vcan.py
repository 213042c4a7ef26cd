"""mrobs-ecu on a real SocketCAN vcan0 (MTU 72), through the vcan harness (QEMU guest when the
host kernel has no CAN): lock-step run with injected faults and a real-time smoke run, checked by
test/can/vcan_ecu_check.py (python-can + cantools + crccheck, independent of the C code)."""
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


def test_ecu_on_vcan0():
    assert ECU.exists(), f"{ECU} not built"
    out = BUILD / "test" / "can" / "runs" / "ecu_vcan"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    p = subprocess.run([sys.executable, str(SRC / "tools" / "vcan" / "mrobs_vcan.py"), "run",
                        "--timeout", "240", "--out", str(out), "--",
                        sys.executable, str(SRC / "test" / "can" / "vcan_ecu_check.py"),
                        "--ecu", str(ECU), "--out", str(out)],
                       capture_output=True, text=True, timeout=300, cwd=SRC)
    sys.stdout.write(p.stdout)
    sys.stderr.write(p.stderr)
    assert p.returncode == 0, (p.stdout.strip().splitlines() or ["(no output)"])[-1]
    res = json.loads((out / "vcan_ecu_check.json").read_text())
    assert res["lockstep"]["ecu"]["steps"] == res["lockstep"]["samples"]
