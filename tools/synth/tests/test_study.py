"""The certificate study's machinery (synthlib/study.py) is checked against what is known
independently before its findings are believed: the committed certificate (certify.py, numpy),
spectral radii (a necessary condition no LMI can beat), the Kalman filter's own equations, and a
direct iteration of the error recursion."""
import math
from dataclasses import replace

import numpy as np
import pytest

from synthlib import study
from synthlib.design import build_problem
from synthlib.model import step_error_matrix


@pytest.fixture(scope="module")
def committed(committed_default):
    c = committed_default
    return c.rec, c.cfg, c.prob, c.K, c.fit, c.veh, c.sec


def test_analysis_lmi_agrees_with_the_committed_certificate(committed):
    rec, cfg, prob, K, *_ = committed
    assert rec["certificate"]["passed"]
    # the committed gains have a common P at their certified decay (certify.py found one) ...
    assert study.common_P_feasible(prob, study.all_pairs(prob, K), cfg.decay_rate_per_s).startswith("optimal")
    # ... and none at a decay faster than their slowest vertex (spectral radius: necessary condition)
    slowest = min(study.radii(prob, K)["own_vertex_decay_per_s"])
    assert study.common_P_feasible(prob, study.all_pairs(prob, K), 3.0 * slowest).startswith("infeasible")


def test_switching_bound_is_consistent_with_the_certificate(committed):
    rec, cfg, prob, K, *_ = committed
    # a certificate with decay rho bounds every product of strict closed loops by rho^len, so no
    # periodic switching may show a slower decay than the certified one
    lb = study.switching_lower_bound(prob, K)
    assert lb["decay_per_s"] >= cfg.decay_rate_per_s


def test_frozen_kalman_gains_satisfy_the_filter_equations(committed):
    _, cfg, prob, *_ = committed
    K = study.frozen_kalman_gains(prob)
    C = prob.C_of(0.5 * prob.i_max)
    R = prob.Dv @ prob.Dv.T
    for j in (0, 7):
        th = prob.design_theta[j]
        A = step_error_matrix(prob.Ts, th[0], th[1], True)
        Q = prob.Bw(th) @ prob.Bw(th).T
        # iterate the covariance recursion to steady state: the gain must be the DARE's
        Pm = np.eye(prob.n) * 1e-6
        for _ in range(200000):
            Kk = Pm @ C.T / (C @ Pm @ C.T + R)
            Pn = A @ ((np.eye(prob.n) - Kk @ C) @ Pm) @ A.T + Q
            if np.max(np.abs(Pn - Pm)) <= 1e-12 * np.max(np.abs(Pm)):
                break
            Pm = Pn
        assert np.allclose(Kk.ravel(), K[j], rtol=1e-4, atol=1e-12), (j, Kk.ravel(), K[j])


def test_destabilising_switching_pattern_grows_when_iterated(committed):
    """The study's claim that instantaneous 0 <-> i_max current switching destabilises the
    frozen-optimal gains (q_b = 0.02): iterate the error recursion along the reported pattern."""
    _, cfg, prob, *_ = committed
    pq = build_problem(committed[4].damper, committed[5], committed[6], replace(cfg, q_b_mps2_per_sqrt_s=0.02))
    K = study.frozen_kalman_gains(pq)
    lb = study.switching_lower_bound(prob, K, matched=True)
    assert lb["decay_per_s"] < 0.0
    pat = lb["worst_pattern"]
    th = [prob.design_theta[2 * jJ] for jJ in range(4)]

    def mat(desc):
        jJ = int(desc.split()[1])
        s = float(desc.rsplit("i = ", 1)[1].split()[0]) / prob.i_max
        return (np.eye(prob.n) - np.outer(K[2 * jJ], prob.C_of(s * prob.i_max))) @ step_error_matrix(
            prob.Ts, th[jJ][0], th[jJ][1], True)

    A1, A2 = mat(pat["first"]), mat(pat["then"])
    e = np.random.default_rng(3).standard_normal(prob.n) * np.diag(prob.S)
    n0 = np.linalg.norm(np.linalg.solve(prob.S, e))
    steps = 0
    while steps < 20000:           # 20 s of 1 kHz steps
        for _ in range(pat["steps_first"]):
            e = A1 @ e
        for _ in range(pat["steps_then"]):
            e = A2 @ e
        steps += pat["steps_first"] + pat["steps_then"]
    growth = math.log(np.linalg.norm(np.linalg.solve(prob.S, e)) / n0) / (steps * prob.Ts)
    assert growth > 0.5 * -lb["decay_per_s"]


@pytest.mark.parametrize("args, field", [(["--q-b", "abc"], "--q-b"), (["--q-b", "nan"], "--q-b"),
                                         (["--q-b", "0.003,-1"], "--q-b"), (["--profile", "nosuch"], "nosuch")])
def test_study_cli_bad_input_is_one_line_naming_the_field(args, field, tmp_path):
    import subprocess
    import sys

    from conftest import ROOT
    p = subprocess.run([sys.executable, ROOT / "tools" / "synth" / "certificate_study.py", *args,
                        "--json", tmp_path / "s.json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], p.stderr
    assert not (tmp_path / "s.json").exists()


def test_restricted_synthesis_finds_the_current_binding(committed):
    """binding_dimension's LMI: consistent with the committed certificate (its gains and P satisfy
    the restricted problem at the certified decay, so the synthesis must be feasible there), and the
    finding it reports: on the fast-z region a decay of 5 /s is certifiable at one current (0 A) but
    not with one gain over both currents (measured 2026-12-20: up to 30 /s at 0 A, 2 /s both)."""
    rec, cfg, prob, K, *_ = committed
    assert study.restricted_feasible(prob, cfg.decay_rate_per_s, -5000.0).startswith("optimal")
    assert study.restricted_feasible(prob, 5.0, -5000.0, currents=(0.0,)).startswith("optimal")
    assert study.restricted_feasible(prob, 5.0, -5000.0).startswith("infeasible")
