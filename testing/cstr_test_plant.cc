#include "testing/cstr_test_plant.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace fmpc::testing {
namespace {

constexpr double kC1 = 5.0e3;   // 1/s
constexpr double kCm1 = 1.0e6;  // 1/s
constexpr double kQ1 = 1.0e4;   // cal/mol
constexpr double kQm1 = 1.5e4;  // cal/mol
constexpr double kRg = 1.987;   // cal/(mol K)
constexpr double kHeat = 5.0;   // (−ΔH)/(ρ C_p), K L/mol
constexpr double kTau = 60.0;   // s
constexpr double kRi = 0.0;     // mol/L

}  // namespace

CstrTestPlant::CstrTestPlant(double a_i, int substeps) : a_i_(a_i), substeps_(substeps) {}

CstrState CstrTestPlant::Derivative(const CstrState& s, double t_i) const {
  const double k1 = kC1 * std::exp(-kQ1 / (kRg * s.t));
  const double km1 = kCm1 * std::exp(-kQm1 / (kRg * s.t));
  const double rate = k1 * s.a - km1 * s.r;
  return CstrState{(a_i_ - s.a) / kTau - rate, (kRi - s.r) / kTau + rate,
                   (t_i - s.t) / kTau + kHeat * rate};
}

double CstrTestPlant::Step(double t_i) {
  const double h = kTs / substeps_;
  auto axpy = [](const CstrState& x, double c, const CstrState& d) {
    return CstrState{x.a + c * d.a, x.r + c * d.r, x.t + c * d.t};
  };
  for (int i = 0; i < substeps_; ++i) {
    const CstrState& x = state_;
    const CstrState k1 = Derivative(x, t_i);
    const CstrState k2 = Derivative(axpy(x, 0.5 * h, k1), t_i);
    const CstrState k3 = Derivative(axpy(x, 0.5 * h, k2), t_i);
    const CstrState k4 = Derivative(axpy(x, h, k3), t_i);
    state_ = CstrState{x.a + h / 6.0 * (k1.a + 2 * k2.a + 2 * k3.a + k4.a),
                       x.r + h / 6.0 * (k1.r + 2 * k2.r + 2 * k3.r + k4.r),
                       x.t + h / 6.0 * (k1.t + 2 * k2.t + 2 * k3.t + k4.t)};
  }
  return state_.r;
}

void CstrTestPlant::SettleAt(double t_i) {
  // 100 samples = 1500 s = 25 residence times: transients decay below 1e-10.
  for (int i = 0; i < 100; ++i) Step(t_i);
}

std::vector<double> Aprbs(int length, const AprbsOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> level(options.lo, options.hi);
  std::uniform_int_distribution<int> hold(options.min_hold, options.max_hold);
  std::vector<double> u(static_cast<size_t>(std::max(length, 0)));
  double current = 0.5 * (options.lo + options.hi);
  double target = level(rng);
  int left = hold(rng);
  for (double& v : u) {
    if (left-- <= 0) {
      target = level(rng);
      left = hold(rng) - 1;
    }
    const double step = target - current;
    current +=
        options.max_rate > 0.0 ? std::clamp(step, -options.max_rate, options.max_rate) : step;
    v = current;
  }
  return u;
}

CstrRun SimulateCstr(const std::vector<double>& u, double a_i, double noise_fraction,
                     uint64_t noise_seed) {
  CstrRun run;
  const int t = static_cast<int>(u.size());
  run.y.resize(t, 1);
  run.u.resize(t, 1);
  if (t == 0) return run;
  CstrTestPlant plant(a_i);
  plant.SettleAt(u[0]);
  std::mt19937_64 rng(noise_seed);
  std::normal_distribution<double> noise(
      0.0, noise_fraction * (CstrTestPlant::kRHi - CstrTestPlant::kRLo));
  double y = plant.output();
  for (int k = 0; k < t; ++k) {
    run.y(k, 0) = y + (noise_fraction > 0.0 ? noise(rng) : 0.0);
    run.u(k, 0) = u[static_cast<size_t>(k)];
    y = plant.Step(u[static_cast<size_t>(k)]);
  }
  return run;
}

CstrRun ScaleCstrRun(const CstrRun& run) {
  CstrRun s;
  s.y = (run.y.array() - CstrTestPlant::kRLo) / (CstrTestPlant::kRHi - CstrTestPlant::kRLo);
  s.u = (run.u.array() - CstrTestPlant::kTiLo) / (CstrTestPlant::kTiHi - CstrTestPlant::kTiLo);
  return s;
}

}  // namespace fmpc::testing
