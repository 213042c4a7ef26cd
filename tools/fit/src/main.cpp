// mrobs-fit: fit Bouc-Wen (paper eqs. 1-5) and Spencer's phenomenological model (Spencer, Dyke,
// Sain & Carlson 1997) to the dyno measurements in shared/data by simulation-error least
// squares (ceres-solver, autodiff through the stiff integration), cross-validate on held-out
// sine tests, compare with Spencer's published table on the NEES white-noise test, and write
// the machine-readable result (gains/fit/damper_fit.json) plus traces and a report under out/.
//
// Initialisation of the observer's model (Bouc-Wen, linear laws, n = 2): a variable-projection
// grid over the loop scale z_max and shape beta/gamma (the force is linear in every other
// parameter), which maps the whole cost landscape; ceres refines the best point of every basin
// (see vp_profile). Variants: cubic current laws, a power-law viscous term, a saturating
// viscous term cs(i)*tanh(v/v_s), Spencer's model and Spencer's structure with extended laws
// (spencer_extended: cubic alpha(i) and a parallel cs(i)*tanh(v/v_s), or --spx-law cubic), all
// reported with the same scores.
// The observer's block, bouc_wen_observer: the same model and objective under the observer
// synthesis' certifiability constraints z_max >= 0.5 mm, 0 <= beta/gamma <= 1 (fit_bw_observer);
// "observer_model" in the JSON names it.
//
//   mrobs-fit [--data DIR] [--json FILE] [--out DIR] [--train LIST] [--heldout LIST]
//             [--nees FILE|none] [--models bw,bwx,spencer,spx] [--starts N] [--threads N]
//             [--spx-law tanh|cubic]
//   mrobs-fit synth --out DIR [--model bouc_wen] [--set name=value,...] [--noise-rel r]
//             [--seed s] [--tests LIST] [--currents LIST]
//
// Exit status: 0 success, 2 bad input (one line on stderr naming file and line or option),
// 3 a fit failed.
#include <ceres/jet.h>
#include <dirent.h>
#include <sys/stat.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "dataio.hpp"
#include "fitter.hpp"
#include "models.hpp"

using namespace mrobs_fit;

namespace {

using Clock = std::chrono::steady_clock;
Clock::time_point g_t0;
double elapsed() { return std::chrono::duration<double>(Clock::now() - g_t0).count(); }

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

std::string stem_of(const std::string& name) {
  return name.size() > 4 && name.substr(name.size() - 4) == ".txt" ? name.substr(0, name.size() - 4) : name;
}
// "25mm0x5Hz1A" -> "25mm0x5Hz"
std::string family_of(const std::string& name) {
  const std::string s = stem_of(name);
  const auto k = s.find("Hz");
  return k == std::string::npos ? s : s.substr(0, k + 2);
}
bool matches(const std::string& name, const std::vector<std::string>& tokens) {
  for (const auto& t : tokens)
    if (t == name || t == stem_of(name) || t == family_of(name)) return true;
  return false;
}

void mkdirs(const std::string& path) {
  std::string cur;
  for (const auto& part : split(path, '/')) {
    cur += (cur.empty() && path[0] != '/') ? part : "/" + part;
    if (cur.empty() || cur == "/") continue;
    ::mkdir(cur.c_str(), 0775);
  }
}

std::vector<std::string> list_txt(const std::string& dir) {
  std::vector<std::string> out;
  DIR* d = ::opendir(dir.c_str());
  if (!d) throw DataError(dir + ":0: cannot open directory");
  while (dirent* e = ::readdir(d)) {
    const std::string n = e->d_name;
    if (n.size() > 4 && n.substr(n.size() - 4) == ".txt") out.push_back(n);
  }
  ::closedir(d);
  std::sort(out.begin(), out.end());
  return out;
}

// ------------------------------------------------------------------ physical parameter lists

struct Named {
  std::string name;
  double value;
  double stderr_;
  bool fixed;
};

enum class Variant { BWLinear, BWCubic, BWPow, BWTanh, Spencer, BWObserver, SpencerCubic, SpencerTanh };
bool is_sp_var(Variant v) { return v == Variant::Spencer || v == Variant::SpencerCubic || v == Variant::SpencerTanh; }

// Physical parameters with delta-method standard errors: the map internal -> physical is
// differentiated exactly with Jets (to_phys is templated).
std::vector<Named> physical(Variant var, const Params& p, const std::vector<double>& cov,
                            const std::vector<int>& fixed, const char* cur_unit) {
  using J = ceres::Jet<double, kNumParams>;
  const ModelKind kind = var == Variant::Spencer        ? ModelKind::Spencer
                         : var == Variant::SpencerCubic ? ModelKind::SpencerCubic
                         : var == Variant::SpencerTanh  ? ModelKind::SpencerTanh
                         : var == Variant::BWTanh       ? ModelKind::BoucWenTanh
                         : var == Variant::BWObserver ? ModelKind::BoucWenObs
                                                      : ModelKind::BoucWen;
  J pj[kNumParams];
  for (int k = 0; k < kNumParams; ++k) pj[k] = J(p[static_cast<size_t>(k)], k);
  const Phys<J> q = to_phys(kind, pj);
  std::vector<std::pair<std::string, J>> list;
  const std::string u = cur_unit;  // "A" or "V"
  const std::string u2 = u + "2", u3 = u + "3";
  if (is_bw(kind)) {
    list = {{"c0a_Ns_per_m", q.c0a},        {"c0b_Ns_per_m" + u, q.c0b}, {"k0_N_per_m", q.k0},
            {"alpha_a_N_per_m", q.aa},      {"alpha_b_N_per_m" + u, q.ab}, {"A", q.A},
            {"beta_per_m_n", q.beta},       {"gamma_per_m_n", q.gamma},  {"n", q.n},
            {"eta_per_s", q.eta},           {"f0_N", q.f0},              {"x0_m", q.x0}};
    if (var == Variant::BWCubic || var == Variant::BWPow) {
      list.push_back({"alpha_c_N_per_m" + u2, q.ac});
      list.push_back({"alpha_d_N_per_m" + u3, q.ad});
      list.push_back({"c0c_Ns_per_m" + u2, q.c0c});
      list.push_back({"c0d_Ns_per_m" + u3, q.c0d});
    }
    if (var == Variant::BWTanh) {
      list.push_back({"alpha_c_N_per_m" + u2, q.ac});
      list.push_back({"alpha_d_N_per_m" + u3, q.ad});
      list.push_back({"cs_a_N", q.csa});
      list.push_back({"cs_b_N_per_" + u, q.csb});
      list.push_back({"v_s_m_per_s", q.vs});
    }
    if (var == Variant::BWPow) {
      list.push_back({"m_visc", q.mv});
      list.push_back({"v_ref_m_per_s", J(kVref)});
    }
  } else {
    const J x0 = -q.f0 / q.k1;  // F = c1*yd + k1*(x - x0)
    list = {{"c0a_Ns_per_m", q.c0a},   {"c0b_Ns_per_m" + u, q.c0b}, {"k0_N_per_m", q.k0},
            {"c1a_Ns_per_m", q.c1a},   {"c1b_Ns_per_m" + u, q.c1b}, {"k1_N_per_m", q.k1},
            {"x0_m", x0},              {"f0_N", q.f0},              {"alpha_a_N_per_m", q.aa},
            {"alpha_b_N_per_m" + u, q.ab}, {"gamma_per_m_n", q.gamma}, {"beta_per_m_n", q.beta},
            {"A", q.A},                {"n", q.n},                  {"eta_per_s", q.eta}};
    if (var == Variant::SpencerCubic || var == Variant::SpencerTanh) {
      list.push_back({"alpha_c_N_per_m" + u2, q.ac});
      list.push_back({"alpha_d_N_per_m" + u3, q.ad});
    }
    if (var == Variant::SpencerCubic) {
      list.push_back({"c0c_Ns_per_m" + u2, q.c0c});
      list.push_back({"c1c_Ns_per_m" + u2, q.c1c});
    }
    if (var == Variant::SpencerTanh) {
      list.push_back({"cs_a_N", q.csa});
      list.push_back({"cs_b_N_per_" + u, q.csb});
      list.push_back({"v_s_m_per_s", q.vs});
    }
  }
  std::vector<Named> out;
  for (auto& [name, j] : list) {
    double var_ = 0.0;
    bool depends_on_free = false;
    for (int a = 0; a < kNumParams; ++a) {
      if (j.v[a] != 0.0 && std::find(fixed.begin(), fixed.end(), a) == fixed.end()) depends_on_free = true;
      if (cov.empty()) continue;
      for (int b = 0; b < kNumParams; ++b)
        var_ += j.v[a] * cov[static_cast<size_t>(a * kNumParams + b)] * j.v[b];
    }
    out.push_back({name, j.a, cov.empty() ? std::nan("") : std::sqrt(std::max(var_, 0.0)), !depends_on_free});
  }
  return out;
}

// --------------------------------------------------------------------------------- JSON

std::string jnum(double v) {
  if (!std::isfinite(v)) return "null";
  char b[40];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}
std::string jstr(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o.push_back('\\');
    o.push_back(c);
  }
  return o + "\"";
}

struct FileScore {
  std::string file;
  double current_A;
  double nrmse;
  double rms_err_N;
  double rms_meas_N;
  std::string role;
  std::vector<double> F;  // simulated force over the scored samples
};

struct ModelReport {
  bool done = false;
  Variant var = Variant::BWLinear;
  std::string law;
  Params p{};
  FitResult fr;
  std::vector<int> fixed;
  std::vector<Named> params;
  std::vector<FileScore> files;
  double train_mean = 0, train_pooled = 0, held_mean = 0, held_pooled = 0, held_max = 0;
  std::vector<double> start_costs;
  double integ_check = 0;  // max |NRMSE(fine) - NRMSE| over all files
  double fit_time_s = 0;
  std::string eta_source;
  double bar = 0;
  std::string extra_json;  // model-specific keys (",\n    \"key\": value" fragments)
};

std::string params_json(const std::vector<Named>& ps, bool err, const std::string& ind) {
  std::ostringstream o;
  o << "{";
  for (size_t k = 0; k < ps.size(); ++k)
    o << (k ? ", " : "") << "\n" << ind << "  " << jstr(ps[k].name) << ": "
      << jnum(err ? (ps[k].fixed ? 0.0 : ps[k].stderr_) : ps[k].value);
  o << "\n" << ind << "}";
  return o.str();
}

std::string model_json(const ModelReport& m) {
  std::ostringstream o;
  const std::string ind = "    ";
  o << "{\n";
  o << ind << "\"law\": " << jstr(m.law) << ",\n";
  o << ind << "\"params\": " << params_json(m.params, false, ind) << ",\n";
  o << ind << "\"stderr\": " << params_json(m.params, true, ind) << ",\n";
  o << ind << "\"fixed\": [";
  bool first = true;
  for (const auto& p : m.params)
    if (p.fixed) {
      o << (first ? "" : ", ") << jstr(p.name);
      first = false;
    }
  o << "],\n";
  if (!m.eta_source.empty()) o << ind << "\"eta_source\": " << jstr(m.eta_source) << ",\n";
  o << ind << "\"train_force_nrmse\": " << jnum(m.train_mean) << ",\n";
  o << ind << "\"heldout_force_nrmse\": " << jnum(m.held_mean) << ",\n";
  o << ind << "\"train_force_nrmse_pooled\": " << jnum(m.train_pooled) << ",\n";
  o << ind << "\"heldout_force_nrmse_pooled\": " << jnum(m.held_pooled) << ",\n";
  o << ind << "\"heldout_force_nrmse_max\": " << jnum(m.held_max) << ",\n";
  o << ind << "\"heldout_bar\": " << jnum(m.bar) << ",\n";
  o << ind << "\"meets_bar\": " << (m.held_mean <= m.bar ? "true" : "false") << ",\n";
  o << ind << "\"fit\": {\"cost\": " << jnum(m.fr.cost) << ", \"iterations\": " << m.fr.iterations
    << ", \"residuals\": " << m.fr.num_residuals << ", \"start_costs\": [";
  for (size_t k = 0; k < m.start_costs.size(); ++k) o << (k ? ", " : "") << jnum(m.start_costs[k]);
  o << "], \"covariance_ok\": " << (m.fr.cov_ok ? "true" : "false")
    << ", \"residual_autocorrelation_inflation\": " << jnum(m.fr.tau)
    << ", \"integrator_check_max_abs_dnrmse\": " << jnum(m.integ_check)
    << ", \"time_s\": " << jnum(m.fit_time_s) << "}" << m.extra_json << ",\n";
  o << ind << "\"per_file\": [";
  for (size_t k = 0; k < m.files.size(); ++k) {
    const auto& f = m.files[k];
    o << (k ? "," : "") << "\n" << ind << "  {\"file\": " << jstr(f.file) << ", \"current_A\": " << jnum(f.current_A)
      << ", \"force_nrmse\": " << jnum(f.nrmse) << ", \"rms_error_N\": " << jnum(f.rms_err_N)
      << ", \"role\": " << jstr(f.role) << "}";
  }
  o << "\n" << ind << "]\n  }";
  return o.str();
}

// ------------------------------------------------------------------------------ options

struct Options {
  std::string data = "../shared/data";
  std::string json;
  std::string out = "out/fit";
  std::vector<std::string> train = {"25mm0x1Hz", "25mm0x5Hz", "5mm3Hz", "2mm5Hz"};
  std::vector<std::string> heldout = {"25mm0x25Hz", "10mm1Hz"};
  std::string nees = "mr-dyno-whitenoise/ranran_50_converted.csv";
  std::vector<std::string> models = {"bw", "bwx", "spencer", "spx"};
  std::string spx_law = "tanh";  // spencer_extended: "tanh" (SpencerTanh) or "cubic" (SpencerCubic)
  int starts = 4;     // Bouc-Wen multi-start (basins of the variable-projection profile)
  int sp_starts = 4;  // Spencer multi-start
  int threads = 2;
  double train_cycles = 2.0;
};

struct NeesReport {
  bool done = false;
  std::string file;
  double pub_all = 0, pub_train = 0, pub_test = 0, fit_all = 0, fit_train = 0, fit_test = 0;
  double t_split = 0, t_skip = 0;
  std::vector<Named> params, pub_params;
  FitResult fr;
  std::vector<double> F_pub, F_fit;  // over the evaluation plan
  double time_s = 0;
};

Params bw_internal(double c0a, double c0b, double k0, double aa, double ab, double gamma,
                   double b, double n, double A, double f0, double eta) {
  Params p{};
  const ParamInfo* pi = param_table(ModelKind::BoucWen);
  auto set = [&](int k, double v) { p[static_cast<size_t>(k)] = v / pi[k].scale; };
  set(bw::c0a, c0a); set(bw::c0b, c0b); set(bw::k0, k0); set(bw::aa, aa); set(bw::ab, ab);
  p[bw::lg] = std::log(gamma);
  p[bw::b] = b;
  set(bw::n, n); set(bw::A, A); set(bw::f0, f0); set(bw::x0, 0.0); set(bw::eta, eta);
  set(bw::mv, 1.0);
  return p;
}

Params sp_internal(double c0a, double c0b, double k0, double c1a, double c1b, double k1,
                   double aa, double ab, double gamma, double b, double n, double A, double f0,
                   double eta) {
  Params p{};
  const ParamInfo* pi = param_table(ModelKind::Spencer);
  auto set = [&](int k, double v) { p[static_cast<size_t>(k)] = v / pi[k].scale; };
  set(sp::c0a, c0a); set(sp::c0b, c0b); set(sp::k0, k0); set(sp::c1a, c1a); set(sp::c1b, c1b);
  set(sp::k1, k1); set(sp::aa, aa); set(sp::ab, ab);
  p[sp::lg] = std::log(gamma);
  p[sp::b] = b;
  set(sp::n, n); set(sp::A, A); set(sp::f0, f0); set(sp::eta, eta);
  return p;
}

// Spencer et al. (1997) published table for the NEES prototype damper, converted to SI with
// z in metres (cm -> m: N s/cm x100, N/cm x100, cm^-2 x1e4, x0 cm x0.01), per volt.
Params spencer_published() {
  const double k1 = 500.0, x0 = 0.143;
  return sp_internal(2100.0, 350.0, 4690.0, 28300.0, 295.0, k1, 14000.0, 69500.0, 3.63e6, 1.0,
                     2.0, 301.0, -k1 * x0, 190.0);
}

// ------------------------------------------------------------------------------- the fit

struct SineSet {
  std::vector<Trace> full;   // as measured
  std::vector<Trace> dec;    // decimated for training (about 2 ms)
  std::vector<std::string> role;
};

double period_of(const Trace& t) { return 1.0 / t.freq_Hz; }

std::vector<Plan> train_plans(const SineSet& S, double cycles, double dx, double hmax,
                              int warm_passes, double huber) {
  std::vector<Plan> v;
  for (size_t k = 0; k < S.dec.size(); ++k) {
    if (S.role[k] != "train") continue;
    const Trace& t = S.dec[k];
    const double T = period_of(t);
    // `cycles` periods, but no more than max(one period, 10 s): the 0.1 Hz tests train on one
    // 10 s cycle (their later cycles repeat it; evaluation uses the whole record).
    v.push_back(make_plan(t, hmax, dx, warm_passes, T, 0.0, std::min(cycles * T, std::max(T, 10.0)), huber));
  }
  return v;
}

// check = true: the integrator check, ROS2 everywhere (also where the exact n = 2 solution is
// used) with lambda*h <= 0.1/4.
std::vector<Plan> eval_plans(const SineSet& S, double dx, double hmax, int warm_passes, bool check = false) {
  std::vector<Plan> v;
  for (const Trace& t : S.full) {
    Plan p = make_plan(t, hmax, dx, warm_passes, period_of(t), 0.0, 1e9, 1e9);
    if (check) {
      p.exact = false;
      p.lam_h = 0.1;
      p.refine = 4;
    }
    v.push_back(std::move(p));
  }
  return v;
}

void score(ModelReport& m, ModelKind kind, bool n2, const SineSet& S, const std::vector<Plan>& ev,
           const std::vector<Plan>& ev_fine) {
  m.files.clear();
  double tr_se = 0, tr_sm = 0, he_se = 0, he_sm = 0, tr_sum = 0, he_sum = 0;
  int ntr = 0, nhe = 0;
  m.held_max = 0;
  m.integ_check = 0;
  for (size_t k = 0; k < S.full.size(); ++k) {
    FileScore f;
    f.file = "mr-dyno-sine/" + S.full[k].name;  // as in data.train / data.heldout
    f.current_A = S.full[k].current_A;
    f.role = S.role[k];
    f.F = predict(kind, n2, m.p, ev[k]);
    f.nrmse = nrmse(ev[k], f.F, &f.rms_err_N, &f.rms_meas_N);
    if (!ev_fine.empty()) {
      const double fine = nrmse(ev_fine[k], predict(kind, n2, m.p, ev_fine[k]));
      m.integ_check = std::max(m.integ_check, std::fabs(fine - f.nrmse));
    }
    const double n = ev[k].score_end - ev[k].score_begin;
    if (f.role == "train") {
      tr_se += f.rms_err_N * f.rms_err_N * n;
      tr_sm += f.rms_meas_N * f.rms_meas_N * n;
      tr_sum += f.nrmse;
      ++ntr;
    } else if (f.role == "heldout") {
      he_se += f.rms_err_N * f.rms_err_N * n;
      he_sm += f.rms_meas_N * f.rms_meas_N * n;
      he_sum += f.nrmse;
      m.held_max = std::max(m.held_max, f.nrmse);
      ++nhe;
    }
    m.files.push_back(std::move(f));
  }
  m.train_mean = ntr ? tr_sum / ntr : std::nan("");
  m.held_mean = nhe ? he_sum / nhe : std::nan("");
  m.train_pooled = ntr ? std::sqrt(tr_se / tr_sm) : std::nan("");
  m.held_pooled = nhe ? std::sqrt(he_se / he_sm) : std::nan("");
}

// ------------------------------------------------------------- variable-projection profile
// With A = 1 fixed, z of eq. (2) depends only on gamma, beta and the displacement path (the
// z-law is rate independent), and the force (1) is LINEAR in the remaining unknowns
// (c0a, c0b, k0, alpha_a, alpha_b, f0; x0 folds into f0). So for each (gamma, beta) the best
// of those is one weighted linear least-squares solve, and a grid over the loop scale
// z_max = sqrt(A/(gamma+beta)) and shape b = beta/gamma maps the whole cost landscape of the
// linear-law n = 2 model: the global optimum of the (non-robust) simulation-error cost lies
// within one grid cell of the best grid point. The ceres fits then start from the best
// points of distinct basins (and the Huber loss, bounds, covariance apply there).
struct VPPoint {
  double zmax_m, b, cost;
  Params p;  // internal parameters of the linear solution (A = 1, n = 2, x0 = 0)
};

// n = 1 form of (2) over a signed travel s (xd of one sign), exact: with zt = sign(s)*z,
// dzt/dst = A - q*zt (zt < 0, q = gamma - beta) until zt = 0, then A - p*zt (p = gamma + beta):
// exponential relaxations towards A/q and z_max = A/p. Used for the n = 1 profile only.
double bw1_travel(double z, double s, double A, double gamma, double beta) {
  if (s == 0.0) return z;
  const double sg = s < 0.0 ? -1.0 : 1.0;
  double zt = sg * z, st = std::fabs(s);
  auto relax = [](double z0, double rate, double A_, double len) {  // dz/ds = A - rate*z
    return rate * len < 1e-12 ? z0 + (A_ - rate * z0) * len
                              : A_ / rate + (z0 - A_ / rate) * std::exp(-rate * len);
  };
  if (zt < 0.0) {
    const double q = gamma - beta;
    const double s_cross = q * (-zt) / A < 1e-12 ? -zt / A : std::log1p(-zt * q / A) / q;
    if (s_cross >= st) return sg * relax(zt, q, A, st);
    zt = 0.0;
    st -= s_cross;
  }
  return sg * relax(zt, gamma + beta, A, st);
}

// z over a plan's scored samples for n = 1 (alpha = 1), the same input handling as simulate()'s
// exact n = 2 branch (piecewise-linear velocity, split at its sign changes, warm-up passes).
std::vector<double> z_path_n1(const Plan& pl, double gamma, double beta) {
  const Trace& tr = *pl.tr;
  double z = 0.0;
  auto step = [&](int k) {
    const size_t a = static_cast<size_t>(k), b = a + 1;
    const double dt = tr.t_s[b] - tr.t_s[a], va = tr.v_mps[a], vb = tr.v_mps[b];
    if (va * vb >= 0.0) {
      z = bw1_travel(z, 0.5 * (va + vb) * dt, 1.0, gamma, beta);
    } else {
      const double tc = dt * va / (va - vb);
      z = bw1_travel(z, 0.5 * va * tc, 1.0, gamma, beta);
      z = bw1_travel(z, 0.5 * vb * (dt - tc), 1.0, gamma, beta);
    }
  };
  for (int p = 0; p < pl.warm_passes; ++p)
    for (int k = 0; k < pl.warm_end; ++k) step(k);
  std::vector<double> out;
  for (int k = 0; k < pl.score_end; ++k) {
    if (k >= pl.score_begin) out.push_back(z);
    if (k + 1 < pl.score_end) step(k);
  }
  return out;
}

// Solve the linear part for one (gamma, b). Weighted as the ceres residuals (per file
// 1/RMS(F)/sqrt(#samples)); cost = 0.5*sum r^2 like ceres' (without the Huber loss).
VPPoint vp_solve(const std::vector<Plan>& plans, double zmax, double b, int n = 2) {
  // z_max = (A/(gamma+beta))^(1/n)
  const double A = 1.0, gamma = A / ((n == 1 ? zmax : zmax * zmax) * (1.0 + b));
  const Params unit = bw_internal(0.0, 0.0, 0.0, 1.0, 0.0, gamma, b, 2.0, A, 0.0, 190.0);
  Eigen::Matrix<double, 6, 6> N = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> r = Eigen::Matrix<double, 6, 1>::Zero();
  double yy = 0.0;
  for (const Plan& pl : plans) {
    const std::vector<double> z = n == 1 ? z_path_n1(pl, gamma, b * gamma)
                                         : predict(ModelKind::BoucWen, true, unit, pl);  // alpha = 1: F = z
    const double w = pl.inv_rmsF * pl.weight, i = pl.tr->current_A;
    for (int k = pl.score_begin; k < pl.score_end; ++k) {
      const size_t s = static_cast<size_t>(k);
      const double zk = z[static_cast<size_t>(k - pl.score_begin)];
      Eigen::Matrix<double, 6, 1> a;
      a << pl.tr->v_mps[s], i * pl.tr->v_mps[s], pl.tr->x_m[s], zk, i * zk, 1.0;
      a *= w;
      const double y = pl.tr->F_N[s] * w;
      N.noalias() += a * a.transpose();
      r += a * y;
      yy += y * y;
    }
  }
  // column-equilibrated normal equations (the columns differ by 6 decades in size)
  Eigen::Matrix<double, 6, 1> d = N.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Eigen::Matrix<double, 6, 6> Ns = d.asDiagonal() * N * d.asDiagonal();
  const Eigen::Matrix<double, 6, 1> th = d.asDiagonal() * Ns.ldlt().solve(d.asDiagonal() * r);
  VPPoint o;
  o.zmax_m = zmax;
  o.b = b;
  o.cost = 0.5 * std::max(yy - th.dot(r), 0.0);
  o.p = bw_internal(th(0), th(1), th(2), th(3), th(4), gamma, b, static_cast<double>(n), A, th(5), 190.0);
  return o;
}

struct VPProfile {
  std::vector<double> zmax;           // grid, log-spaced
  std::vector<double> b;              // grid of beta/gamma
  std::vector<std::vector<double>> cost;  // [zmax][b]
  std::vector<VPPoint> best_per_zmax;
  double time_s = 0;
};

VPProfile vp_profile(const std::vector<Plan>& plans, int n = 2) {
  const double t0 = elapsed();
  VPProfile P;
  // z_max from 0.05 mm (a near-rigid-plastic element) to 10 mm (the loop rounds over the
  // whole stroke of the small tests); b over the admissible |beta| <= gamma, denser towards
  // -1 (fast unloading, slow loading: where this damper's optimum lies).
  const int nz = 16;
  for (int k = 0; k < nz; ++k) P.zmax.push_back(0.05e-3 * std::pow(10e-3 / 0.05e-3, k / (nz - 1.0)));
  P.b = {-0.995, -0.98, -0.95, -0.9, -0.7, -0.5, -0.25, 0.0, 0.25, 0.5, 0.7, 0.9};
  for (double zm : P.zmax) {
    std::vector<double> row;
    VPPoint best;
    best.cost = 1e300;
    for (double b : P.b) {
      const VPPoint q = vp_solve(plans, zm, b, n);
      row.push_back(q.cost);
      if (q.cost < best.cost) best = q;
    }
    P.cost.push_back(row);
    P.best_per_zmax.push_back(best);
  }
  P.time_s = elapsed() - t0;
  return P;
}

void print_model(const ModelReport& m, const char* title) {
  std::printf("\n== %s (law %s) ==\n", title, m.law.c_str());
  for (const auto& p : m.params)
    std::printf("  %-22s %14.6g  +- %-12.4g%s\n", p.name.c_str(), p.value, p.fixed ? 0.0 : p.stderr_,
                p.fixed ? " (fixed)" : "");
  std::printf("  %-22s %-10s %8s %10s\n", "file", "role", "NRMSE", "RMS err N");
  for (const auto& f : m.files)
    std::printf("  %-22s %-10s %7.2f%% %10.1f\n", f.file.c_str(), f.role.c_str(), 100 * f.nrmse, f.rms_err_N);
  std::printf("  train NRMSE: mean %.2f%%  pooled %.2f%%\n", 100 * m.train_mean, 100 * m.train_pooled);
  std::printf("  held-out NRMSE: mean %.2f%%  pooled %.2f%%  worst %.2f%%   (bar %.0f%%: %s)\n",
              100 * m.held_mean, 100 * m.held_pooled, 100 * m.held_max, 100 * m.bar,
              m.held_mean <= m.bar ? "met" : "NOT met");
  std::printf("  covariance %s, residual autocorrelation inflation tau %.1f; integrator check "
              "(ROS2, lambda*h <= 0.025) max |dNRMSE| %.2e; fit time %.1f s\n",
              m.fr.cov_ok ? "ok" : "FAILED", m.fr.tau, m.integ_check, m.fit_time_s);
  std::fflush(stdout);
}

// Jacobian bounds of the n = 2 z-law (2), g(v, z), over |z| <= z_max and |v| <= v_env: what the
// observer synthesis' polytope spans. J1 = dg/dv = A - gamma sign(v) z|z| - beta z^2 reaches
// A + (gamma - beta) z_max^2 (unloading); J2 = dg/dz = -2 (gamma |v||z| + beta v z) reaches
// -2 (gamma + |beta|) z_max v_env.
struct ZJacobian { double zmax_m, b, J1_max, J2_min_per_s; };
ZJacobian z_jacobian(const Phys<double>& q, double v_env) {
  ZJacobian j;
  j.zmax_m = std::sqrt(q.A / (q.gamma + q.beta));
  j.b = q.beta / q.gamma;
  j.J1_max = q.A + std::max(q.gamma - q.beta, 0.0) * j.zmax_m * j.zmax_m;
  j.J2_min_per_s = -2.0 * (q.gamma + std::fabs(q.beta)) * j.zmax_m * v_env;
  return j;
}
std::string z_jacobian_json(const ZJacobian& j) {
  return "{\"z_max_m\": " + jnum(j.zmax_m) + ", \"beta_over_gamma\": " + jnum(j.b) + ", \"J1_max\": " + jnum(j.J1_max) +
         ", \"J2_min_per_s\": " + jnum(j.J2_min_per_s) + ", \"v_env_mps\": " + jnum(kObsVenv_mps) + "}";
}

struct Run {
  Options o;
  SineSet S;
  Trace nees_full, nees_dec;
  ModelReport bw, bwc, bwx, bwt, spn, bwo, spx;
  NeesReport nees;
  VPProfile vp;
  double runtime = 0;
  std::string sine_dir;
};

void write_json(const Run& R, const std::string& path) {
  if (path.empty()) return;
  std::ostringstream o;
  o << "{\n  \"schema\": \"mrobs.damperfit/1\",\n  \"generated_by\": \"tools/mrobs fit\",\n";
  o << "  \"data\": {\"train\": [";
  bool first = true;
  for (size_t k = 0; k < R.S.full.size(); ++k)
    if (R.S.role[k] == "train") {
      o << (first ? "" : ", ") << jstr("mr-dyno-sine/" + R.S.full[k].name);
      first = false;
    }
  o << "],\n           \"heldout\": [";
  first = true;
  for (size_t k = 0; k < R.S.full.size(); ++k)
    if (R.S.role[k] == "heldout") {
      o << (first ? "" : ", ") << jstr("mr-dyno-sine/" + R.S.full[k].name);
      first = false;
    }
  o << "],\n           \"nees\": " << (R.nees.done || !R.nees.file.empty() ? jstr(R.nees.file) : "null") << "},\n";
  o << "  \"conventions\": {\"units\": \"SI, z in metres, current in A (NEES: command voltage in V)\", "
       "\"bouc_wen\": \"F = c0(i) xd + k0 (x - x0) + alpha(i) z + f0; zd = -gamma |xd| z |z|^(n-1) - beta xd |z|^n + A xd; "
       "alpha = alpha_a + alpha_b i; c0 = c0a + c0b i; di/dt = -eta (i - u)\", "
       "\"spencer\": \"F = c1(u) yd + k1 (x - x0); yd = (alpha(u) z + c0(u) xd + k0 (x - y))/(c0 + c1); "
       "zd = -gamma |xd - yd| z |z|^(n-1) - beta (xd - yd) |z|^n + A (xd - yd); alpha, c0, c1 linear in u\", "
       "\"spencer_extended\": \"spencer with n = 2, A = 1 and alpha = alpha_a + alpha_b u + alpha_c u^2 + alpha_d u^3; "
       "law tanh: F = c1(u) yd + k1 (x - x0) + (cs_a + cs_b u) tanh(xd/v_s), c0, c1 linear; law cubic: "
       "c0 += c0c u^2, c1 += c1c u^2\", "
       "\"force_nrmse\": \"RMS(F_model - F_meas)/RMS(F_meas) over the whole record after a one-period warm-up; "
       "train/heldout_force_nrmse = mean over files, *_pooled = over all samples\"},\n";
  if (R.bw.done) o << "  \"bouc_wen\": " << model_json(R.bw) << ",\n";
  if (R.bwo.done) o << "  \"bouc_wen_observer\": " << model_json(R.bwo) << ",\n";
  if (R.bwx.done) o << "  \"bouc_wen_extended\": " << model_json(R.bwx) << ",\n";
  if (R.bwt.done) o << "  \"bouc_wen_tanh_viscous\": " << model_json(R.bwt) << ",\n";
  if (R.bwc.done) o << "  \"bouc_wen_cubic_law\": " << model_json(R.bwc) << ",\n";
  if (R.spn.done) o << "  \"spencer\": " << model_json(R.spn) << ",\n";
  if (R.spx.done) o << "  \"spencer_extended\": " << model_json(R.spx) << ",\n";
  if (R.nees.done) {
    const auto& n = R.nees;
    o << "  \"nees\": {\n    \"file\": " << jstr(n.file) << ",\n"
      << "    \"score_from_s\": " << jnum(n.t_skip) << ", \"train_until_s\": " << jnum(n.t_split) << ",\n"
      << "    \"spencer_published_force_nrmse\": " << jnum(n.pub_all) << ",\n"
      << "    \"spencer_fit_force_nrmse\": " << jnum(n.fit_all) << ",\n"
      << "    \"spencer_published_force_nrmse_test\": " << jnum(n.pub_test) << ",\n"
      << "    \"spencer_fit_force_nrmse_test\": " << jnum(n.fit_test) << ",\n"
      << "    \"spencer_published_force_nrmse_train\": " << jnum(n.pub_train) << ",\n"
      << "    \"spencer_fit_force_nrmse_train\": " << jnum(n.fit_train) << ",\n"
      << "    \"fit_beats_published\": " << (n.fit_test < n.pub_test && n.fit_all < n.pub_all ? "true" : "false") << ",\n"
      << "    \"params\": " << params_json(n.params, false, "    ") << ",\n"
      << "    \"stderr\": " << params_json(n.params, true, "    ") << ",\n"
      << "    \"published_params\": " << params_json(n.pub_params, false, "    ") << "\n  },\n";
  }
  o << "  \"observer_model\": " << jstr(R.bwo.done ? "bouc_wen_observer" : "bouc_wen") << ",\n";
  {
    // say plainly which block the observer uses, why, what it costs, and which block meets its bar
    std::string met, notmet;
    const std::pair<const ModelReport*, const char*> blocks[7] = {
        {&R.bw, "bouc_wen"},          {&R.bwo, "bouc_wen_observer"}, {&R.bwc, "bouc_wen_cubic_law"},
        {&R.bwx, "bouc_wen_extended"}, {&R.bwt, "bouc_wen_tanh_viscous"}, {&R.spn, "spencer"},
        {&R.spx, "spencer_extended"}};
    for (const auto& [m, key] : blocks) {
      if (!m->done) continue;
      char b[200];
      std::snprintf(b, sizeof b, "%s %.1f %% (bar %.0f %%)%s", key, 100 * m->held_mean, 100 * m->bar,
                    m == &R.bwt   ? " - but its cs(i) tanh(v/v_s) term is not in the core's eq. (1)"
                    : m == &R.spx ? " - extended laws, not the paper's linear ones"
                                  : "");
      std::string& dst = m->held_mean <= m->bar ? met : notmet;
      dst += (dst.empty() ? "" : ", ") + std::string(b);
    }
    std::string note;
    if (R.bwo.done) {
      const ZJacobian ju = z_jacobian(to_phys(ModelKind::BoucWen, R.bw.p.data()), kObsVenv_mps);
      const ZJacobian jo = z_jacobian(to_phys(ModelKind::BoucWenObs, R.bwo.p.data()), kObsVenv_mps);
      char b[1200];
      std::snprintf(b, sizeof b,
                    "the observer uses the bouc_wen_observer block: the paper's eqs. (1)-(5) with linear laws (3)-(4) "
                    "and n = 2 (what the core implements), fitted under the synthesis' certifiability constraints "
                    "z_max >= %.2f mm and 0 <= beta/gamma <= 1. The unconstrained optimum (bouc_wen: z_max %.3f mm, "
                    "beta/gamma %.3f) is not certifiable: over the %.1f m/s envelope its z-step Jacobian reaches "
                    "J1 = dg/dv = %.1f and J2 = dg/dz = %.3g 1/s (the observer block: z_max %.3f mm, beta/gamma %.3f, "
                    "J1 <= %.2f, J2 >= %.3g 1/s). Cost: held-out mean NRMSE %.1f %% instead of %.1f %% (+%.1f points). ",
                    1e3 * kObsZmaxMin_m, 1e3 * ju.zmax_m, ju.b, kObsVenv_mps, ju.J1_max, ju.J2_min_per_s,
                    1e3 * jo.zmax_m, jo.b, jo.J1_max, jo.J2_min_per_s, 100 * R.bwo.held_mean, 100 * R.bw.held_mean,
                    100 * (R.bwo.held_mean - R.bw.held_mean));
      note = b;
    } else {
      note = "the observer core implements the linear laws (3)-(4) with n = 2: it uses the bouc_wen block (law linear, "
             "n = 2) as is. ";
    }
    note += "Held-out NRMSE: ";
    note += met.empty() ? "no model meets its bar" : "meets its bar: " + met;
    if (!notmet.empty()) note += "; misses its bar: " + notmet;
    if (R.bw.done && !R.vp.best_per_zmax.empty()) {
      const auto& pz = R.vp.best_per_zmax;
      size_t kmin = 0;
      int nloc = 0;
      for (size_t k = 0; k < pz.size(); ++k) {
        if (pz[k].cost < pz[kmin].cost) kmin = k;
        if ((k == 0 || pz[k].cost < pz[k - 1].cost) && (k + 1 == pz.size() || pz[k].cost < pz[k + 1].cost)) ++nloc;
      }
      double worst = 0;
      for (double c : R.bw.start_costs) worst = std::max(worst, std::isfinite(c) ? c / R.bw.fr.cost - 1.0 : 1e9);
      char b[320];
      std::snprintf(b, sizeof b,
                    ". bouc_wen.variable_projection_profile (the cost over the loop scale z_max, 0.05-10 mm) has %d local "
                    "minimum(s), the lowest at z_max %.3f mm; the %zu multi-start fits end within %.2g %% of the best cost",
                    nloc, 1e3 * pz[kmin].zmax_m, R.bw.start_costs.size(), 100 * worst);
      note += b;
    }
    o << "  \"observer_model_note\": " << jstr(note) << ",\n";
  }
  o << "  \"runtime_s\": " << jnum(R.runtime) << "\n}\n";
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    if (!f) throw DataError(path + ":0: cannot write");
    f << o.str();
  }
  std::rename(tmp.c_str(), path.c_str());
  std::printf("  wrote %s (%.1f s)\n", path.c_str(), elapsed());
  std::fflush(stdout);
}

void write_traces(const Run& R) {
  const std::string dir = R.o.out + "/traces";
  mkdirs(dir);
  for (size_t k = 0; k < R.S.full.size(); ++k) {
    const Trace& t = R.S.full[k];
    std::ofstream f(dir + "/" + stem_of(t.name) + ".csv");
    f << "# role " << R.S.role[k] << " current_A " << t.current_A << " freq_Hz " << t.freq_Hz << "\n";
    f << "t_s,x_m,v_mps,F_meas_N";
    if (R.bw.done) f << ",F_bouc_wen_N";
    if (R.bwo.done) f << ",F_bouc_wen_observer_N";
    if (R.bwx.done) f << ",F_bouc_wen_extended_N";
    if (R.bwt.done) f << ",F_bouc_wen_tanh_viscous_N";
    if (R.spn.done) f << ",F_spencer_N";
    if (R.spx.done) f << ",F_spencer_extended_N";
    f << "\n";
    for (size_t j = 0; j < t.t_s.size(); ++j) {
      f << jnum(t.t_s[j]) << "," << jnum(t.x_m[j]) << "," << jnum(t.v_mps[j]) << "," << jnum(t.F_N[j]);
      if (R.bw.done) f << "," << jnum(R.bw.files[k].F[j]);
      if (R.bwo.done) f << "," << jnum(R.bwo.files[k].F[j]);
      if (R.bwx.done) f << "," << jnum(R.bwx.files[k].F[j]);
      if (R.bwt.done) f << "," << jnum(R.bwt.files[k].F[j]);
      if (R.spn.done) f << "," << jnum(R.spn.files[k].F[j]);
      if (R.spx.done) f << "," << jnum(R.spx.files[k].F[j]);
      f << "\n";
    }
  }
  if (R.nees.done) {
    const Trace& t = R.nees_full;
    std::ofstream f(dir + "/nees.csv");
    f << "t_s,x_m,v_mps,u_V,F_meas_N,F_spencer_published_N,F_spencer_fit_N\n";
    const size_t b = static_cast<size_t>(t.t_s.size() - R.nees.F_pub.size());
    for (size_t j = b; j < t.t_s.size(); ++j)
      f << jnum(t.t_s[j]) << "," << jnum(t.x_m[j]) << "," << jnum(t.v_mps[j]) << "," << jnum(t.cmd[j]) << ","
        << jnum(t.F_N[j]) << "," << jnum(R.nees.F_pub[j - b]) << "," << jnum(R.nees.F_fit[j - b]) << "\n";
  }
}

// Sub-step bounds: travel <= 0.05 mm per sub-step (the Bouc-Wen z-law is rate independent:
// its stiffness is set by travel, 2*gamma*|z|*|dx|); time <= 5 ms for Bouc-Wen and 1 ms for
// Spencer, whose series stage adds a rate-dependent time constant. The integrator check
// re-simulates every file with ROS2 at lambda*h <= 0.025 (exact solution replaced too).
constexpr double kDx = 0.05e-3;
constexpr double kHmaxBW = 5e-3;
constexpr double kHmaxSP = 1e-3;
constexpr double kLamSP = 0.25;  // Spencer ROS2: lambda*h bound of the final fit and evaluation
constexpr double kHuber = 0.25;  // Huber threshold on the error normalised by the file's RMS force

void fit_bw_linear(Run& R) {
  const double t0 = elapsed();
  ModelReport& m = R.bw;
  m.var = Variant::BWLinear;
  m.law = "linear";
  m.bar = 0.10;
  m.fixed = {bw::n, bw::A, bw::x0, bw::eta, bw::ac, bw::ad, bw::c0c, bw::c0d, bw::mv};
  const std::vector<Plan> fine = train_plans(R.S, R.o.train_cycles, kDx, kHmaxBW, 1, kHuber);
  const double nfiles = static_cast<double>(fine.size());
  // cost -> RMS over files of the per-file NRMSE (each file's residuals sum to NRMSE^2)
  auto rms_nrmse = [&](double cost) { return std::sqrt(2.0 * cost / nfiles); };
  std::printf("\n[bouc-wen linear] variable-projection profile over z_max x beta/gamma (%zu x %zu grid), "
              "linear parameters solved exactly at each point:\n", size_t{16}, size_t{12});
  std::fflush(stdout);
  R.vp = vp_profile(fine);
  const VPProfile& P = R.vp;
  std::printf("  %10s %8s %12s %10s %12s %12s\n", "z_max mm", "best b", "cost", "rms NRMSE", "alpha(1A)*zmax", "c0(1A) Ns/m");
  for (const VPPoint& q : P.best_per_zmax) {
    const Phys<double> ph = to_phys(ModelKind::BoucWen, q.p.data());
    std::printf("  %10.3f %8.3f %12.5f %9.2f%% %12.0f N %12.0f\n", q.zmax_m * 1e3, q.b, q.cost, 100 * rms_nrmse(q.cost),
                (ph.aa + ph.ab) * q.zmax_m, ph.c0a + ph.c0b);
  }
  std::printf("  (%.1f s)\n", P.time_s);
  // the exponent: the same profile for n = 1 (exact exponential form of (2)); n is not the
  // limitation if its best cost is not clearly below the n = 2 one
  const VPProfile P1 = vp_profile(fine, 1);
  const VPPoint* b1 = &P1.best_per_zmax[0];
  const VPPoint* b2 = &P.best_per_zmax[0];
  for (const VPPoint& q : P1.best_per_zmax) if (q.cost < b1->cost) b1 = &q;
  for (const VPPoint& q : P.best_per_zmax) if (q.cost < b2->cost) b2 = &q;
  std::printf("  n = 1 profile: best cost %.5f (rms NRMSE %.2f%%) at z_max %.3f mm, b %.3f; n = 2: %.5f (%.2f%%) at "
              "%.3f mm (%.1f s)\n",
              b1->cost, 100 * rms_nrmse(b1->cost), 1e3 * b1->zmax_m, b1->b, b2->cost, 100 * rms_nrmse(b2->cost),
              1e3 * b2->zmax_m, P1.time_s);
  // Starts: the best grid point overall, then the best with z_max >= 0.5 mm and >= 2 mm (the
  // mm-scale basin a yield force with rounded corners suggests), then the other local minima
  // of the profile: every basin of the landscape is refined, not only the lowest.
  std::vector<const VPPoint*> starts;
  auto add = [&](const VPPoint* q) {
    if (!q) return;
    for (const VPPoint* s : starts)
      if (s == q) return;
    starts.push_back(q);
  };
  auto best_from = [&](double zmin) {
    const VPPoint* b = nullptr;
    for (const VPPoint& q : P.best_per_zmax)
      if (q.zmax_m >= zmin * (1 - 1e-9) && (!b || q.cost < b->cost)) b = &q;
    return b;
  };
  add(best_from(0.0));
  add(best_from(0.5e-3));
  add(best_from(2e-3));
  for (size_t k = 0; k < P.best_per_zmax.size(); ++k) {
    const double c = P.best_per_zmax[k].cost;
    const bool lm = (k == 0 || c < P.best_per_zmax[k - 1].cost) &&
                    (k + 1 == P.best_per_zmax.size() || c < P.best_per_zmax[k + 1].cost);
    if (lm) add(&P.best_per_zmax[k]);
  }
  if (static_cast<int>(starts.size()) > R.o.starts) starts.resize(static_cast<size_t>(R.o.starts));
  FitResult best;
  best.cost = 1e300;
  std::ostringstream sj;
  sj << ",\n    \"starts\": [";
  for (size_t k = 0; k < starts.size(); ++k) {
    const VPPoint& q = *starts[k];
    FitSpec fs;
    char lab[96];
    std::snprintf(lab, sizeof lab, "bw start %zu (z_max %.2f mm, b %.3f)", k + 1, q.zmax_m * 1e3, q.b);
    fs.label = lab;
    fs.kind = ModelKind::BoucWen;
    fs.fixed = m.fixed;
    fs.max_iterations = 100;
    fs.threads = R.o.threads;
    FitResult r = fit(fs, q.p, fine, true);
    const Phys<double> ph = to_phys(ModelKind::BoucWen, r.p.data());
    const double zf = std::sqrt(ph.A / (ph.gamma + ph.beta));
    std::printf("    -> cost %.5f (rms NRMSE %.2f%%), z_max %.3f mm, b %.3f\n", r.cost, 100 * rms_nrmse(r.cost), zf * 1e3,
                ph.beta / ph.gamma);
    std::fflush(stdout);
    m.start_costs.push_back(r.usable ? r.cost : std::nan(""));
    sj << (k ? ", " : "") << "{\"zmax_m\": " << jnum(q.zmax_m) << ", \"beta_over_gamma\": " << jnum(q.b)
       << ", \"grid_cost\": " << jnum(q.cost) << ", \"cost\": " << jnum(r.cost) << ", \"final_zmax_m\": " << jnum(zf)
       << ", \"final_beta_over_gamma\": " << jnum(ph.beta / ph.gamma) << "}";
    if (r.usable && r.cost < best.cost) best = r;
  }
  sj << "],\n    \"variable_projection_profile\": {\"note\": \"for each z_max the best beta/gamma of the grid and the "
        "exact least-squares optimum of the linear parameters (no robust loss); cost as ceres' 0.5*sum r^2\", "
        "\"zmax_m\": [";
  for (size_t k = 0; k < P.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(P.best_per_zmax[k].zmax_m);
  sj << "], \"best_beta_over_gamma\": [";
  for (size_t k = 0; k < P.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(P.best_per_zmax[k].b);
  sj << "], \"cost\": [";
  for (size_t k = 0; k < P.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(P.best_per_zmax[k].cost);
  sj << "], \"rms_file_nrmse\": [";
  for (size_t k = 0; k < P.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(rms_nrmse(P.best_per_zmax[k].cost));
  sj << "]},\n    \"variable_projection_profile_n1\": {\"note\": \"the same profile with n = 1 in (2), z_max = A/(gamma+beta)\", "
        "\"zmax_m\": [";
  for (size_t k = 0; k < P1.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(P1.best_per_zmax[k].zmax_m);
  sj << "], \"best_beta_over_gamma\": [";
  for (size_t k = 0; k < P1.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(P1.best_per_zmax[k].b);
  sj << "], \"cost\": [";
  for (size_t k = 0; k < P1.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(P1.best_per_zmax[k].cost);
  sj << "], \"rms_file_nrmse\": [";
  for (size_t k = 0; k < P1.best_per_zmax.size(); ++k) sj << (k ? ", " : "") << jnum(rms_nrmse(P1.best_per_zmax[k].cost));
  sj << "]}";
  m.extra_json = sj.str();
  m.fr = best;
  m.p = best.p;
  const std::vector<Plan> ev = eval_plans(R.S, kDx, kHmaxBW, 1);
  const std::vector<Plan> evf = eval_plans(R.S, kDx, kHmaxBW, 1, true);
  score(m, ModelKind::BoucWen, true, R.S, ev, evf);
  m.params = physical(m.var, m.p, m.fr.cov, m.fixed, "A");
  m.eta_source = "not identifiable from the constant-current sine tests; placeholder: Spencer et al. 1997 published value (NEES fit pending)";
  m.fit_time_s = elapsed() - t0;
  m.done = true;
  print_model(m, "Bouc-Wen, paper eqs. (1)-(5), n = 2");
}

// The observer's model: the paper's Bouc-Wen (1)-(5), linear laws, n = 2, with the objective,
// robust loss, integration, data and covariance of fit_bw_linear, under the synthesis'
// certifiability rule z_max >= kObsZmaxMin_m, 0 <= beta/gamma <= 1 (box bounds of the
// BoucWenObs parametrization). Starts: the constraint corner (z_max_min, beta/gamma = 0) and the
// best admissible point of the variable-projection grid, linear parameters solved exactly at
// each; iterations capped (the landscape is monotone towards the corner, see the profile).
void fit_bw_observer(Run& R) {
  const double t0 = elapsed();
  ModelReport& m = R.bwo;
  m.var = Variant::BWObserver;
  m.law = "linear";
  m.bar = 0.10;
  m.fixed = R.bw.fixed;
  const ParamInfo* pt = param_table(ModelKind::BoucWenObs);
  const std::vector<Plan> fine = train_plans(R.S, R.o.train_cycles, kDx, kHmaxBW, 1, kHuber);
  const double nfiles = static_cast<double>(fine.size());
  auto rms_nrmse = [&](double cost) { return std::sqrt(2.0 * cost / nfiles); };
  auto to_obs = [&](const VPPoint& q) {
    Params p = q.p;  // BoucWen internal -> BoucWenObs internal: only the lg slot differs
    p[bw::lg] = q.zmax_m / pt[bw::lg].scale;
    for (int k = 0; k < kNumParams; ++k) p[static_cast<size_t>(k)] = std::clamp(p[static_cast<size_t>(k)], pt[k].lo, pt[k].hi);
    return p;
  };
  std::vector<VPPoint> starts = {vp_solve(fine, kObsZmaxMin_m, kObsBetaOverGammaMin)};
  {
    const VPProfile& P = R.vp;
    double bc = 1e300;
    double gz = 0.0, gb = 0.0;
    for (size_t a = 0; a < P.zmax.size(); ++a)
      for (size_t c = 0; c < P.b.size(); ++c)
        if (P.zmax[a] >= kObsZmaxMin_m * (1 - 1e-9) && P.b[c] >= kObsBetaOverGammaMin && P.cost[a][c] < bc) {
          bc = P.cost[a][c];
          gz = P.zmax[a];
          gb = P.b[c];
        }
    if (bc < 1e300 && (std::fabs(gz / kObsZmaxMin_m - 1) > 1e-6 || std::fabs(gb - kObsBetaOverGammaMin) > 1e-12))
      starts.push_back(vp_solve(fine, gz, gb));
  }
  std::printf("\n[bouc-wen observer] certifiable fit: z_max >= %.2f mm, beta/gamma >= %.2f\n", 1e3 * kObsZmaxMin_m,
              kObsBetaOverGammaMin);
  FitResult best;
  best.cost = 1e300;
  std::ostringstream sj;
  sj << ",\n    \"starts\": [";
  for (size_t k = 0; k < starts.size(); ++k) {
    const VPPoint& q = starts[k];
    FitSpec fs;
    char lab[96];
    std::snprintf(lab, sizeof lab, "bw-observer start %zu (z_max %.2f mm, b %.3f, grid rms NRMSE %.2f%%)", k + 1,
                  q.zmax_m * 1e3, q.b, 100 * rms_nrmse(q.cost));
    fs.label = lab;
    fs.kind = ModelKind::BoucWenObs;
    fs.fixed = m.fixed;
    fs.max_iterations = 50;  // ~1 s; the cost moves < 1e-7 (relative) after 30
    fs.threads = R.o.threads;
    FitResult r = fit(fs, to_obs(q), fine, false);
    const ZJacobian j = z_jacobian(to_phys(ModelKind::BoucWenObs, r.p.data()), kObsVenv_mps);
    std::printf("    -> cost %.5f (rms NRMSE %.2f%%), z_max %.3f mm, b %.3f\n", r.cost, 100 * rms_nrmse(r.cost),
                1e3 * j.zmax_m, j.b);
    std::fflush(stdout);
    m.start_costs.push_back(r.usable ? r.cost : std::nan(""));
    sj << (k ? ", " : "") << "{\"zmax_m\": " << jnum(q.zmax_m) << ", \"beta_over_gamma\": " << jnum(q.b)
       << ", \"grid_cost\": " << jnum(q.cost) << ", \"cost\": " << jnum(r.cost) << ", \"final_zmax_m\": " << jnum(j.zmax_m)
       << ", \"final_beta_over_gamma\": " << jnum(j.b) << "}";
    if (r.usable && r.cost < best.cost) best = r;
  }
  sj << "]";
  // Covariance at the optimum conditional on the active constraints: a parameter sitting on its
  // bound is held there (ceres' covariance ignores bounds; the curvature across an active bound
  // is not an uncertainty of the fit).
  std::vector<std::string> active;
  if (best.usable) {
    FitSpec fs;
    fs.label = "bw-observer covariance";
    fs.kind = ModelKind::BoucWenObs;
    fs.fixed = m.fixed;
    for (int k : {static_cast<int>(bw::lg), static_cast<int>(bw::b)}) {
      const double v = best.p[static_cast<size_t>(k)];
      if (std::fabs(v - pt[k].lo) <= 1e-6 * std::max(1.0, std::fabs(pt[k].lo)) ||
          std::fabs(v - pt[k].hi) <= 1e-6 * std::max(1.0, std::fabs(pt[k].hi))) {
        fs.fixed.push_back(k);
        active.push_back(k == bw::lg ? "z_max" : "beta_over_gamma");
      }
    }
    {
      fs.max_iterations = 5;
      fs.progress = false;
      fs.threads = R.o.threads;
      FitResult r = fit(fs, best.p, fine, true);
      if (r.usable && r.cov_ok && r.cost <= best.cost * (1 + 1e-6)) {
        r.iterations += best.iterations;
        best = r;
        m.fixed = fs.fixed;
      }
    }
  }
  m.fr = best;
  m.p = best.p;
  const ZJacobian ju = z_jacobian(to_phys(ModelKind::BoucWen, R.bw.p.data()), kObsVenv_mps);
  const ZJacobian jo = z_jacobian(to_phys(ModelKind::BoucWenObs, m.p.data()), kObsVenv_mps);
  char why[900];
  std::snprintf(why, sizeof why,
                "certifiability rule of the observer synthesis (tools/mrobs synth, DMVT LMIs over the Jacobian polytope "
                "of the implicit-Euler z step): beta >= 0 keeps J1 = dg/dv <= A + (gamma - beta) z_max^2 <= 2, and "
                "|J2| = |dg/dz| <= 2 (gamma + |beta|) z_max v_env = 2 A v_env / z_max <= %.0f 1/s over the %.1f m/s "
                "envelope needs z_max >= 2 A v_env / %.0f = %.2f mm. The unconstrained optimum (block bouc_wen: z_max "
                "%.3f mm, beta/gamma %.3f) has J1 up to %.1f and J2 down to %.3g 1/s and is not certifiable",
                kObsJ2Max_per_s, kObsVenv_mps, kObsJ2Max_per_s, 1e3 * kObsZmaxMin_m, 1e3 * ju.zmax_m, ju.b, ju.J1_max,
                ju.J2_min_per_s);
  sj << ",\n    \"constraints\": {\"z_max_min_m\": " << jnum(kObsZmaxMin_m)
     << ", \"beta_over_gamma_min\": " << jnum(kObsBetaOverGammaMin) << ", \"beta_over_gamma_max\": 1"
     << ", \"J2_max_per_s\": " << jnum(kObsJ2Max_per_s) << ", \"v_env_mps\": " << jnum(kObsVenv_mps)
     << ", \"reason\": " << jstr(why) << ", \"active_at_optimum\": [";
  for (size_t k = 0; k < active.size(); ++k) sj << (k ? ", " : "") << jstr(active[k]);
  sj << "], \"stderr_note\": \"covariance conditional on the active constraints (a parameter on its bound is held "
        "there; gamma and beta are then fixed by z_max and beta/gamma)\"}";
  sj << ",\n    \"z_jacobian\": " << z_jacobian_json(jo);
  sj << ",\n    \"z_jacobian_unconstrained\": " << z_jacobian_json(ju);
  sj << ",\n    \"cost_vs_bouc_wen\": {\"note\": \"held-out mean force NRMSE of this block minus that of bouc_wen\", "
        "\"heldout_force_nrmse_increase\": ";
  m.extra_json = sj.str();  // completed after scoring
  score(m, ModelKind::BoucWenObs, true, R.S, eval_plans(R.S, kDx, kHmaxBW, 1), eval_plans(R.S, kDx, kHmaxBW, 1, true));
  m.extra_json += jnum(m.held_mean - R.bw.held_mean) + "}";
  m.params = physical(m.var, m.p, m.fr.cov, m.fixed, "A");
  m.eta_source = R.bw.eta_source;
  m.fit_time_s = elapsed() - t0;
  m.done = true;
  print_model(m, "Bouc-Wen observer model: eqs. (1)-(5), n = 2, certifiability constraints");
  std::printf("  z_max %.3f mm, beta/gamma %.3f: J1 <= %.2f, J2 >= %.4g 1/s (unconstrained optimum: J1 %.1f, J2 %.4g 1/s)\n",
              1e3 * jo.zmax_m, jo.b, jo.J1_max, jo.J2_min_per_s, ju.J1_max, ju.J2_min_per_s);
  std::fflush(stdout);
}

// Bouc-Wen with another law, started from `from` (and from `alt` if given), n = 2.
void fit_bw_variant(Run& R, ModelReport& m, const ModelReport& from, Variant var, const std::string& law,
                    const std::vector<Params>& starts, const char* title, const char* label) {
  const double t0 = elapsed();
  m.var = var;
  m.law = law;
  m.bar = 0.10;
  const ModelKind kind = var == Variant::BWPow    ? ModelKind::BoucWenPow
                         : var == Variant::BWTanh ? ModelKind::BoucWenTanh
                                                  : ModelKind::BoucWen;
  m.fixed = {bw::n, bw::A, bw::x0, bw::eta};
  if (var != Variant::BWPow && var != Variant::BWTanh) m.fixed.push_back(bw::mv);
  const std::vector<Plan> fine = train_plans(R.S, R.o.train_cycles, kDx, kHmaxBW, 1, kHuber);
  FitResult best;
  best.cost = 1e300;
  for (size_t s = 0; s < starts.size(); ++s) {
    FitSpec fs;
    fs.label = std::string(label) + " start " + std::to_string(s + 1);
    fs.kind = kind;
    fs.fixed = m.fixed;
    fs.max_iterations = 80;
    fs.threads = R.o.threads;
    FitResult r = fit(fs, starts[s], fine, true);
    m.start_costs.push_back(r.cost);
    if (r.usable && r.cost < best.cost) best = r;
  }
  (void)from;
  m.fr = best;
  m.p = best.p;
  score(m, kind, true, R.S, eval_plans(R.S, kDx, kHmaxBW, 1), eval_plans(R.S, kDx, kHmaxBW, 1, true));
  m.params = physical(m.var, m.p, m.fr.cov, m.fixed, "A");
  m.eta_source = R.bw.eta_source;
  m.fit_time_s = elapsed() - t0;
  m.done = true;
  print_model(m, title);
}

// The paper's current laws replaced by cubic ones (alpha and c0), from the linear optimum and
// from it with the cubic terms pre-set to bend alpha(i) the way the per-current yield forces
// do (slow rise 0 -> 0.25 A): shows whether the current law limits the fit.
void fit_bw_cubic(Run& R) {
  Params p1 = R.bw.p, p2 = R.bw.p;
  p2[bw::ac] = 0.5 * p2[bw::ab];
  p2[bw::ad] = -0.5 * p2[bw::ab];
  fit_bw_variant(R, R.bwc, R.bw, Variant::BWCubic, "cubic", {p1, p2},
                 "Bouc-Wen, cubic current laws, n = 2 (diagnostic)", "bw-cubic");
}

// Extended: cubic current laws and the power-law viscous term (the measured post-yield force
// grows like |v|^m with m < 1), from the cubic optimum with m = 1 and m = 0.5.
void fit_bw_extended(Run& R) {
  const ModelReport& c = R.bwc.done ? R.bwc : R.bw;
  std::vector<Params> starts;
  for (double m : {1.0, 0.5}) {
    Params p = c.p;
    p[bw::mv] = m;
    starts.push_back(p);
  }
  // and m = 0.4 at other yield scales / loop shapes: z_max in {0.2, 1, 3} mm with
  // beta/gamma in {0.2, 0, 0.5}, alpha rescaled so that alpha*z_max (the yield force) is kept
  const Phys<double> q = to_phys(ModelKind::BoucWen, c.p.data());
  const double zm0 = std::sqrt(q.A / (q.gamma + q.beta));
  const double grid[3][2] = {{0.2e-3, 0.2}, {1e-3, 0.0}, {3e-3, 0.5}};
  for (const auto& g : grid) {
    Params p = c.p;
    const double gamma = q.A / (g[0] * g[0] * (1.0 + g[1]));
    p[bw::lg] = std::log(gamma);
    p[bw::b] = g[1];
    for (int k : {bw::aa, bw::ab, bw::ac, bw::ad}) p[static_cast<size_t>(k)] *= zm0 / g[0];
    p[bw::mv] = 0.4;
    starts.push_back(p);
  }
  fit_bw_variant(R, R.bwx, c, Variant::BWPow, "cubic current laws + power-law viscous term", starts,
                 "Bouc-Wen, extended: cubic current laws, c0(i)*v_ref*sign(v)*|v/v_ref|^m, n = 2", "bw-extended");
}

// Saturating viscous term (see models.hpp, BoucWenTanh): from the cubic-law optimum, with
// cs(i) = 0.3 of its yield force alpha(i)*z_max, at v_s = 5, 10, 20 mm/s; and at the
// variable-projection grid's z_max = 0.4 mm, beta/gamma = -0.8 (where a grid scan of this
// model put its optimum) with v_s = 10 mm/s.
void fit_bw_tanh(Run& R) {
  const ModelReport& c = R.bwc.done ? R.bwc : R.bw;
  const ParamInfo* pt = param_table(ModelKind::BoucWenTanh);
  const Phys<double> q = to_phys(ModelKind::BoucWen, c.p.data());
  const double zm0 = std::sqrt(q.A / (q.gamma + q.beta));
  std::vector<Params> starts;
  auto make = [&](double zmax, double b, double vs) {
    Params p = c.p;  // kBW and kBWT share slots and scales except c0c, c0d, mv
    const double s = zm0 / zmax;
    for (int k : {bw::aa, bw::ab, bw::ac, bw::ad}) p[static_cast<size_t>(k)] *= s;  // keep alpha*z_max
    p[bw::lg] = std::log(q.A / (zmax * zmax * (1.0 + b)));
    p[bw::b] = b;
    p[bw::c0c] = 0.3 * q.aa * zm0 / pt[bw::c0c].scale;
    p[bw::c0d] = 0.3 * q.ab * zm0 / pt[bw::c0d].scale;
    p[bw::mv] = vs / pt[bw::mv].scale;
    return p;
  };
  const double b0 = q.beta / q.gamma;
  for (double vs : {0.005, 0.01, 0.02}) starts.push_back(make(zm0, b0, vs));
  starts.push_back(make(0.4e-3, -0.8, 0.01));
  fit_bw_variant(R, R.bwt, c, Variant::BWTanh, "cubic alpha(i), linear c0(i) and cs(i), saturating viscous cs*tanh(v/v_s)",
                 starts, "Bouc-Wen + saturating viscous term cs(i)*tanh(v/v_s), cubic alpha(i), n = 2", "bw-tanh");
}

void fit_spencer(Run& R) {
  const double t0 = elapsed();
  ModelReport& m = R.spn;
  m.var = Variant::Spencer;
  m.law = "linear";
  m.bar = 0.08;
  m.fixed = {sp::n, sp::A, sp::eta, sp::u14, sp::u15};
  const std::vector<Plan> coarse = train_plans(R.S, 1.0, 2 * kDx, 2 * kHmaxSP, 1, kHuber);
  std::vector<Plan> fine = train_plans(R.S, R.o.train_cycles, kDx, kHmaxSP, 1, kHuber);
  for (Plan& p : fine) p.lam_h = kLamSP;
  const Phys<double> b = to_phys(ModelKind::BoucWen, R.bw.p.data());
  struct Start { Params p; double cost; };
  std::vector<Start> st;
  // starts (series dashpot c1 = 15 c0: the measured low-velocity slope of F(v) is 10-20
  // times the post-yield slope): the Bouc-Wen optimum's yield scale and loop shape; the same
  // yield scale with a classical loop shape beta/gamma = +0.2; the mm-scale basin: the
  // variable-projection optimum of the Bouc-Wen element at z_max = 1.2 and 3.5 mm (alpha =
  // yield force / z_max, its best beta/gamma and c0); with --sp-starts 5, 6 also c1/c0 = 5, 40.
  // Every one of them has reached the same basin (cost within 0.5 %) after 15 iterations.
  struct SpStart { double mu; int kind; double zmax; };  // kind 0: bw optimum, 1: classical, 2: vp grid
  const SpStart sps[6] = {{15, 0, 0}, {15, 1, 0}, {15, 2, 1.2e-3}, {15, 2, 3.5e-3}, {5, 0, 0}, {40, 0, 0}};
  int idx = 0;
  for (const SpStart& sv : sps) {
    if (idx >= R.o.sp_starts) break;
    ++idx;
    Phys<double> q = b;
    std::string what = "bw optimum";
    if (sv.kind == 1) {
      // same z_max = sqrt(A/(gamma+beta)) with beta/gamma = 0.2: gamma = (gamma+beta)/1.2
      q.gamma = (b.gamma + b.beta) / 1.2;
      q.beta = 0.2 * q.gamma;
      what = "bw yield scale, b +0.2";
    } else if (sv.kind == 2 && !R.vp.best_per_zmax.empty()) {
      const VPPoint* v = &R.vp.best_per_zmax[0];
      for (const VPPoint& c : R.vp.best_per_zmax)
        if (std::fabs(std::log(c.zmax_m / sv.zmax)) < std::fabs(std::log(v->zmax_m / sv.zmax))) v = &c;
      q = to_phys(ModelKind::BoucWen, v->p.data());
      char w[64];
      std::snprintf(w, sizeof w, "vp grid z_max %.2f mm, b %.3f", v->zmax_m * 1e3, v->b);
      what = w;
    }
    const double c0a = std::max(q.c0a, 50.0), c0b = std::max(q.c0b, 0.0);
    Params p = sp_internal(c0a, c0b, 100.0, sv.mu * c0a, sv.mu * c0b, q.k0, std::max(q.aa, 1.0), std::max(q.ab, 0.0),
                           q.gamma, q.beta / q.gamma, 2.0, 1.0, q.f0, 190.0);
    FitSpec fs;
    char lab[128];
    std::snprintf(lab, sizeof lab, "spencer start %d (c1/c0 %.0f, %s)", idx, sv.mu, what.c_str());
    fs.label = lab;
    fs.kind = ModelKind::Spencer;
    fs.fixed = m.fixed;
    fs.max_iterations = 15;
    fs.threads = R.o.threads;
    FitResult r = fit(fs, p, coarse, false);
    st.push_back({r.p, r.usable ? r.cost : 1e300});
    m.start_costs.push_back(r.cost);
  }
  std::sort(st.begin(), st.end(), [](const Start& a, const Start& c) { return a.cost < c.cost; });
  FitResult best;
  best.cost = 1e300;
  for (size_t k = 0; k < std::min<size_t>(1, st.size()); ++k) {
    FitSpec fs;
    fs.label = "spencer refine " + std::to_string(k + 1);
    fs.kind = ModelKind::Spencer;
    fs.fixed = m.fixed;
    fs.max_iterations = 100;
    // the refinement's last 30 iterations changed the cost by 1e-4 (relative): stop at 1e-6
    // per iteration (the held-out NRMSE then moves in the 5th digit)
    fs.function_tolerance = 1e-6;
    fs.threads = R.o.threads;
    FitResult r = fit(fs, st[k].p, fine, true);
    if (r.usable && r.cost < best.cost) best = r;
  }
  m.fr = best;
  m.p = best.p;
  std::vector<Plan> ev = eval_plans(R.S, kDx, kHmaxSP, 2);
  for (Plan& p : ev) p.lam_h = kLamSP;
  score(m, ModelKind::Spencer, true, R.S, ev, eval_plans(R.S, kDx, kHmaxSP, 2, true));
  m.params = physical(m.var, m.p, m.fr.cov, m.fixed, "A");
  m.eta_source = R.bw.eta_source;
  m.fit_time_s = elapsed() - t0;
  m.done = true;
  print_model(m, "Spencer phenomenological model (1997)");
}

// Extended Spencer (block spencer_extended; models.hpp, SpencerCubic / SpencerTanh): the
// paper's structure, data, objective, integration and scores of fit_spencer, with the current
// laws / viscous element the linear-law Spencer lacks. Starts from the Spencer optimum
// (extension zero; for the cubic law also alpha(i) bent as in fit_bw_cubic; for the tanh law
// cs(i) = 0.3 of the yield force alpha(i)*z_max at v_s = 5, 10, 20 mm/s), coarse 15 iterations
// each, the best refined on the training plans of fit_spencer.
void fit_spencer_extended(Run& R) {
  const double t0 = elapsed();
  ModelReport& m = R.spx;
  const bool cubic = R.o.spx_law == "cubic";
  const ModelKind kind = cubic ? ModelKind::SpencerCubic : ModelKind::SpencerTanh;
  m.var = cubic ? Variant::SpencerCubic : Variant::SpencerTanh;
  m.law = cubic ? "cubic alpha(i), quadratic c0(i) and c1(i)"
                : "cubic alpha(i), linear c0(i) and c1(i), saturating viscous cs(i)*tanh(v/v_s) in parallel";
  m.bar = 0.08;
  m.fixed = {sp::eta};
  if (cubic) m.fixed.push_back(sp::u16);
  const ParamInfo* pt = param_table(kind);
  const std::vector<Plan> coarse = train_plans(R.S, 1.0, 2 * kDx, 2 * kHmaxSP, 1, kHuber);
  std::vector<Plan> fine = train_plans(R.S, R.o.train_cycles, kDx, kHmaxSP, 1, kHuber);
  for (Plan& p : fine) p.lam_h = kLamSP;
  // Spencer internal -> extended internal: slots 0-13 share names and scales except n, A
  const Phys<double> q = to_phys(ModelKind::Spencer, R.spn.p.data());
  Params base = R.spn.p;
  base[sp::n] = 0.0;
  base[sp::A] = 0.0;
  base[sp::u14] = base[sp::u15] = base[sp::u16] = 0.0;
  std::vector<std::pair<std::string, Params>> starts;
  if (cubic) {
    starts.push_back({"spencer optimum", base});
    Params p = base;
    p[sp::n] = 0.5 * base[sp::ab];
    p[sp::A] = -0.5 * base[sp::ab];
    starts.push_back({"spencer optimum, alpha(i) bent", p});
  } else {
    const double zm = std::sqrt(q.A / (q.gamma + q.beta));
    for (double vs : {0.005, 0.01, 0.02}) {
      Params p = base;
      p[sp::u14] = 0.3 * q.aa * zm / pt[sp::u14].scale;
      p[sp::u15] = 0.3 * q.ab * zm / pt[sp::u15].scale;
      p[sp::u16] = vs / pt[sp::u16].scale;
      char w[64];
      std::snprintf(w, sizeof w, "spencer optimum, v_s %.0f mm/s", 1e3 * vs);
      starts.push_back({w, p});
    }
  }
  std::printf("\n[spencer extended] %s\n", m.law.c_str());
  std::fflush(stdout);
  struct Start { Params p; double cost; };
  std::vector<Start> st;
  for (size_t k = 0; k < starts.size(); ++k) {
    FitSpec fs;
    fs.label = "spencer-ext start " + std::to_string(k + 1) + " (" + starts[k].first + ")";
    fs.kind = kind;
    fs.fixed = m.fixed;
    fs.max_iterations = 15;
    fs.threads = R.o.threads;
    FitResult r = fit(fs, starts[k].second, coarse, false);
    st.push_back({r.p, r.usable ? r.cost : 1e300});
    m.start_costs.push_back(r.cost);
  }
  std::sort(st.begin(), st.end(), [](const Start& a, const Start& c) { return a.cost < c.cost; });
  FitSpec fs;
  fs.label = "spencer-ext refine";
  fs.kind = kind;
  fs.fixed = m.fixed;
  fs.max_iterations = 100;
  // as fit_spencer's refinement (1e-9 moved the held-out NRMSE by 0.01 points, 45 iterations)
  fs.function_tolerance = 1e-6;
  fs.threads = R.o.threads;
  m.fr = fit(fs, st.front().p, fine, true);
  m.p = m.fr.p;
  std::vector<Plan> ev = eval_plans(R.S, kDx, kHmaxSP, 2);
  for (Plan& p : ev) p.lam_h = kLamSP;
  score(m, kind, true, R.S, ev, eval_plans(R.S, kDx, kHmaxSP, 2, true));
  m.params = physical(m.var, m.p, m.fr.cov, m.fixed, "A");
  m.eta_source = R.spn.eta_source;
  {
    std::ostringstream sj;
    sj << ",\n    \"vs_spencer\": {\"note\": \"held-out / train mean force NRMSE of this block minus that of spencer\", "
       << "\"heldout_force_nrmse_change\": " << jnum(m.held_mean - R.spn.held_mean)
       << ", \"train_force_nrmse_change\": " << jnum(m.train_mean - R.spn.train_mean) << "}";
    m.extra_json = sj.str();
  }
  m.fit_time_s = elapsed() - t0;
  m.done = true;
  print_model(m, cubic ? "Spencer extended: cubic alpha(i), quadratic c0(i), c1(i)"
                       : "Spencer extended: cubic alpha(i), + cs(i)*tanh(v/v_s) in parallel");
}

void fit_nees(Run& R) {
  const double t0 = elapsed();
  NeesReport& n = R.nees;
  const Trace& full = R.nees_full;
  const Trace& dec = R.nees_dec;
  const double T = full.t_s.back() - full.t_s.front();
  n.t_skip = 1.0;          // initial transient of y, z and u excluded from every score
  n.t_split = 0.5 * T;     // fit on [t_skip, t_split), test on [t_split, end]
  const Params pub = spencer_published();
  const std::vector<int> fixed = {sp::n, sp::A, sp::u14, sp::u15};
  auto plan = [&](const Trace& t, double a, double b, double hub) {
    Plan p = make_plan(t, kHmaxSP / 3, kDx, 0, 0.0, a, b, hub);
    p.lam_h = kLamSP;
    return p;
  };
  const Plan ev_all = plan(full, n.t_skip, 1e9, 1e9);
  const Plan ev_tr = plan(full, n.t_skip, n.t_split, 1e9);
  const Plan ev_te = plan(full, n.t_split, 1e9, 1e9);
  n.pub_all = nrmse(ev_all, predict(ModelKind::Spencer, true, pub, ev_all));
  n.pub_train = nrmse(ev_tr, predict(ModelKind::Spencer, true, pub, ev_tr));
  n.pub_test = nrmse(ev_te, predict(ModelKind::Spencer, true, pub, ev_te));
  std::printf("\n[nees] published Spencer et al. (1997) parameters: NRMSE all %.2f%%, train part %.2f%%, test part %.2f%%\n",
              100 * n.pub_all, 100 * n.pub_train, 100 * n.pub_test);
  std::fflush(stdout);
  std::vector<Plan> tr = {make_plan(dec, kHmaxSP, kDx * 2, 0, 0.0, n.t_skip, n.t_split, kHuber)};
  tr[0].lam_h = kLamSP;
  FitSpec fs;
  fs.label = "nees spencer fit";
  fs.kind = ModelKind::Spencer;
  fs.fixed = fixed;
  fs.max_iterations = 45;  // iterations 45-60 changed the cost by 0.05 % (NRMSE by 0.02 %)
  fs.threads = 1;
  FitResult r = fit(fs, pub, tr, true);
  n.fr = r;
  n.fit_all = nrmse(ev_all, predict(ModelKind::Spencer, true, r.p, ev_all));
  n.fit_train = nrmse(ev_tr, predict(ModelKind::Spencer, true, r.p, ev_tr));
  n.fit_test = nrmse(ev_te, predict(ModelKind::Spencer, true, r.p, ev_te));
  n.F_pub = predict(ModelKind::Spencer, true, pub, ev_all);
  n.F_fit = predict(ModelKind::Spencer, true, r.p, ev_all);
  n.params = physical(Variant::Spencer, r.p, r.cov, fixed, "V");
  n.pub_params = physical(Variant::Spencer, pub, {}, fixed, "V");
  n.time_s = elapsed() - t0;
  n.done = true;
  std::printf("\n== NEES white-noise test (%s), Spencer model ==\n", n.file.c_str());
  for (size_t k = 0; k < n.params.size(); ++k)
    std::printf("  %-22s fit %14.6g +- %-12.4g published %14.6g\n", n.params[k].name.c_str(), n.params[k].value,
                n.params[k].fixed ? 0.0 : n.params[k].stderr_, n.pub_params[k].value);
  std::printf("  NRMSE  published: all %.2f%%  train %.2f%%  test %.2f%%\n", 100 * n.pub_all, 100 * n.pub_train, 100 * n.pub_test);
  std::printf("  NRMSE  project fit: all %.2f%%  train %.2f%%  test %.2f%%  -> %s\n", 100 * n.fit_all, 100 * n.fit_train,
              100 * n.fit_test, (n.fit_test < n.pub_test && n.fit_all < n.pub_all) ? "fit beats the published table" : "fit does NOT beat the published table");
  std::printf("  (train %.1f-%.1f s, test %.1f s-end; fit time %.1f s)\n", n.t_skip, n.t_split, n.t_split, n.time_s);
  std::fflush(stdout);
}

// eta for the observer's Bouc-Wen: the sine tests run at constant current, so (5) leaves no
// trace in them; the only measured current-driver lag in the data is the NEES test's, fitted
// there with Spencer's model.
void apply_nees_eta(Run& R) {
  if (!R.nees.done) return;
  double eta = 0, err = 0;
  for (const auto& p : R.nees.params)
    if (p.name == "eta_per_s") {
      eta = p.value;
      err = p.stderr_;
    }
  const std::string src = "not identifiable from the constant-current sine tests; taken from the Spencer fit on the NEES "
                          "random-voltage test (command voltage -> current driver lag of the 1997 prototype)";
  for (ModelReport* m : {&R.bw, &R.bwo, &R.bwc, &R.bwx, &R.bwt, &R.spn, &R.spx}) {
    if (!m->done) continue;
    const int ie = is_sp_var(m->var) ? static_cast<int>(sp::eta) : static_cast<int>(bw::eta);
    m->p[static_cast<size_t>(ie)] = eta / param_table(is_sp_var(m->var) ? ModelKind::Spencer : ModelKind::BoucWen)[ie].scale;  // eta's scale is the same in every BW and every Spencer table
    for (auto& p : m->params)
      if (p.name == "eta_per_s") {
        p.value = eta;
        p.stderr_ = err;
        p.fixed = false;
      }
    m->eta_source = src;
  }
}

std::string arg_value(int& i, int argc, char** argv) {
  if (i + 1 >= argc) throw UsageError(std::string("option ") + argv[i] + " needs a value");
  return argv[++i];
}

int run_fit(int argc, char** argv) {
  Run R;
  Options& o = R.o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf(
          "usage: mrobs-fit [--data DIR] [--json FILE] [--out DIR] [--train LIST] [--heldout LIST]\n"
          "                 [--nees FILE|none] [--models bw,bwx,spencer,spx] [--starts N] [--sp-starts N]\n"
          "                 [--threads N] [--train-cycles C] [--spx-law tanh|cubic]\n"
          "       mrobs-fit synth --out DIR [--model bouc_wen|spencer] [--set name=value,...] [--noise-rel r] [--seed s]\n"
          "                 [--tests LIST] [--currents LIST]\n"
          "LIST: comma-separated test families (25mm0x5Hz) or file names of DIR/mr-dyno-sine.\n");
      return 0;
    }
    if (a == "--data") o.data = arg_value(i, argc, argv);
    else if (a == "--json") o.json = arg_value(i, argc, argv);
    else if (a == "--out") o.out = arg_value(i, argc, argv);
    else if (a == "--train") o.train = split(arg_value(i, argc, argv), ',');
    else if (a == "--heldout") o.heldout = split(arg_value(i, argc, argv), ',');
    else if (a == "--nees") o.nees = arg_value(i, argc, argv);
    else if (a == "--models") o.models = split(arg_value(i, argc, argv), ',');
    else if (a == "--starts") o.starts = std::atoi(arg_value(i, argc, argv).c_str());
    else if (a == "--sp-starts") o.sp_starts = std::atoi(arg_value(i, argc, argv).c_str());
    else if (a == "--threads") o.threads = std::atoi(arg_value(i, argc, argv).c_str());
    else if (a == "--spx-law") o.spx_law = arg_value(i, argc, argv);
    else if (a == "--train-cycles") o.train_cycles = std::atof(arg_value(i, argc, argv).c_str());
    else throw UsageError("unknown option " + a + " (see the header of tools/fit/src/main.cpp or tools/mrobs fit --help)");
  }
  if (o.starts < 1 || o.starts > 6) throw UsageError("--starts must be 1..6");
  if (o.sp_starts < 1 || o.sp_starts > 6) throw UsageError("--sp-starts must be 1..6");
  if (o.threads < 1) throw UsageError("--threads must be >= 1");
  for (const auto& m : o.models)
    if (m != "bw" && m != "bwx" && m != "spencer" && m != "spx") throw UsageError("--models: unknown model '" + m + "'");
  auto want = [&](const char* m) { return std::find(o.models.begin(), o.models.end(), m) != o.models.end(); };
  if (want("spx") && !want("spencer")) throw UsageError("--models: spx (spencer_extended) starts from spencer: list both");
  if (o.spx_law != "tanh" && o.spx_law != "cubic") throw UsageError("--spx-law must be tanh or cubic, got '" + o.spx_law + "'");

  R.sine_dir = o.data + "/mr-dyno-sine";
  std::printf("mrobs-fit: loading %s\n", R.sine_dir.c_str());
  for (const auto& name : list_txt(R.sine_dir)) {
    const bool tr = matches(name, o.train), he = matches(name, o.heldout);
    if (!tr && !he) continue;
    if (tr && he) throw UsageError("file " + name + " is in both --train and --heldout");
    Trace t = load_sine(R.sine_dir + "/" + name);
    const double dt = (t.t_s.back() - t.t_s.front()) / static_cast<double>(t.t_s.size() - 1);
    const int dec = std::max(1, static_cast<int>(std::floor(2e-3 / dt + 1e-6)));
    R.S.dec.push_back(decimate(t, dec));
    R.S.full.push_back(std::move(t));
    R.S.role.push_back(tr ? "train" : "heldout");
  }
  // the decimated traces are referenced by plans: fix their addresses before planning
  int ntr = 0, nhe = 0;
  for (const auto& r : R.S.role) (r == "train" ? ntr : nhe)++;
  if (ntr == 0) throw UsageError("no training files in " + R.sine_dir + " match --train");
  int nrc = 0;
  for (const auto& t : R.S.full) nrc += t.velocity_recentred ? 1 : 0;
  std::printf("  %d training and %d held-out sine tests; %d with a backward-difference velocity column "
              "(half a sample late), re-centred on the sample times\n", ntr, nhe, nrc);
  if (o.nees != "none") {
    R.nees.file = o.nees;
    R.nees_full = load_nees(o.data + "/" + o.nees);
    R.nees_dec = decimate(R.nees_full, 3);
  }
  std::fflush(stdout);

  // Stage order: the linear Bouc-Wen (the observer's model) first; NEES next (gives eta);
  // then the other models.
  if (!want("bw")) throw UsageError("--models must include bw (the observer model)");
  // Intermediate results go to <out>/damper_fit.partial.json; --json is written once, at the
  // end, so an interrupted run never leaves a half-filled result in the tree.
  mkdirs(o.out);
  const std::string partial = o.out + "/damper_fit.partial.json";
  fit_bw_linear(R);
  fit_bw_observer(R);
  R.runtime = elapsed();
  write_json(R, partial);
  if (o.nees != "none") {
    fit_nees(R);
    apply_nees_eta(R);
    R.runtime = elapsed();
    write_json(R, partial);
  }
  if (want("spencer")) {
    fit_spencer(R);
    apply_nees_eta(R);
    R.runtime = elapsed();
    write_json(R, partial);
  }
  if (want("spx")) {
    fit_spencer_extended(R);
    apply_nees_eta(R);
    R.runtime = elapsed();
    write_json(R, partial);
  }
  if (want("bwx")) {
    fit_bw_cubic(R);
    apply_nees_eta(R);
    fit_bw_extended(R);
    apply_nees_eta(R);
    fit_bw_tanh(R);
    apply_nees_eta(R);
  }
  write_traces(R);
  R.runtime = elapsed();
  write_json(R, o.json);
  std::remove(partial.c_str());
  std::printf("\n== summary ==\n");
  for (const ModelReport* m : {&R.bw, &R.bwo, &R.bwc, &R.bwx, &R.bwt, &R.spn, &R.spx})
    if (m->done)
      std::printf("  %-30s held-out NRMSE mean %6.2f%% (pooled %6.2f%%, worst %6.2f%%), train %6.2f%%  bar %2.0f%% %s\n",
                  m == &R.bw ? "bouc_wen (linear law, n = 2)" : m == &R.bwo ? "bouc_wen_observer (certifiable)" : m == &R.bwc ? "bouc_wen_cubic_law" : m == &R.bwx ? "bouc_wen_extended" : m == &R.bwt ? "bouc_wen_tanh_viscous" : m == &R.spn ? "spencer (linear law)" : "spencer_extended",
                  100 * m->held_mean, 100 * m->held_pooled, 100 * m->held_max, 100 * m->train_mean, 100 * m->bar,
                  m->held_mean <= m->bar ? "met" : "NOT met");
  if (R.nees.done)
    std::printf("  NEES: published Spencer NRMSE %.2f%% (test half %.2f%%), project fit %.2f%% (test half %.2f%%)\n",
                100 * R.nees.pub_all, 100 * R.nees.pub_test, 100 * R.nees.fit_all, 100 * R.nees.fit_test);
  std::printf("  observer model: %s (linear laws (3)-(4), n = 2%s)\n  runtime %.1f s\n",
              R.bwo.done ? "bouc_wen_observer" : "bouc_wen", R.bwo.done ? ", certifiability constraints" : "", R.runtime);
  for (const ModelReport* m : {&R.bw, &R.bwo, &R.bwc, &R.bwx, &R.bwt, &R.spn, &R.spx})
    if (m->done && !m->fr.usable) return 3;
  return 0;
}

// --------------------------------------------------------------------------------- synth

int run_synth(int argc, char** argv) {
  std::string out, model = "bouc_wen", sets;
  double noise = 0.02;
  unsigned seed = 1;
  std::vector<std::string> tests = {"25mm0x5Hz", "5mm3Hz", "10mm1Hz", "2mm5Hz"};
  std::vector<std::string> currents = {"0", "0x5", "1"};
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out") out = arg_value(i, argc, argv);
    else if (a == "--model") model = arg_value(i, argc, argv);
    else if (a == "--set") sets = arg_value(i, argc, argv);
    else if (a == "--noise-rel") noise = std::atof(arg_value(i, argc, argv).c_str());
    else if (a == "--seed") seed = static_cast<unsigned>(std::atol(arg_value(i, argc, argv).c_str()));
    else if (a == "--tests") tests = split(arg_value(i, argc, argv), ',');
    else if (a == "--currents") currents = split(arg_value(i, argc, argv), ',');
    else throw UsageError("synth: unknown option " + a);
  }
  if (out.empty()) throw UsageError("synth: --out DIR is required");
  if (model != "bouc_wen" && model != "spencer") throw UsageError("synth: --model must be bouc_wen or spencer");
  const bool spencer = model == "spencer";
  // physical truth (SI, z in m); Bouc-Wen defaults are of the size the real damper fit gives,
  // Spencer defaults are the published 1997 table (per volt, converted to SI)
  std::map<std::string, double> v;
  if (!spencer)
    v = {{"c0a", 800}, {"c0b", 4000}, {"k0", 300}, {"alpha_a", 1.2e5}, {"alpha_b", 9e5},
         {"gamma", 8e5}, {"beta", 2e5}, {"A", 1.0}, {"f0", 5.0}};
  else
    v = {{"c0a", 2100}, {"c0b", 350}, {"k0", 4690}, {"c1a", 28300}, {"c1b", 295}, {"k1", 500},
         {"alpha_a", 14000}, {"alpha_b", 69500}, {"gamma", 3.63e6}, {"beta", 3.63e6}, {"A", 301},
         {"f0", -71.5}};
  for (const auto& kv : split(sets, ',')) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos) throw UsageError("synth: --set expects name=value, got '" + kv + "'");
    const std::string k = kv.substr(0, eq);
    if (!v.count(k)) throw UsageError("synth: --set: unknown parameter '" + k + "'");
    v[k] = std::atof(kv.substr(eq + 1).c_str());
  }
  const Params p = spencer ? sp_internal(v["c0a"], v["c0b"], v["k0"], v["c1a"], v["c1b"], v["k1"], v["alpha_a"],
                                         v["alpha_b"], v["gamma"], v["beta"] / v["gamma"], 2.0, v["A"], v["f0"], 190.0)
                           : bw_internal(v["c0a"], v["c0b"], v["k0"], v["alpha_a"], v["alpha_b"], v["gamma"],
                                         v["beta"] / v["gamma"], 2.0, v["A"], v["f0"], 190.0);
  const ModelKind kind = spencer ? ModelKind::Spencer : ModelKind::BoucWen;
  const std::string dir = out + "/mr-dyno-sine";
  mkdirs(dir);
  std::mt19937 rng(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (const auto& fam : tests)
    for (const auto& cur : currents) {
      const std::string name = fam + cur + "A.txt";
      double amp_mm, f_Hz, i_A;
      if (!parse_sine_name(stem_of(name), &amp_mm, &f_Hz, &i_A)) throw UsageError("synth: bad test name " + name);
      Trace t;
      t.name = name;
      t.current_A = i_A;
      t.freq_Hz = f_Hz;
      const double dt = 2e-3, T = 3.0 / f_Hz, w = 2 * M_PI * f_Hz, X = amp_mm * 1e-3;
      for (double tt = 0; tt < T; tt += dt) {
        t.t_s.push_back(tt);
        t.x_m.push_back(X * std::sin(w * tt));
        t.v_mps.push_back(X * w * std::cos(w * tt));
        t.F_N.push_back(0);
        t.cmd.push_back(i_A);
      }
      // truth: Bouc-Wen with the exact n = 2 solution (no integrator error); Spencer with the
      // fitter's own integrator at kLamSP (what the fit and the evaluation use)
      Plan pl = make_plan(t, kHmaxBW / 8, kDx / 8, spencer ? 2 : 1, 1.0 / f_Hz, 0.0, 1e9, 1e9);
      pl.lam_h = kLamSP;
      const std::vector<double> F = predict(kind, true, p, pl);
      double s2 = 0;
      for (double f : F) s2 += f * f;
      const double sig = noise * std::sqrt(s2 / static_cast<double>(F.size()));
      for (size_t k = 0; k < F.size(); ++k) t.F_N[k] = F[k] + sig * nd(rng);
      write_sine(dir + "/" + name, t);
    }
  std::ofstream tj(out + "/truth.json");
  const std::vector<Named> ph = physical(spencer ? Variant::Spencer : Variant::BWLinear, p, {}, {}, "A");
  tj << "{\"model\": " << jstr(model) << ", \"noise_rel\": " << jnum(noise) << ", \"params\": " << params_json(ph, false, "") << "}\n";
  std::printf("mrobs-fit synth: wrote %zu tests to %s\n", tests.size() * currents.size(), dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  g_t0 = Clock::now();
  try {
    if (argc > 1 && std::strcmp(argv[1], "synth") == 0) return run_synth(argc, argv);
    return run_fit(argc, argv);
  } catch (const DataError& e) {
    std::fprintf(stderr, "mrobs-fit: error: %s\n", e.what());
    return 2;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "mrobs-fit: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mrobs-fit: error: %s\n", e.what());
    return 3;
  }
}
