"""The T-S models are exact inside the sector; the firmware step's Jacobian bounds and the DMVT
error matrix agree with finite differences of the step itself; the plant's exact z flow agrees
with a stiff ODE solver."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from synthlib import model, simcheck
from synthlib.inputs import Damper


def _stiff_damper():
    # the first fit of shared/data (gains/fit/damper_fit.json, 01:22): gamma ~ 1e10, beta ~ -gamma
    return Damper(c0a_Ns_per_m=1452.85, c0b_Ns_per_mA=8405.54, k0_N_per_m=987.93,
                  alpha_a_N_per_m=572257.7, alpha_b_N_per_mA=4373881.5, A=1.0,
                  beta_per_m_n=-9612832574.0, gamma_per_m_n=9648059545.0, n=2.0, eta_per_s=190.0)


def test_paper_ts_model_reproduces_nonlinear_derivative(vehicle, fit):
    """Eq. (20) with the exact sector premises theta1 = f1, theta2 = f2 equals (6)-(7), (1)-(5)."""
    d = fit.damper
    sec = model.sectors(d, vehicle, fit.current_max_A)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(500):
        v = rng.uniform(-sec.v_max, sec.v_max)
        zsd = rng.uniform(-1.0, 1.0)
        x = np.array([rng.uniform(-0.1, 0.1), zsd, rng.uniform(-0.02, 0.02), zsd - v,
                      rng.uniform(-sec.z_max, sec.z_max), rng.uniform(0.0, fit.current_max_A)])
        u, zr = rng.uniform(0, 1), rng.uniform(-1, 1)
        ref = model.paper_nonlinear_rhs(d, vehicle, x, u, zr)
        ts = model.paper_ts_rhs(d, vehicle, sec, x, u, zr)
        worst = max(worst, float(np.max(np.abs(ts - ref)) / np.max(np.abs(ref))))
    assert worst <= 1e-9, worst


def test_reduced_ts_model_reproduces_nonlinear_derivative(fit):
    d = fit.damper

    class V:  # envelope only
        v_max_mps, x1_max_m, Ts_s = 1.0, 0.12, 1e-3
    sec = model.sectors(d, V, fit.current_max_A)
    rng = np.random.default_rng(3)
    for _ in range(500):
        xi = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-1, 1), rng.uniform(-sec.z_max, sec.z_max)])
        a = rng.uniform(-20, 20)
        ref = model.reduced_nonlinear_rhs(d, xi, a)
        ts = model.reduced_ts_rhs(d, sec, xi, a)
        assert np.max(np.abs(ts - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_memberships_are_convex_and_reconstruct_premise():
    for p in np.linspace(-3.0, 5.0, 17):
        lo, hi = model.memberships(p, -3.0, 5.0)
        assert 0.0 <= lo <= 1.0 and abs(lo + hi - 1.0) < 1e-15
        assert abs(lo * -3.0 + hi * 5.0 - p) < 1e-12


@pytest.mark.parametrize("z_step", ["linearly-implicit", "implicit"])
def test_step_jacobian_within_sector_bounds_and_matches_finite_differences(vehicle, fit, z_step):
    d = fit.damper
    Ts = vehicle.Ts_s
    sec = model.sectors(d, vehicle, fit.current_max_A, z_step=z_step)
    rng = np.random.default_rng(11)
    for _ in range(2000):
        v = rng.uniform(-sec.v_max, sec.v_max)
        z = rng.uniform(-sec.z_max, sec.z_max)
        dv, dz = model.dphi(d, Ts, v, z, z_step)
        assert sec.dphi_dv[0] - 1e-12 <= dv <= sec.dphi_dv[1] + 1e-12
        assert sec.dphi_dz[0] - 1e-12 <= dz <= sec.dphi_dz[1] + 1e-12
        if abs(v) > 1e-3 and abs(z) > 1e-3 * sec.z_max:
            h = 1e-7
            fv = (model.phi(d, Ts, v + h * sec.v_max, z, z_step) - model.phi(d, Ts, v - h * sec.v_max, z, z_step)) / (2 * h * sec.v_max)
            fz = (model.phi(d, Ts, v, z + h * sec.z_max, z_step) - model.phi(d, Ts, v, z - h * sec.z_max, z_step)) / (2 * h * sec.z_max)
            assert abs(fv - dv) <= 1e-5 * max(abs(dv), Ts)
            assert abs(fz - dz) <= 1e-5


def test_implicit_z_step_solves_implicit_euler_and_is_contractive():
    d = _stiff_damper()
    Ts = 1e-3
    zm = model.z_max(d)
    rng = np.random.default_rng(5)
    for _ in range(2000):
        v = rng.uniform(-1, 1) * 10 ** rng.uniform(-6, 0)
        z = rng.uniform(-zm, zm)
        zp = float(model.phi_implicit(d, Ts, v, z))
        # residual of z+ = z + Ts g(v, z+)
        assert abs(zp - z - Ts * model.g(d, v, zp)) <= 1e-9 * zm
        assert abs(zp) <= zm * (1 + 1e-12)
        _, dz = model.dphi(d, Ts, v, z, "implicit")
        assert 0.0 < dz <= 1.0


def test_linearly_implicit_step_is_not_contractive_for_the_stiff_fit():
    """What made the stiff fit uncertifiable with form 1: d phi/dz >> 1 next to z = 0."""
    d = _stiff_damper()
    Ts = 1e-3
    zm = model.z_max(d)
    _, dz = model.dphi(d, Ts, 0.5, -1e-9 * zm, "linearly-implicit")
    expected = 1.0 + 2 * Ts * Ts * (d.gamma_per_m_n - d.beta_per_m_n) * 0.25 * d.A  # analytic limit z -> 0-
    assert dz == pytest.approx(expected, rel=1e-3)
    assert dz > 1e3


def test_error_matrix_is_the_linearisation_of_the_step(vehicle, fit):
    """step_error_matrix (DMVT, with the core's bias clarification) against finite differences of
    the prediction of gain_table.h step 2 written out independently here."""
    d = fit.damper
    Ts = vehicle.Ts_s

    def predict(x, am_prev, am):
        x1, v, z, b = x
        vp = v + Ts * ((am_prev + am) / 2.0 - b)
        x1p = x1 + Ts * (v + vp) / 2.0
        vm = (v + vp) / 2.0
        zp = z + Ts * model.g(d, vm, z) / (1.0 - Ts * model.J2(d, vm, z))
        return np.array([x1p, vp, zp, b])

    x = np.array([0.01, 0.2, 0.3 * model.z_max(d), 0.02])
    am_prev, am = 1.3, 1.1
    vm = x[1] + Ts * ((am_prev + am) / 2 - x[3]) / 2
    thv, thz = model.dphi(d, Ts, vm, x[2])
    M = model.step_error_matrix(Ts, thv, thz, True)
    scale = np.array([1e-3, 1e-3, 1e-3 * model.z_max(d), 1e-3])
    for k in range(4):
        e = np.zeros(4)
        e[k] = scale[k] * 1e-3
        fd = (predict(x + e, am_prev, am) - predict(x - e, am_prev, am)) / (2 * e[k])
        assert np.allclose(fd, M[:, k], rtol=1e-5, atol=1e-12 * max(1.0, abs(M[:, k]).max())), (k, fd, M[:, k])


@pytest.mark.parametrize("params", [(1.0, 11250.0, 11250.0), (1.0, 9.648e9, -9.6128e9), (1.0, 100.0, -50.0)])
def test_plant_z_flow_matches_stiff_solver(params):
    A, gam, bet = params
    zm = math.sqrt(A / (gam + bet))
    for z0 in (0.0, 0.5 * zm, -0.9 * zm, 0.999 * zm):
        for v in (0.3, -0.01):
            f = lambda t, z: [A * v - gam * abs(v) * z[0] * abs(z[0]) - bet * v * z[0] ** 2]
            r = solve_ivp(f, (0, 1e-3), [z0], method="Radau", rtol=1e-12, atol=1e-16 * zm)
            assert simcheck.z_flow(z0, v, 1e-3, A, gam, bet) == pytest.approx(r.y[0, -1], abs=1e-8 * zm)


def test_plant_substeps_converged(vehicle, fit):
    """The accuracy check's plant (default sub-steps) against 32 sub-steps: v within 1e-4 of RMS v."""
    sc = simcheck.Scenario("conv", duration_s=6.0, t_step_s=3.0)
    ref = simcheck.simulate_plant(fit.damper, vehicle, sc, 1e-3, nsub=32)
    run = simcheck.simulate_plant(fit.damper, vehicle, sc, 1e-3)
    assert np.max(np.abs(run[2] - ref[2])) <= 1e-4 * np.sqrt(np.mean(ref[2] ** 2))


@pytest.mark.parametrize("which", ["reference", "stiff", "mild"])
def test_linimp_dphi_dz_sup_bounds_the_jacobian(vehicle, fit, which):
    """The analytic supremum of d phi/dz (linearly implicit step) against dense random sampling,
    with and without the strict-region restriction J2 <= J2_s."""
    d = {"reference": fit.damper, "stiff": _stiff_damper(),
         "mild": Damper(1000, 1500, 500, 3e4, 1e5, 1.0, 2000.0, 9000.0, 2.0, 100.0)}[which]
    Ts, vmax = 1e-3, 1.0
    zm = model.z_max(d)
    rng = np.random.default_rng(9)
    v = rng.uniform(-1, 1, 200000) * 10 ** rng.uniform(-6, 0, 200000) * vmax
    z = rng.uniform(-1, 1, 200000) * 10 ** rng.uniform(-9, 0, 200000) * zm
    _, dz = model.dphi(d, Ts, v, z, "linearly-implicit")
    sup = model.linimp_dphi_dz_sup(d, Ts, vmax, 0.0)
    assert np.max(dz) <= sup * (1 + 1e-12)
    assert np.max(dz) >= 1.0 - 1e-9 + (sup - 1.0) * 0.5       # and it is nearly attained
    j2s = -15.0
    sel = model.J2(d, v, z) <= j2s
    assert np.max(dz[sel]) <= model.linimp_dphi_dz_sup(d, Ts, vmax, j2s) * (1 + 1e-12)
