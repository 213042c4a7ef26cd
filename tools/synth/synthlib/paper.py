"""The paper's literal design (Section III): 6-state model (9)-(17) with the exact sector premises
theta1 = f1, theta2 = f2 (4 rules), unknown-input decoupling (38)-(40) of the road velocity, and the
observer (29) with N_i = M_i A_i - K_i C_i, L_i = K_i - N_i F_i, G_i = M_i B.

Stability condition actually checked: (41) needs H11 < 0; H11 (43) = N_bar'P + P N_bar + (PSD terms
N_bar'P N_bar and lambda rho^2 I), so H11 < 0 implies N_bar'P + P N_bar < 0, whose (1,1) block is
N_i'P11 + P11 N_i < 0 for every rule with one P11 > 0. That necessary condition is what the tool
tries to satisfy (LMI in P11 and Y_i = P11 K_i) — if it is infeasible, Theorem 1 cannot hold for any
rho, lambda. (The discrete-looking N_bar'P N_bar term in (43) is not consistent with the continuous
proof (50)-(51); being PSD it only makes H11 harder to satisfy.)
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.signal as ssig

from .inputs import Damper, Vehicle
from .model import Sectors, paper_matrices


def rules(d: Damper, veh: Vehicle, sec: Sectors):
    out = []
    for a in range(2):
        for b in range(2):
            A, B, D, C = paper_matrices(d, veh, sec.f1[a], sec.f2[b])
            out.append({"label": f"f1={'hi' if a else 'lo'},f2={'hi' if b else 'lo'}",
                        "theta": [sec.f1[a], sec.f2[b]], "A": A, "B": B, "D": D, "C": C})
    return out


def invariant_zeros(A, D, C, tol=1e-6):
    """Invariant zeros of (A, D, C) with one input, two outputs: the common zeros of both rows'
    transfer functions from the road velocity (Rosenbrock matrix [[sI-A, -D], [C, 0]] loses rank)."""
    zs = []
    for k in range(C.shape[0]):
        num, _ = ssig.ss2tf(A, D, C[k:k + 1, :], np.zeros((1, 1)))
        num = np.trim_zeros(np.where(np.abs(num[0]) < 1e-12 * np.max(np.abs(num[0])), 0.0, num[0]), "f")
        zs.append(np.roots(num) if len(num) > 1 else np.array([]))
    common = []
    for z0 in zs[0]:
        if all(np.min(np.abs(zk - z0)) <= tol * max(1.0, abs(z0)) for zk in zs[1:] if len(zk)):
            common.append(complex(z0))
    return common, zs


def rosenbrock_rank(A, D, C, s):
    n = A.shape[0]
    R = np.block([[s * np.eye(n) - A, -D], [C, np.zeros((C.shape[0], D.shape[1]))]])
    return int(np.linalg.matrix_rank(R, tol=1e-9 * np.linalg.norm(R))), R.shape


def obsv_rank(A, C):
    """Observability rank by the PBH test at each eigenvalue (robust to the 1e-3..1e4 spread of the
    suspension entries, unlike powers of A): n minus the unobservable eigen-directions."""
    n = A.shape[0]
    ev = np.linalg.eigvals(A)
    lost = 0
    seen = []
    tol = 1e-6 * max(1.0, np.linalg.norm(A, 2))
    for lam in ev:
        if any(abs(lam - s) <= tol for s in seen):
            continue       # one PBH test per cluster (a Jordan block's eigenvalue splits numerically)
        seen.append(lam)
        cluster = [e for e in ev if abs(e - lam) <= tol]
        lam0 = complex(np.mean(cluster))
        lam0 = lam0.real if abs(lam0.imag) <= tol else lam0
        M = np.vstack([lam0 * np.eye(n) - A, C])
        sv = np.linalg.svd(M, compute_uv=False)
        lost += int(np.sum(sv <= 1e-8 * sv[0]))
    O = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])
    svo = np.linalg.svd(O, compute_uv=False)
    return n - lost, svo


def unobservable_zero_mode(A, C):
    """Unit vectors u with A u = 0 and C u = 0 (the eigenvalue-0 unobservable directions)."""
    M = np.vstack([A, C])
    _, sv, Vt = np.linalg.svd(M)
    k = int(np.sum(sv <= 1e-10 * sv[0]))
    return [Vt[-1 - j] for j in range(k)], sv


def literal_design(d: Damper, veh: Vehicle, sec: Sectors, log=print) -> dict:
    import cvxpy as cp

    R = rules(d, veh, sec)
    D = R[0]["D"]
    CD = [r["C"] @ D for r in R]
    cd_spread = float(max(np.max(np.abs(c - CD[0])) for c in CD))
    F = -D @ np.linalg.pinv(CD[0])               # M D = 0 needs rank(C D) = rank(D)
    rows = []
    # scaling for the LMI (states and outputs O(1))
    S = np.diag([0.01, 0.1, 0.005, 0.5, sec.z_max, sec.i_max])
    Si = np.linalg.inv(S)
    zeros_all = []
    for r in R:
        A, B, C = r["A"], r["B"], r["C"]
        M = np.eye(6) + F @ C
        MA = M @ A
        rk, sv = obsv_rank(MA, C)
        ev = np.linalg.eigvals(MA)
        common, _ = invariant_zeros(A, D, C)
        rr, shape = rosenbrock_rank(A, D, C, 0.0)
        zeros_all.append(common)
        rows.append({"rule": r["label"], "theta_f1_N_per_m_f2_per_s": r["theta"],
                     "decoupling_M_D_residual": float(np.max(np.abs(M @ D))),
                     "rank_C_D": int(np.linalg.matrix_rank(C @ D)), "rank_D": 1,
                     "eig_M_A": [[float(e.real), float(e.imag)] for e in sorted(ev, key=lambda e: e.real)],
                     "obsv_rank_MA_C": rk, "obsv_min_singular_rel": float(sv[-1] / sv[0]),
                     "invariant_zeros_road_to_accels": [[z.real, z.imag] for z in common],
                     "rosenbrock_rank_at_s0": rr, "rosenbrock_normal_rank": shape[1]})
    # try the necessary LMI: common P11, N_i' P + P N_i < -eps I, N_i = M_i A_i - K_i C_i
    P = cp.Variable((6, 6), symmetric=True)
    Ys = [cp.Variable((6, 2)) for _ in R]
    eps = 1e-6
    cons = [P >> np.eye(6)]
    for r, Y in zip(R, Ys):
        M = np.eye(6) + F @ r["C"]
        MAs = Si @ (M @ r["A"]) @ S
        Cs = r["C"] @ S
        X = P @ MAs - Y @ Cs
        cons.append(X + X.T << -eps * np.eye(6))
    pr = cp.Problem(cp.Minimize(0), cons)
    status = "unsolved"
    for solver in ("CLARABEL", "SCS"):
        try:
            pr.solve(solver=solver)
            status = f"{pr.status} ({solver})"
            if pr.status in ("optimal", "infeasible", "infeasible_inaccurate"):
                break
        except cp.error.SolverError as exc:
            status = f"solver error ({solver}): {str(exc).splitlines()[0]}"
    # K for the (38)-(40) residual check: pole placement on the observable part (the unobservable
    # eigenvalue 0 of M A stays in N for every K; this is what makes Theorem 1 uncertifiable)
    resid = []
    for r, row in zip(R, rows):
        A, B, C = r["A"], r["B"], r["C"]
        M = np.eye(6) + F @ C
        MA = M @ A
        K = _place_observable(MA, C)
        N = MA - K @ C
        L = K - N @ F
        G = M @ B
        r38 = float(np.max(np.abs(N @ M - M @ A + L @ C)))
        r39 = float(np.max(np.abs(G - M @ B)))
        r40 = float(np.max(np.abs(M @ D)))
        evN = np.linalg.eigvals(N)
        row.update({"residual_38": r38, "residual_39": r39, "residual_40": r40,
                    "max_real_eig_N_with_pole_placement": float(np.max(evN.real)),
                    "eig_N_closest_to_0": float(np.min(np.abs(evN)))})
        resid.append(max(r38, r39, r40))
        us, _ = unobservable_zero_mode(MA, C)
        if us:
            u = us[0] / np.max(np.abs(us[0]))
            row["unobservable_zero_mode"] = {
                "u": u.tolist(), "norm_MA_u": float(np.linalg.norm(MA @ u)), "norm_C_u": float(np.linalg.norm(C @ u)),
                "norm_N_u_for_the_K_used": float(np.linalg.norm(N @ u)),
                "meaning": "N u = (M A - K C) u = 0 for EVERY K: eigenvalue 0 of N, no strict Lyapunov decrease"}
    # certified only if the solver found P AND numpy confirms N_i'P + PN_i < 0 (never the case
    # here: every rule has the structural eigenvalue 0 of N shown in 'unobservable_zero_mode')
    certified = False
    numpy_check = None
    if status.startswith("optimal") and P.value is not None:
        Pv = np.asarray(P.value)
        lams = []
        for r, Y in zip(R, Ys):
            # the solver's P, Y: recompute N_i'P + P N_i with numpy (N_i = M_i A_i - K_i C_i scaled)
            X = Pv @ (Si @ ((np.eye(6) + F @ r["C"]) @ r["A"]) @ S) - np.asarray(Y.value) @ (r["C"] @ S)
            lams.append(float(np.max(np.linalg.eigvalsh(X + X.T))))
        numpy_check = {"lambda_max_NtP_plus_PN_per_rule": lams, "P_min_eig": float(np.min(np.linalg.eigvalsh(Pv)))}
        certified = all(l < 0 for l in lams) and numpy_check["P_min_eig"] > 0
        if not certified:
            status += f", rejected by the numpy check (lambda_max {max(lams):.3g} >= 0)"
    zero_at_0 = all(any(abs(z) < 1e-6 for z in zs) for zs in zeros_all)
    log(f"synth[paper-literal]: necessary LMI of Theorem 1 (common P, N_i'P + PN_i < 0): {status}")
    ranks = sorted({r["obsv_rank_MA_C"] for r in rows})
    reason = ("certified" if certified else
              f"uncertifiable: (M_i A_i, C_i) has observability rank {'/'.join(map(str, ranks))} of 6 "
              "(5 at the f2-lo rules: the common-mode absolute velocity z_s' = z_u', eigenvalue 0, the "
              f"invariant zero of road velocity -> accelerations at s = 0 [{zero_at_0}]; one less at the "
              "f2-hi = 0 rules: the static force balance); N_i = M_i A_i - K_i C_i keeps the eigenvalue 0 "
              "for every K_i (N_i u = 0, see rules[].unobservable_zero_mode), so no P > 0 satisfies "
              f"N_i'P + PN_i < 0 and (41) cannot hold (LMI: {status})")
    return {"variant": "paper-literal", "rules": rows, "F": F.tolist(), "C_D_spread_over_rules": cd_spread,
            "decoupling_residual_max": float(max(resid)), "lmi_status": status, "certified": certified,
            "lmi_numpy_check": numpy_check,
            "outcome": reason, "invariant_zero_at_s0_all_rules": zero_at_0}


def _place_observable(A, C):
    """Observer gain placing the observable eigenvalues of (A, C) (Kalman decomposition); the
    unobservable ones are left where they are."""
    n = A.shape[0]
    rk, _ = obsv_rank(A, C)
    O = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])
    U, s, Vt = np.linalg.svd(O)
    T = Vt.T                                    # first rk columns: observable subspace
    At = T.T @ A @ T
    Ct = C @ T
    Ao, Co = At[:rk, :rk], Ct[:, :rk]
    # steady-state Kalman gain of the observable part (CARE dual), unit weights in scaled units
    Q = np.eye(rk)
    Rm = np.eye(C.shape[0])
    X = sla.solve_continuous_are(Ao.T, Co.T, Q, Rm)
    Ko = X @ Co.T @ np.linalg.inv(Rm)
    K = T @ np.vstack([Ko, np.zeros((n - rk, C.shape[0]))])
    return K
