import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SYNTH = HERE.parent
ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", SYNTH.parent.parent)).resolve()
sys.path.insert(0, str(SYNTH))
import synthlib  # noqa: E402,F401  (pins the BLAS before any test imports numpy)

FIXTURE_FIT = HERE / "fixtures" / "damper_fit_reference.json"
DEFAULT_VEHICLE = ROOT / "gains" / "vehicles" / "default.toml"


@pytest.fixture(scope="session")
def vehicle():
    from synthlib.inputs import load_vehicle
    return load_vehicle(DEFAULT_VEHICLE)


@pytest.fixture(scope="session")
def fit():
    from synthlib.inputs import load_fit
    return load_fit(FIXTURE_FIT)
