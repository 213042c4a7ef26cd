"""Quick accuracy check of a gain table: the observer step exactly as gain_table.h specifies it,
run on an independent Bouc-Wen quarter-car plant (eqs. 1-7 integrated with RK4 sub-steps).

Paper test (Section IV): sine road, current 0 A then a step at 15 s (the paper's 1.06 / 2.12 A
mapped to this damper's 0.5 / 1.0 A), white noise per accelerometer at 1 kHz, optional constant
bias per channel. NRMSE = RMS(v_hat - v) / RMS(v), first second skipped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .inputs import Damper, Vehicle


@dataclass(frozen=True)
class Scenario:
    name: str
    freq_Hz: float = 2.0
    amp_m: float = 0.0148
    i_step_A: float = 1.0
    t_step_s: float = 15.0
    duration_s: float = 30.0
    noise_rms_mps2: float = 0.02
    bias_s_mps2: float = 0.0
    bias_u_mps2: float = 0.0
    seed: int = 1
    # > 0: after t_step_s the command switches between i_step_A and 0 A at this rate (an on/off
    # semi-active law's command), on for i_on_share of each period; 0: a plain step
    i_switch_Hz: float = 0.0
    i_on_share: float = 0.5
    # > 0: the observer starts (from x = 0, as after an ECU restart or a re-initialisation) at this
    # time of a moving run instead of with the plant at rest; NRMSE is then taken after the core's
    # warm-up from that start (warmup_s), and the largest error after it is reported too
    observer_start_s: float = 0.0


# firmware/core/include/mrobs/observer.h MROBS_WARMUP_S: the core reports its warm-up for
# max(MROBS_WARMUP_S, acq_samples Ts) after every (re)initialisation (tests check the two agree)
CORE_WARMUP_S = 2.0
# observer.h MROBS_RESTART_HOLD_S: after an outage of a running estimate the core re-initialises with
# the learnt b kept and held this long (synth certifies that phase; tests check the two agree)
CORE_RESTART_HOLD_S = 5.0


# observer.h "Kalman acquisition": for the first MROBS_ACQ_S after every (re)initialisation step 4
# uses the Kalman gain of the step linearised at the estimate (x1, v, z; b not corrected), with
# this sensor noise per accelerometer and these initial standard deviations (z: half its bound)
CORE_ACQ_S = 0.4
CORE_ACQ_NOISE_MPS2 = 0.03
CORE_ACQ_P0_X1_M = 0.01
CORE_ACQ_P0_V_MPS = 0.3
# observer.h "Start-up bias estimate": over the first MROBS_BIAS_LS_S after init the core fits the
# bias error to the innovations through the sensitivity S = dx/db0 and applies it once if
# |d| > MROBS_BIAS_LS_T cluster-robust standard errors over MROBS_BIAS_LS_BLOCKS blocks
CORE_BIAS_LS_S = 1.0
CORE_BIAS_LS_BLOCKS = 10
CORE_BIAS_LS_T = 4.78


def warmup_s(tab: dict) -> float:
    return max(CORE_WARMUP_S, int(tab.get("acq_samples", 0)) * tab["Ts_s"])


def z_flow(z0: float, v: float, tau_s: float, A: float, gam: float, bet: float) -> float:
    """Exact solution of eq. (2) with n = 2 over tau_s seconds at constant v.

    With u = z sign(v): u' = |v| (A - K u^2), K = gamma sign(u) + beta. K > 0: tanh branch
    (saturates at sqrt(A/K)); K < 0: tan branch (u rises to 0, then the K > 0 branch). Exact for
    any stiffness: the fitted constants make z' stiff far beyond what explicit steps can follow."""
    if v == 0.0 or tau_s <= 0.0:
        return z0
    sv = 1.0 if v > 0 else -1.0
    u = z0 * sv
    T = abs(v) * tau_s
    for _ in range(3):
        if T <= 0.0:
            break
        K = gam * (1.0 if u >= 0.0 else -1.0) + bet
        if u >= 0.0:
            if K <= 0.0:
                u += A * T        # cannot happen with gamma >= |beta| unless K == 0
                break
            a = math.sqrt(A / K)
            r = math.sqrt(A * K)
            u = a * math.tanh(r * T + math.atanh(min(u / a, 1.0 - 1e-15)))
            break
        # u < 0: K = beta - gamma <= 0 (inputs require |beta| <= gamma)
        if K == 0.0:                    # gamma == beta: u' = |v| A until u reaches 0
            t0 = -u / A
            if t0 >= T:
                u += A * T
                break
            T -= t0
            u = 0.0
            continue
        b = math.sqrt(A / -K)
        r = math.sqrt(-A * K)
        t0 = -math.atan(u / b) / r      # "time" (in |v| t) to reach u = 0
        if t0 >= T:
            u = b * math.tan(r * T + math.atan(u / b))
            break
        T -= t0
        u = 0.0
    return u * sv


def default_substeps(d: Damper, veh: Vehicle, Ts: float) -> int:
    """Sub-steps per sample for the splitting: 2 (error < 1e-4 of RMS v against 32 sub-steps with
    the reference damper) unless the z dynamics are stiff, where the splitting error of the
    z <-> mechanics coupling grows with Ts |J2_min|."""
    zm = math.sqrt(d.A / (d.gamma_per_m_n + d.beta_per_m_n))
    j2min = 2.0 * (d.gamma_per_m_n + abs(d.beta_per_m_n)) * zm * veh.v_max_mps
    return int(min(64, max(2, 2 * math.ceil(Ts * j2min / 50.0))))


def simulate_plant(d: Damper, veh: Vehicle, sc: Scenario, Ts: float, nsub: int | None = None):
    """Quarter car (6)-(7) with the Bouc-Wen damper (1)-(5). Strang splitting per sub-step: exact
    z flow (z_flow) for half a sub-step, RK4 of the mechanical states and the current with z held,
    exact z flow for the other half. Returns accel_s, accel_u (true), v true, command u per sample."""
    n = int(round(sc.duration_s / Ts))
    ms, mu, ks, kt = veh.m_s_kg, veh.m_u_kg, veh.k_s_N_per_m, veh.k_t_N_per_m
    c0a, c0b, k0 = d.c0a_Ns_per_m, d.c0b_Ns_per_mA, d.k0_N_per_m
    aa, ab, A, bet, gam, eta = (d.alpha_a_N_per_m, d.alpha_b_N_per_mA, d.A, d.beta_per_m_n,
                                d.gamma_per_m_n, d.eta_per_s)
    w = 2.0 * math.pi * sc.freq_Hz
    nsub = default_substeps(d, veh, Ts) if nsub is None else nsub
    h = Ts / nsub

    def rhs(t, s, z, u):
        zs, zsd, zu, zud, i = s
        zr = sc.amp_m * math.sin(w * t)
        v = zsd - zud
        F = (c0a + c0b * i) * v + k0 * (zs - zu) + (aa + ab * i) * z
        return (zsd, (-ks * (zs - zu) - F) / ms, zud, (ks * (zs - zu) - kt * (zu - zr) + F) / mu,
                -eta * (i - u))

    def acc(t, s, z):
        zs, zsd, zu, zud, i = s
        zr = sc.amp_m * math.sin(w * t)
        v = zsd - zud
        F = (c0a + c0b * i) * v + k0 * (zs - zu) + (aa + ab * i) * z
        return (-ks * (zs - zu) - F) / ms, (ks * (zs - zu) - kt * (zu - zr) + F) / mu

    s = (0.0,) * 5
    z = 0.0
    j2 = np.empty(n)
    acc_s = np.empty(n)
    acc_u = np.empty(n)
    vtrue = np.empty(n)
    tk = np.arange(n) * Ts
    ucmd = np.where(tk >= sc.t_step_s, sc.i_step_A, 0.0)
    if sc.i_switch_Hz > 0.0:
        on = np.mod((tk - sc.t_step_s) * sc.i_switch_Hz, 1.0) < sc.i_on_share
        ucmd = np.where(on, ucmd, 0.0)
    t = 0.0
    for k in range(n):
        if k > 0:
            u = float(ucmd[k])  # held over (t_{k-1}, t_k]: matches the exact discretisation of (5)
            for _ in range(nsub):
                z = z_flow(z, s[1] - s[3], 0.5 * h, A, gam, bet)
                k1 = rhs(t, s, z, u)
                s2 = tuple(a + 0.5 * h * b for a, b in zip(s, k1))
                k2 = rhs(t + 0.5 * h, s2, z, u)
                s3 = tuple(a + 0.5 * h * b for a, b in zip(s, k2))
                k3 = rhs(t + 0.5 * h, s3, z, u)
                s4 = tuple(a + h * b for a, b in zip(s, k3))
                k4 = rhs(t + h, s4, z, u)
                s = tuple(a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
                          for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))
                z = z_flow(z, s[1] - s[3], 0.5 * h, A, gam, bet)
                t += h
            t = k * Ts
        acc_s[k], acc_u[k] = acc(t, s, z)
        vtrue[k] = s[1] - s[3]
        j2[k] = -2.0 * gam * abs(vtrue[k]) * abs(z) - 2.0 * bet * vtrue[k] * z
    simulate_plant.last_J2 = j2
    return acc_s, acc_u, vtrue, ucmd


def run_observer(tab: dict, acc_s, acc_u, ucmd, acq_s: float = CORE_ACQ_S, bias_ls_s: float = CORE_BIAS_LS_S):
    """gain_table.h steps 1-4, in float64. tab: the table fields as a dict (see emit.table_fields).
    acq_s: length of the core's Kalman acquisition (mrobs_observer_set_acquisition; 0: off).
    bias_ls_s: window of the core's start-up bias estimate (mrobs_observer_set_bias_estimate;
    0: off). run_observer.last_bias_ls: (d, variance, applied) of the last run's window."""
    Ts = tab["Ts_s"]
    ns = tab["n_states"]
    ms, ks, c0a, c0b, k0 = tab["m_s_kg"], tab["k_s_N_per_m"], tab["c0a_Ns_per_m"], tab["c0b_Ns_per_mA"], tab["k0_N_per_m"]
    aa, ab, A, bet, gam = tab["alpha_a_N_per_m"], tab["alpha_b_N_per_mA"], tab["A"], tab["beta_per_m2"], tab["gamma_per_m2"]
    lag, imax = tab["current_lag"], tab["current_max_A"]
    pmin, pmax = tab["premise_min"], tab["premise_max"]
    smin, smax = tab["state_min"], tab["state_max"]
    Kcols = [[float(tab["gain"][j][q]) for j in range(8)] for q in range(4)]
    Kacq = [[float(tab["gain_acq"][j][q]) for j in range(8)] for q in range(4)]
    n_acq = int(tab.get("acq_samples", 0))
    implicit = tab["form"] == 2
    n = len(acc_s)
    vhat = np.empty(n)
    # Kalman acquisition (observer.h): covariance of (x1, v, z), its guard rails as in the core
    n_kf = int(acq_s / Ts + 0.5)
    zb = max(smax[2], -smin[2])
    p0_var = np.array([CORE_ACQ_P0_X1_M ** 2, CORE_ACQ_P0_V_MPS ** 2, (0.5 * zb) ** 2])
    P = np.diag(p0_var)
    sn2 = CORE_ACQ_NOISE_MPS2 ** 2
    x1 = v = z = b = 0.0
    i = 0.0
    am_prev = None
    # start-up bias estimate (observer.h): S = dx/db0 of (x1, v, z, b), block sums of phi r, phi^2
    ls_blk = int(bias_ls_s / Ts / CORE_BIAS_LS_BLOCKS + 0.5)
    ls_on = ls_blk > 0 and ns == 4
    S = np.array([0.0, 0.0, 0.0, 1.0])
    ls_a = ls_b = 0.0
    ls_sum = np.zeros(5)
    run_observer.last_bias_ls = (0.0, 0.0, False)
    for k in range(n):
        u = min(max(float(ucmd[k]), 0.0), imax)
        i = i + lag * (u - i)
        am = float(acc_s[k] - acc_u[k])
        if am_prev is None:
            am_prev = am
        a = am - b
        a_prev = am_prev - b          # clarification: both samples corrected with b_{k-1}
        vp = v + Ts * (a_prev + a) / 2.0
        x1p = x1 + Ts * (v + vp) / 2.0
        vm = (v + vp) / 2.0
        if implicit:
            sv = 1.0 if vm > 0 else (-1.0 if vm < 0 else 0.0)
            if sv == 0.0:
                zp = z
            else:
                tau = Ts * abs(vm)
                c = z * sv + tau * A
                Kq = gam + bet if c >= 0 else bet - gam
                zp = sv * 2.0 * c / (1.0 + math.sqrt(1.0 + 4.0 * tau * Kq * c))
        else:
            j2 = -2.0 * gam * abs(vm) * abs(z) - 2.0 * bet * vm * z
            gz = A * vm - gam * abs(vm) * z * abs(z) - bet * vm * z * z
            zp = z + Ts * gz / (1.0 - Ts * j2)
        am_prev = am
        if k < n_kf or ls_on:
            # d z-/d vm and d z-/d z of the z step; F = [[1, Ts, 0], [0, 1, 0], [0, dzdv, dzdz]]
            svm = 1.0 if vm > 0 else (-1.0 if vm < 0 else 0.0)
            if implicit:
                j1z = A - gam * svm * zp * abs(zp) - bet * zp * zp
                j2z = -2.0 * gam * abs(vm) * abs(zp) - 2.0 * bet * vm * zp
                dzdz, dzdv = 1.0 / (1.0 - Ts * j2z), Ts * j1z / (1.0 - Ts * j2z)
            else:
                den = 1.0 - Ts * j2
                j1m = A - gam * svm * z * abs(z) - bet * z * z
                szz = 1.0 if z > 0 else (-1.0 if z < 0 else 0.0)
                dj2dz = -2.0 * gam * abs(vm) * szz - 2.0 * bet * vm
                dj2dv = -2.0 * gam * svm * abs(z) - 2.0 * bet * z
                dzdz = 1.0 + Ts * j2 / den + Ts * Ts * gz * dj2dz / den ** 2
                dzdv = Ts * j1m / den + Ts * Ts * gz * dj2dv / den ** 2
        if k < n_kf:
            F = np.array([[1.0, Ts, 0.0], [0.0, 1.0, 0.0], [0.0, dzdv, dzdz]])
            G = np.array([Ts * Ts / 2.0, Ts, dzdv * Ts / 2.0])
            P = F @ P @ F.T + 2.0 * sn2 * np.outer(G, G)
            P[2, 2] += zb * zb * Ts
        if ls_on:
            # S- = F S with the b column: v- and x1- move with -b (trapezoid in a - b)
            sv_ = S[1] - Ts * S[3]
            svm_ = 0.5 * (S[1] + sv_)
            S = np.array([S[0] + Ts * svm_, sv_, dzdv * svm_ + dzdz * S[2], S[3]])
        sv = 1.0 if vp > 0 else (-1.0 if vp < 0 else 0.0)
        p0 = min(max(i, pmin[0]), pmax[0])
        p1 = min(max(A - gam * sv * zp * abs(zp) - bet * zp * zp, pmin[1]), pmax[1])
        p2 = min(max(-2.0 * gam * abs(vp) * abs(zp) - 2.0 * bet * vp * zp, pmin[2]), pmax[2])
        l0 = (pmax[0] - p0) / (pmax[0] - pmin[0])
        l1 = (pmax[1] - p1) / (pmax[1] - pmin[1])
        l2 = (pmax[2] - p2) / (pmax[2] - pmin[2])
        u0, u1, u2 = 1.0 - l0, 1.0 - l1, 1.0 - l2
        # vertex j: bit0 current hi, bit1 J1 hi, bit2 J2 hi (gain_table.h step 3)
        h = (l0 * l1 * l2, u0 * l1 * l2, l0 * u1 * l2, u0 * u1 * l2,
             l0 * l1 * u2, u0 * l1 * u2, l0 * u1 * u2, u0 * u1 * u2)
        y = -((ks + k0) * x1p + (c0a + c0b * i) * vp + (aa + ab * i) * zp) / ms
        r_ = float(acc_s[k]) - y
        kk = [sum(hj * kj for hj, kj in zip(h, col)) for col in (Kacq if k < n_acq else Kcols)]
        if k < n_kf:
            # Kalman gain with the sprung noise in both the input and the output: S = -sn^2 Gk
            H = np.array([-(ks + k0), -(c0a + c0b * i), -(aa + ab * i)]) / ms
            Gk = np.array([Ts * Ts / 4.0, Ts / 2.0, dzdv * Ts / 4.0])
            pxy = P @ H - sn2 * Gk
            pyy = float(H @ pxy) - sn2 * float(H @ Gk) + sn2
            Kk = pxy / pyy
            P = P - np.outer(Kk, pxy)
            P = (P + P.T) / 2.0
            d = np.clip(np.diag(P), 1e-24, 100.0 * p0_var)
            for (a_, c_) in ((0, 1), (0, 2), (1, 2)):
                lim = d[a_] * d[c_]
                if P[a_, c_] ** 2 > lim:
                    P[a_, c_] = P[c_, a_] = lim / P[a_, c_]
            P[np.diag_indices(3)] = d
            kk = [float(Kk[0]), float(Kk[1]), float(Kk[2]), 0.0]
        xn = np.array([x1p + kk[0] * r_, vp + kk[1] * r_, zp + kk[2] * r_, b + kk[3] * r_])
        if ls_on:
            Hs = np.array([-(ks + k0), -(c0a + c0b * i), -(aa + ab * i)]) / ms
            phi = float(Hs @ S[:3])
            S = S - np.array(kk[:4]) * phi
            ls_a += phi * r_
            ls_b += phi * phi
            if (k + 1) % ls_blk == 0:
                ls_sum += np.array([ls_a, ls_b, ls_a * ls_a, ls_a * ls_b, ls_b * ls_b])
                ls_a = ls_b = 0.0
                if k + 1 >= ls_blk * CORE_BIAS_LS_BLOCKS:
                    ls_on = False
                    if ls_sum[1] > 0.0:
                        M = float(CORE_BIAS_LS_BLOCKS)
                        dd = ls_sum[0] / ls_sum[1]
                        var = (ls_sum[2] - 2.0 * dd * ls_sum[3] + dd * dd * ls_sum[4]) / ls_sum[1] ** 2 * M / (M - 1.0)
                        applied = dd * dd > CORE_BIAS_LS_T ** 2 * var
                        if applied:
                            xn = xn + S * dd
                        run_observer.last_bias_ls = (float(dd), float(var), bool(applied))
        x1 = min(max(xn[0], smin[0]), smax[0])
        v = min(max(xn[1], smin[1]), smax[1])
        z = min(max(xn[2], smin[2]), smax[2])
        b = min(max(xn[3], smin[3]), smax[3]) if ns == 4 else 0.0
        vhat[k] = v
    return vhat


def nrmse(vhat, vtrue, Ts: float, skip_s: float = 1.0) -> float:
    k0 = int(round(skip_s / Ts))
    e = vhat[k0:] - vtrue[k0:]
    return float(np.sqrt(np.mean(e * e)) / np.sqrt(np.mean(vtrue[k0:] ** 2)))


def paper_scenarios(noise: float, bias: float, duration_s: float = 30.0) -> list[Scenario]:
    out = []
    for f, a in ((2.0, 0.0148), (4.0, 0.0082)):
        for istep in (0.5, 1.0):
            out.append(Scenario(name=f"{f:g}Hz-{a * 1000:g}mm-{istep:g}A", freq_Hz=f, amp_m=a,
                                i_step_A=istep, duration_s=duration_s, noise_rms_mps2=noise))
            if bias > 0.0:
                out.append(Scenario(name=f"{f:g}Hz-{a * 1000:g}mm-{istep:g}A-bias+-", freq_Hz=f, amp_m=a,
                                    i_step_A=istep, duration_s=duration_s, noise_rms_mps2=noise,
                                    bias_s_mps2=bias, bias_u_mps2=-bias))
                out.append(Scenario(name=f"{f:g}Hz-{a * 1000:g}mm-{istep:g}A-bias++", freq_Hz=f, amp_m=a,
                                    i_step_A=istep, duration_s=duration_s, noise_rms_mps2=noise,
                                    bias_s_mps2=bias, bias_u_mps2=bias))
    return out


_PLANT_CACHE: dict = {}


def check(d: Damper, veh: Vehicle, tab: dict, scenarios: list[Scenario], j2_strict: float | None = None,
          acq_s: float = CORE_ACQ_S, bias_ls_s: float = CORE_BIAS_LS_S) -> list[dict]:
    Ts = tab["Ts_s"]
    res = []
    for sc in scenarios:
        key = (d, veh, sc.freq_Hz, sc.amp_m, sc.i_step_A, sc.t_step_s, sc.duration_s, Ts, sc.i_switch_Hz, sc.i_on_share)
        if key not in _PLANT_CACHE:
            _PLANT_CACHE[key] = simulate_plant(d, veh, sc, Ts) + (simulate_plant.last_J2,)
        acc_s, acc_u, vtrue, ucmd, j2 = _PLANT_CACHE[key]
        rng = np.random.default_rng(sc.seed)
        ms_ = acc_s + sc.noise_rms_mps2 * rng.standard_normal(len(acc_s)) + sc.bias_s_mps2
        mu_ = acc_u + sc.noise_rms_mps2 * rng.standard_normal(len(acc_u)) + sc.bias_u_mps2
        ks = int(round(sc.observer_start_s / Ts))
        vhat = run_observer(tab, ms_[ks:], mu_[ks:], ucmd[ks:], acq_s=acq_s, bias_ls_s=bias_ls_s)
        vt = vtrue[ks:]
        skip = warmup_s(tab) if ks > 0 else 1.0
        k0 = int(round(skip / Ts))
        err = vhat[k0:] - vt[k0:]
        r = {"scenario": sc.name, "noise_rms_mps2": sc.noise_rms_mps2,
             "bias_mps2": [sc.bias_s_mps2, sc.bias_u_mps2],
             "nrmse": nrmse(vhat, vt, Ts, skip_s=skip), "rms_error_mps": float(np.sqrt(np.mean(err * err))),
             "rms_v_mps": float(np.sqrt(np.mean(vt[k0:] ** 2))),
             "share_of_steps_with_true_J2_le_J2_strict":
                 None if j2_strict is None else float(np.mean(j2[ks + k0:] <= j2_strict))}
        if ks > 0:
            r.update({"observer_start_s": sc.observer_start_s, "skipped_warmup_s": skip,
                      "max_error_after_warmup_mps": float(np.max(np.abs(err)))})
        res.append(r)
    return res
