"""Quarter-car MR suspension model: nonlinear equations, exact T-S sector models, the firmware's
discrete step (gain_table.h) and the bounds of its Jacobian.

Notation (paper eqs. 1-14, notes "Notation fixes"): x1 = z_s - z_u, v = z_s' - z_u', z the Bouc-Wen
hysteretic variable in metres, i the coil current.
  F  = c0(i) v + k0 x1 + alpha(i) z                                  (1), (3), (4)
  z' = g(v, z) = A v - gamma |v| z |z| - beta v z^2                   (2), n = 2
  f1 = c0b v + alpha_b z                                             (13)
  f2 = -|z| (gamma |v| + beta v sign z)      so that f2 z = g - A v  (14)
  J1 = dg/dv = A - gamma sign(v) z|z| - beta z^2,  J2 = dg/dz = -2 gamma |v||z| - 2 beta v z
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .inputs import Damper, Vehicle


# ----------------------------------------------------------------------------- Bouc-Wen law

def g(d: Damper, v, z):
    return d.A * v - d.gamma_per_m_n * np.abs(v) * z * np.abs(z) - d.beta_per_m_n * v * z * z


def J1(d: Damper, v, z):
    return d.A - d.gamma_per_m_n * np.sign(v) * z * np.abs(z) - d.beta_per_m_n * z * z


def J2(d: Damper, v, z):
    return -2.0 * d.gamma_per_m_n * np.abs(v) * np.abs(z) - 2.0 * d.beta_per_m_n * v * z


def dJ2_dv(d: Damper, v, z):
    return -2.0 * d.gamma_per_m_n * np.sign(v) * np.abs(z) - 2.0 * d.beta_per_m_n * z


def dJ2_dz(d: Damper, v, z):
    return -2.0 * d.gamma_per_m_n * np.abs(v) * np.sign(z) - 2.0 * d.beta_per_m_n * v


def f1(d: Damper, v, z):
    return d.c0b_Ns_per_mA * v + d.alpha_b_N_per_mA * z


def f2(d: Damper, v, z):
    return -np.abs(z) * (d.gamma_per_m_n * np.abs(v) + d.beta_per_m_n * v * np.sign(z))


def z_max(d: Damper) -> float:
    """|z| <= (A / (gamma + beta))^(1/n) for z(0) = 0 when gamma >= |beta| (eq. 2)."""
    return float((d.A / (d.gamma_per_m_n + d.beta_per_m_n)) ** (1.0 / d.n))


def damper_force(d: Damper, x1, v, z, i):
    return ((d.c0a_Ns_per_m + d.c0b_Ns_per_mA * i) * v + d.k0_N_per_m * x1
            + (d.alpha_a_N_per_m + d.alpha_b_N_per_mA * i) * z)


# ----------------------------------------------------------------------------- the firmware step

Z_STEPS = ("linearly-implicit", "implicit")


def phi_linimp(d: Damper, Ts: float, vm, z):
    """z- of step 2 in gain_table.h (form 1): linearly implicit Euler of eq. (2)."""
    return z + Ts * g(d, vm, z) / (1.0 - Ts * J2(d, vm, z))


def phi_implicit(d: Damper, Ts: float, vm, z):
    """Proposed z step: implicit Euler z+ = z + Ts g(vm, z+), solved exactly.

    With u = z sign(vm), tau = Ts |vm|, K(u) = gamma sign(u) + beta (K u >= 0 when gamma >= |beta|):
    u+ + tau K(u+) u+^2 = c := u + tau A has exactly one root (the left side is increasing), with
    the sign of c, u+ = 2 c / (1 + sqrt(1 + 4 tau K c)). Its Jacobian is d u+/d u = 1/(1 - Ts J2),
    d z+/d vm = Ts J1 / (1 - Ts J2) at (vm, z+): contractive in z for any stiffness."""
    vm = np.asarray(vm, dtype=float)
    z = np.asarray(z, dtype=float)
    sv = np.sign(vm)
    tau = Ts * np.abs(vm)
    c = z * np.where(sv == 0, 1.0, sv) + tau * d.A
    K = np.where(c >= 0, d.gamma_per_m_n + d.beta_per_m_n, d.beta_per_m_n - d.gamma_per_m_n)
    up = 2.0 * c / (1.0 + np.sqrt(1.0 + 4.0 * tau * K * c))
    return np.where(sv == 0, z, up * sv)


def phi(d: Damper, Ts: float, vm, z, z_step: str = "linearly-implicit"):
    return phi_linimp(d, Ts, vm, z) if z_step == "linearly-implicit" else phi_implicit(d, Ts, vm, z)


def dphi(d: Damper, Ts: float, vm, z, z_step: str = "linearly-implicit"):
    """(d phi / d vm, d phi / d z) of the z step, analytic (piecewise smooth: |.| and sign)."""
    if z_step == "implicit":
        zp = phi_implicit(d, Ts, vm, z)
        den = 1.0 - Ts * J2(d, vm, zp)
        return Ts * J1_quadrant(d, vm, zp) / den, 1.0 / den
    j2 = J2(d, vm, z)
    den = 1.0 - Ts * j2
    gg = g(d, vm, z)
    dv = Ts * (J1(d, vm, z) / den + Ts * gg * dJ2_dv(d, vm, z) / den ** 2)
    dz = 1.0 + Ts * (j2 / den + Ts * gg * dJ2_dz(d, vm, z) / den ** 2)
    return dv, dz


def linimp_dphi_dz_sup(d: Damper, Ts: float, vmax: float, j2_bound: float) -> float:
    """Supremum of d phi/dz of the linearly implicit step over |v| <= vmax, |z| <= z_max with
    J2 <= j2_bound (<= 0), analytic. Inside a quadrant g = v (A - K z^2), J2 = -2 K v z with
    K = gamma sign(vz) + beta and K v z >= 0, D = 1 - Ts J2:
      d phi/dz = 1 + Ts J2/D - 2 Ts^2 K v^2 (A - K z^2)/D^2.
    Loading (K > 0): <= 1/D <= 1/(1 - Ts j2_bound). Unloading (K = beta - gamma = -kappa <= 0),
    a = Ts kappa |v||z| >= Ts |j2_bound|/2 = a_s:
      d phi/dz = (1 + 2a + 2a^2)/(1 + 2a)^2 + 2 Ts^2 kappa v^2 A/(1 + 2a)^2,
    both terms decreasing in a, so <= f(a_s) + 2 Ts^2 kappa vmax^2 A/(1 + 2 a_s)^2."""
    kappa = d.gamma_per_m_n - d.beta_per_m_n
    a_s = Ts * abs(j2_bound) / 2.0
    loading = 1.0 / (1.0 - Ts * j2_bound)
    unloading = ((1.0 + 2 * a_s + 2 * a_s * a_s) + 2 * Ts * Ts * kappa * vmax * vmax * d.A) / (1.0 + 2 * a_s) ** 2
    return float(max(loading, unloading))


def J1_quadrant(d: Damper, v, z):
    """dg/dv inside a (sign v, sign z) quadrant, = A - (gamma sign(v z) + beta) z^2."""
    s = np.where(np.asarray(v) * np.asarray(z) >= 0, 1.0, -1.0)
    return d.A - (d.gamma_per_m_n * s + d.beta_per_m_n) * z * z


@dataclass(frozen=True)
class Sectors:
    """Sector / premise bounds on the envelope |v| <= v_max, |z| <= z_max, 0 <= i <= i_max."""
    v_max: float
    z_max: float
    x1_max: float
    i_max: float
    f1: tuple[float, float]
    f2: tuple[float, float]
    J1: tuple[float, float]
    J2: tuple[float, float]
    # bounds of the discrete step's Jacobian (the DMVT polytope of the error dynamics)
    dphi_dv: tuple[float, float]
    dphi_dz: tuple[float, float]
    grid: int
    z_step: str
    method: str

    def as_dict(self) -> dict:
        return {"v_max_mps": self.v_max, "z_max_m": self.z_max, "x1_max_m": self.x1_max,
                "current_A": [0.0, self.i_max],
                "f1_N_per_m": list(self.f1), "f2_per_s": list(self.f2),
                "J1": list(self.J1), "J2_per_s": list(self.J2),
                "dphi_dvm_s": list(self.dphi_dv), "dphi_dz": list(self.dphi_dz),
                "z_step": self.z_step, "jacobian_bound_method": self.method}


def grid_bounds(fun, vmax: float, zmax: float, grid: int, where=None) -> tuple[float, float]:
    """Bounds of fun over the envelope. The Jacobian is smooth inside each (sign v, sign z) quadrant
    and jumps across v = 0 and z = 0 (|.| and sign): grid each closed quadrant separately with the
    quadrant's one-sided limits on its edges (the generalized Jacobian is the convex hull of those),
    and widen by the largest neighbour difference inside the quadrant (what the grid can miss)."""
    lo, hi = math.inf, -math.inf
    tiny = 1e-300
    # linear and logarithmic spacing: with stiff fits the Jacobian varies on scales of
    # |v||z| ~ 1/(Ts gamma), many decades below the envelope
    r = np.unique(np.concatenate([np.linspace(0.0, 1.0, grid), np.logspace(-12.0, 0.0, grid)]))
    r[0] = tiny
    for sv in (-1.0, 1.0):
        for sz in (-1.0, 1.0):
            vv, zz = np.meshgrid(sv * vmax * r, sz * zmax * r, indexing="ij")
            val = fun(vv, zz)
            marg = max(np.max(np.abs(np.diff(val, axis=0))), np.max(np.abs(np.diff(val, axis=1))))
            sel = val if where is None else val[where(vv, zz)]
            if sel.size:
                lo = min(lo, float(np.min(sel) - marg))
                hi = max(hi, float(np.max(sel) + marg))
    return lo, hi


def sectors(d: Damper, veh: Vehicle, i_max: float, z_step: str = "linearly-implicit", grid: int = 601) -> Sectors:
    vmax, zm = veh.v_max_mps, z_max(d)
    Ts = veh.Ts_s
    gam, bet = d.gamma_per_m_n, d.beta_per_m_n
    f1b = d.c0b_Ns_per_mA * vmax + d.alpha_b_N_per_mA * zm
    # f2 = -|z||v| (gamma + beta sign(v z)): extreme -(gamma + |beta|) z_max v_max, largest value 0
    f2min = -(gam + abs(bet)) * zm * vmax
    j2min = 2.0 * f2min
    j1 = (d.A - (gam + bet) * zm * zm, d.A + (gam - bet) * zm * zm)
    if z_step == "implicit":
        # exact: (vm, z+) stays in the envelope, J1 in [J1_min, J1_max] >= 0 and 1 - Ts J2 in
        # [1, 1 - Ts J2_min] there, so theta_v = Ts J1/(1 - Ts J2), theta_z = 1/(1 - Ts J2)
        dv = (0.0 if j1[0] >= 0 else Ts * j1[0], Ts * j1[1])
        dz = (1.0 / (1.0 - Ts * j2min), 1.0)
        method = "analytic (implicit z step: theta_v = Ts J1/(1 - Ts J2), theta_z = 1/(1 - Ts J2))"
    else:
        dv = grid_bounds(lambda a, b: dphi(d, Ts, a, b)[0], vmax, zm, grid)
        dz = grid_bounds(lambda a, b: dphi(d, Ts, a, b)[1], vmax, zm, grid)
        # upper bound analytic (linimp_dphi_dz_sup): the grid margin would push it above its
        # true value (1 exactly when gamma = beta: the marginal mode)
        dz = (dz[0], linimp_dphi_dz_sup(d, Ts, vmax, 0.0))
        method = (f"{grid}x{grid} grid per (sign v, sign z) quadrant of the analytic Jacobian of the "
                  "linearly implicit z step, widened by the largest neighbour difference")
    return Sectors(v_max=vmax, z_max=zm, x1_max=veh.x1_max_m, i_max=i_max, f1=(-f1b, f1b),
                   f2=(f2min, 0.0), J1=j1, J2=(j2min, 0.0), dphi_dv=dv, dphi_dz=dz, grid=grid,
                   z_step=z_step, method=method)


# ----------------------------------------------------------------------------- paper's 6-state model

def paper_matrices(d: Damper, veh: Vehicle, th1: float, th2: float):
    """A(theta) of eq. (10) with the exact sector premises theta1 = f1, theta2 = f2; B (11), D (12),
    C (17) = rows 2 and 4 of A. State (9): [x1, z_s', z_u - z_r, z_u', z, i]."""
    ms, mu, ks, kt = veh.m_s_kg, veh.m_u_kg, veh.k_s_N_per_m, veh.k_t_N_per_m
    k = ks + d.k0_N_per_m
    c = d.c0a_Ns_per_m
    a = d.alpha_a_N_per_m
    A = np.array([
        [0, 1, 0, -1, 0, 0],
        [-k / ms, -c / ms, 0, c / ms, -a / ms, -th1 / ms],
        [0, 0, 0, 1, 0, 0],
        [k / mu, c / mu, -kt / mu, -c / mu, a / mu, th1 / mu],
        [0, d.A, 0, -d.A, th2, 0],
        [0, 0, 0, 0, 0, -d.eta_per_s]], dtype=float)
    B = np.array([0, 0, 0, 0, 0, d.eta_per_s], dtype=float).reshape(6, 1)
    D = np.array([0, 0, -1, 0, 0, 0], dtype=float).reshape(6, 1)
    C = A[[1, 3], :].copy()
    return A, B, D, C


def paper_nonlinear_rhs(d: Damper, veh: Vehicle, x, u, zr_dot):
    """Right-hand side of (6), (7), (1)-(5) directly (no T-S), state (9)."""
    x1, zsd, x3, zud, z, i = x
    v = zsd - zud
    F = damper_force(d, x1, v, z, i)
    ms, mu = veh.m_s_kg, veh.m_u_kg
    return np.array([
        v,
        (-veh.k_s_N_per_m * x1 - F) / ms,
        zud - zr_dot,
        (veh.k_s_N_per_m * x1 - veh.k_t_N_per_m * x3 + F) / mu,
        g(d, v, z),
        -d.eta_per_s * (i - u)])


def memberships(p, lo, hi):
    """Sector memberships: p = w_lo lo + w_hi hi, w_lo + w_hi = 1."""
    w_lo = (hi - p) / (hi - lo)
    return w_lo, 1.0 - w_lo


def paper_ts_rhs(d: Damper, veh: Vehicle, sec: Sectors, x, u, zr_dot):
    """Eq. (20) with the exact sector memberships: sum_j h_j (A_j x + B u + D zr')."""
    v = x[1] - x[3]
    w1 = memberships(f1(d, v, x[4]), *sec.f1)
    w2 = memberships(f2(d, v, x[4]), *sec.f2)
    out = np.zeros(6)
    for a in range(2):
        for b in range(2):
            A, B, D, _ = paper_matrices(d, veh, sec.f1[a], sec.f2[b])
            out += w1[a] * w2[b] * (A @ x + B[:, 0] * u + D[:, 0] * zr_dot)
    return out


def reduced_ts_rhs(d: Damper, sec: Sectors, xi, a_rel):
    """Reduced realization used by the firmware (gain_table.h): xi = [x1, v, z], input a_rel,
    T-S over the exact sector premise theta2 = f2: xi' = sum_b w_b (A_b xi + B a_rel)."""
    w2 = memberships(f2(d, xi[1], xi[2]), *sec.f2)
    out = np.zeros(3)
    for b in range(2):
        A = np.array([[0, 1, 0], [0, 0, 0], [0, d.A, sec.f2[b]]], dtype=float)
        out += w2[b] * (A @ xi + np.array([0.0, a_rel, 0.0]))
    return out


def reduced_nonlinear_rhs(d: Damper, xi, a_rel):
    return np.array([xi[1], a_rel, g(d, xi[1], xi[2])])


def output_row(d: Damper, veh: Vehicle, i: float, n_err: int) -> np.ndarray:
    """y = accel_sprung = -((k_s + k0) x1 + c0(i) v + alpha(i) z) / m_s (eq. 6 with eq. 1)."""
    c = np.zeros(n_err)
    c[0] = -(veh.k_s_N_per_m + d.k0_N_per_m) / veh.m_s_kg
    c[1] = -(d.c0a_Ns_per_m + d.c0b_Ns_per_mA * i) / veh.m_s_kg
    c[2] = -(d.alpha_a_N_per_m + d.alpha_b_N_per_mA * i) / veh.m_s_kg
    return c


def step_error_matrix(Ts: float, th_v: float, th_z: float, bias: bool) -> np.ndarray:
    """Exact linearization (DMVT) of prediction step 2 of gain_table.h in the estimation error
    [x1, v, z] or [x1, v, z, b]. With the core's clarification the trapezoid uses the CURRENT bias
    estimate for both samples: v- = v + Ts ((am_{k-1} + am_k)/2 - b), so d v-/d b = -Ts,
    d x1-/d b = -Ts^2/2, d vm/d b = -Ts/2. th_v = d phi/d vm, th_z = d phi/d z at the unknown
    intermediate point of the mean-value theorem."""
    if not bias:
        return np.array([[1.0, Ts, 0.0], [0.0, 1.0, 0.0], [0.0, th_v, th_z]])
    return np.array([
        [1.0, Ts, 0.0, -Ts * Ts / 2.0],
        [0.0, 1.0, 0.0, -Ts],
        [0.0, th_v, th_z, -th_v * Ts / 2.0],
        [0.0, 0.0, 0.0, 1.0]])
