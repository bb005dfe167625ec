#include "core/pid/tuner.h"

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {

namespace {

// Log-space parametrization of the loops: [ln|Kc|, ln τI, (ln τD)] per loop.
class Packing {
 public:
  explicit Packing(const std::vector<PidTuning>& initial) : initial_(initial) {}
  Eigen::VectorXd Pack(const std::vector<PidTuning>& t) const {
    std::vector<double> v;
    for (const PidTuning& p : t) {
      v.push_back(std::log(std::abs(p.kc)));
      v.push_back(std::log(p.tau_i));
      if (!p.is_pi()) v.push_back(std::log(p.tau_d));
    }
    return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<int>(v.size()));
  }
  std::vector<PidTuning> Unpack(const Eigen::VectorXd& v) const {
    std::vector<PidTuning> t = initial_;
    int k = 0;
    for (PidTuning& p : t) {
      p.kc = std::copysign(std::exp(v[k++]), p.kc);
      p.tau_i = std::exp(v[k++]);
      if (!p.is_pi()) p.tau_d = std::exp(v[k++]);
    }
    return t;
  }

 private:
  std::vector<PidTuning> initial_;
};

}  // namespace

absl::Status TunerOptions::Validate() const {
  if (max_evaluations < 1) return absl::InvalidArgumentError("max_evaluations: must be >= 1");
  if (!(initial_log_step > 0.0)) return absl::InvalidArgumentError("initial_log_step: must be > 0");
  if (!(cost_tolerance > 0.0)) return absl::InvalidArgumentError("cost_tolerance: must be > 0");
  if (!(parameter_tolerance > 0.0)) {
    return absl::InvalidArgumentError("parameter_tolerance: must be > 0");
  }
  return absl::OkStatus();
}

namespace {

// One Nelder–Mead step on the simplex: reflect the worst vertex through the others' centroid,
// then expand, accept, contract or shrink towards the best (indices of the ranked vertices).
template <typename Eval>
void NelderMeadStep(std::vector<Eigen::VectorXd>& simplex, std::vector<double>& f, int best,
                    int second, int worst, Eval& eval) {
  const int n = static_cast<int>(simplex.size()) - 1;
  Eigen::VectorXd centroid = Eigen::VectorXd::Zero(n);
  for (int i = 0; i <= n; ++i) {
    if (i != worst) centroid += simplex[i];
  }
  centroid /= n;
  const Eigen::VectorXd xr = centroid + (centroid - simplex[worst]);
  const double fr = eval(xr);
  if (fr < f[best]) {
    const Eigen::VectorXd xe = centroid + 2.0 * (centroid - simplex[worst]);
    const double fe = eval(xe);
    if (fe < fr) {
      simplex[worst] = xe, f[worst] = fe;
    } else {
      simplex[worst] = xr, f[worst] = fr;
    }
  } else if (fr < f[second]) {
    simplex[worst] = xr, f[worst] = fr;
  } else {
    const bool outside = fr < f[worst];
    const Eigen::VectorXd xc = outside
                                   ? Eigen::VectorXd(centroid + 0.5 * (xr - centroid))
                                   : Eigen::VectorXd(centroid + 0.5 * (simplex[worst] - centroid));
    const double fc = eval(xc);
    if (fc < std::min(fr, f[worst])) {
      simplex[worst] = xc, f[worst] = fc;
    } else {
      for (int i = 0; i <= n; ++i) {
        if (i == best) continue;
        simplex[i] = simplex[best] + 0.5 * (simplex[i] - simplex[best]);
        f[i] = eval(simplex[i]);
      }
    }
  }
}

// The tuner's inputs: every initial tuning valid, with a non-zero gain.
absl::Status CheckTunerInputs(const std::vector<PidTuning>& initial, const LoopCost& cost) {
  if (initial.empty()) return absl::InvalidArgumentError("initial: need at least one loop");
  if (!cost) return absl::InvalidArgumentError("cost: must be callable");
  for (size_t i = 0; i < initial.size(); ++i) {
    FMPC_RETURN_IF_ERROR(initial[i].Validate());
    if (initial[i].kc == 0.0) {
      return absl::InvalidArgumentError(absl::StrCat("initial[", i, "].kc: must be non-zero"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<TunerSummary> TuneLoops(const std::vector<PidTuning>& initial, const LoopCost& cost,
                                       const TunerOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  FMPC_RETURN_IF_ERROR(CheckTunerInputs(initial, cost));
  const auto start = std::chrono::steady_clock::now();
  TunerSummary s;
  const Packing packing(initial);
  auto eval = [&](const Eigen::VectorXd& v) {
    ++s.evaluations;
    absl::StatusOr<double> c = cost(packing.Unpack(v));
    return c.ok() && std::isfinite(*c) ? *c : HUGE_VAL;
  };
  const Eigen::VectorXd x0 = packing.Pack(initial);
  const int n = static_cast<int>(x0.size());
  std::vector<Eigen::VectorXd> simplex(n + 1, x0);
  std::vector<double> f(n + 1);
  f[0] = eval(x0);
  s.initial_cost = f[0];
  s.best = initial;
  s.best_cost = f[0];
  if (!std::isfinite(f[0])) {
    s.termination = TunerSummary::Termination::kFailed;
    s.message = "the initial tuning has an infinite cost (unstable or failed run)";
    return s;
  }
  for (int i = 0; i < n; ++i) {
    simplex[i + 1][i] += options.initial_log_step;
    f[i + 1] = eval(simplex[i + 1]);
  }
  s.termination = TunerSummary::Termination::kEvaluationLimit;
  std::vector<int> order(n + 1);
  while (s.evaluations < options.max_evaluations) {
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return f[a] < f[b]; });
    const int best = order[0], worst = order[n], second = order[n - 1];
    double spread = 0.0;
    for (int i = 0; i <= n; ++i) {
      spread = std::max(spread, (simplex[i] - simplex[best]).cwiseAbs().maxCoeff());
    }
    if (std::isfinite(f[worst]) &&
        f[worst] - f[best] <= options.cost_tolerance * std::max(std::abs(f[best]), 1e-300) &&
        spread <= options.parameter_tolerance) {
      s.termination = TunerSummary::Termination::kConverged;
      break;
    }
    NelderMeadStep(simplex, f, best, second, worst, eval);
  }
  const int best = static_cast<int>(std::min_element(f.begin(), f.end()) - f.begin());
  if (f[best] < s.best_cost) {
    s.best_cost = f[best];
    s.best = packing.Unpack(simplex[best]);
  }
  s.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  s.message = absl::StrCat(
      s.termination == TunerSummary::Termination::kConverged ? "converged"
                                                             : "evaluation limit reached",
      ": cost ", s.initial_cost, " -> ", s.best_cost, " in ", s.evaluations, " evaluations");
  return s;
}

}  // namespace fmpc
