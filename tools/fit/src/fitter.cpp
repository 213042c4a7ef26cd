#include "fitter.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

namespace mrobs_fit {

// Bounds are on internal values (see models.hpp). They keep the simulation physical
// (non-negative damping at zero current, |beta| <= gamma, gamma within 12 decades) and
// leave the optimum interior for every fit reported.
static const ParamInfo kBW[kNumParams] = {
    {"c0a", 1e3, false, 0.0, 100.0},       // N s/m
    {"c0b", 1e3, false, -50.0, 100.0},     // N s/(m A)
    {"k0", 1e3, false, -50.0, 100.0},      // N/m
    {"alpha_a", 1e4, false, 0.0, 1e5},     // N/m
    {"alpha_b", 1e4, false, -1e5, 1e5},    // N/(m A)
    {"ln_gamma", 1.0, true, 0.0, 32.0},    // gamma = exp(.) in m^-n
    {"beta_over_gamma", 1.0, false, -1.0, 1.0},
    {"n", 1.0, false, 1.0, 4.0},
    {"A", 1.0, false, 1e-3, 1e4},
    {"f0", 10.0, false, -200.0, 200.0},    // N
    {"x0", 1e-3, false, -50.0, 50.0},      // m
    {"eta", 100.0, false, 0.05, 50.0},     // 1/s
    {"alpha_c", 1e4, false, -1e5, 1e5},    // N/(m A^2)
    {"alpha_d", 1e4, false, -1e5, 1e5},    // N/(m A^3)
    {"c0c", 1e3, false, -100.0, 100.0},    // N s/(m A^2)
    {"c0d", 1e3, false, -100.0, 100.0},    // N s/(m A^3)
    {"m_visc", 1.0, false, 0.1, 1.5},      // power-law viscous exponent (BoucWenPow only)
};

// BoucWenObs (observer block): as kBW with slot lg -> z_max (mm scale) and beta/gamma in
// [kObsBetaOverGammaMin, 1]: the certifiability rule of the observer synthesis as box bounds.
static const ParamInfo kBWO[kNumParams] = {
    {"c0a", 1e3, false, 0.0, 100.0},       // N s/m
    {"c0b", 1e3, false, -50.0, 100.0},     // N s/(m A)
    {"k0", 1e3, false, 0.0, 100.0},        // N/m (>= 0: no negative spring in the observer model)
    {"alpha_a", 1e4, false, 0.0, 1e5},     // N/m
    {"alpha_b", 1e4, false, -1e5, 1e5},    // N/(m A)
    {"z_max", 1e-3, false, kObsZmaxMin_m / 1e-3, 10.0},  // m; gamma = A/(z_max^2 (1 + b))
    {"beta_over_gamma", 1.0, false, kObsBetaOverGammaMin, 1.0},
    {"n", 1.0, false, 1.0, 4.0},
    {"A", 1.0, false, 1e-3, 1e4},
    {"f0", 10.0, false, -200.0, 200.0},    // N
    {"x0", 1e-3, false, -50.0, 50.0},      // m
    {"eta", 100.0, false, 0.05, 50.0},     // 1/s
    {"alpha_c", 1e4, false, -1e5, 1e5},    // N/(m A^2)
    {"alpha_d", 1e4, false, -1e5, 1e5},    // N/(m A^3)
    {"c0c", 1e3, false, -100.0, 100.0},    // N s/(m A^2)
    {"c0d", 1e3, false, -100.0, 100.0},    // N s/(m A^3)
    {"m_visc", 1.0, false, 0.1, 1.5},      // power-law viscous exponent (BoucWenPow only)
};
// BoucWenTanh: as kBW with c0c, c0d -> cs_a, cs_b (N, N/A) and m_visc -> v_s (m/s).
static const ParamInfo kBWT[kNumParams] = {
    {"c0a", 1e3, false, 0.0, 100.0},       // N s/m
    {"c0b", 1e3, false, -50.0, 100.0},     // N s/(m A)
    {"k0", 1e3, false, -50.0, 100.0},      // N/m
    {"alpha_a", 1e4, false, 0.0, 1e5},     // N/m
    {"alpha_b", 1e4, false, -1e5, 1e5},    // N/(m A)
    {"ln_gamma", 1.0, true, 0.0, 32.0},    // gamma = exp(.) in m^-n
    {"beta_over_gamma", 1.0, false, -1.0, 1.0},
    {"n", 1.0, false, 1.0, 4.0},
    {"A", 1.0, false, 1e-3, 1e4},
    {"f0", 10.0, false, -200.0, 200.0},    // N
    {"x0", 1e-3, false, -50.0, 50.0},      // m
    {"eta", 100.0, false, 0.05, 50.0},     // 1/s
    {"alpha_c", 1e4, false, -1e5, 1e5},    // N/(m A^2)
    {"alpha_d", 1e4, false, -1e5, 1e5},    // N/(m A^3)
    {"cs_a", 100.0, false, -50.0, 50.0},   // N
    {"cs_b", 100.0, false, -50.0, 50.0},   // N/A
    {"v_s", 0.01, false, 0.1, 10.0},       // m/s (1-100 mm/s)
};
static const ParamInfo kSP[kNumParams] = {
    {"c0a", 1e3, false, 1e-3, 100.0},      // N s/m
    {"c0b", 1e3, false, 0.0, 100.0},       // N s/(m A) (or per V)
    {"k0", 1e3, false, 0.0, 100.0},        // N/m
    {"c1a", 1e4, false, 1e-3, 1e3},        // N s/m
    {"c1b", 1e4, false, 0.0, 1e3},         // N s/(m A)
    {"k1", 1e3, false, -50.0, 100.0},      // N/m
    {"alpha_a", 1e4, false, 0.0, 1e5},     // N/m
    {"alpha_b", 1e4, false, 0.0, 1e5},     // N/(m A)
    {"ln_gamma", 1.0, true, 0.0, 34.0},
    {"beta_over_gamma", 1.0, false, -1.0, 1.0},
    {"n", 1.0, false, 1.0, 4.0},
    {"A", 1.0, false, 1e-3, 1e4},
    {"f0", 10.0, false, -200.0, 200.0},    // N
    {"eta", 100.0, false, 0.05, 50.0},     // 1/s
    {"unused14", 1.0, false, -1.0, 1.0},
    {"unused15", 1.0, false, -1.0, 1.0},
    {"unused16", 1.0, false, -1.0, 1.0},
};

// SpencerCubic / SpencerTanh: as kSP (alpha_b may be negative: the cubic law bends alpha(i)),
// with the constant slots n, A -> alpha_c, alpha_d and 14-16 -> the extension (models.hpp).
static const ParamInfo kSPC[kNumParams] = {
    {"c0a", 1e3, false, 1e-3, 100.0},      // N s/m
    {"c0b", 1e3, false, 0.0, 100.0},       // N s/(m A)
    {"k0", 1e3, false, 0.0, 100.0},        // N/m
    {"c1a", 1e4, false, 1e-3, 1e3},        // N s/m
    {"c1b", 1e4, false, 0.0, 1e3},         // N s/(m A)
    {"k1", 1e3, false, -50.0, 100.0},      // N/m
    {"alpha_a", 1e4, false, 0.0, 1e5},     // N/m
    {"alpha_b", 1e4, false, -1e5, 1e5},    // N/(m A)
    {"ln_gamma", 1.0, true, 0.0, 34.0},
    {"beta_over_gamma", 1.0, false, -1.0, 1.0},
    {"alpha_c", 1e4, false, -1e5, 1e5},    // N/(m A^2), slot n
    {"alpha_d", 1e4, false, -1e5, 1e5},    // N/(m A^3), slot A
    {"f0", 10.0, false, -200.0, 200.0},    // N
    {"eta", 100.0, false, 0.05, 50.0},     // 1/s
    {"c0c", 1e3, false, -100.0, 100.0},    // N s/(m A^2)
    {"c1c", 1e4, false, -1e3, 1e3},        // N s/(m A^2)
    {"unused16", 1.0, false, -1.0, 1.0},
};
static const ParamInfo kSPT[kNumParams] = {
    {"c0a", 1e3, false, 1e-3, 100.0},      // N s/m
    {"c0b", 1e3, false, 0.0, 100.0},       // N s/(m A)
    {"k0", 1e3, false, 0.0, 100.0},        // N/m
    {"c1a", 1e4, false, 1e-3, 1e3},        // N s/m
    {"c1b", 1e4, false, 0.0, 1e3},         // N s/(m A)
    {"k1", 1e3, false, -50.0, 100.0},      // N/m
    {"alpha_a", 1e4, false, 0.0, 1e5},     // N/m
    {"alpha_b", 1e4, false, -1e5, 1e5},    // N/(m A)
    {"ln_gamma", 1.0, true, 0.0, 34.0},
    {"beta_over_gamma", 1.0, false, -1.0, 1.0},
    {"alpha_c", 1e4, false, -1e5, 1e5},    // N/(m A^2), slot n
    {"alpha_d", 1e4, false, -1e5, 1e5},    // N/(m A^3), slot A
    {"f0", 10.0, false, -200.0, 200.0},    // N
    {"eta", 100.0, false, 0.05, 50.0},     // 1/s
    {"cs_a", 100.0, false, -50.0, 50.0},   // N
    {"cs_b", 100.0, false, -50.0, 50.0},   // N/A
    {"v_s", 0.01, false, 0.1, 10.0},       // m/s (1-100 mm/s)
};

const ParamInfo* param_table(ModelKind kind) {
  switch (kind) {
    case ModelKind::BoucWenTanh: return kBWT;
    case ModelKind::BoucWenObs: return kBWO;
    case ModelKind::SpencerCubic: return kSPC;
    case ModelKind::SpencerTanh: return kSPT;
    case ModelKind::Spencer: return kSP;
    default: return kBW;
  }
}

Plan make_plan(const Trace& tr, double h_max_s, double dx_max_m, int warm_passes, double warm_s,
               double score_from_s, double score_to_s, double huber) {
  Plan pl;
  pl.tr = &tr;
  const size_t N = tr.t_s.size();
  pl.nsub.assign(N, 1);
  for (size_t k = 0; k + 1 < N; ++k) {
    const double dt = tr.t_s[k + 1] - tr.t_s[k];
    const double dx = std::max(std::fabs(tr.x_m[k + 1] - tr.x_m[k]),
                               0.5 * (std::fabs(tr.v_mps[k]) + std::fabs(tr.v_mps[k + 1])) * dt);
    const int a = static_cast<int>(std::ceil(dt / h_max_s - 1e-9));
    const int b = static_cast<int>(std::ceil(dx / dx_max_m - 1e-9));
    pl.nsub[k] = std::max(1, std::max(a, b));
  }
  const double t0 = tr.t_s[0];
  auto index_at = [&](double t) {
    const auto it = std::lower_bound(tr.t_s.begin(), tr.t_s.end(), t0 + t - 1e-9);
    return static_cast<int>(it - tr.t_s.begin());
  };
  pl.warm_passes = warm_passes;
  pl.warm_end = std::min(index_at(warm_s), static_cast<int>(N) - 1);
  if (pl.warm_end <= 0) pl.warm_passes = 0;
  pl.score_begin = index_at(score_from_s);
  pl.score_end = std::min(static_cast<int>(N), std::max(pl.score_begin + 1, index_at(score_to_s)));
  double s2 = 0.0;
  for (int k = pl.score_begin; k < pl.score_end; ++k) s2 += tr.F_N[static_cast<size_t>(k)] * tr.F_N[static_cast<size_t>(k)];
  const int ns = pl.score_end - pl.score_begin;
  pl.inv_rmsF = 1.0 / std::sqrt(std::max(s2 / ns, 1e-12));
  pl.weight = 1.0 / std::sqrt(static_cast<double>(ns));
  pl.huber = huber;
  return pl;
}

namespace {

// sqrt(2*rho(e)) with the sign of e for the Huber function rho: a residual whose square is
// the robust loss, so the loss acts per sample although a whole file is one residual block
// (ceres' LossFunction acts on a block's squared norm). C1 at |e| = delta.
template <typename T>
T huber_residual(const T& e, double delta) {
  using std::abs;
  using std::sqrt;
  const T ae = abs(e);
  if (ae <= T(delta)) return e;
  const T r = sqrt(T(2.0 * delta) * ae - T(delta * delta));
  return e < T(0.0) ? -r : r;
}

template <typename T>
bool finite_value(const T& x) {
  using std::isfinite;
  return isfinite(x);
}

struct TraceCost {
  ModelKind kind;
  bool n_is_2;
  const Plan* pl;
  template <typename T>
  bool operator()(const T* p, T* r) const {
    const Phys<T> q = to_phys(kind, p);
    int j = 0;
    bool ok = true;
    simulate(kind, q, n_is_2, *pl, [&](int k, const T& F) {
      const T e = (F - T(pl->tr->F_N[static_cast<size_t>(k)])) * pl->inv_rmsF;
      r[j] = huber_residual(e, pl->huber) * pl->weight;
      if (!finite_value(r[j])) ok = false;
      ++j;
    });
    return ok;
  }
};

class Progress : public ceres::IterationCallback {
 public:
  Progress(std::string label, bool on) : label_(std::move(label)), on_(on) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (on_ && (s.iteration % 5 == 0))
      std::printf("    %s: iter %3d  cost %.6e  |step| %.2e  %.1f s\n", label_.c_str(), s.iteration,
                  s.cost, s.step_norm, s.cumulative_time_in_seconds);
    std::fflush(stdout);
    return ceres::SOLVER_CONTINUE;
  }

 private:
  std::string label_;
  bool on_;
};

}  // namespace

std::vector<double> predict(ModelKind kind, bool n_is_2, const Params& p, const Plan& pl) {
  std::vector<double> F;
  F.reserve(static_cast<size_t>(pl.score_end - pl.score_begin));
  const Phys<double> q = to_phys(kind, p.data());
  simulate(kind, q, n_is_2, pl, [&](int, double f) { F.push_back(f); });
  return F;
}

double nrmse(const Plan& pl, const std::vector<double>& Fm, double* rms_err, double* rms_meas) {
  double se = 0.0, sm = 0.0;
  for (int k = pl.score_begin; k < pl.score_end; ++k) {
    const double f = pl.tr->F_N[static_cast<size_t>(k)];
    const double e = Fm[static_cast<size_t>(k - pl.score_begin)] - f;
    se += e * e;
    sm += f * f;
  }
  const double n = pl.score_end - pl.score_begin;
  if (rms_err) *rms_err = std::sqrt(se / n);
  if (rms_meas) *rms_meas = std::sqrt(sm / n);
  return std::sqrt(se / std::max(sm, 1e-300));
}

FitResult fit(const FitSpec& spec, const Params& p0, const std::vector<Plan>& plans,
              bool want_covariance) {
  FitResult res;
  res.p = p0;
  const ParamInfo* pi = param_table(spec.kind);
  ceres::Problem::Options popt;
  ceres::Problem problem(popt);
  double* p = res.p.data();
  int nres = 0;
  for (const Plan& pl : plans) {
    const int m = pl.score_end - pl.score_begin;
    nres += m;
    auto* cf = new ceres::AutoDiffCostFunction<TraceCost, ceres::DYNAMIC, kNumParams>(
        new TraceCost{spec.kind, spec.n_is_2, &pl}, m);
    problem.AddResidualBlock(cf, nullptr, p);
  }
  res.num_residuals = nres;
  std::vector<int> fixed = spec.fixed;
  std::sort(fixed.begin(), fixed.end());
  fixed.erase(std::unique(fixed.begin(), fixed.end()), fixed.end());
  if (!fixed.empty()) problem.SetManifold(p, new ceres::SubsetManifold(kNumParams, fixed));
  for (int k = 0; k < kNumParams; ++k) {
    if (std::find(fixed.begin(), fixed.end(), k) != fixed.end()) continue;
    // start strictly inside the box
    res.p[static_cast<size_t>(k)] = std::min(std::max(res.p[static_cast<size_t>(k)], pi[k].lo), pi[k].hi);
    problem.SetParameterLowerBound(p, k, pi[k].lo);
    problem.SetParameterUpperBound(p, k, pi[k].hi);
  }
  ceres::Solver::Options opt;
  opt.linear_solver_type = ceres::DENSE_QR;
  opt.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  opt.max_num_iterations = spec.max_iterations;
  opt.function_tolerance = spec.function_tolerance;
  opt.parameter_tolerance = 1e-10;
  opt.gradient_tolerance = 1e-12;
  opt.num_threads = spec.threads;
  opt.logging_type = ceres::SILENT;
  opt.minimizer_progress_to_stdout = false;
  Progress cb(spec.label, spec.progress);
  opt.callbacks.push_back(&cb);
  ceres::Solver::Summary sum;
  ceres::Solve(opt, &problem, &sum);
  res.cost = sum.final_cost;
  res.iterations = static_cast<int>(sum.iterations.size()) - 1;
  res.usable = sum.IsSolutionUsable();
  res.message = sum.message;
  if (spec.progress)
    std::printf("    %s: done, %d iterations, cost %.6e (%s)\n", spec.label.c_str(), res.iterations,
                res.cost, ceres::TerminationTypeToString(sum.termination_type));

  if (want_covariance && res.usable) {
    const int nfree = kNumParams - static_cast<int>(fixed.size());
    res.sigma2 = 2.0 * res.cost / std::max(1, nres - nfree);
    // Residual autocorrelation: the errors are model error, correlated along the record, so
    // the white-residual covariance is inflated by tau = 1 + 2*sum_k rho_k (summed over lags
    // until rho first drops below 0.05), averaged over files weighted by their length.
    double tau_sum = 0.0, wsum = 0.0;
    for (const Plan& pl : plans) {
      const std::vector<double> F = predict(spec.kind, spec.n_is_2, res.p, pl);
      const size_t m = F.size();
      std::vector<double> e(m);
      double mean = 0.0;
      for (size_t j = 0; j < m; ++j) {
        e[j] = F[j] - pl.tr->F_N[static_cast<size_t>(pl.score_begin) + j];
        mean += e[j];
      }
      mean /= static_cast<double>(m);
      double c0 = 0.0;
      for (double& v : e) {
        v -= mean;
        c0 += v * v;
      }
      double tau = 1.0;
      for (size_t lag = 1; lag < m / 4 && c0 > 0.0; ++lag) {
        double c = 0.0;
        for (size_t j = 0; j + lag < m; ++j) c += e[j] * e[j + lag];
        const double rho = c / c0;
        if (rho < 0.05) break;
        tau += 2.0 * rho;
      }
      tau_sum += tau * static_cast<double>(m);
      wsum += static_cast<double>(m);
    }
    res.tau = tau_sum / std::max(wsum, 1.0);
    ceres::Covariance::Options copt;
    copt.algorithm_type = ceres::DENSE_SVD;
    copt.null_space_rank = -1;
    copt.min_reciprocal_condition_number = 1e-14;
    copt.num_threads = spec.threads;
    ceres::Covariance cov(copt);
    std::vector<std::pair<const double*, const double*>> blocks = {{p, p}};
    res.cov.assign(static_cast<size_t>(kNumParams * kNumParams), 0.0);
    if (cov.Compute(blocks, &problem) && cov.GetCovarianceBlock(p, p, res.cov.data())) {
      for (double& c : res.cov) c *= res.sigma2 * res.tau;
      res.cov_ok = true;
    }
  }
  return res;
}

}  // namespace mrobs_fit
