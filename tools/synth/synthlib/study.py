"""Certificate study: why the certified gains are slow, measured.

The firmware's certificate (design.py) is one common quadratic Lyapunov function V = e'Pe over every
(gain vertex, Jacobian vertex, current vertex) of the strict region. The gains it admits for the
dyno-fitted damper decay at ~0.1-0.4 1/s, which is what makes a power-up bias, the EKF ratio and
the fault-recovery bars fail. This module asks the two questions that decide what to do about it:

1. What would gains that are optimal at each FROZEN vertex do? Per gain vertex, the steady-state
   Kalman gain (discrete Riccati equation, scipy) of the vertex's own linearisation A_d(theta_j),
   C(i_mid), with the profile's H2 noise channels (design.build_problem Bw, Dv) and a chosen bias
   walk q_b; blended exactly as the firmware blends (gain_table.h step 3); simulated with the
   synthesis' accuracy check (simcheck: the gain_table.h step in float64 on a Bouc-Wen plant).
2. Which certificate could cover them? LMI feasibility in P only (the gains fixed) at decay 0,
   in the delta form (A = I + Ts F: [[-(F'P + PF) - c P, sqrt(Ts) F'P], [sqrt(Ts) PF, P]] >= 0 with
   c = (1 - rho^2)/Ts, exactly A'PA <= rho^2 P, better conditioned at 1 kHz than the Schur form):
     - the firmware's certificate: one P over all strict (gain, Jacobian, current) pairs;
     - measured premises (the estimate's Jacobian = the truth's): one P over the matched double-sum
       vertices {A_ii, (A_ij + A_ji)/2} (Tanaka-Sugeno relaxation), i.e. without any premise
       mismatch at all;
     - the same for every pair of gain vertices (which pair breaks it).
   The analysis is validated on the committed certified gains (it must find them feasible at their
   certified decay) before it is believed on the frozen-optimal ones.
3. Which premise dimension limits a fast certificate (binding_dimension): synthesis feasibility
   (gains free) of the decay LMI on the fast-z part of the strict region with the premises matched
   up to one segment, for both currents with one gain, each current alone, and a gain per current;
   and the frozen-optimal gains' own decay at the strict edge J2 = J2_strict.
Nothing here writes a gain table: the frozen-optimal gains are NOT certified (that is the finding).
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import replace

import numpy as np

from . import pipeline, simcheck
from .design import Problem, build_problem, jacobian_vertices, vertex_bits
from .model import sectors, step_error_matrix


def frozen_kalman_gains(prob: Problem) -> list[np.ndarray]:
    """Per gain vertex j: steady-state Kalman gain of (A_d(design_theta_j), C(i_max/2), Bw, Dv).
    Filter form x+ = x- + K (y - C x-), x- = A x, so the error is e+ = (I - K C) A e: the
    firmware's correction. Equal at both current vertices (the firmware design's gain structure)."""
    import scipy.linalg as sl

    C = prob.C_of(0.5 * prob.i_max)
    R = prob.Dv @ prob.Dv.T
    K = []
    for j in range(8):
        th = prob.design_theta[j]
        A = step_error_matrix(prob.Ts, th[0], th[1], prob.n == 4)
        Bw = prob.Bw(th)
        Pm = sl.solve_discrete_are(A.T, C.T, Bw @ Bw.T, R)
        K.append((Pm @ C.T @ np.linalg.inv(C @ Pm @ C.T + R)).ravel())
    return K


def _acl(prob: Problem, k: np.ndarray, th, s: float) -> np.ndarray:
    """Scaled closed loop (I - k C(s i_max)) A_d(th) (the LMIs' coordinates)."""
    A = (np.eye(prob.n) - np.outer(k, prob.C_of(s * prob.i_max))) @ step_error_matrix(prob.Ts, th[0], th[1], prob.n == 4)
    return np.linalg.solve(prob.S, A @ prob.S)


def _feasibility_status(cons: list) -> str:
    """cvxpy status of the feasibility problem with these constraints (Clarabel, SCS fallback)."""
    import cvxpy as cp

    pr = cp.Problem(cp.Minimize(0), cons)
    for solver in ("CLARABEL", "SCS"):
        try:
            pr.solve(solver=solver)
            return pr.status
        except cp.error.SolverError:
            continue
    return "solver failed"


def common_P_feasible(prob: Problem, mats: list, rate_per_s: float) -> str:
    """Is there one P > 0 with A'PA <= rho^2 P for every A in mats (rho = exp(-rate Ts))? cvxpy
    status ('optimal' = yes; 'infeasible' = provably no; anything else = the solver could not say)."""
    import cvxpy as cp

    n, Ts = prob.n, prob.Ts
    P = cp.Variable((n, n), symmetric=True)
    c = (1.0 - math.exp(-2.0 * rate_per_s * Ts)) / Ts
    cons = [P >> np.eye(n), P << 1e7 * np.eye(n)]
    for A in mats:
        F = (A - np.eye(n)) / Ts
        M = cp.bmat([[-(P @ F + F.T @ P) - c * P, math.sqrt(Ts) * F.T @ P], [math.sqrt(Ts) * P @ F, P]])
        cons.append(0.5 * (M + M.T) >> 0)
    return _feasibility_status(cons)


def all_pairs(prob: Problem, K: list) -> list:
    """The firmware certificate's strict blocks: every gain J-vertex x Jacobian vertex x current."""
    return [_acl(prob, K[2 * jJ], th, s) for jJ in range(4) for th in jacobian_vertices(prob, "strict")
            for s in (0.0, 1.0)]


def matched_vertices(prob: Problem, K: list, which=range(4)) -> list:
    """Measured premises: gain vertex i meets only its own Jacobian theta_i; the blend
    sum_i sum_j h_i h_j (I - K_i C) A_j lies in conv{A_ii, (A_ij + A_ji)/2} (weights h_i^2, 2 h_i h_j)."""
    th = [prob.design_theta[2 * jJ] for jJ in range(4)]
    out = []
    for s in (0.0, 1.0):
        for a in which:
            out.append(_acl(prob, K[2 * a], th[a], s))
            for b in which:
                if b > a:
                    out.append(0.5 * (_acl(prob, K[2 * a], th[b], s) + _acl(prob, K[2 * b], th[a], s)))
    return out


def radii(prob: Problem, K: list) -> dict:
    own, worst = [], 0.0
    for j in range(8):
        bi, _, _ = vertex_bits(j)
        A = _acl(prob, K[j], prob.design_theta[j], float(bi))
        own.append(float(np.max(np.abs(np.linalg.eigvals(A)))))
    for A in all_pairs(prob, K):
        worst = max(worst, float(np.max(np.abs(np.linalg.eigvals(A)))))
    rate = lambda r: -math.log(r) / prob.Ts
    return {"own_vertex_decay_per_s": [rate(r) for r in own], "worst_strict_pair_radius": worst,
            "worst_strict_pair_decay_per_s": rate(worst)}


def switching_lower_bound(prob: Problem, K: list, dwell=(1, 5, 20, 100, 500), matched: bool = False,
                          currents=(0.0, 1.0)) -> dict:
    """Lower bound of the joint spectral radius of the strict closed loops: the largest
    rho(A_b^q A_a^p)^(1/(p+q)) over two-vertex periodic switching with the given dwell times.
    > 1 proves that some premise switching destabilises the gains; < 1 proves nothing.
    matched: only each gain vertex with its own Jacobian (measured premises, no estimate-truth
    mismatch): the pure vertex closed loops A_ii at both currents."""
    th = [prob.design_theta[2 * jJ] for jJ in range(4)]
    labels = ([(f"gain {jJ} / own Jacobian", s) for jJ in range(4) for s in currents] if matched else
              [(f"gain {jJ} / Jacobian {list(t)}", s) for jJ in range(4) for t in jacobian_vertices(prob, "strict")
               for s in currents])
    mats = ([_acl(prob, K[2 * jJ], th[jJ], s) for jJ in range(4) for s in currents] if matched else
            [_acl(prob, K[2 * jJ], t, s) for jJ in range(4) for t in jacobian_vertices(prob, "strict") for s in currents])
    best, arg = 0.0, None
    for a, b in itertools.permutations(range(len(mats)), 2):
        for p in dwell:
            Ap = np.linalg.matrix_power(mats[a], p)
            for q in dwell:
                r = float(np.max(np.abs(np.linalg.eigvals(np.linalg.matrix_power(mats[b], q) @ Ap)))) ** (1.0 / (p + q))
                if r > best:
                    best, arg = r, (a, p, b, q)
    a, p, b, q = arg
    return {"max_radius_per_step": best, "decay_per_s": -math.log(best) / prob.Ts, "dwell_steps": list(dwell),
            "worst_pattern": {"first": f"{labels[a][0]}, i = {labels[a][1] * prob.i_max:g} A", "steps_first": p,
                              "then": f"{labels[b][0]}, i = {labels[b][1] * prob.i_max:g} A", "steps_then": q}}


def accuracy(d, veh, tab, prob, quick: bool) -> list:
    scs = [s for s in pipeline.accuracy_scenarios(veh, quick=True) if s.freq_Hz == 2.0] if quick \
        else pipeline.accuracy_scenarios(veh, quick=True)
    out = [{"scenario": r["scenario"], "nrmse": r["nrmse"]} for r in simcheck.check(d, veh, tab, scs, j2_strict=prob.j2_strict)]
    # an on/off semi-active command (40 Hz, 0 <-> 1 A, through the driver lag of eq. 5): the current
    # switching that the switching bound shows can destabilise the frozen-optimal gains when it is
    # instantaneous
    sc = simcheck.Scenario(name="2Hz/14.8mm 40 Hz on/off 0<->1A from 2 s", duration_s=20.0, t_step_s=2.0,
                           i_switch_Hz=40.0, i_on_share=0.5)
    r = simcheck.check(d, veh, tab, [sc], j2_strict=prob.j2_strict)[0]
    out.append({"scenario": r["scenario"], "nrmse": r["nrmse"]})
    for lab, dd in pipeline.mismatch_dampers(d):
        r = simcheck.check(dd, veh, tab, [simcheck.Scenario(name=f"2Hz/14.8mm 0->1A plant {lab}", duration_s=20.0)],
                           j2_strict=prob.j2_strict)[0]
        out.append({"scenario": r["scenario"], "nrmse": r["nrmse"]})
    return out


def run(veh, fit, cfg, committed_gains: list, q_b_list: list, quick: bool, log=print, binding: bool = False) -> dict:
    t0 = time.monotonic()
    sec = sectors(fit.damper, veh, fit.current_max_A, z_step=cfg.z_step)
    prob = build_problem(fit.damper, veh, sec, cfg)
    out = {"schema": "mrobs.certstudy/1", "profile": cfg.name, "Ts_s": prob.Ts,
           "strict_vertices": [list(t) for t in jacobian_vertices(prob, "strict")],
           "method": __doc__.strip().splitlines()[0], "sets": []}
    sets = [("certified (committed gains/%s)" % cfg.name, [np.asarray(k[:prob.n], dtype=float) for k in committed_gains],
             cfg.q_b_mps2_per_sqrt_s)]
    for qb in q_b_list:
        cq = replace(cfg, q_b_mps2_per_sqrt_s=qb)
        pq = build_problem(fit.damper, veh, sec, cq)
        sets.append((f"frozen-optimal q_b={qb:g}", frozen_kalman_gains(pq), qb))
    for name, K, qb in sets:
        ts = time.monotonic()
        rec = {"name": name, "q_b_mps2_per_sqrt_s": qb, "gains": [k.tolist() for k in K], **radii(prob, K)}
        rec["switching_lower_bound"] = switching_lower_bound(prob, K)
        rec["switching_lower_bound_matched"] = switching_lower_bound(prob, K, matched=True)
        # the same at a constant current (0 A, then i_max): premise switching alone
        rec["switching_lower_bound_matched_constant_current"] = [
            switching_lower_bound(prob, K, matched=True, currents=(s,)) for s in (0.0, 1.0)]
        rec["switching_lower_bound_constant_current"] = [
            switching_lower_bound(prob, K, currents=(s,)) for s in (0.0, 1.0)]
        rec["lmi_decay_0"] = {"all_strict_pairs_common_P": common_P_feasible(prob, all_pairs(prob, K), 0.0),
                              "matched_premises_common_P": common_P_feasible(prob, matched_vertices(prob, K), 0.0)}
        if name.startswith("certified"):
            rec["lmi_at_certified_decay"] = common_P_feasible(prob, all_pairs(prob, K), cfg.decay_rate_per_s)
        pairs = {}
        for a, b in itertools.combinations(range(4), 2):
            pairs[f"{a}-{b}"] = common_P_feasible(prob, matched_vertices(prob, K, (a, b)), 0.0)
        rec["matched_pair_common_P"] = pairs
        tab = pipeline.firmware_table(veh, fit, sec, K, prob.n_states, cfg.z_step)
        rec["accuracy"] = accuracy(fit.damper, veh, tab, prob, quick)
        rec["seconds"] = time.monotonic() - ts
        out["sets"].append(rec)
        log(f"certstudy: {name}: done in {rec['seconds']:.0f} s")
    # which premise dimension limits a fast certificate (the last frozen-optimal set: the fastest)
    if binding:
        out["binding_dimension"] = binding_dimension(prob, [np.asarray(k) for k in sets[-1][1]], log=log)
    out["seconds"] = time.monotonic() - t0
    return out


def restricted_feasible(prob: Problem, rate_per_s: float, j2_cap: float, currents=(0.0, 1.0),
                        current_scheduled: bool = False, j1_segments: int = 2, j2_segments: int = 4) -> str:
    """Which premise dimension limits a FAST certificate? Synthesis feasibility (slack-G LMI, gains
    free, one common P, decay rate_per_s) on a restricted strict region J2 in [J2_min, j2_cap], with
    the premises matched up to one segment: the region is cut into j1_segments x j2_segments boxes
    (J1 x J2); the gain, blended in (J1, J2) exactly as the firmware blends, is taken at the box's
    corners and meets only the Jacobians of the same box (the closed loop is multi-affine in the box
    coordinates, so the corners cover the box). currents: the current vertices included; with
    current_scheduled the gain differs per current vertex (only those vertices are constrained,
    not the blend between them). Returns the cvxpy status."""
    import cvxpy as cp

    n, Ts = prob.n, prob.Ts
    S, Si = prob.S, np.linalg.inv(prob.S)
    j1lo, j1hi = prob.J1
    j2min = (1.0 - 1.0 / prob.theta_z_strict[0]) / Ts
    P = cp.Variable((n, n), symmetric=True)
    G = cp.Variable((n, n))
    Y = {(jJ, c): cp.Variable((n, 1)) for jJ in range(4) for c in (0, 1)}
    if not current_scheduled:
        for jJ in range(4):
            Y[(jJ, 1)] = Y[(jJ, 0)]
    GG = G + G.T - P
    rho2 = math.exp(-2.0 * rate_per_s * Ts)
    cons = [P >> np.eye(n)]

    def Yat(j1, j2, c):
        u1, l2 = (j1 - j1lo) / (j1hi - j1lo), j2 / j2min      # J2 membership as the firmware: J2 in [J2_min, 0]
        return ((1 - u1) * (l2 * Y[(0, c)] + (1 - l2) * Y[(2, c)]) + u1 * (l2 * Y[(1, c)] + (1 - l2) * Y[(3, c)]))

    e1 = np.linspace(j1lo, j1hi, j1_segments + 1)
    e2 = np.linspace(j2min, j2_cap, j2_segments + 1)
    for a2, b2 in zip(e2[:-1], e2[1:]):
        for a1, b1 in zip(e1[:-1], e1[1:]):
            for s in currents:
                c = int(round(s))
                Cs = prob.C_of(s * prob.i_max) @ S / prob.y_scale
                for g1 in (a1, b1):
                    for g2 in (a2, b2):
                        YC = Yat(g1, g2, c) @ Cs
                        for t1 in (a1, b1):
                            for t2 in (a2, b2):
                                tz = 1.0 / (1.0 - Ts * t2)
                                Ad = Si @ step_error_matrix(Ts, Ts * t1 * tz, tz, n == 4) @ S
                                GA = (G - YC) @ Ad
                                M = cp.bmat([[rho2 * P, GA.T], [GA, GG]])
                                cons.append(0.5 * (M + M.T) >> 1e-7 * np.eye(2 * n))
    return _feasibility_status(cons)


def binding_dimension(prob: Problem, K_frozen: list, rates=(1.0, 2.0, 5.0, 30.0),
                      j2_cap: float = -5000.0, log=print) -> dict:
    """The largest decay rate (of `rates`) a certificate of the restricted kind above admits, per
    restriction, and the frozen-optimal gains' own decay at the strict region's edge J2 = J2_strict
    (where the static force-balance direction becomes unobservable, whatever the gain)."""
    cases = [("both currents, one gain", (0.0, 1.0), False), ("0 A only", (0.0,), False),
             ("1 A only", (1.0,), False), ("both currents, a gain per current", (0.0, 1.0), True)]
    out = {"j2_cap_per_s": j2_cap, "rates_tried_per_s": list(rates), "cases": []}
    for label, cur, sched in cases:
        best, first_fail = None, None
        for r in rates:
            st = restricted_feasible(prob, r, j2_cap, cur, sched)
            if st.startswith("optimal"):
                best = r
            else:
                first_fail = (r, st)
                break
        out["cases"].append({"restriction": label, "max_feasible_rate_per_s": best,
                             "first_failed": None if first_fail is None else
                             {"rate_per_s": first_fail[0], "status": first_fail[1]}})
        log(f"certstudy: fast-z region J2 <= {j2_cap:g}/s, premises matched per segment, {label}: "
            f"certifiable up to {best} /s" + (f" ({first_fail[1]} at {first_fail[0]:g} /s)" if first_fail else ""))
    # own-vertex decay of the frozen-optimal gains at the strict edge, both currents
    tz = prob.theta_z_strict[1]
    edge = []
    for b1, j1 in ((0, prob.J1[0]), (1, prob.J1[1])):
        # gain vertex (J1 b1, J2 hi) at the strict edge with its own J1: blend weight of the J2-lo
        # vertex there is J2_strict / J2_min, as the firmware blends
        l2 = prob.j2_strict / ((1.0 - 1.0 / prob.theta_z_strict[0]) / prob.Ts)
        k = l2 * K_frozen[2 * b1] + (1.0 - l2) * K_frozen[2 * (b1 + 2)]
        for s in (0.0, 1.0):
            r = float(np.max(np.abs(np.linalg.eigvals(_acl(prob, k, (prob.Ts * j1 * tz, tz), s)))))
            edge.append(-math.log(r) / prob.Ts)
    out["frozen_optimal_decay_at_strict_edge_per_s"] = {"min": min(edge), "max": max(edge)}
    return out
