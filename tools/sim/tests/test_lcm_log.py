"""mrobs-sim --lcm-log: every CSV row is also an mrobs.truth_t event on MROBS_TRUTH, decodable
with the Python types lcm-gen made for this build tree (host_sim/lcm)."""
import sys

import numpy as np
import pytest

import reference_model as rm


def test_lcm_log_matches_csv(tmp_path):
    types = rm.BUILD / "python" / "lcmtypes"
    if not (types / "mrobs").is_dir():
        pytest.fail(f"{types}/mrobs missing: this tree was configured without LCM (host_sim/lcm)")
    sys.path.insert(0, str(types))
    import lcm
    from mrobs import truth_t

    log = tmp_path / "run.lcm"
    d, _ = rm.sim_csv(tmp_path, "pothole", "--lcm-log", str(log), "--duration", "2")
    ev = [e for e in lcm.EventLog(str(log), "r") if e.channel == "MROBS_TRUTH"]
    assert len(ev) == d["t_s"].size == 2000
    m = [truth_t.decode(e.data) for e in ev]
    assert [x.sample for x in m] == list(range(2000))
    for col, field in [("t_s", "t_s"), ("v_rel_true_mps", "v_rel_mps"), ("accel_sprung_mps2", "accel_sprung_mps2"),
                       ("accel_unsprung_true_mps2", "accel_unsprung_true_mps2"), ("road_m", "road_m"),
                       ("current_cmd_A", "current_cmd_A"), ("z_bw_true", "z_bw_m")]:
        np.testing.assert_allclose(np.array([getattr(x, field) for x in m]), d[col], rtol=1e-8, atol=1e-12)
    # the wheel leaves the road in the pothole: status bit MROBS_SIM_WHEEL_AIRBORNE (1 << 5)
    assert any(x.plant_status & (1 << 5) for x in m)
    assert all(abs(x.damper_force_N) < 1e5 for x in m)
