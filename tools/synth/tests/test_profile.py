"""Design profiles (gains/<name>/profile.toml): validation of the file, and the committed robust
set: its certificate recomputed with numpy from design.json, its envelope, its objective channels,
and the model-mismatch accuracy it was built for (Python plant of simcheck, second implementation
of the step; the bench harness runs the C core on the same table)."""
import json

import numpy as np
import pytest

from conftest import ROOT
from synthlib import certify, simcheck
from synthlib.design import DesignConfig, build_problem
from synthlib.inputs import InputError, load_fit, load_vehicle
from synthlib.model import sectors
from synthlib.pipeline import mismatch_dampers
from synthlib.profile import load_profile

ROBUST = ROOT / "gains" / "robust"
GOOD = (ROBUST / "profile.toml").read_text()


def _write(tmp_path, text):
    p = tmp_path / "profile.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("edit, needle", [
    (lambda s: s.replace('schema = "mrobs.synthprofile/1"', 'schema = "x"'), "field 'schema'"),
    (lambda s: s.replace('name = "robust"', 'name = "paper-literal"'), "field 'name'"),
    (lambda s: s.replace('name = "robust"', 'name = "robust set"'), "field 'name'"),
    (lambda s: s + '\n[acquisition]\nq_b_mps2_per_sqrt_s = 0.02\n', "field 'seconds' missing"),
    (lambda s: s + '\n[acquisition]\nseconds = 90.0\n', "'seconds' must be <= 60"),
    (lambda s: s + '\n[acquisition]\nseconds = 2.0\nz_step = "implicit"\n', "unknown field 'z_step'"),
    (lambda s: s + '\n[acquisition]\nseconds = 5.0\nfreeze_bias = 1\n', "'freeze_bias' must be true or false"),
    (lambda s: s + '\n[acquisition]\nseconds = 5.0\nfreeze_bias = true\nq_b_mps2_per_sqrt_s = 0.02\n',
     "design field 'q_b_mps2_per_sqrt_s' has no meaning there"),
    (lambda s: s.replace("[design]", "[design]\nbias_state = false") + '\n[acquisition]\nseconds = 5.0\nfreeze_bias = true\n',
     "'freeze_bias = true' needs the bias state"),
    (lambda s: s.replace("[design]", '[design]\nz_step = "explicit"'), "'z_step' must be one of"),
    (lambda s: s.replace("v_max_mps = 2.5", "v_max_mps = -1"), "'v_max_mps'"),
    (lambda s: s.replace("[design]", "[design]\nq_zz = 1.0"), "unknown field 'q_zz'"),
    (lambda s: s.replace("h2_vertex_P = true", "h2_vertex_P = 1"), "'h2_vertex_P' must be true or false"),
    (lambda s: s.replace("decay_rate_per_s = 0.1", "decay_rate_per_s = 0.0"), "'decay_rate_per_s'"),
    (lambda s: s.replace("gate_bias_scenarios = true", "gate_bias_scenarios = false"), "needs a 'reason'"),
])
def test_bad_profile_names_the_field(tmp_path, edit, needle):
    with pytest.raises(InputError) as exc:
        load_profile(_write(tmp_path, edit(GOOD)))
    msg = str(exc.value)
    assert needle in msg and "profile.toml" in msg and "\n" not in msg


def test_profile_overrides_only_what_it_names(vehicle):
    prof = load_profile(ROBUST / "profile.toml")
    v2 = prof.vehicle(vehicle)
    assert (v2.v_max_mps, v2.accel_limit_mps2) == (2.5, 327.0)
    assert (v2.m_s_kg, v2.x1_max_m, v2.noise_rms_mps2) == (vehicle.m_s_kg, vehicle.x1_max_m, vehicle.noise_rms_mps2)
    assert prof.cfg.h2_vertex_P and prof.cfg.q_b_mps2_per_sqrt_s == 3e-4


@pytest.fixture(scope="module")
def robust():
    rec = json.loads((ROBUST / "design.json").read_text())
    prof = load_profile(ROOT / rec["inputs"]["profile"])
    veh = prof.vehicle(load_vehicle(ROOT / rec["inputs"]["vehicle"]))
    fit = load_fit(ROOT / rec["inputs"]["fit"])
    cfg = DesignConfig(**rec["design"]["config"])
    sec = sectors(fit.damper, veh, fit.current_max_A, z_step=cfg.z_step)
    prob = build_problem(fit.damper, veh, sec, cfg)
    K = [np.array(g[:prob.n], dtype=float) for g in rec["gains"]]
    return rec, veh, fit, prob, K


def test_robust_certificate_recomputed(robust):
    rec, veh, fit, prob, K = robust
    c = certify.check(prob, K, np.array(rec["design"]["P_scaled"]))
    assert c["passed"] and c["strict_lambda_max"] < 0 and c["strict_max_spectral_radius"] < 1.0
    assert c["strict_lambda_max"] == pytest.approx(rec["certificate"]["strict_lambda_max"], rel=1e-9)
    # the marginal-mode treatment of the README holds on the wider envelope: growth bounded,
    # static force-balance direction exactly marginal (eigenvalue 1)
    assert 1.0 < c["marginal_growth_per_step"] <= c["marginal_growth_bound_per_step"]
    assert max(s["residual_Acl_u_minus_u"] for s in c["marginal_static_direction"]) < 1e-12
    # J2 sector on |v| <= 2.5 m/s: -4 gamma z_max v_max (gamma = beta)
    d = fit.damper
    assert rec["sectors"]["J2_per_s"][0] == pytest.approx(-4 * d.gamma_per_m_n * rec["sectors"]["z_max_m"] * 2.5, rel=1e-9)


def test_robust_table_envelope_and_objective(robust):
    rec = robust[0]
    f = rec["table"]["fields"]
    assert f["state_max"][1] == 2.5 and f["state_min"][1] == -2.5 and f["accel_limit_mps2"] == 327.0
    ch = {c["channel"]: c for c in rec["design"]["performance_channels"]}
    z = ch["hysteresis model error (random walk on z)"]
    # the EKF baseline's q_z: z_max sqrt(Ts) per step
    assert z["per_step_m"] == pytest.approx(rec["sectors"]["z_max_m"] * np.sqrt(1e-3), rel=1e-12)
    # every scenario gated, the bias ones too (the core's start-up bias estimate, observer.h)
    assert rec["accuracy_check"]["not_gated"] == []
    assert rec["profile"]["accuracy_gate"]["bias_scenarios_gated"] is True


def test_robust_beats_default_under_damper_mismatch(robust):
    """Plant damper differs from the model (alpha x1.2, c0 x0.8, gamma/beta x2; 2 Hz paper road):
    the robust set must stay below 2 % (the old form-1 default design on this damper got
    3.3-7.2 %), and stay <= 2 % on the perfect model (the paper-test bar)."""
    rec, veh, fit, prob, K = robust
    tab = rec["table"]["fields"]
    sc = simcheck.Scenario(name="m", duration_s=20.0)
    worst = 0.0
    for _, dd in mismatch_dampers(fit.damper):
        worst = max(worst, simcheck.check(dd, veh, tab, [sc], j2_strict=prob.j2_strict)[0]["nrmse"])
    assert worst < 0.02
    perfect = simcheck.check(fit.damper, veh, tab, [sc], j2_strict=prob.j2_strict)[0]["nrmse"]
    assert perfect <= 0.02


def test_check_covers_the_profile_set_and_sees_a_changed_profile(tmp_path, capsys):
    """--check without --variant finds gains/robust (a committed set), and a profile whose content
    differs from what design.json recorded is reported as a difference (exit 1). That the unchanged
    set passes is the ctest synth.check (every committed set, robust included), so it is not re-run."""
    import shutil
    import sys as _sys
    from conftest import SYNTH
    _sys.path.insert(0, str(SYNTH))
    import mrobs_synth

    out = tmp_path / "gains"
    shutil.copytree(ROBUST, out / "robust")
    rec = json.loads((out / "robust" / "design.json").read_text())
    assert rec["inputs"]["profile"] == "gains/robust/profile.toml"
    rec["inputs"]["profile_sha256"] = "0" * 64
    (out / "robust" / "design.json").write_text(json.dumps(rec, indent=2) + "\n")
    assert mrobs_synth.main(["--check", "-q", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "gains/robust/profile.toml changed since robust/ was generated" in err
