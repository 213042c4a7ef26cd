"""Analytic check: with the hysteretic force switched off (alpha_a = alpha_b = 0) both damper models
are linear (Bouc-Wen: F = c0 v + k0 x; Spencer: F = [c1 s (c0 s + k0) / ((c0 + c1) s + k0) + k1] x),
so the quarter car (6)-(7) on a sine road settles to the closed-form steady state
v = Re(H(j w) a e^{j w t}). The simulated v, once the slowest mode has decayed below 1e-9, must
match amplitude and phase to 1e-7 (integrator rtol 1e-8; seen: ~3e-10)."""
import numpy as np
import pytest

import reference_model as rm


def transfer(p: dict, w: float, spencer: bool) -> complex:
    s = 1j * w
    ms, mu = p["vehicle.m_s_kg"], p["vehicle.m_u_kg"]
    ks, kt = p["vehicle.k_s_N_per_m"], p["vehicle.k_t_N_per_m"]
    i = 0.5
    if spencer:
        c0 = p["spencer.c0a_Ns_per_m"] + p["spencer.c0b_Ns_per_mA"] * i
        c1 = p["spencer.c1a_Ns_per_m"] + p["spencer.c1b_Ns_per_mA"] * i
        k0, k1 = p["spencer.k0_N_per_m"], p["spencer.k1_N_per_m"]
        zd = c1 * s * (c0 * s + k0) / ((c0 + c1) * s + k0) + k1
    else:
        c0 = p["damper.c0a_Ns_per_m"] + p["damper.c0b_Ns_per_mA"] * i
        zd = c0 * s + p["damper.k0_N_per_m"]
    K = ks + zd
    M = np.array([[ms * s * s + K, -K], [-K, mu * s * s + K + kt]])
    zs, zu = np.linalg.solve(M, np.array([0.0, kt]))
    return s * (zs - zu)  # relative velocity per metre of road


def slowest_decay(p: dict, spencer: bool) -> float:
    """Smallest |Re(eigenvalue)| of the linear model (states zs, vs, zu, vu[, y])."""
    ms, mu = p["vehicle.m_s_kg"], p["vehicle.m_u_kg"]
    ks, kt = p["vehicle.k_s_N_per_m"], p["vehicle.k_t_N_per_m"]
    i = 0.5
    if spencer:
        c0 = p["spencer.c0a_Ns_per_m"] + p["spencer.c0b_Ns_per_mA"] * i
        c1 = p["spencer.c1a_Ns_per_m"] + p["spencer.c1b_Ns_per_mA"] * i
        k0, k1 = p["spencer.k0_N_per_m"], p["spencer.k1_N_per_m"]
        # F = c1 ydot + k1 x, ydot = (c0 v + k0 (x - y)) / (c0 + c1); x = zs - zu, v = vs - vu
        g = 1.0 / (c0 + c1)
        dF = np.array([c1 * g * k0 + k1, c1 * g * c0, -(c1 * g * k0 + k1), -c1 * g * c0, -c1 * g * k0])
        A = np.zeros((5, 5))
        A[0, 1] = 1
        A[2, 3] = 1
        A[1, :] = -(np.array([ks, 0, -ks, 0, 0]) + dF) / ms
        A[3, :] = (np.array([ks, 0, -ks - kt, 0, 0]) + dF) / mu
        A[4, :] = g * np.array([k0, c0, -k0, -c0, -k0])
    else:
        c0 = p["damper.c0a_Ns_per_m"] + p["damper.c0b_Ns_per_mA"] * i
        k = ks + p["damper.k0_N_per_m"]
        A = np.array([[0, 1, 0, 0], [-k / ms, -c0 / ms, k / ms, c0 / ms], [0, 0, 0, 1],
                      [k / mu, c0 / mu, -(k + kt) / mu, -c0 / mu]])
    return float(np.min(np.abs(np.linalg.eigvals(A).real)))


@pytest.mark.parametrize("plant", ["bouc-wen", "spencer"])
@pytest.mark.parametrize("scenario,freq,amp", [("paper-2hz-low", 2.0, 14.8e-3), ("paper-3hz-low", 3.0, 10e-3),
                                               ("paper-4hz-low", 4.0, 8.2e-3)])
def test_linear_steady_state(tmp_path, plant, scenario, freq, amp):
    spencer = plant == "spencer"
    pre = "spencer" if spencer else "damper"
    kv = tmp_path / "linear.params"
    kv.write_text(f"{pre}.alpha_a_N_per_m = 0\n{pre}.alpha_b_N_per_mA = 0\n")
    p = rm.dump_params("--plant", plant, "--params", str(kv))
    sigma = slowest_decay(p, spencer)
    t_settle = np.log(1e9) / sigma + 0.1   # the driver lag (eta) is far faster than this
    periods = 8
    t_fit = np.ceil(t_settle * freq) / freq
    duration = t_fit + periods / freq + 0.01
    d, _ = rm.sim_csv(tmp_path, scenario, "--plant", plant, "--params", str(kv), "--noise-mps2", "0",
                      "--current", "const:0.5", "--duration", f"{duration:.3f}")
    t, v = d["t_s"], d["v_rel_true_mps"]
    sel = (t >= t_fit - 1e-9) & (t < t_fit + periods / freq - 1e-9)
    w = 2 * np.pi * freq
    # least-squares fit of v = a cos(wt) + b sin(wt) over whole periods
    B = np.column_stack([np.cos(w * t[sel]), np.sin(w * t[sel])])
    (a, b), *_ = np.linalg.lstsq(B, v[sel], rcond=None)
    got = a - 1j * b                       # v = Re(got e^{jwt})
    want = transfer(p, w, spencer) * amp   # road z_r = amp sin(wt) = Re(-j amp e^{jwt})
    want = want * -1j
    resid = v[sel] - B @ np.array([a, b])
    print(f"{plant} {scenario}: |V| sim {abs(got):.6f} analytic {abs(want):.6f} m/s, rel err "
          f"{abs(got - want) / abs(want):.2e}, residual RMS {np.sqrt(np.mean(resid ** 2)):.1e}, "
          f"settle {t_settle:.1f} s")
    assert abs(got - want) / abs(want) < 1e-7
    assert np.sqrt(np.mean(resid ** 2)) < 1e-7 * abs(want)
