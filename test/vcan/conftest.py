"""Shared helpers of the vcan0 harness tests: where the harness, the build tree and run dirs are."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SOURCE = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SOURCE / "build" / "host-release"))
HARNESS = SOURCE / "tools" / "vcan" / "mrobs_vcan.py"
sys.path.insert(0, str(HARNESS.parent))


def run_dir(name: str) -> Path:
    """A fresh run directory under the build tree (the guest can write there)."""
    d = BUILD / "test" / "vcan" / "runs" / name
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    return d


def harness(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    """The harness's command line, as a user runs it; returns exit code, stdout, stderr (text)."""
    p = subprocess.run([sys.executable, str(HARNESS), *args], capture_output=True, text=True,
                       timeout=timeout, cwd=SOURCE)
    sys.stderr.write(p.stderr)  # harness lines (transport, timings) end up in ctest's log
    return p


@pytest.fixture
def build_dir() -> Path:
    return BUILD
