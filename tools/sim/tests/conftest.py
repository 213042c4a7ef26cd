import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference_model as rm  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def _need_binary():
    if not rm.SIM.exists():
        pytest.fail(f"{rm.SIM} is not built (cmake --build build/host-release --target mrobs-sim)")
