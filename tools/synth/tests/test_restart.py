"""The observer (re)started from x = 0 in the middle of a drive, and the frozen-bias acquisition
phase ([acquisition] freeze_bias = true) that makes such a start converge.

References: the Python plant and step of simcheck (the second implementation of gain_table.h's
step; the C core runs the same tables in the golden and bench tests), the block structure of the
4-state error dynamics (the b row of A_d is [0 0 0 1] and y does not depend on b), and the
committed default gains. The figures the bounds come from were measured on 2026-12-20 with
gains/default (CRC 0xC2E18A76) and are recorded in its design.json
(accuracy_check.restart_mid_drive_not_gated)."""
import json
import re

import numpy as np
import pytest

from conftest import DEFAULT_VEHICLE, ROOT
from synthlib import certify, pipeline, simcheck
from synthlib.design import analyse_fixed_gains, build_problem, closed_loop, jacobian_vertices
from synthlib.model import step_error_matrix

FREEZE = """
[acquisition]
seconds = 5.0
freeze_bias = true
"""


def test_simcheck_warmup_is_the_cores():
    """simcheck skips the core's warm-up after a restart: MROBS_WARMUP_S of observer.h."""
    h = (ROOT / "firmware" / "core" / "include" / "mrobs" / "observer.h").read_text()
    m = re.search(r"#define MROBS_WARMUP_S ([0-9.]+)f", h)
    assert m and float(m.group(1)) == simcheck.CORE_WARMUP_S
    assert simcheck.warmup_s({"Ts_s": 1e-3, "acq_samples": 5000}) == 5.0
    assert simcheck.warmup_s({"Ts_s": 1e-3, "acq_samples": 0}) == simcheck.CORE_WARMUP_S


def test_restart_hold_is_the_cores_and_certified(committed_default):
    """The core's bias hold after an outage (observer.h MROBS_RESTART_HOLD_S) is simcheck's constant,
    and every committed 4-state set records a passing certificate of it (design.json bias_hold)."""
    h = (ROOT / "firmware" / "core" / "include" / "mrobs" / "observer.h").read_text()
    m = re.search(r"#define MROBS_RESTART_HOLD_S ([0-9.]+)f", h)
    assert m and float(m.group(1)) == simcheck.CORE_RESTART_HOLD_S
    n4 = 0
    for p in sorted((ROOT / "gains").glob("*/design.json")):
        rec = json.loads(p.read_text())
        if rec.get("n_states") != 4:
            assert "bias_hold" not in rec, p
            continue
        n4 += 1
        bh = rec["bias_hold"]
        assert bh["seconds"] == simcheck.CORE_RESTART_HOLD_S and bh["error_state"] == ["x1", "v", "z"], p
        assert bh["certificate"]["passed"] and bh["certificate"]["strict_lambda_max"] < 0, p
        assert rec["certificate"]["passed"] and bh["switch_to_steady_kappa"] >= 1.0, p
    assert n4 >= 1


def test_frozen_bias_error_dynamics_are_block_triangular(committed_default):
    """With the bias gain 0 the 4-state closed loop is [[M, m], [0, 1]] with M the 3-state closed
    loop of the same first three gain columns: e_b stays constant and the certificate of the
    (x1, v, z) block is the whole story (plus a bounded constant input). Checked at every strict
    and marginal block and at random interior points, against closed_loop of a 3-state problem."""
    c = committed_default
    from dataclasses import replace
    p3 = build_problem(c.fit.damper, c.veh, c.sec, replace(c.cfg, bias_state=False))
    K4 = [np.array([k[0], k[1], k[2], 0.0]) for k in c.K]
    K3 = [k[:3] for k in c.K]
    rng = np.random.default_rng(7)
    thetas = jacobian_vertices(c.prob, "strict") + jacobian_vertices(c.prob, "marginal")
    thetas += [(rng.uniform(0, 0.002), rng.uniform(0.09, 1.0)) for _ in range(20)]
    for jJ in range(4):
        for s in (0.0, 0.37, 1.0):
            for th in thetas:
                A4 = closed_loop(c.prob, K4, jJ, s, s, th)
                A3 = closed_loop(p3, K3, jJ, s, s, th)
                assert np.allclose(A4[:3, :3], A3, rtol=0, atol=1e-15)
                assert np.array_equal(A4[3], [0.0, 0.0, 0.0, 1.0])
    # and the output row has no b entry (the reason the split is exact)
    assert c.prob.C_of(0.5).ravel()[3] == 0.0
    assert np.array_equal(step_error_matrix(1e-3, 0.001, 0.5, True)[3], [0.0, 0.0, 0.0, 1.0])


def test_frozen_bias_block_certificate_and_a_perturbed_gain(committed_default):
    """The analysis LMI finds a P for the committed gains' (x1, v, z) block that the numpy
    certificate accepts; the same check rejects that P once a gain is perturbed."""
    c = committed_default
    from dataclasses import replace
    p3 = build_problem(c.fit.damper, c.veh, c.sec, replace(c.cfg, bias_state=False))
    K3 = [k[:3].copy() for k in c.K]
    res = analyse_fixed_gains(p3, K3, log=lambda *_: None)
    cert = certify.check(p3, K3, res["P_scaled"])
    assert cert["passed"] and cert["strict_lambda_max"] < 0 and cert["marginal_passed"]
    bad = [k.copy() for k in K3]
    bad[6][1] *= 3.0                  # the v gain of gain vertex 6 (J1 hi, J2 hi, 0 A)
    assert not certify.check(p3, bad, res["P_scaled"])["passed"]


@pytest.fixture(scope="module")
def freeze_built(tmp_path_factory):
    """gains/default's profile plus [acquisition] freeze_bias, built by the pipeline from the
    committed inputs (LMI, analysis, certificate; accuracy check off: the restart runs below)."""
    from synthlib.inputs import load_fit, load_vehicle
    from synthlib.profile import load_profile

    d = tmp_path_factory.mktemp("freeze")
    rec0 = json.loads((ROOT / "gains" / "default" / "design.json").read_text())
    text = (ROOT / rec0["inputs"]["profile"]).read_text().replace('name = "default"', 'name = "freeze"') + FREEZE
    (d / "profile.toml").write_text(text)
    prof = load_profile(d / "profile.toml")
    veh = prof.vehicle(load_vehicle(ROOT / rec0["inputs"]["vehicle"]))
    fit_path = ROOT / rec0["inputs"]["fit"]
    fit = load_fit(fit_path)
    rec = pipeline.build_dmvt(veh, fit, prof.cfg, ROOT, DEFAULT_VEHICLE, fit_path, d / "out",
                              log=lambda *_: None, sim=False, profile=prof)
    return rec, rec0, veh, fit


def test_freeze_bias_table_is_the_steady_gains_without_the_bias_column(freeze_built):
    rec, rec0, _, _ = freeze_built
    f = rec["table"]["fields"]
    assert f["acq_samples"] == 5000
    assert rec["gains"] == rec0["gains"]          # the steady set is not touched
    for ga, g in zip(f["gain_acq"], f["gain"]):
        assert ga[:3] == g[:3] and ga[3] == 0.0
    a = rec["acquisition"]
    assert a["freeze_bias"] and a["error_state"] == ["x1", "v", "z"] and a["certificate"]["passed"]
    assert rec["certificate"]["passed"] and a["switch_to_steady_kappa"] >= 1.0


def test_restart_mid_drive_converges_with_the_bias_frozen(freeze_built):
    """Observer started from x = 0 at four phases of the moving 2 Hz run. The table's phases alone
    (the core's Kalman acquisition off, acq_s = 0): committed default (steady gains throughout, 2 s
    warm-up) measured 14-22 mm/s max |error| after its warm-up (the bias state soaks up part of the
    start transient and gives it back over ~10 s); frozen bias for 5 s: 1.7-2.9 mm/s after it.
    With the core's Kalman acquisition (the default, observer.h) the committed gains converge as
    well: 1.70-1.72 mm/s. Bounds with margin on both sides, so the test fails if the freeze or the
    acquisition stopped working, or if the steady set's restart behaviour changed without notice."""
    rec, rec0, veh, fit = freeze_built
    tab_f = rec["table"]["fields"]
    tab_0 = rec0["table"]["fields"]
    scs = pipeline.restart_scenarios()
    # the table alone: the core's Kalman acquisition and its start-up bias estimate off (the fit
    # would read the uncorrected start transient of a start in motion as a bias)
    r0 = simcheck.check(fit.damper, veh, tab_0, scs, acq_s=0.0, bias_ls_s=0.0)
    rf = simcheck.check(fit.damper, veh, tab_f, scs, acq_s=0.0, bias_ls_s=0.0)
    ra = simcheck.check(fit.damper, veh, tab_0, scs)
    ea = [r["max_error_after_warmup_mps"] for r in ra]
    assert max(ea) < 0.005 and max(r["nrmse"] for r in ra) < 0.01, ea
    e0 = [r["max_error_after_warmup_mps"] for r in r0]
    ef = [r["max_error_after_warmup_mps"] for r in rf]
    assert [r["skipped_warmup_s"] for r in r0 + rf] == pytest.approx([2.0] * 4 + [5.0] * 4, rel=1e-6)
    assert min(e0) > 0.010, e0
    assert max(ef) < 0.005, ef
    assert max(r["nrmse"] for r in rf) < 0.01 < min(r["nrmse"] for r in r0)
    # the committed record holds the same figures (regenerated by tools/mrobs synth)
    rec_r = rec0["accuracy_check"]["restart_mid_drive_not_gated"]
    assert [r["max_error_after_warmup_mps"] for r in rec_r] == pytest.approx(ea, rel=1e-9)
