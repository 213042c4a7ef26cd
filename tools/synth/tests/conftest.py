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


@pytest.fixture(scope="session")
def committed_default():
    """gains/default as committed: its design record, config, the problem rebuilt from the inputs
    it records, the gains the firmware runs (n states) and the certificate's P (scaled)."""
    import json
    from types import SimpleNamespace

    import numpy as np
    from synthlib.design import DesignConfig, build_problem
    from synthlib.inputs import load_fit, load_vehicle
    from synthlib.model import sectors

    rec = json.loads((ROOT / "gains" / "default" / "design.json").read_text())
    veh = load_vehicle(ROOT / rec["inputs"]["vehicle"])
    fit = load_fit(ROOT / rec["inputs"]["fit"])
    cfg = DesignConfig(**rec["design"]["config"])
    sec = sectors(fit.damper, veh, fit.current_max_A, z_step=cfg.z_step)
    prob = build_problem(fit.damper, veh, sec, cfg)
    K = [np.array(g[:prob.n], dtype=float) for g in rec["gains"]]
    return SimpleNamespace(rec=rec, cfg=cfg, prob=prob, K=K, P=np.array(rec["design"]["P_scaled"]),
                           fit=fit, veh=veh, sec=sec)
