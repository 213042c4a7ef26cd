// Damper models and their stiff-capable simulation over a measured trace, templated on the
// scalar type so that ceres' Jets differentiate through the whole simulated record.
//
// Bouc-Wen (paper eqs. 1-5), z in metres (a hysteretic displacement):
//   F    = c0(i)*xd + k0*(x - x0) + alpha(i)*z + f0                                  (1)
//   zd   = -gamma*|xd|*z*|z|^(n-1) - beta*xd*|z|^n + A*xd                              (2)
//   alpha(i) = alpha_a + alpha_b*i (3),  c0(i) = c0a + c0b*i (4),  id = -eta*(i - u)  (5)
//   "cubic" extended law: alpha(i) += alpha_c*i^2 + alpha_d*i^3, c0(i) += c0c*i^2 + c0d*i^3.
// Spencer, Dyke, Sain & Carlson (1997) phenomenological model:
//   F  = c1(u)*yd + k1*x + f0            (the paper's k1*(x - x0) with f0 = -k1*x0)
//   yd = (alpha(u)*z + c0(u)*xd + k0*(x - y)) / (c0(u) + c1(u))
//   zd = -gamma*|xd - yd|*z*|z|^(n-1) - beta*(xd - yd)*|z|^n + A*(xd - yd)
//   alpha, c0, c1 linear in u; ud = -eta*(u - v).
// Extended Spencer (block spencer_extended, see SpencerCubic / SpencerTanh below): the same
// structure with cubic alpha(u) and, either, quadratic c0(u), c1(u) (SpencerCubic), or a
// saturating viscous element in parallel, F += cs(u)*tanh(xd/v_s) (SpencerTanh).
// The scale of z is not identifiable (z -> s*z, alpha -> alpha/s, A -> s*A, gamma, beta ->
// gamma/s^(n-1), beta/s^(n-1) gives the same force), so A is held fixed in every fit.
//
// Integration: z (and y) become very stiff (|dzd/dz| = 2*gamma*|xd|*|z| reaches 1e4 /s), so
// each data interval is split into sub-steps (bounded in time and in displacement travelled)
// and each sub-step is one two-stage Rosenbrock step, ROS2 of Verwer et al. (1999), with
// gamma_R = 1 + 1/sqrt(2): second order and L-stable, linearly implicit (no Newton
// iterations), so it is exact to differentiate and stable for any stiffness. The inputs x, xd
// are linearly interpolated inside a data interval; the current filter (5) is advanced with
// its exact zero-order-hold solution.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <ceres/jet.h>

#include "dataio.hpp"

namespace mrobs_fit {

constexpr int kNumParams = 17;  // one fixed-size internal parameter block for every model

// BoucWenPow: Bouc-Wen with the viscous term c0(i)*xd replaced by the power law
// c0(i)*v_ref*sign(xd)*|xd/v_ref|^m (v_ref = 50 mm/s; m = 1 is the paper's model), the
// "extended" diagnostic variant.
// BoucWenTanh: Bouc-Wen (2) with a saturating viscous term added to eq. (1):
//   F = c0(i)*xd + cs(i)*tanh(xd/v_s) + k0*(x - x0) + alpha(i)*z + f0,  cs = cs_a + cs_b*i,
// alpha cubic in i (alpha_c, alpha_d); internal slots c0c, c0d hold cs_a, cs_b and mv holds
// v_s (table kBWT). The measured post-yield force rises steeply up to |xd| ~ 30 mm/s and
// slowly above: a rate dependence the rate-independent z-law (2) cannot give.
// BoucWenObs: the paper's Bouc-Wen (1)-(5), linear laws, n = 2, with the loop scale as the
// internal variable (slot lg holds z_max in mm; gamma = A/(z_max^2 (1 + beta/gamma))) so that
// the observer synthesis' certifiability rule becomes box bounds (table kBWO):
// z_max >= kObsZmaxMin_m and 0 <= beta/gamma <= 1.
// SpencerCubic / SpencerTanh: Spencer's model (n = 2 and A = 1 held as constants, so that
// their slots n, A and the unused 14-16 carry the extension; table kSPC / kSPT):
//   SpencerCubic: alpha = aa + ab*u + ac*u^2 + ad*u^3, c0 = c0a + c0b*u + c0c*u^2,
//                 c1 = c1a + c1b*u + c1c*u^2 (slots n, A -> ac, ad; 14, 15, 16 -> c0c, c1c, unused);
//   SpencerTanh:  cubic alpha (slots n, A -> ac, ad), linear c0, c1, and
//                 F = c1*yd + k1*x + f0 + cs(u)*tanh(xd/v_s), cs = cs_a + cs_b*u (14, 15, 16 ->
//                 cs_a, cs_b, v_s): the saturating viscous element of BoucWenTanh, in parallel.
enum class ModelKind { BoucWen, Spencer, BoucWenPow, BoucWenTanh, BoucWenObs, SpencerCubic, SpencerTanh };
inline bool is_sp(ModelKind k) {
  return k == ModelKind::Spencer || k == ModelKind::SpencerCubic || k == ModelKind::SpencerTanh;
}
inline bool is_bw(ModelKind k) { return !is_sp(k); }
constexpr double kVref = 0.05;  // m/s, reference velocity of the power-law viscous term
// Certifiability rule of the observer synthesis (tools/mrobs synth: DMVT LMIs over the Jacobian
// polytope of the implicit-Euler z step). With beta >= 0, J1 = dg/dv <= A + (gamma - beta) z_max^2
// <= 2 A, and |J2| = |dg/dz| <= 2 (gamma + beta) z_max v_env = 2 A v_env / z_max; the lead's
// synthesis runs certified |J2| <= 1e4 1/s over the 2.5 m/s envelope, hence
// z_max >= 2 A v_env / J2_max = 0.5 mm (A = 1).
constexpr double kObsVenv_mps = 2.5;
constexpr double kObsJ2Max_per_s = 1e4;
constexpr double kObsZmaxMin_m = 2.0 * kObsVenv_mps / kObsJ2Max_per_s;
constexpr double kObsBetaOverGammaMin = 0.0;
enum class Law { Linear, Cubic };

// Internal parameter indices. Internal values are O(1): physical = scale * internal, except
// gamma = exp(internal) and beta = b * gamma with b in [-1, 1] (|beta| <= gamma keeps the
// loading and unloading branches well posed).
namespace bw {
enum : int { c0a, c0b, k0, aa, ab, lg, b, n, A, f0, x0, eta, ac, ad, c0c, c0d, mv };
}
namespace sp {
enum : int { c0a, c0b, k0, c1a, c1b, k1, aa, ab, lg, b, n, A, f0, eta, u14, u15, u16 };
}

struct ParamInfo {
  const char* name;   // internal name
  double scale;       // physical = scale * internal (ignored for log parameters)
  bool log;           // physical = exp(internal)
  double lo, hi;      // bounds on the internal value
};

const ParamInfo* param_table(ModelKind kind);

// Per-file simulation plan: which samples are simulated, which are scored.
struct Plan {
  const Trace* tr = nullptr;
  std::vector<int> nsub;     // sub-steps for the interval k -> k+1
  int warm_end = 0;          // warm-up passes simulate samples [0, warm_end]
  int warm_passes = 0;       // number of warm-up passes (state carried into the scored pass)
  int score_begin = 0;       // scored samples [score_begin, score_end)
  int score_end = 0;
  double inv_rmsF = 1.0;     // 1 / RMS of the measured force over the scored samples
  double weight = 1.0;       // extra residual weight (1/sqrt(#scored) for per-file balance)
  double huber = 1e9;        // Huber threshold on the normalised error (F - Fm)/rmsF
  bool exact = true;         // n = 2 Bouc-Wen: exact per-interval solution (else ROS2)
  double lam_h = 0.5;        // ROS2: stiffness bound * sub-step <= lam_h
  int max_sub = 400;         // ROS2: cap of sub-steps per data interval (before refine)
  int refine = 1;            // ROS2: sub-step multiplier (integrator check)
};

// Build a plan. h_max_s and dx_max_m bound the sub-step in time and in travel.
Plan make_plan(const Trace& tr, double h_max_s, double dx_max_m, int warm_passes,
               double warm_s, double score_from_s, double score_to_s, double huber);

template <typename T>
struct Phys {
  // Bouc-Wen and Spencer share names where they mean the same thing.
  T c0a, c0b, c0c, c0d, k0, c1a, c1b, k1, aa, ab, ac, ad, gamma, beta, n, A, f0, x0, eta, mv;
  T csa, csb, vs;  // BoucWenTanh, SpencerTanh only (zero otherwise)
  T c1c;           // SpencerCubic only (zero otherwise)
  bool sp_ext = false;  // SpencerCubic / SpencerTanh: the extra terms are evaluated
};

template <typename T>
Phys<T> to_phys(ModelKind kind, const T* p) {
  using std::exp;
  const ParamInfo* pi = param_table(kind);
  auto s = [&](int k) { return p[k] * pi[k].scale; };
  Phys<T> q;
  const T zero(0.0);
  if (is_bw(kind)) {
    q.mv = s(bw::mv);
    q.c0a = s(bw::c0a); q.c0b = s(bw::c0b); q.c0c = s(bw::c0c); q.c0d = s(bw::c0d);
    q.k0 = s(bw::k0); q.c1a = zero; q.c1b = zero; q.k1 = zero;
    q.aa = s(bw::aa); q.ab = s(bw::ab); q.ac = s(bw::ac); q.ad = s(bw::ad);
    q.gamma = exp(p[bw::lg]); q.beta = p[bw::b] * q.gamma;
    q.n = s(bw::n); q.A = s(bw::A); q.f0 = s(bw::f0); q.x0 = s(bw::x0); q.eta = s(bw::eta);
    if (kind == ModelKind::BoucWenObs) {
      const T zmax = s(bw::lg);  // m
      q.gamma = q.A / (zmax * zmax * (T(1.0) + p[bw::b]));
      q.beta = p[bw::b] * q.gamma;
    }
    q.csa = zero; q.csb = zero; q.vs = T(1.0); q.c1c = zero;
    if (kind == ModelKind::BoucWenTanh) {
      q.csa = q.c0c; q.csb = q.c0d; q.vs = q.mv;
      q.c0c = zero; q.c0d = zero; q.mv = T(1.0);
    }
  } else {
    q.mv = T(1.0);
    q.c0a = s(sp::c0a); q.c0b = s(sp::c0b); q.c0c = zero; q.c0d = zero;
    q.k0 = s(sp::k0); q.c1a = s(sp::c1a); q.c1b = s(sp::c1b); q.k1 = s(sp::k1);
    q.aa = s(sp::aa); q.ab = s(sp::ab); q.ac = zero; q.ad = zero;
    q.gamma = exp(p[sp::lg]); q.beta = p[sp::b] * q.gamma;
    q.n = s(sp::n); q.A = s(sp::A); q.f0 = s(sp::f0); q.x0 = zero; q.eta = s(sp::eta);
    q.csa = zero; q.csb = zero; q.vs = T(1.0);
    q.c1c = zero;
    if (kind == ModelKind::SpencerCubic || kind == ModelKind::SpencerTanh) {
      q.sp_ext = true;
      q.n = T(2.0); q.A = T(1.0);  // constants: their slots hold alpha_c, alpha_d
      q.ac = s(sp::n); q.ad = s(sp::A);
      if (kind == ModelKind::SpencerCubic) {
        q.c0c = s(sp::u14); q.c1c = s(sp::u15);
      } else {
        q.csa = s(sp::u14); q.csb = s(sp::u15); q.vs = s(sp::u16);
      }
    }
  }
  return q;
}

// Bouc-Wen evolution (2) and its derivative with respect to z, for velocity w.
template <typename T>
inline void bw_rate(const T& z, const T& w, const Phys<T>& q, bool n_is_2, T* f, T* dfdz,
                    T* dfdw) {
  using std::abs;
  using std::pow;
  const T az = abs(z);
  const T aw = abs(w);
  const T sz = z < T(0.0) ? T(-1.0) : T(1.0);
  const T sw = w < T(0.0) ? T(-1.0) : T(1.0);
  if (n_is_2) {
    *f = -q.gamma * aw * z * az - q.beta * w * z * z + q.A * w;
    *dfdz = T(-2.0) * (q.gamma * aw * az + q.beta * w * z);
    *dfdw = -q.gamma * sw * z * az - q.beta * z * z + q.A;
  } else {
    const T azs = az + T(1e-30);                 // pow(0, n-1) has no derivative in n
    const T p1 = pow(azs, q.n - T(1.0));         // |z|^(n-1)
    const T pn = p1 * az;                         // |z|^n
    *f = -q.gamma * aw * z * p1 - q.beta * w * pn + q.A * w;
    *dfdz = -q.n * p1 * (q.gamma * aw + q.beta * w * sz);
    *dfdw = -q.gamma * sw * z * p1 - q.beta * pn + q.A;
  }
}

// Current laws (3)-(4) (and the cubic extension, zero for the linear law).
template <typename T>
inline void laws(const Phys<T>& q, const T& u, T* alpha, T* c0, T* c1) {
  const T u2 = u * u;
  *alpha = q.aa + q.ab * u + q.ac * u2 + q.ad * u2 * u;
  *c0 = q.c0a + q.c0b * u + q.c0c * u2 + q.c0d * u2 * u;
  *c1 = q.c1a + q.c1b * u;
  if (q.sp_ext) *c1 += q.c1c * u2;  // (a separate branch: the linear-law blocks stay bit-identical)
}

inline double val(double x) { return x; }
template <int N>
inline double val(const ceres::Jet<double, N>& x) { return x.a; }

// tan(t)/t, tanh(t)/t and atan(u)/u as functions of t^2 (u^2): smooth at 0, where a Jet's
// sqrt would have an infinite derivative (gamma = beta makes the unloading coefficient zero).
template <typename T>
inline T tanc_sq(const T& t2) {
  using std::sqrt;
  using std::tan;
  if (val(t2) < 1e-6) return T(1.0) + t2 / T(3.0) + T(2.0 / 15.0) * t2 * t2;
  const T t = sqrt(t2);
  return tan(t) / t;
}
template <typename T>
inline T tanhc_sq(const T& t2) {
  using std::sqrt;
  using std::tanh;
  if (val(t2) < 1e-6) return T(1.0) - t2 / T(3.0) + T(2.0 / 15.0) * t2 * t2;
  const T t = sqrt(t2);
  return tanh(t) / t;
}
template <typename T>
inline T atanc_sq(const T& u2) {
  using std::atan;
  using std::sqrt;
  if (val(u2) < 1e-6) return T(1.0) - u2 / T(3.0) + u2 * u2 / T(5.0);
  const T u = sqrt(u2);
  return atan(u) / u;
}

// Exact solution of the n = 2 Bouc-Wen law (2) over a signed travel s = integral of xd dt
// with xd of one sign: (2) is rate independent, dz/dx = A - gamma*sign(xd)*z|z| - beta*z^2,
// a Riccati equation in x. With zt = sign(s)*z and st = |s|:
//   zt < 0 (unloading): dzt/dst = A + q*zt^2, q = gamma - beta >= 0 -> tan solution, until
//                       zt reaches 0 after st* = |zt|/A * atan(u)/u, u = |zt|*sqrt(q/A);
//   zt >= 0 (loading):  dzt/dst = A - p*zt^2, p = gamma + beta >= 0 -> tanh solution,
//                       zt -> z_max = sqrt(A/p).
// Written with the addition theorems so that q, p -> 0 give the linear limit z + A*s.
template <typename T>
inline T bw2_travel(const T& z, const T& s, const T& A, const T& gamma, const T& beta) {
  using std::abs;
  if (val(s) == 0.0) return z;
  const T sg(val(s) < 0.0 ? -1.0 : 1.0);
  T zt = sg * z;
  T st = abs(s);
  if (zt < T(0.0)) {
    const T q = gamma - beta;
    const T st_cross = -zt / A * atanc_sq(T(zt * zt * q / A));
    if (st_cross >= st) {
      const T Tq = tanc_sq(T(A * q * st * st));
      zt = (zt + A * st * Tq) / (T(1.0) - zt * q * st * Tq);
      return sg * zt;
    }
    zt = T(0.0);
    st = st - st_cross;
  }
  const T p = gamma + beta;
  const T H = tanhc_sq(T(A * p * st * st));
  zt = (zt + A * st * H) / (T(1.0) + zt * p * st * H);
  return sg * zt;
}
// Simulate the model over a plan; emit(k, F_model) is called for every sample k in
// [score_begin, score_end) of the scored pass.
//
// Bouc-Wen, n = 2 (pl.exact): bw2_travel per data interval, split where the piecewise-linear
// velocity changes sign: exact for the interpolated input, whatever the stiffness.
// Bouc-Wen otherwise (n != 2, or the integrator check): ROS2 sub-steps, at least the data
// plan's count and lambda*h <= pl.lam_h with lambda = n*(gamma+|beta|)*|xd|*z_max^(n-1) the
// bound of |d zd/dz|.
// Spencer (n = 2): the Bouc-Wen element is driven by its own travel r = x - y, so z is the
// exact bw2_travel function of r along a sub-step, and only the scalar ODE
//   rd = (c1*xd - k0*r - alpha*z(r)) / (c0 + c1)
// is integrated, by ROS2 with W = d rd/dr at the start (ROS2 keeps order 2 for any W). Its
// stiffness is lambda = (|k0| + alpha*dz/dr)/(c0 + c1) with dz/dr <= A + max(gamma - beta, 0)*z^2
// (unloading), taken at the z of the interval start.
template <typename T, typename Emit>
void simulate(ModelKind kind, const Phys<T>& q, bool n_is_2, const Plan& pl, Emit emit) {
  using std::exp;
  const Trace& tr = *pl.tr;
  const double gR = 1.0 + 1.0 / std::sqrt(2.0);
  const bool exact_bw = is_bw(kind) && n_is_2 && pl.exact;
  T z(0.0);
  T r(0.0);  // Spencer: x - y
  T u(tr.cmd[0]);
  T alpha, c0, c1;
  laws(q, u, &alpha, &c0, &c1);
  const double gd = val(q.gamma), bd = val(q.beta), Ad = val(q.A), nd = val(q.n);
  const double zmax = std::pow(Ad / std::max(gd + bd, 1e-300), 1.0 / nd);
  const double kz = nd * (gd + std::fabs(bd)) * std::pow(zmax, nd - 1.0);

  auto force = [&](int k) -> T {
    const T x(tr.x_m[static_cast<size_t>(k)]);
    const T v(tr.v_mps[static_cast<size_t>(k)]);
    if (kind == ModelKind::BoucWen || kind == ModelKind::BoucWenObs) return c0 * v + q.k0 * (x - q.x0) + alpha * z + q.f0;
    if (kind == ModelKind::BoucWenPow) {
      using std::pow;
      const double av = std::fabs(tr.v_mps[static_cast<size_t>(k)]);
      const T visc = av > 0.0 ? T(std::copysign(kVref, val(v))) * pow(T(av / kVref), q.mv) : T(0.0);
      return c0 * visc + q.k0 * (x - q.x0) + alpha * z + q.f0;
    }
    if (kind == ModelKind::BoucWenTanh) {
      using std::tanh;
      return c0 * v + (q.csa + q.csb * u) * tanh(v / q.vs) + q.k0 * (x - q.x0) + alpha * z + q.f0;
    }
    const T rd = (c1 * v - q.k0 * r - alpha * z) / (c0 + c1);
    if (kind == ModelKind::SpencerTanh) {
      using std::tanh;
      return c1 * (v - rd) + q.k1 * x + q.f0 + (q.csa + q.csb * u) * tanh(v / q.vs);
    }
    return c1 * (v - rd) + q.k1 * x + q.f0;  // F = c1*yd + k1*x + f0
  };

  auto step = [&](int k) {
    const size_t a = static_cast<size_t>(k), b = a + 1;
    const double dt = tr.t_s[b] - tr.t_s[a];
    if (!tr.constant_cmd) {
      // (5) exact ZOH solution over the interval; laws evaluated at the new current.
      const T e = exp(-q.eta * T(dt));
      u = T(tr.cmd[a]) + (u - T(tr.cmd[a])) * e;
      laws(q, u, &alpha, &c0, &c1);
    }
    const double va = tr.v_mps[a], vb = tr.v_mps[b];
    if (exact_bw) {
      if (va * vb >= 0.0) {
        z = bw2_travel(z, T(0.5 * (va + vb) * dt), q.A, q.gamma, q.beta);
      } else {
        const double tc = dt * va / (va - vb);
        z = bw2_travel(z, T(0.5 * va * tc), q.A, q.gamma, q.beta);
        z = bw2_travel(z, T(0.5 * vb * (dt - tc)), q.A, q.gamma, q.beta);
      }
      return;
    }
    if (is_sp(kind)) {
      const T cs = c0 + c1;
      const double zd = val(z);
      const double lam =
          (std::fabs(val(q.k0)) + std::fabs(val(alpha)) * (Ad + std::max(gd - bd, 0.0) * zd * zd)) / val(cs);
      int ns = std::max(1, static_cast<int>(std::ceil(lam * dt / pl.lam_h)));
      // extended Spencer: also the plan's travel / time bound (pl.nsub). Its fitted loop is
      // mild (lambda*dt ~ 0.1: one sub-step per interval), and the curvature of z(r) over a
      // reversal, which lambda does not bound, then cost up to 1 point of NRMSE (integrator
      // check 1e-2 without, 5e-4 with). Not for Spencer: its block stays as fitted.
      if (q.sp_ext) ns = std::max(ns, pl.nsub[a]);
      ns = std::min(ns, pl.max_sub) * pl.refine;
      const double h = dt / ns;
      for (int j = 0; j < ns; ++j) {
        const double v0d = va + (vb - va) * static_cast<double>(j) / ns;
        const double v1d = va + (vb - va) * static_cast<double>(j + 1) / ns;
        const T f0 = (c1 * T(v0d) - q.k0 * r - alpha * z) / cs;
        // W = d rd/dr = -(k0 + alpha*dz/dr), dz/dr of (2) in the direction of motion,
        // clipped at 0 (|z| > z_max transiently) so that 1 - gR*h*W >= 1.
        const T sgn = f0 < T(0.0) ? T(-1.0) : T(1.0);
        using std::abs;
        T dzdr = q.A - q.gamma * sgn * z * abs(z) - q.beta * z * z;
        if (dzdr < T(0.0)) dzdr = T(0.0);
        const T den = T(1.0) + T(gR * h) * (q.k0 + alpha * dzdr) / cs;
        const T k1 = f0 / den;
        const T zs = bw2_travel(z, T(T(h) * k1), q.A, q.gamma, q.beta);
        const T f1 = (c1 * T(v1d) - q.k0 * (r + T(h) * k1) - alpha * zs) / cs;
        const T k2 = (f1 - T(2.0) * k1) / den;
        const T dr = T(1.5 * h) * k1 + T(0.5 * h) * k2;
        z = bw2_travel(z, dr, q.A, q.gamma, q.beta);
        r = r + dr;
      }
      return;
    }
    // Bouc-Wen, ROS2
    const double lam = kz * std::max(std::fabs(va), std::fabs(vb));
    int ns = std::max(pl.nsub[a], static_cast<int>(std::ceil(lam * dt / pl.lam_h)));
    ns = std::min(ns, pl.max_sub) * pl.refine;
    const double h = dt / ns;
    for (int j = 0; j < ns; ++j) {
      const double v0d = va + (vb - va) * static_cast<double>(j) / ns;
      const double v1d = va + (vb - va) * static_cast<double>(j + 1) / ns;
      T f, dz, dw;
      bw_rate(z, T(v0d), q, n_is_2, &f, &dz, &dw);
      const T den = T(1.0) - T(gR * h) * dz;  // dz <= 0 for |beta| <= gamma: den >= 1
      const T k1 = f / den;
      T f2, dz2, dw2;
      bw_rate(T(z + T(h) * k1), T(v1d), q, n_is_2, &f2, &dz2, &dw2);
      const T k2 = (f2 - T(2.0) * k1) / den;
      z = z + T(1.5 * h) * k1 + T(0.5 * h) * k2;
    }
  };

  // Warm-up: the state after the first warm_end samples starts the scored pass (for a sine
  // test with warm_end = one period this is the periodic steady state at t = 0).
  for (int p = 0; p < pl.warm_passes; ++p) {
    for (int k = 0; k < pl.warm_end; ++k) step(k);
    if (!tr.constant_cmd) {
      u = T(tr.cmd[0]);
      laws(q, u, &alpha, &c0, &c1);
    }
  }
  for (int k = 0; k < pl.score_end; ++k) {
    if (k >= pl.score_begin) emit(k, force(k));
    if (k + 1 < pl.score_end) step(k);
  }
}

}  // namespace mrobs_fit
