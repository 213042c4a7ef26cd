"""`tools/mrobs synth`: inputs -> T-S model -> LMI gains -> independent certificate -> accuracy check
-> gains/<name>/ (C table + design.json)."""
from __future__ import annotations

import hashlib
import math
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

import synthlib

from . import certify, emit, paper, simcheck
from . import table as T
from .design import (DesignConfig, DesignError, analyse_fixed_gains, build_problem, current_control_points,
                     jacobian_vertices, synthesize)
from .inputs import FitInput, Vehicle
from .model import sectors, z_max

DESIGN_SCHEMA = "mrobs.design/1"
FORM_NAMES = {T.FORM_DMVT_BLENDED: "MROBS_FORM_DMVT_BLENDED",
              T.FORM_DMVT_BLENDED_IMPLICIT_Z: "MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z"}
ACCURACY_TARGET = 0.02   # NRMSE bar of the brief (EKF reference: 0.8-1.5 %)

VARIANTS = {
    # the firmware's design: DMVT blended gains, bias state (the 3-state structure cannot reject a
    # relative-accel bias: the accuracy check shows 30-40 % NRMSE with +-0.05 m/s^2 without it)
    "default": DesignConfig(name="default", bias_state=True),
    # same without the bias state, kept for the benchmark (not written unless asked)
    "no-bias-state": DesignConfig(name="no-bias-state", bias_state=False),
    # proposed firmware z step (exact implicit Euler, form 2): contractive for stiff fits
    "implicit-z": DesignConfig(name="implicit-z", bias_state=True, z_step="implicit", strict_corner_cut=True,
                               marginal_growth_per_s=0.0),
}


class SynthError(Exception):
    pass


def _rel(path: Path, root: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path)


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _clean(x):
    """JSON-safe: numpy -> python, complex -> [re, im]."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return x


def common_record(veh: Vehicle, fit: FitInput, sec, root: Path, veh_path: Path, fit_path: Path,
                  profile=None) -> dict:
    d = fit.damper
    inputs = {"vehicle": _rel(veh_path, root), "vehicle_sha256": _sha(veh_path),
              "fit": _rel(fit_path, root), "fit_sha256": _sha(fit_path)}
    if profile is not None:
        inputs.update({"profile": _rel(profile.path, root), "profile_sha256": _sha(profile.path)})
    return {
        "schema": DESIGN_SCHEMA,
        "generated_by": "tools/mrobs synth",
        # the LMI solution depends on the BLAS kernels (synthlib/__init__.py): what this run used
        "numerics": {"blas": synthlib.BLAS_PIN},
        "inputs": inputs,
        "Ts_s": veh.Ts_s,
        "current_max_A": fit.current_max_A,
        "vehicle": {"m_s_kg": veh.m_s_kg, "m_u_kg": veh.m_u_kg, "k_s_N_per_m": veh.k_s_N_per_m,
                    "k_t_N_per_m": veh.k_t_N_per_m, "name": veh.name, "provenance": veh.provenance},
        "sensors": {"sample_rate_Hz": veh.sample_rate_Hz, "noise_rms_mps2": veh.noise_rms_mps2,
                    "bias_max_mps2": veh.bias_max_mps2, "accel_limit_mps2": veh.accel_limit_mps2,
                    "invalid_after_samples": veh.invalid_after_samples,
                    "sprung_fill_max_samples": veh.sprung_fill_max_samples},
        "damper": {"model": "bouc-wen", **d.as_dict(),
                   "current_lag": 1.0 - math.exp(-d.eta_per_s * veh.Ts_s),
                   "z_max_m": z_max(d),
                   "equations": "F = (c0a + c0b i) v + k0 x1 + (alpha_a + alpha_b i) z; "
                                "z' = -gamma |v| z |z|^(n-1) - beta v |z|^n + A v; i' = -eta (i - u) "
                                "(paper eqs. 1-5, SI, z in metres, v = z_s' - z_u', x1 = z_s - z_u)"},
        "fit": {**fit.fit_record, "file": _rel(fit_path, root)},
        "sectors": sec.as_dict(),
    }


def firmware_table(veh: Vehicle, fit: FitInput, sec, K: list, n_states: int, z_step: str,
                   K_acq: list | None = None, acq_samples: int = 0) -> dict:
    d = fit.damper
    bmax = max(10.0 * veh.bias_max_mps2, 0.5)

    def rows(KK):
        return [[float(k[q]) if q < n_states else 0.0 for q in range(T.MAX_STATES)] for k in KK]

    gain = rows(K)
    gain_acq = rows(K_acq) if (K_acq is not None and acq_samples > 0) else [[0.0] * T.MAX_STATES] * T.N_VERTICES
    tab = {
        "schema_version": T.SCHEMA_VERSION, "n_states": n_states,
        "form": T.FORM_DMVT_BLENDED if z_step == "linearly-implicit" else T.FORM_DMVT_BLENDED_IMPLICIT_Z,
        "n_vertices": T.N_VERTICES, "invalid_after_samples": veh.invalid_after_samples,
        "acq_samples": int(acq_samples) if K_acq is not None else 0,
        "sprung_fill_max_samples": veh.sprung_fill_max_samples,
        "Ts_s": veh.Ts_s, "m_s_kg": veh.m_s_kg, "k_s_N_per_m": veh.k_s_N_per_m,
        "c0a_Ns_per_m": d.c0a_Ns_per_m, "c0b_Ns_per_mA": d.c0b_Ns_per_mA, "k0_N_per_m": d.k0_N_per_m,
        "alpha_a_N_per_m": d.alpha_a_N_per_m, "alpha_b_N_per_mA": d.alpha_b_N_per_mA, "A": d.A,
        "beta_per_m2": d.beta_per_m_n, "gamma_per_m2": d.gamma_per_m_n,
        "current_lag": 1.0 - math.exp(-d.eta_per_s * veh.Ts_s), "current_max_A": fit.current_max_A,
        "accel_limit_mps2": veh.accel_limit_mps2,
        "premise_min": [0.0, sec.J1[0], sec.J2[0]], "premise_max": [fit.current_max_A, sec.J1[1], sec.J2[1]],
        "state_min": [-sec.x1_max, -sec.v_max, -sec.z_max, -bmax if n_states == 4 else 0.0],
        "state_max": [sec.x1_max, sec.v_max, sec.z_max, bmax if n_states == 4 else 0.0],
        "gain": gain, "gain_acq": gain_acq,
    }
    return T.round_table(tab)


def mismatch_dampers(d):
    from dataclasses import replace
    return [("alpha x1.2", replace(d, alpha_a_N_per_m=1.2 * d.alpha_a_N_per_m, alpha_b_N_per_mA=1.2 * d.alpha_b_N_per_mA)),
            ("c0 x0.8", replace(d, c0a_Ns_per_m=0.8 * d.c0a_Ns_per_m, c0b_Ns_per_mA=0.8 * d.c0b_Ns_per_mA)),
            ("gamma,beta x2", replace(d, gamma_per_m_n=2.0 * d.gamma_per_m_n, beta_per_m_n=2.0 * d.beta_per_m_n))]


def accuracy_scenarios(veh: Vehicle, quick: bool) -> list:
    noise = 0.02     # the paper-test noise of the brief (design noise is veh.noise_rms_mps2)
    bias = veh.bias_max_mps2
    dur = 20.0 if quick else 30.0
    scs = []
    # the paper's six sine tests (Section IV: 2/3/4 Hz at 14.8/10/8.2 mm; its 1.06/2.12 A steps
    # mapped to 0.5/1.0 A of this damper's 0..1 A range)
    for f, a in ((2.0, 0.0148), (3.0, 0.010), (4.0, 0.0082)):
        for istep in (0.5, 1.0):
            scs.append(simcheck.Scenario(name=f"{f:g}Hz/{a * 1000:g}mm 0->{istep:g}A", freq_Hz=f, amp_m=a,
                                         i_step_A=istep, duration_s=dur, noise_rms_mps2=noise))
            if bias > 0:
                scs.append(simcheck.Scenario(name=f"{f:g}Hz/{a * 1000:g}mm 0->{istep:g}A bias +{bias:g}/-{bias:g}",
                                             freq_Hz=f, amp_m=a, i_step_A=istep, duration_s=dur,
                                             noise_rms_mps2=noise, bias_s_mps2=bias, bias_u_mps2=-bias))
    if not quick:
        scs.append(simcheck.Scenario(name=f"2Hz/14.8mm 0->1A noise {veh.noise_rms_mps2:g} bias +{bias:g}/+{bias:g}",
                                     freq_Hz=2.0, amp_m=0.0148, i_step_A=1.0, duration_s=dur,
                                     noise_rms_mps2=veh.noise_rms_mps2, bias_s_mps2=bias, bias_u_mps2=bias))
    return scs


def restart_scenarios() -> list:
    """The observer (re)started from x = 0 in the middle of a drive (ECU restart, re-initialisation
    after an input outage) at four phases of the 2 Hz paper road (0, 90, 180, 270 degrees), current
    stepped 0 -> 1 A at 15 s. Recorded, not gated: a power-up at rest starts from the true state."""
    return [simcheck.Scenario(name=f"2Hz/14.8mm 0->1A observer started at {t:g} s", duration_s=30.0,
                              observer_start_s=t) for t in (3.0, 3.125, 3.25, 3.375)]


def _config_record(cfg: DesignConfig) -> dict:
    """asdict(cfg) without the fields added after the default set was committed while they hold
    their defaults, so that gains/default/design.json regenerates byte-identically."""
    rec = asdict(cfg)
    if not rec.get("h2_vertex_P"):
        rec.pop("h2_vertex_P", None)
    return rec


def performance_channels(prob, cfg: DesignConfig, sec, veh: Vehicle) -> list:
    """What the H2 objective's disturbance columns stand for (design.build_problem's Bw, Dv)."""
    qz = cfg.q_z_m_per_sqrt_s if cfg.q_z_m_per_sqrt_s > 0 else cfg.q_z_frac_per_sqrt_s * sec.z_max
    ch = [{"channel": "accelerometer noise through the input a_s - a_u", "enters": "x1, v, z (trapezoid)",
           "rms_per_channel_mps2": veh.noise_rms_mps2},
          {"channel": "relative-velocity random walk", "enters": "v", "intensity_per_sqrt_s": cfg.q_v_mps_per_sqrt_s},
          {"channel": "hysteresis model error (random walk on z)", "enters": "z",
           "intensity_m_per_sqrt_s": qz, "per_step_m": qz * math.sqrt(prob.Ts)}]
    if prob.n == 4:
        ch.append({"channel": "relative-accel bias random walk", "enters": "b",
                   "intensity_mps2_per_sqrt_s": cfg.q_b_mps2_per_sqrt_s})
    ch.append({"channel": "output / force-balance error (mass and damper-force error) + sprung sensor noise",
               "enters": "y = a_s", "rms_mps2": float(prob.Dv[0, 0]),
               "model_error_part_mps2": cfg.y_model_mps2})
    return ch


def build_dmvt(veh: Vehicle, fit: FitInput, cfg: DesignConfig, root: Path, veh_path: Path, fit_path: Path,
               outdir: Path, log=print, sim: bool = True, profile=None) -> dict:
    t0 = time.monotonic()
    sec = sectors(fit.damper, veh, fit.current_max_A, z_step=cfg.z_step)
    prob = build_problem(fit.damper, veh, sec, cfg)
    log(f"synth[{cfg.name}]: sectors v in +-{sec.v_max:g} m/s, z in +-{sec.z_max:.6g} m, J1 in "
        f"[{sec.J1[0]:.6g}, {sec.J1[1]:.6g}], J2 in [{sec.J2[0]:.6g}, 0] 1/s; step Jacobian "
        f"dphi/dvm in [{sec.dphi_dv[0]:.4g}, {sec.dphi_dv[1]:.4g}] s, dphi/dz in [{sec.dphi_dz[0]:.6g}, 1]")
    log(f"synth[{cfg.name}]: strict region J2 <= {prob.j2_strict:.6g} 1/s (dphi/dz <= "
        f"{prob.theta_z_strict[1]:.9g}); marginal J2 in ({prob.j2_strict:.6g}, 0]")
    res = synthesize(prob, cfg, log=log)
    n_states = prob.n_states
    acq = None
    if profile is not None and profile.acq_cfg is not None and profile.acq_freeze_bias:
        # acquisition phase with the bias frozen: the steady gains with the bias-state gain 0, so b
        # keeps its (re)initial value while x1, v, z converge and cannot soak up their transient (it
        # did: after a mid-drive restart b took 0.02 m/s^2 of it and gave it back over ~10 s). The
        # error then splits into e_b (constant) and the (x1, v, z) block, whose closed loop is the
        # 3-state one with the steady gains' first three columns: certified by analysis below.
        prob_acq = build_problem(fit.damper, veh, sec, replace(cfg, bias_state=False))
        prob_acq.corner_cut = prob.corner_cut
        K_acq = [np.array([k[0], k[1], k[2], 0.0]) for k in res["K"]]
        log(f"synth[{cfg.name}]: acquisition phase: first {profile.acq_seconds:g} s after (re)initialisation, "
            f"the steady gains with the bias gain 0 (bias frozen)")
        acq = {"prob": prob_acq, "res": {"K": K_acq}, "samples": int(round(profile.acq_seconds / veh.Ts_s)),
               "freeze_bias": True}
    elif profile is not None and profile.acq_cfg is not None:
        # acquisition phase: its own design and certificate over the same sectors (gain_table.h step 4)
        if profile.acq_cfg.z_step != cfg.z_step or profile.acq_cfg.bias_state != cfg.bias_state:
            raise DesignError(f"variant '{cfg.name}': the acquisition phase must keep z_step and bias_state")
        prob_acq = build_problem(fit.damper, veh, sec, profile.acq_cfg)
        log(f"synth[{cfg.name}]: acquisition phase: first {profile.acq_seconds:g} s after (re)initialisation")
        res_acq = synthesize(prob_acq, profile.acq_cfg, log=log)
        acq = {"prob": prob_acq, "res": res_acq, "samples": int(round(profile.acq_seconds / veh.Ts_s))}
    # the certificate is checked on the gains the firmware runs: float32-rounded
    tab = firmware_table(veh, fit, sec, res["K"], n_states, cfg.z_step,
                         K_acq=acq["res"]["K"] if acq else None, acq_samples=acq["samples"] if acq else 0)
    K32 = [np.array(row[:n_states], dtype=float) for row in tab["gain"]]
    cert = certify.check(prob, K32, res["P_scaled"])
    if acq is not None:
        K32a = [np.array(row[:acq["prob"].n], dtype=float) for row in tab["gain_acq"]]
        if acq.get("freeze_bias"):
            acq["res"] = {**analyse_fixed_gains(acq["prob"], K32a, log=log), "K": acq["res"]["K"]}
        acq["cert"] = certify.check(acq["prob"], K32a, acq["res"]["P_scaled"])
        ca = acq["cert"]
        # the one switch acquisition -> steady: V_steady(e) <= kappa V_acq(e) with
        # kappa = lambda_max(P_acq^-1/2 P_steady P_acq^-1/2) (same state scaling S in both); with the
        # bias frozen V_acq covers (x1, v, z) only and the constant e_b is weighted by P_steady's own
        # b entry: V_steady(e) <= kappa (V_acq(e_xvz) + P_bb e_b^2)
        Pa, Ps = np.asarray(acq["res"]["P_scaled"]), np.asarray(res["P_scaled"])
        if Pa.shape != Ps.shape:
            Pa = np.block([[Pa, np.zeros((Pa.shape[0], 1))], [np.zeros((1, Pa.shape[0])), Ps[-1:, -1:]]])
        La = np.linalg.cholesky(Pa)
        Li = np.linalg.inv(La)
        acq["switch_kappa"] = float(np.max(np.linalg.eigvalsh(Li @ Ps @ Li.T)))
        log(f"synth[{cfg.name}]: acquisition certificate (numpy, float32 gains"
            f"{', (x1, v, z) block' if acq.get('freeze_bias') else ''}): worst lambda_max = "
            f"{ca['strict_lambda_max']:.6g} at {ca['strict_worst_block']}, rho = {acq['prob'].rho:.9f}/step, "
            f"spectral radii " + " ".join(f"{r:.6f}" for r in ca["vertex_spectral_radius"])
            + f"; switch to the steady gains: V_steady <= {acq['switch_kappa']:.4g} V_acq")
        if not ca["passed"]:
            raise DesignError(f"variant '{cfg.name}': acquisition-phase certificate failed at gain vertex "
                              f"{ca['strict_worst_block']} (lambda_max {ca['strict_lambda_max']:.3g} >= 0)")
    hold = bias_hold_certificate(prob, fit, veh, sec, cfg, tab, res, log) if n_states == 4 else None
    det = certify.detectability(prob, sec)
    log(f"synth[{cfg.name}]: certificate (numpy, float32 gains): P eig in [{cert['P_min_eig']:.6g}, "
        f"{cert['P_max_eig']:.6g}] (scaled), {cert['n_strict_blocks']} strict blocks, worst "
        f"lambda_max(Acl'P Acl - rho^2 P) = {cert['strict_lambda_max']:.6g} (rel {cert['strict_lambda_max_rel']:.3g}) "
        f"at {cert['strict_worst_block']}, rho = {prob.rho:.9f}/step")
    log(f"synth[{cfg.name}]: spectral radius per gain vertex (own Jacobian): "
        + " ".join(f"{r:.6f}" for r in cert["vertex_spectral_radius"])
        + f"; max over all strict pairs {cert['strict_max_spectral_radius']:.6f}")
    log(f"synth[{cfg.name}]: MARGINAL region (J2 > {prob.j2_strict:.4g}/s, e.g. unloading v z < 0 "
        f"and rest): V may grow by at most x{cert['marginal_growth_per_step']:.9f} per step (certified bound "
        f"x{cert['marginal_growth_bound_per_step'] or float('nan'):.9f}); V contracts over any window that "
        f"spends more than {100 * cert['strict_share_needed_for_contraction']:.1f} % of its steps in the strict "
        f"region; the static "
        f"force-balance direction (k_s + k0) dx1 + alpha dz = 0 is unobservable there (eigenvalue 1, "
        f"|A_cl u - u| = {max(s['residual_Acl_u_minus_u'] for s in cert['marginal_static_direction']):.2e})")
    log(f"synth[{cfg.name}]: observability gap 1 (common-mode absolute velocity, invariant zero at s = 0 "
        f"of the 6-state realization): removed by the realization: states x1, v, z, b with the measured "
        f"relative acceleration as input; the road velocity does not enter, nothing to decouple")
    ndet = sum(1 for r in det if not r["detectable"])
    log(f"synth[{cfg.name}]: observability gap 2 (static force balance at J2 = 0): vertex detectability "
        f"{len(det) - ndet}/{len(det)} vertices detectable; "
        f"undetectable (eigenvalue 1 unobservable): " + ", ".join(f"(i={r['current_A']:g} A, dphi/dvm={r['theta_v']:.3g} s, dphi/dz={r['theta_z']:.6g})" for r in det
                                      if not r["detectable"]))
    if not cert["passed"]:
        raise DesignError(f"variant '{cfg.name}': certificate failed at gain vertex "
                          f"{cert['strict_worst_block']} (lambda_max {cert['strict_lambda_max']:.3g} >= 0)")
    acc, mism, gated, restart = [], [], [], []
    if sim:
        ts = time.monotonic()
        acc = simcheck.check(fit.damper, veh, tab, accuracy_scenarios(veh, quick=False), j2_strict=prob.j2_strict)
        for r in acc:
            log(f"synth[{cfg.name}]: accuracy {r['scenario']:<44s} NRMSE {100 * r['nrmse']:.2f} % "
                f"(RMS error {r['rms_error_mps'] * 1000:.2f} mm/s; true state in the strict region "
                f"{100 * r['share_of_steps_with_true_J2_le_J2_strict']:.0f} % of steps)")
        log(f"synth[{cfg.name}]: accuracy check {time.monotonic() - ts:.1f} s")
        # information, not a gate: the same table on a plant whose damper differs from the model
        for lab, dd in mismatch_dampers(fit.damper):
            sc = simcheck.Scenario(name=f"2Hz/14.8mm 0->1A plant {lab}", duration_s=20.0)
            r = simcheck.check(dd, veh, tab, [sc], j2_strict=prob.j2_strict)[0]
            mism.append(r)
            log(f"synth[{cfg.name}]: model mismatch {r['scenario']:<38s} NRMSE {100 * r['nrmse']:.2f} % (not gated)")
        restart = simcheck.check(fit.damper, veh, tab, restart_scenarios(), j2_strict=prob.j2_strict)
        for r in restart:
            log(f"synth[{cfg.name}]: restart {r['scenario']:<44s} after the {r['skipped_warmup_s']:g} s warm-up: "
                f"NRMSE {100 * r['nrmse']:.2f} %, max |error| {1000 * r['max_error_after_warmup_mps']:.1f} mm/s (not gated)")
        gated = [r for r in acc if not (profile is not None and profile.ungate_bias_scenarios
                                        and "bias" in r["scenario"])]
        if len(gated) < len(acc):
            log(f"synth[{cfg.name}]: sensor-bias scenarios NOT gated (profile): {profile.ungate_reason}")
        worst = max(gated, key=lambda r: r["nrmse"])
        if worst["nrmse"] > ACCURACY_TARGET:
            raise DesignError(f"variant '{cfg.name}': accuracy check failed: NRMSE "
                              f"{100 * worst['nrmse']:.2f} % > {100 * ACCURACY_TARGET:g} % on '{worst['scenario']}'")
    crc = T.crc32(tab)
    src = f"{_rel(veh_path, root)}, {_rel(fit_path, root)}" + (f", {_rel(profile.path, root)}" if profile else "")
    stamp = (f"generated by tools/mrobs synth from {src} "
             f"\u2014 do not edit (schema {T.SCHEMA_VERSION}, form {FORM_NAMES[tab['form']][len('MROBS_FORM_'):]}, {n_states} states, "
             f"{T.N_VERTICES} vertices, CRC-32 0x{crc:08X})")
    outdir.mkdir(parents=True, exist_ok=True)
    comments = {"Ts_s": "quarter car and Bouc-Wen damper (eqs. 1-5), SI, z in metres",
                "current_lag": "1 - exp(-eta Ts): eq. (5) discretised exactly",
                "premise_min": "premises [current_A, J1 = dg/dv, J2 = dg/dz (1/s)] sector bounds",
                "state_min": "state clamps [x1 m, v m/s, z m, b m/s^2]",
                "gain": "K_j [state unit per m/s^2], vertex j: bit0 current hi, bit1 J1 hi, bit2 J2 hi"}
    files = emit.write_c(outdir, cfg.name, tab, crc, stamp, comments)
    rec = common_record(veh, fit, sec, root, veh_path, fit_path, profile)
    provisional = fit.fit_record.get("generated_by") != "tools/mrobs fit"
    rec.update({
        "name": cfg.name,
        "provisional": provisional,
        "provisional_reason": ("the damper parameters are not a tools/mrobs fit result (see fit.note)"
                               if provisional else None),
        "form": FORM_NAMES[tab["form"]], "form_id": tab["form"], "n_states": n_states,
        "states": ["x1_m", "v_mps", "z_m", "b_mps2"][:n_states],
        "table": {"c_symbol": emit.c_ident(cfg.name), "files": [f.name for f in files],
                  "crc32": f"0x{crc:08X}", "bytes_before_crc": T.TABLE_BYTES_BEFORE_CRC,
                  "fields": {k: tab[k] for k, _, _ in T.LAYOUT}},
        "premises": {"names": ["current_A", "J1", "J2_per_s"], "min": tab["premise_min"], "max": tab["premise_max"]},
        "state_clamps": {"min": tab["state_min"], "max": tab["state_max"]},
        "gains": tab["gain"],
        "design": {
            "config": _config_record(cfg),
            "method": "DMVT error dynamics e+ = (I - K(h_hat) C(i)) A_d(theta) e of the gain_table.h step; "
                      "common P, slack G (de Oliveira), H2 noise->error objective at each vertex's own "
                      "Jacobian, decay rho over every (gain vertex, Jacobian vertex, current control point)",
            "error_state": ["x1", "v", "z", "b"][:prob.n],
            "scaling_S": np.diag(prob.S).tolist(), "y_scale": prob.y_scale,
            "rho_per_step": prob.rho, "j2_strict_per_s": prob.j2_strict,
            "strict_corner_cut_J1_J2": list(prob.corner_cut) if prob.corner_cut else None,
            "strict_vertices": [list(t) for t in jacobian_vertices(prob, "strict")],
            "marginal_vertices": [list(t) for t in jacobian_vertices(prob, "marginal")],
            "theta_v_s": list(prob.theta_v), "theta_z_strict": list(prob.theta_z_strict),
            "theta_z_marginal": list(prob.theta_z_marginal),
            "current_control_points": [lab for lab, _, _ in current_control_points(prob)],
            "design_theta_per_vertex": [list(t) for t in prob.design_theta],
            "vertex_premises": [list(p) for p in prob.vertex_premises],
            "solver": res["solver"], "solver_status": res["status"],
            "h2_objective_mean_trace": res["objective_h2_mean_trace"], "n_lmi_constraints": res["n_lmi"],
            "P_scaled": res["P_scaled"], "P_physical": res["P"],
        },
        "certificate": {**{k: v for k, v in cert.items() if k != "blocks"}, "blocks": cert["blocks"],
                        "region_of_strict_decrease":
                            f"V(e) = e' P e (P in design.P_physical) decreases at least by rho^2 = {prob.rho ** 2:.9f} "
                            f"per step whenever every step Jacobian on the segment estimate-truth has "
                            f"dphi/dz <= {prob.theta_z_strict[1]:.9g} (J2 <= {prob.j2_strict:.6g} 1/s, i.e. the "
                            f"loading branch v z > 0 with |v||z| large enough), |v| <= {sec.v_max:g} m/s, "
                            f"|z| <= {sec.z_max:.6g} m, any current in [0, {fit.current_max_A:g}] A and any "
                            "blend of the gains. Elsewhere (J2 in (J2_strict, 0]: the unloading branch, "
                            "where J2 = 0 exactly when gamma = beta, and rest) V grows by at most "
                            f"x{cert['marginal_growth_per_step']:.9f} per step, and the static force-balance "
                            "direction is exactly unobservable at J2 = 0 (marginal, eigenvalue 1): the spring "
                            "and the hysteretic force cannot be told apart at rest. Convergence relies on "
                            "the loading phases of the motion. The certificate assumes the state clamps are "
                            "inactive (true state inside the envelope)."},
        "detectability": det,
        "observability_gaps": {
            "gap1_common_mode_absolute_velocity":
                "removed by the realization: the firmware's states are x1, v, z (b) with the measured "
                "relative acceleration as input; no absolute velocity is a state and the road velocity "
                "does not enter (see gains/paper-literal/design.json for the 6-state realization, where "
                "it is an invariant zero at s = 0 and an unobservable eigenvalue 0)",
            "gap2_static_force_balance_at_J2_0":
                "kept visible: certified strict decrease only for J2 <= j2_strict_per_s; at J2 = 0 the "
                "vertex is undetectable (see 'detectability') and the certificate reports the growth bound "
                "of the marginal region instead of hiding it"},
        "accuracy_check": {"target_nrmse": ACCURACY_TARGET,
                           "method": "gain_table.h step in float64 on a Bouc-Wen quarter car (RK4 sub-steps), "
                                     "sine road, current stepped at 15 s, white noise per accelerometer, seed 1, "
                                     "NRMSE = RMS(v_hat - v) / RMS(v) after the first second",
                           "results": acc,
                           "model_mismatch_not_gated": mism,
                           "restart_mid_drive_not_gated": restart},
    })
    if acq is not None:
        pa, ra, ca = acq["prob"], acq["res"], acq["cert"]
        fb = bool(acq.get("freeze_bias"))
        rec["acquisition"] = {
            "seconds": profile.acq_seconds, "samples": acq["samples"],
            "what": "gain_acq runs for the first 'samples' steps after every (re)initialisation "
                    "(gain_table.h step 4), then the steady gains; status is DEGRADED throughout",
            **({"freeze_bias": True,
                "gains": "the steady gains with the bias-state column 0: b keeps its (re)initial value "
                         "during the phase; the error splits into the constant e_b and the (x1, v, z) "
                         "block, whose closed loop (I - K C) A_d is the 3-state one with the steady gains' "
                         "first three columns; its certificate below is over that block (P from an "
                         "analysis LMI with the gains fixed, checked with numpy like the steady one)",
                "error_state": ["x1", "v", "z"]} if fb else {"config": _config_record(profile.acq_cfg)}),
            "rho_per_step": pa.rho, "solver": ra["solver"], "solver_status": ra["status"],
            **({"h2_objective_mean_trace": ra["objective_h2_mean_trace"]} if not fb else {}),
            "P_scaled": ra["P_scaled"], "P_physical": ra["P"],
            "certificate": {k: v for k, v in ca.items() if k != "blocks"},
            "switch_to_steady_kappa": acq["switch_kappa"],
            "switch_bound": ("V_steady(e) <= kappa (V_acq(e_xvz) + P_bb e_b^2) at the one switch (kappa = largest "
                             "eigenvalue of Pa^-1/2 P_steady Pa^-1/2 with Pa = blockdiag(P_acq, P_steady[b, b]), "
                             "scaled states): a single bounded jump, after which the steady certificate applies"
                             if fb else
                             "V_steady(e) <= kappa V_acq(e) at the one switch (kappa = largest eigenvalue of "
                             "P_acq^-1/2 P_steady P_acq^-1/2, scaled states): a single bounded jump, after "
                             "which the steady certificate applies"),
        }
        rec["certificate"]["passed"] = bool(cert["passed"] and ca["passed"])
    if hold is not None:
        rec["bias_hold"] = hold
        rec["certificate"]["passed"] = bool(rec["certificate"]["passed"] and hold["certificate"]["passed"])
    if profile is not None:
        rec["profile"] = profile.record()
        rec["design"]["performance_channels"] = performance_channels(prob, cfg, sec, veh)
        rec["accuracy_check"]["not_gated"] = [r["scenario"] for r in acc if r not in gated] if acc else []
    emit.write_json(outdir / "design.json", _clean(rec))
    log(f"synth[{cfg.name}]: wrote {_rel(outdir, root)}/ ({', '.join(f.name for f in files)}, design.json), "
        f"CRC-32 0x{crc:08X}, {time.monotonic() - t0:.1f} s")
    return rec


def bias_hold_certificate(prob, fit, veh, sec, cfg, tab, res, log) -> dict:
    """The core's restart after an outage (observer.h "Restart after an outage") runs the steady
    gains with b's correction skipped for MROBS_RESTART_HOLD_S: with the bias gain 0 the error
    dynamics are [[M, m], [0, 1]] (the b row of A_d is [0 0 0 1] and y has no b entry), e_b is a
    constant and M the 3-state closed loop of the steady float32 gains' first three columns. The
    table is only emitted if that block has a certificate too: P from the analysis LMI with the
    gains fixed, every block recomputed with numpy (certify.check), and the jump bound of the one
    switch back to the steady set."""
    prob_h = build_problem(fit.damper, veh, sec, replace(cfg, bias_state=False))
    prob_h.corner_cut = prob.corner_cut
    K3 = [np.array(row[:3], dtype=float) for row in tab["gain"]]
    ra = analyse_fixed_gains(prob_h, K3, log=log)
    ch = certify.check(prob_h, K3, ra["P_scaled"])
    Ps = np.asarray(res["P_scaled"])
    Pa = np.asarray(ra["P_scaled"])
    Pa = np.block([[Pa, np.zeros((Pa.shape[0], 1))], [np.zeros((1, Pa.shape[0])), Ps[-1:, -1:]]])
    Li = np.linalg.inv(np.linalg.cholesky(Pa))
    kappa = float(np.max(np.linalg.eigvalsh(Li @ Ps @ Li.T)))
    log(f"synth[{cfg.name}]: bias-hold certificate (numpy, float32 gains, (x1, v, z) block): worst lambda_max = "
        f"{ch['strict_lambda_max']:.6g} at {ch['strict_worst_block']}, rho = {prob_h.rho:.9f}/step, spectral radii "
        + " ".join(f"{r:.6f}" for r in ch["vertex_spectral_radius"]) + f"; back to the steady gains: "
        f"V_steady <= {kappa:.4g} (V_hold + P_bb e_b^2)")
    if not ch["passed"]:
        raise DesignError(f"variant '{cfg.name}': bias-hold certificate ((x1, v, z) block of the steady gains) "
                          f"failed at gain vertex {ch['strict_worst_block']} (lambda_max "
                          f"{ch['strict_lambda_max']:.3g} >= 0)")
    return {"seconds": simcheck.CORE_RESTART_HOLD_S,
            "what": "after the re-initialisation that ends an outage of a running estimate the core keeps b and "
                    "skips its correction for MROBS_RESTART_HOLD_S (observer.h, 'Restart after an outage'); the "
                    "error splits into the constant e_b and the (x1, v, z) block, whose closed loop is the "
                    "3-state one with the steady gains' first three columns; the certificate is over that block "
                    "(P from an analysis LMI with the gains fixed, checked with numpy like the steady one)",
            "error_state": ["x1", "v", "z"], "rho_per_step": prob_h.rho, "solver": ra["solver"],
            "solver_status": ra["status"], "P_scaled": ra["P_scaled"], "P_physical": ra["P"],
            "certificate": {k: v for k, v in ch.items() if k != "blocks"},
            "switch_to_steady_kappa": kappa,
            "switch_bound": "V_steady(e) <= kappa (V_hold(e_xvz) + P_bb e_b^2) when the hold ends (kappa = largest "
                            "eigenvalue of Ph^-1/2 P_steady Ph^-1/2 with Ph = blockdiag(P_hold, P_steady[b, b]), "
                            "scaled states): a single bounded jump, after which the steady certificate applies"}


def build_paper(veh: Vehicle, fit: FitInput, root: Path, veh_path: Path, fit_path: Path, outdir: Path,
                log=print) -> dict:
    t0 = time.monotonic()
    sec = sectors(fit.damper, veh, fit.current_max_A)
    lit = paper.literal_design(fit.damper, veh, sec, log=log)
    for r in lit["rules"]:
        zs = ", ".join(f"{z[0]:.3g}{z[1]:+.3g}j" for z in r["invariant_zeros_road_to_accels"]) or "none"
        log(f"synth[paper-literal]: rule {r['rule']}: residuals (38) {r['residual_38']:.2e} (39) "
            f"{r['residual_39']:.2e} (40) {r['residual_40']:.2e}; rank(M A, C) observability "
            f"{r['obsv_rank_MA_C']}/6; invariant zeros road->accels: {zs}; Rosenbrock rank at s=0 "
            f"{r['rosenbrock_rank_at_s0']}/{r['rosenbrock_normal_rank']}; eig of N nearest 0: {r['eig_N_closest_to_0']:.2e}")
    if lit["decoupling_residual_max"] > 1e-9:
        raise DesignError(f"variant 'paper-literal': decoupling residual {lit['decoupling_residual_max']:.3g} > 1e-9")
    log(f"synth[paper-literal]: certificate outcome: {lit['outcome']}")
    outdir.mkdir(parents=True, exist_ok=True)
    rec = common_record(veh, fit, sec, root, veh_path, fit_path)
    rec.update({"name": "paper-literal", "form": "paper-6-state-multiple-observer (29)", "n_states": 6,
                "states": ["x1_m", "zs_dot_mps", "zu_minus_zr_m", "zu_dot_mps", "z_m", "i_A"],
                "table": None,
                "table_note": "no C gain table: the variant failed its certificate (and the firmware has no "
                              "form for the 6-state multiple observer)",
                "certificate": {"certified": lit["certified"], "outcome": lit["outcome"],
                                "lmi": "common P > 0 with N_i'P + PN_i < -1e-6 I (necessary for (41))",
                                "lmi_status": lit["lmi_status"], "lmi_numpy_check": lit["lmi_numpy_check"],
                                "decoupling_residual_max": lit["decoupling_residual_max"]},
                "unknown_input_decoupling": {"F": lit["F"], "C_D_spread_over_rules": lit["C_D_spread_over_rules"]},
                "rules": lit["rules"]})
    emit.write_json(outdir / "design.json", _clean(rec))
    for stale in outdir.glob("*.[ch]"):
        stale.unlink()
    log(f"synth[paper-literal]: wrote {_rel(outdir, root)}/design.json ({time.monotonic() - t0:.1f} s)")
    return rec
