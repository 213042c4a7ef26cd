"""Independent certificate check (numpy only, no solver): recomputes every LMI block from the
gains the firmware actually runs (float32-rounded) and the Lyapunov matrix P.

Checked, for the DMVT error dynamics e+ = (I - K C) A_d(theta) e of gain_table.h:
  * P > 0;
  * for every gain J-vertex x current control point x Jacobian vertex of the STRICT region:
    lambda_max(A_cl' P A_cl - rho^2 P) < 0  (V = e'Pe decays at least by rho^2 per step);
  * spectral radius of every closed-loop vertex;
  * on the MARGINAL region (J2 between J2_strict and 0): the largest one-step growth of V,
    max ||P^1/2 A_cl P^-1/2||^2 (>= 1, reported, never hidden), and the exactly unobservable
    static force-balance direction at J2 = 0.
Everything is evaluated in the scaled coordinates the LMIs were solved in (same numbers, better
conditioning); P is stored in both.
"""
from __future__ import annotations

import numpy as np

from .design import Problem, closed_loop, current_control_points, jacobian_vertices, vertex_bits
from .model import step_error_matrix


def _sc(prob: Problem, A: np.ndarray) -> np.ndarray:
    return np.linalg.solve(prob.S, A @ prob.S)


def check(prob: Problem, K: list, P_scaled: np.ndarray, rel_margin: float = 1e-9) -> dict:
    n = prob.n
    P = 0.5 * (P_scaled + P_scaled.T)
    ev = np.linalg.eigvalsh(P)
    out = {"P_min_eig": float(ev[0]), "P_max_eig": float(ev[-1]), "P_cond": float(ev[-1] / ev[0]),
           "rho_per_step": prob.rho, "blocks": []}
    L = np.linalg.cholesky(P)            # P = L L'
    Li = np.linalg.inv(L)
    worst = -np.inf
    worst_lab = None
    max_sr = 0.0
    for jJ in range(4):
        for lab, sa, sb in current_control_points(prob):
            for th in jacobian_vertices(prob, "strict"):
                Acl = _sc(prob, closed_loop(prob, K, jJ, sa, sb, th))
                M = Acl.T @ P @ Acl - prob.rho ** 2 * P
                lam = float(np.max(np.linalg.eigvalsh(0.5 * (M + M.T))))
                sr = float(np.max(np.abs(np.linalg.eigvals(Acl))))
                max_sr = max(max_sr, sr)
                out["blocks"].append({"gain_J_vertex": jJ, "current": lab, "theta": [th[0], th[1]],
                                      "lambda_max": lam, "spectral_radius": sr})
                if lam > worst:
                    worst, worst_lab = lam, (jJ, lab, th)
    out["strict_lambda_max"] = float(worst)
    out["strict_lambda_max_rel"] = float(worst / ev[-1])
    out["strict_worst_block"] = {"gain_J_vertex": worst_lab[0], "current": worst_lab[1],
                                 "theta": list(worst_lab[2])}
    out["strict_max_spectral_radius"] = max_sr
    out["n_strict_blocks"] = len(out["blocks"])
    # design-pair spectral radii (each gain vertex with the Jacobian it was designed for)
    vsr = []
    for j in range(8):
        bi, _, _ = vertex_bits(j)
        i = prob.vertex_premises[j][0]
        th = prob.design_theta[j]
        Acl = (np.eye(n) - np.outer(K[j], prob.C_of(i))) @ step_error_matrix(prob.Ts, th[0], th[1], n == 4)
        vsr.append(float(np.max(np.abs(np.linalg.eigvals(Acl)))))
    out["vertex_spectral_radius"] = vsr
    # marginal region: growth of V, never hidden
    growth = 1.0
    gl = None
    for jJ in range(4):
        for lab, sa, sb in current_control_points(prob):
            for th in jacobian_vertices(prob, "marginal"):
                Acl = _sc(prob, closed_loop(prob, K, jJ, sa, sb, th))
                Q = L.T @ Acl @ Li.T            # ||P^1/2 A P^-1/2|| with P^1/2 -> L'
                gfac = float(np.linalg.norm(Q, 2) ** 2)
                if gfac > growth:
                    growth, gl = gfac, (jJ, lab, th)
    out["marginal_growth_per_step"] = growth
    out["marginal_worst_block"] = None if gl is None else {"gain_J_vertex": gl[0], "current": gl[1],
                                                           "theta": list(gl[2])}
    # the exactly unobservable direction at J2 = 0 (theta_z = 1): static force balance
    sdir = []
    for s in (0.0, 1.0):
        c = prob.C_of(s * prob.i_max).ravel()
        u = np.zeros(n)
        u[0], u[2] = -c[2], c[0]       # c0 * x1 + c2 * z = 0
        u /= np.linalg.norm(u)
        jJ = 2  # any gain: C u = 0 makes (I - K C) A_d u = u
        Acl = closed_loop(prob, K, jJ, s, s, (prob.theta_v[1], 1.0))
        sdir.append({"current_A": s * prob.i_max, "direction_x1_z": [float(u[0]), float(u[2])],
                     "residual_Acl_u_minus_u": float(np.linalg.norm(Acl @ u - u))})
    out["marginal_static_direction"] = sdir
    out["marginal_growth_bound_per_step"] = prob.rho_marginal ** 2 if prob.rho_marginal > 1.0 else None
    marg_ok = out["marginal_growth_bound_per_step"] is None or growth <= out["marginal_growth_bound_per_step"] * (1.0 + 1e-9)
    out["marginal_passed"] = bool(marg_ok)
    # dwell-time reading: V contracts over a window if the strict-region share of its steps exceeds
    # ln(growth) / (ln(growth) - ln(rho^2))
    lg, lr = np.log(growth), np.log(prob.rho ** 2)
    out["strict_share_needed_for_contraction"] = float(lg / (lg - lr)) if growth > 1.0 else 0.0
    out["passed"] = bool(ev[0] > 0 and worst < -rel_margin * ev[-1] and marg_ok)
    return out


def detectability(prob: Problem, sec) -> list[dict]:
    """PBH test of (A_d(theta), C(i)) at every Jacobian-box vertex and current vertex: the
    eigenvalues with |lambda| >= 1 - 1e-12 and whether each is observable."""
    rows = []
    n = prob.n
    for s in (0.0, 1.0):
        C = prob.C_of(s * prob.i_max)
        for thv in prob.theta_v:
            for thz in (prob.theta_z_strict[0], prob.theta_z_strict[1], 1.0):
                Ad = step_error_matrix(prob.Ts, thv, thz, n == 4)
                lam = np.linalg.eigvals(Ad)
                bad = []
                for l in np.unique(np.round(lam, 12)):
                    if abs(l) >= 1.0 - 1e-12:
                        M = np.vstack([l * np.eye(n) - Ad, C])
                        # the stored-bias row d is a pure delay of b: not a free state
                        r = np.linalg.matrix_rank(M, tol=1e-9 * np.linalg.norm(M))
                        if r < n:
                            bad.append(complex(l))
                rows.append({"current_A": s * prob.i_max, "theta_v": thv, "theta_z": thz,
                             "unobservable_eigs_on_or_outside_unit_circle": [[b.real, b.imag] for b in bad],
                             "detectable": not bad})
    return rows
