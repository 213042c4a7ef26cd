"""Shared fixtures for the damper-fit tests: locate the fitter binary of the build tree."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def fitter() -> Path:
    build = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
    for cand in (build / "tools" / "fit" / "mrobs-fit", build / "fit" / "mrobs-fit"):
        if cand.is_file():
            return cand
    pytest.fail(f"mrobs-fit not found under {build} (build the host tree first)")
