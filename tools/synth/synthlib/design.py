"""LMI synthesis of the vertex gains of MROBS_FORM_DMVT_BLENDED (gain_table.h).

Error dynamics of one firmware step (DMVT form, Ichalal/Marx/Maquin/Ragot): the prediction uses the
nonlinear model at the estimate, so by the mean-value theorem the prediction error is
A_d(theta) e with theta = (d phi/d vm, d phi/d z) at an unknown intermediate point of the segment
estimate-truth; the correction then applies the gain blended at the ESTIMATED premises:
    e+ = (I - K(h_hat) C(i)) A_d(theta) e  (+ noise terms)
theta and h_hat are independent, so the certificate must hold for every pair (gain vertex,
Jacobian vertex). The current i is known (computed from the command), but the gain interpolates
linearly in i and so does C(i): K(s) C(s) is quadratic in s = i / i_max. It is covered exactly by
Bernstein control points on sub-segments of [0, 1] (the LMI is linear in the closed loop, the
closed loop is a degree-2 polynomial in s, so LMIs at the control points imply it for all s).

Stability/decay LMI per pair (de Oliveira-Bernussou-Geromel slack form, common P, common G):
    [[rho^2 P, (G A_cl)^T], [G A_cl, G + G^T - P]] > 0,   G A_cl = (G - Y C) A_d,   Y = G K
implies A_cl^T P A_cl < rho^2 P.

Performance (H2 of noise -> weighted estimation error, at each gain vertex's own Jacobian):
    [[P - E^T E, (G A_cl)^T], [G A_cl, G + G^T - P]] > 0,  [[W, (G B_cl)^T], [G B_cl, G + G^T - P]] > 0,
minimise sum trace W. Everything is solved in scaled coordinates (states and outputs O(1)).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .inputs import Damper, Vehicle
from .model import Sectors, linimp_dphi_dz_sup, output_row, step_error_matrix


class DesignError(Exception):
    """Synthesis failed: one-line reason naming the variant and vertex."""


@dataclass(frozen=True)
class DesignConfig:
    name: str = "default"
    bias_state: bool = True
    z_step: str = "linearly-implicit"   # gain_table.h form 1; "implicit" = proposed exact implicit Euler
    decay_rate_per_s: float = 1.0       # certified decay of V = e'Pe in the strict region
    decay_headroom: float = 1.2         # LMI solved for decay x this, certificate checked at decay
    # strict region: J2 <= J2_strict = -min(frac |J2_min|, cap): the z error contracts at least at
    # |J2_strict| there; the marginal rest of the sector (J2 near 0) is reported, not hidden
    j2_strict_frac: float = 0.05
    j2_strict_cap_per_s: float = 20.0
    # Gains equal at both current vertices make K C(i) affine in i: the two current vertices then
    # cover every current exactly, which the marginal (J2 ~ 0) region needs (there every vertex has
    # an eigenvalue exactly 1, so no Bernstein relaxation of a quadratic i-dependence can be
    # certified). With current-scheduled gains the i-dependence is covered by Bernstein control
    # points on current_segments sub-segments instead.
    current_scheduled_gains: bool = False
    # implicit z step only: if the strict polytope is infeasible, cut its corner {J1 > J1_cut,
    # J2 > J2_cut} (velocity reversal with saturated z of a stiff fit) off, searching the smallest
    # cut that is certifiable; the cut corner joins the marginal (reported) region
    strict_corner_cut: bool = False
    current_segments: int = 2           # Bernstein sub-segments of [0, i_max]
    # certified bound on the growth of V = e'Pe in the marginal region (J2 near 0): rate [1/s] of
    # sqrt(V). 0 = not constrained (then only reported). A common quadratic V cannot be
    # non-increasing there (every J2 = 0 vertex has an eigenvalue exactly 1 whose left eigenvector
    # differs between current and gain vertices), so the bound is > 0 by necessity.
    marginal_growth_per_s: float = 3.0
    # H2 noise model (per channel white noise at the sample rate) and process noises that stand
    # for model mismatch; standard deviations per sqrt(second).
    q_v_mps_per_sqrt_s: float = 0.002
    q_z_m_per_sqrt_s: float = 0.0
    q_z_frac_per_sqrt_s: float = 0.5    # q_z = frac * z_max when q_z_m_per_sqrt_s == 0
    q_b_mps2_per_sqrt_s: float = 0.02
    y_model_mps2: float = 0.0           # extra output noise for model mismatch
    # H2 bound with its own Lyapunov matrix per gain vertex (P_h,j; the slack G stays common, so
    # Y_j = G K_j stays linear): the decay certificate keeps the common P, only the performance
    # bound is parameter-dependent (de Oliveira-Bernussou-Geromel 1999). False = one P for both.
    h2_vertex_P: bool = False
    weight_x1: float = 0.05             # performance weights relative to v (scaled units)
    weight_z: float = 0.05
    weight_b: float = 0.05
    solver: str = "CLARABEL"


@dataclass
class Problem:
    """Everything the LMIs and the certificate check are built from (physical units)."""
    Ts: float
    n: int                       # error-state dimension = n_states (3, or 4 with the bias)
    n_states: int                # firmware states (3 or 4)
    S: np.ndarray                # state scaling x = S x_s
    y_scale: float
    C_of: callable               # i [A] -> output row (1 x n)
    i_max: float
    theta_v: tuple[float, float]
    theta_z_strict: tuple[float, float]
    theta_z_marginal: tuple[float, float]
    design_theta: list           # per gain vertex j: (theta_v, theta_z)
    vertex_premises: list        # per gain vertex j: (i, J1, J2_design)
    Bw: callable                 # theta -> process noise input (n x nw)
    Dv: np.ndarray               # output noise (1 x nv)
    E: np.ndarray                # performance output (scaled)
    rho: float
    rho_design: float            # rho with headroom: the LMI is solved at rho_design < rho
    rho_marginal: float
    rho_marginal_design: float   # the growth bound the LMI is solved for (headroom below rho_marginal)
    s_grid: list
    j2_strict: float
    affine_in_current: bool
    z_step: str
    J1: tuple[float, float]
    corner_cut: tuple | None = None      # (J1_cut, J2_cut) when the strict region's corner is cut
    extra: dict = field(default_factory=dict)


def vertex_bits(j: int) -> tuple[int, int, int]:
    """gain_table.h: bit0 = current hi, bit1 = J1 hi, bit2 = J2 hi."""
    return j & 1, (j >> 1) & 1, (j >> 2) & 1


def build_problem(d: Damper, veh: Vehicle, sec: Sectors, cfg: DesignConfig) -> Problem:
    Ts = veh.Ts_s
    bias = cfg.bias_state
    n = 4 if bias else 3
    # strict region of the Jacobian polytope: grid points of the envelope with J2 <= J2_strict
    j2s = -min(cfg.j2_strict_frac * abs(sec.J2[0]), cfg.j2_strict_cap_per_s)
    if cfg.z_step == "implicit":
        thz_strict_hi = 1.0 / (1.0 - Ts * j2s)      # exact: theta_z = 1/(1 - Ts J2(vm, z+))
    else:
        thz_strict_hi = linimp_dphi_dz_sup(d, Ts, sec.v_max, j2s)
    thz_strict = (sec.dphi_dz[0], thz_strict_hi)
    thz_marg = (thz_strict_hi, sec.dphi_dz[1])
    # scaling: typical magnitudes of the errors
    S = np.diag([0.01, 0.1, sec.z_max, 0.05][:n])
    y_scale = 1.0
    sig = veh.noise_rms_mps2
    qz = cfg.q_z_m_per_sqrt_s if cfg.q_z_m_per_sqrt_s > 0 else cfg.q_z_frac_per_sqrt_s * sec.z_max

    def C_of(i):
        return output_row(d, veh, i, n).reshape(1, n)

    def Bw(theta):
        thv = theta[0]
        # a_rel = difference of two channels: sqrt(2) sig per sample; the trapezoid averages two
        # samples: Ts sig per step on v (white approximation), Ts^2/2 on x1, thv Ts/2 on z
        sr = math.sqrt(2.0) * sig / math.sqrt(2.0)
        cols = [np.array([Ts * Ts / 2, Ts, thv * Ts / 2, 0][:n]) * sr,
                np.array([0, 1, 0, 0][:n]) * cfg.q_v_mps_per_sqrt_s * math.sqrt(Ts),
                np.array([0, 0, 1, 0][:n]) * qz * math.sqrt(Ts)]
        if bias:
            cols.append(np.array([0, 0, 0, 1]) * cfg.q_b_mps2_per_sqrt_s * math.sqrt(Ts))
        return np.column_stack(cols)

    Dv = np.array([[math.sqrt(sig ** 2 + cfg.y_model_mps2 ** 2)]])
    wts = [cfg.weight_x1, 1.0, cfg.weight_z, cfg.weight_b][:n]
    E = np.diag(wts)
    E = E[[k for k in range(n) if wts[k] > 0], :]
    design_theta, prem = [], []
    j2_design_hi = j2s
    for j in range(8):
        bi, b1, b2 = vertex_bits(j)
        i = bi * sec.i_max
        j1 = sec.J1[b1]
        j2 = j2_design_hi if b2 else sec.J2[0]
        den = 1.0 - Ts * j2
        th = (min(max(Ts * j1 / den, sec.dphi_dv[0]), sec.dphi_dv[1]),
              min(max(1.0 / den, thz_strict[0]), thz_strict[1]))
        design_theta.append(th)
        prem.append((i, j1, j2))
    segs = max(1, int(cfg.current_segments)) if cfg.current_scheduled_gains else 1
    s_grid = [k / segs for k in range(segs + 1)]
    rho = math.exp(-cfg.decay_rate_per_s * Ts)
    return Problem(Ts=Ts, n=n, n_states=4 if bias else 3, S=S, y_scale=y_scale, C_of=C_of,
                   i_max=sec.i_max, theta_v=sec.dphi_dv, theta_z_strict=thz_strict,
                   theta_z_marginal=thz_marg, design_theta=design_theta, vertex_premises=prem,
                   Bw=Bw, Dv=Dv, E=E, rho=rho, rho_design=math.exp(-cfg.decay_headroom * cfg.decay_rate_per_s * Ts),
                   rho_marginal=math.exp(cfg.marginal_growth_per_s * Ts),
                   rho_marginal_design=math.exp(cfg.marginal_growth_per_s * Ts / cfg.decay_headroom), s_grid=s_grid, j2_strict=j2s,
                   affine_in_current=not cfg.current_scheduled_gains, z_step=cfg.z_step,
                   J1=(max(sec.J1[0], 0.0), sec.J1[1]))


def jacobian_vertices(prob: Problem, region: str) -> list[tuple[float, float]]:
    """See _jacobian_vertices; with a corner cut the strict region is the trapezoid minus the
    corner and the marginal region the hull of everything else."""
    if prob.z_step == "implicit" and prob.corner_cut is not None:
        j1c, j2c = prob.corner_cut
        tzmin, tzs = prob.theta_z_strict
        tzc = 1.0 / (1.0 - prob.Ts * j2c)
        j1lo, j1hi = prob.J1
        Ts = prob.Ts
        if region == "strict":
            return [(Ts * j1lo * tzmin, tzmin), (Ts * j1lo * tzs, tzs), (Ts * j1hi * tzmin, tzmin),
                    (Ts * j1c * tzs, tzs), (Ts * j1hi * tzc, tzc)]
        return [(Ts * j1lo * tzs, tzs), (Ts * j1lo, 1.0), (Ts * j1hi, 1.0), (Ts * j1hi * tzc, tzc),
                (Ts * j1c * tzs, tzs)]
    return _jacobian_vertices(prob, region)


def _jacobian_vertices(prob: Problem, region: str) -> list[tuple[float, float]]:
    """Vertices of the polytope that contains every step Jacobian (theta_v, theta_z) of the region.
    Implicit z step: theta = theta_z (Ts J1, 1), bilinear in (J1, theta_z), so the hull is spanned by
    the 4 corners (Ts J1 theta_z, theta_z); the MVT point of the scalar z map is one point, its
    Clarke gradient a hull of such limits. Linearly implicit step: the box of the grid bounds."""
    thz = prob.theta_z_strict if region == "strict" else prob.theta_z_marginal
    if prob.z_step == "implicit":
        return [(prob.Ts * j1 * tz, tz) for j1 in prob.J1 for tz in thz]
    return [(tv, tz) for tv in prob.theta_v for tz in thz]


def current_control_points(prob: Problem):
    """Bernstein control points of the degree-2 dependence on s = i/i_max: (label, s_a, s_b).
    s_a == s_b: the curve itself at a grid point; s_a != s_b: the blossom (polar) point."""
    pts = [(f"s={s:g}", s, s) for s in prob.s_grid]
    if prob.affine_in_current:
        return pts      # A_cl affine in s: the end points are the exact convex hull
    for a, b in zip(prob.s_grid[:-1], prob.s_grid[1:]):
        pts.append((f"s=[{a:g},{b:g}]", a, b))
    return pts


def closed_loop(prob: Problem, K: list, jJ: int, sa: float, sb: float, theta) -> np.ndarray:
    """(I - K C) A_d at a control point; K[j] are the 8 vertex gains (n vectors, physical units).
    jJ in 0..3 = (J1 bit, J2 bit) of the gain; the current part interpolates vertices jJ*2 + {0,1}."""
    Ka = lambda s: (1 - s) * K[2 * jJ] + s * K[2 * jJ + 1]
    Ca = lambda s: prob.C_of(s * prob.i_max)
    KC = 0.5 * (np.outer(Ka(sa), Ca(sb)) + np.outer(Ka(sb), Ca(sa)))
    Ad = step_error_matrix(prob.Ts, theta[0], theta[1], prob.n == 4)
    return (np.eye(prob.n) - KC) @ Ad


def synthesize(prob: Problem, cfg: DesignConfig, log=print) -> dict:
    import cvxpy as cp

    if cfg.strict_corner_cut and cfg.z_step == "implicit":
        choose_corner_cut(prob, log)
    n = prob.n
    S, Si = prob.S, np.linalg.inv(prob.S)
    ys = prob.y_scale
    sc_A = lambda A: Si @ A @ S
    sc_C = lambda C: C @ S / ys
    P = cp.Variable((n, n), symmetric=True)
    G = cp.Variable((n, n))
    # Y_j = G K_j (scaled)
    Ys = []
    for j in range(8):
        if j % 2 == 1 and not cfg.current_scheduled_gains:
            Ys.append(Ys[j - 1])        # same gain at the current-hi vertex
            continue
        Ys.append(cp.Variable((n, 1)))
    eps = 1e-7
    cons = [P >> np.eye(n)]
    GG = G + G.T - P

    def lmi(tl, GA):
        M = cp.bmat([[tl, GA.T], [GA, GG]])
        return 0.5 * (M + M.T) >> eps * np.eye(2 * n)

    # robust decay over the strict Jacobian polytope, every gain J-vertex, every current point
    for jJ in range(4):
        for lab, sa, sb in current_control_points(prob):
            YC = 0.5 * (((1 - sa) * Ys[2 * jJ] + sa * Ys[2 * jJ + 1]) @ sc_C(prob.C_of(sb * prob.i_max))
                        + ((1 - sb) * Ys[2 * jJ] + sb * Ys[2 * jJ + 1]) @ sc_C(prob.C_of(sa * prob.i_max)))
            for th in jacobian_vertices(prob, "strict"):
                Ad = sc_A(step_error_matrix(prob.Ts, th[0], th[1], n == 4))
                cons.append(lmi(prob.rho_design ** 2 * P, (G - YC) @ Ad))
            if cfg.marginal_growth_per_s > 0:
                for th in jacobian_vertices(prob, "marginal"):
                    Ad = sc_A(step_error_matrix(prob.Ts, th[0], th[1], n == 4))
                    cons.append(lmi(prob.rho_marginal_design ** 2 * P, (G - YC) @ Ad))
    # H2 performance at each gain vertex's own Jacobian
    Ws = []
    for j in range(8):
        Ph = P
        GGh = GG
        if cfg.h2_vertex_P:
            Ph = cp.Variable((n, n), symmetric=True)
            cons.append(Ph >> 0)
            GGh = G + G.T - Ph
        i, _, _ = prob.vertex_premises[j]
        th = prob.design_theta[j]
        Cs = sc_C(prob.C_of(i))
        Ad = sc_A(step_error_matrix(prob.Ts, th[0], th[1], n == 4))
        Bw = Si @ prob.Bw(th)
        Dv = prob.Dv / ys
        E = prob.E
        if cfg.h2_vertex_P:
            M = cp.bmat([[Ph - E.T @ E, ((G - Ys[j] @ Cs) @ Ad).T], [(G - Ys[j] @ Cs) @ Ad, GGh]])
            cons.append(0.5 * (M + M.T) >> eps * np.eye(2 * n))
        else:
            cons.append(lmi(P - E.T @ E, (G - Ys[j] @ Cs) @ Ad))
        nw = Bw.shape[1] + Dv.shape[1]
        W = cp.Variable((nw, nw), symmetric=True)
        GB = cp.hstack([(G - Ys[j] @ Cs) @ Bw, -Ys[j] @ Dv])
        M = cp.bmat([[W, GB.T], [GB, GGh]])
        cons.append(0.5 * (M + M.T) >> 0)
        Ws.append(W)
    obj = cp.Minimize(sum(cp.trace(W) for W in Ws) / 8.0)
    pr = cp.Problem(obj, cons)
    t0 = time.monotonic()
    status = None
    used = None
    for solver in ([cfg.solver, "SCS"] if cfg.solver != "SCS" else ["SCS"]):
        try:
            pr.solve(solver=solver)
            status = pr.status
        except cp.error.SolverError as exc:
            status = f"solver error: {str(exc).splitlines()[0]}"
        log(f"synth: LMI ({len(cons)} constraints) with {solver}: {status} in {time.monotonic() - t0:.1f} s")
        if status in ("optimal", "optimal_inaccurate") and P.value is not None:
            used = solver      # accepted only if the independent numpy certificate passes
            break
        if status in ("infeasible", "infeasible_inaccurate"):
            break              # a second solver would only take longer to say the same
    if used is None:
        raise DesignError(f"variant '{cfg.name}': LMI {status}: {diagnose(prob)}")
    Gv = np.asarray(G.value)
    Kscaled = [np.linalg.solve(Gv, np.asarray(Y.value)).ravel() for Y in Ys]
    # unscale: x = S x_s, y = ys y_s  ->  K = S K_s / ys
    K = [S @ k / ys for k in Kscaled]
    Pphys = Si.T @ np.asarray(P.value) @ Si   # V = e_s' P e_s = e' (S^-T P S^-1) e
    return {"K": K, "P_scaled": np.asarray(P.value), "P": Pphys, "G_scaled": Gv, "solver": used,
            "status": status, "objective_h2_mean_trace": float(pr.value), "solve_s": time.monotonic() - t0,
            "n_lmi": len(cons)}


def _robust_feasible(prob: Problem, thetas: list, scs_max_iters: int | None = None) -> str:
    """Is there ONE gain and one P with decay rho at every listed Jacobian vertex and both current
    vertices? (The necessary core of the synthesis LMI: each gain vertex must meet every Jacobian.)
    scs_max_iters caps the SCS fallback (None: SCS's default, 100000 iterations)."""
    import cvxpy as cp

    n = prob.n
    S, Si = prob.S, np.linalg.inv(prob.S)
    P = cp.Variable((n, n), symmetric=True)
    G = cp.Variable((n, n))
    Y = cp.Variable((n, 1))
    cons = [P >> np.eye(n), P << 1e6 * np.eye(n)]
    for th in thetas:
        Ad = Si @ step_error_matrix(prob.Ts, th[0], th[1], n == 4) @ S
        for s in (0.0, 1.0):
            GA = (G - Y @ (prob.C_of(s * prob.i_max) @ S / prob.y_scale)) @ Ad
            M = cp.bmat([[prob.rho ** 2 * P, GA.T], [GA, G + G.T - P]])
            cons.append(0.5 * (M + M.T) >> 1e-7 * np.eye(2 * n))
    pr = cp.Problem(cp.Minimize(0), cons)
    for solver in ("CLARABEL", "SCS"):
        opts = {"max_iters": scs_max_iters} if solver == "SCS" and scs_max_iters else {}
        try:
            pr.solve(solver=solver, **opts)
            if pr.status in ("optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate"):
                return pr.status
        except cp.error.SolverError:
            continue
    return "unsolved"


def diagnose(prob: Problem) -> str:
    """One line naming the Jacobian vertex (or pair) that no single gain can stabilise.
    Only an error message is built here, so the SCS fallback (taken where Clarabel fails on a badly
    conditioned vertex) is capped at 10,000 iterations: uncapped, each such sub-problem ran to SCS's
    100,000 and still ended "optimal_inaccurate" (13-14 s each, 4 of them for the stiff fit in
    tests/test_cli.py), which the capped run reports the same."""
    import itertools

    verts = jacobian_vertices(prob, "strict")

    def name(th):
        return f"(dphi/dvm {th[0]:.4g} s, dphi/dz {th[1]:.6g})"

    for th in verts:
        if prob.z_step == "linearly-implicit" and abs(th[1]) > 1.0:
            return (f"Jacobian vertex {name(th)} of the linearly implicit z step has |dphi/dz| > 1: the "
                    f"step amplifies z errors (stiff fit: gamma/beta too large for Ts); no gain is "
                    f"certifiable over the strict region J2 <= {prob.j2_strict:.4g}/s")
    for th in verts:
        st = _robust_feasible(prob, [th], scs_max_iters=10000)
        if not st.startswith("optimal"):
            return f"Jacobian vertex {name(th)} alone is {st} with decay rho = {prob.rho:.6f}/step"
    for a, b in itertools.combinations(verts, 2):
        st = _robust_feasible(prob, [a, b], scs_max_iters=10000)
        if not st.startswith("optimal"):
            return (f"no single gain stabilises both Jacobian vertices {name(a)} and {name(b)} "
                    f"({st}, decay rho = {prob.rho:.6f}/step, strict region J2 <= {prob.j2_strict:.4g}/s)")
    return (f"infeasible over the strict Jacobian polytope (decay rho = {prob.rho:.6f}/step, "
            f"J2 <= {prob.j2_strict:.4g}/s, {len(verts)} Jacobian x 4 gain x "
            f"{len(current_control_points(prob))} current vertices)")


def choose_corner_cut(prob: Problem, log=print) -> None:
    """Smallest corner {J1 > J1_cut, J2 > J2_cut} to cut off the strict polytope so that one gain
    with decay rho exists at every remaining vertex (searched from small cuts to large)."""
    prob.corner_cut = None
    if _robust_feasible(prob, jacobian_vertices(prob, "strict")).startswith("optimal"):
        return
    j1lo, j1hi = prob.J1
    j1cuts = [j1hi / 2 ** k for k in range(1, 40) if j1hi / 2 ** k > max(j1lo, 1e-12)]
    j2min = (1.0 - 1.0 / prob.theta_z_strict[0]) / prob.Ts    # theta_z_min = 1/(1 - Ts J2_min)
    j2cuts = [-(10.0 ** k) for k in range(1, 12) if j2min < -(10.0 ** k) < prob.j2_strict]
    for j1c in j1cuts:
        for j2c in j2cuts:
            prob.corner_cut = (j1c, j2c)
            if _robust_feasible(prob, jacobian_vertices(prob, "strict")).startswith("optimal"):
                log(f"synth: strict region: corner J1 > {j1c:.4g}, J2 > {j2c:.4g} 1/s cut off (certifiable)")
                return
    prob.corner_cut = None


def analyse_fixed_gains(prob: Problem, K: list, log=print) -> dict:
    """LMI analysis with the gains FIXED (P the only unknown): one common P > 0 with
    A_cl' P A_cl <= rho_design^2 P at every strict block and <= rho_marginal_design^2 P at every
    marginal block (the same blocks certify.check recomputes), for gains that were not synthesised
    by `synthesize` (the frozen-bias acquisition set). Solved in the delta form A = I + Ts F:
        [[-(F'P + P F) - c P, sqrt(Ts) F'P], [sqrt(Ts) P F, P]] >= 0,  c = (1 - rho^2) / Ts,
    which is exactly A'PA <= rho^2 P and conditions far better at 1 kHz than the Schur form (whose
    blocks differ from P by O(Ts)); the slack-G form is for synthesis, not needed here."""
    import cvxpy as cp

    n, Ts = prob.n, prob.Ts
    P = cp.Variable((n, n), symmetric=True)
    cons = [P >> np.eye(n), P << 1e7 * np.eye(n)]

    def block(A, rho):
        F = (A - np.eye(n)) / Ts
        c = (1.0 - rho ** 2) / Ts
        M = cp.bmat([[-(F.T @ P + P @ F) - c * P, math.sqrt(Ts) * F.T @ P], [math.sqrt(Ts) * P @ F, P]])
        return 0.5 * (M + M.T) >> 0

    for jJ in range(4):
        for _, sa, sb in current_control_points(prob):
            for th in jacobian_vertices(prob, "strict"):
                A = np.linalg.solve(prob.S, closed_loop(prob, K, jJ, sa, sb, th) @ prob.S)
                cons.append(block(A, prob.rho_design))
            if prob.rho_marginal > 1.0:
                for th in jacobian_vertices(prob, "marginal"):
                    A = np.linalg.solve(prob.S, closed_loop(prob, K, jJ, sa, sb, th) @ prob.S)
                    cons.append(block(A, prob.rho_marginal_design))
    pr = cp.Problem(cp.Minimize(cp.trace(P)), cons)
    t0 = time.monotonic()
    status, used = None, None
    for solver in ("CLARABEL", "SCS"):
        try:
            pr.solve(solver=solver)
            status = pr.status
        except cp.error.SolverError as exc:
            status = f"solver error: {str(exc).splitlines()[0]}"
        log(f"synth: analysis LMI ({len(cons)} constraints, gains fixed) with {solver}: {status} "
            f"in {time.monotonic() - t0:.1f} s")
        if status in ("optimal", "optimal_inaccurate") and P.value is not None:
            used = solver      # accepted only if the independent numpy certificate passes
            break
        if status in ("infeasible", "infeasible_inaccurate"):
            break
    if used is None:
        raise DesignError(f"analysis LMI {status}: no common P for the fixed gains over the strict "
                          f"(decay {prob.rho:.9f}/step) and marginal blocks")
    Ps = np.asarray(P.value)
    Si = np.linalg.inv(prob.S)
    return {"P_scaled": Ps, "P": Si.T @ Ps @ Si, "solver": used, "status": status,
            "objective_trace_P": float(pr.value), "solve_s": time.monotonic() - t0, "n_lmi": len(cons)}
