// Simulation-error least-squares fit of the damper models with ceres-solver.
#pragma once

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "models.hpp"

namespace mrobs_fit {

using Params = std::array<double, kNumParams>;

struct FitSpec {
  std::string label;             // progress prefix, e.g. "bouc-wen linear"
  ModelKind kind = ModelKind::BoucWen;
  bool n_is_2 = true;            // use the exact n = 2 form of (2) (n held at 2)
  std::vector<int> fixed;        // internal indices held constant
  int max_iterations = 100;
  double function_tolerance = 1e-9;  // ceres: stop when |d cost|/cost < this
  int threads = 2;
  bool progress = true;
};

struct FitResult {
  Params p{};
  double cost = 0.0;             // ceres cost (0.5 * sum r^2) at the optimum
  int iterations = 0;
  bool usable = false;           // ceres reported a usable solution
  std::string message;
  // Covariance of the internal parameters (row-major, kNumParams^2), already scaled by the
  // residual variance and the autocorrelation inflation factor tau.
  std::vector<double> cov;
  bool cov_ok = false;
  double sigma2 = 0.0;           // residual variance of the weighted residuals
  double tau = 1.0;              // autocorrelation inflation (1 + 2*sum rho_k)
  int num_residuals = 0;
};

FitResult fit(const FitSpec& spec, const Params& p0, const std::vector<Plan>& plans,
              bool want_covariance);

// Simulated force over the scored samples of a plan (double precision), and NRMSE.
std::vector<double> predict(ModelKind kind, bool n_is_2, const Params& p, const Plan& pl);
double nrmse(const Plan& pl, const std::vector<double>& Fm, double* rms_err = nullptr,
             double* rms_meas = nullptr);

}  // namespace mrobs_fit
