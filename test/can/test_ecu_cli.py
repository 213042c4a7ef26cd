"""mrobs-ecu's command line and interface errors on the host (no CAN needed): every failure is one
line on stderr naming the problem, with the documented exit code (2 usage, 3 CAN interface)."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

SRC = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SRC / "build" / "host-release"))
ECU = BUILD / "firmware" / "port" / "linux" / "mrobs-ecu"


def run(*args: str) -> subprocess.CompletedProcess:
    assert ECU.exists(), f"{ECU} not built"
    return subprocess.run([str(ECU), *args], capture_output=True, text=True, timeout=20)


@pytest.mark.parametrize("args, needle", [
    ((), "--can IFACE is required"),
    (("--can",), "unknown or incomplete option '--can'"),
    (("--can", "vcan0", "--bogus"), "unknown or incomplete option '--bogus'"),
    (("--can", "vcan0", "--max-steps", "0"), "--max-steps '0'"),
    (("--can", "vcan0", "--lockstep-wait-ms", "x"), "--lockstep-wait-ms 'x'"),
    (("--can", "vcan0", "--duration-s", "-1"), "--duration-s '-1'"),
    (("--can", "vcan0", "--rt-priority", "100"), "--rt-priority '100'"),
    (("--can", "vcan0", "--rcvbuf", "12"), "--rcvbuf '12'"),
])
def test_usage_errors(args, needle):
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mrobs-ecu: error: ") and needle in lines[0], r.stderr


def test_missing_interface_is_one_line():
    # Without kernel CAN (CI here): "no SocketCAN"; with it (a laptop): "not found". Both exit 3.
    r = run("--can", "mrobsnone0", "--max-steps", "1")
    assert r.returncode == 3, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mrobs-ecu: error: "), r.stderr
    assert ("no SocketCAN" in lines[0]) or ("'mrobsnone0' not found" in lines[0]), lines[0]


def test_interface_name_too_long():
    r = run("--can", "x" * 16)
    assert r.returncode == 3
    assert "longer than 15" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_help():
    r = run("--help")
    assert r.returncode == 0 and "--lockstep" in r.stdout and "--can IFACE" in r.stdout
