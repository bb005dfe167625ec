#include "core/rules/raw_rule_predictor.h"

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/autodiff/jet.h"
#include "core/base/status_macros.h"
#include "core/timeseries/scaling.h"

namespace fmpc {
namespace {

// Runs the scaled simulation on jets of type J (one variable per plan element) and writes the
// engineering-unit prediction and Jacobian.
template <typename J>
void PredictWithJacobian(const RawRuleSet& rules, const std::vector<double>& yh,
                         const std::vector<double>& uh, const std::vector<double>& plan_scaled,
                         int steps, RuleSearch search, Eigen::MatrixXd* prediction,
                         Eigen::MatrixXd* jacobian, std::vector<FuzzyStepInfo>* infos) {
  const ModelSpec& spec = rules.spec();
  const int ny = spec.ny(), nu = spec.nu();
  const int nvar = nu * steps;
  std::vector<J> yj(yh.begin(), yh.end()), uj(uh.begin(), uh.end());
  std::vector<J> pj(static_cast<size_t>(nvar));
  for (int k = 0; k < nvar; ++k) {
    pj[static_cast<size_t>(k)] = J::Variable(plan_scaled[static_cast<size_t>(k)], k, nvar);
  }
  std::vector<J> out(static_cast<size_t>(ny) * steps);
  SimulateRawRules(rules, yj.data(), uj.data(), pj.data(), steps, out.data(), infos->data(),
                   search);
  jacobian->setZero(Eigen::Index{ny} * steps, nvar);
  for (int i = 0; i < steps; ++i) {
    for (int r = 0; r < ny; ++r) {
      const J& o = out[static_cast<size_t>(ny) * i + r];
      const EngineeringRange& yr = spec.output_ranges[static_cast<size_t>(r)];
      (*prediction)(r, i) = Unscale(o.a, yr);
      if (o.v.size() == 0) continue;  // a constant: extrapolated or independent of the plan
      for (int k = 0; k < nvar; ++k) {
        const EngineeringRange& ur = spec.input_ranges[static_cast<size_t>(k % nu)];
        (*jacobian)(ny * i + r, k) = o.v[k] * yr.span() / ur.span();
      }
    }
  }
}

}  // namespace

absl::Status RawRulePredictor::Predict(const History& history, const Eigen::MatrixXd& plan,
                                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                       PredictionQuality* quality) const {
  if (rules_.size() == 0) return absl::FailedPreconditionError("rules: the rule set is empty");
  if (prediction == nullptr) return absl::InvalidArgumentError("prediction: must not be null");
  const ModelSpec& spec = rules_.spec();
  const int ny = spec.ny(), nu = spec.nu();
  FMPC_RETURN_IF_ERROR(CheckPredictorArguments(*this, history, plan, options_.max_steps));
  const int steps = static_cast<int>(plan.cols());

  // Scaled, column-major copies (the layout SimulateRawRules expects).
  const Eigen::MatrixXd ys = ScaleRows(history.y, spec.output_ranges);
  const Eigen::MatrixXd us = ScaleRows(history.u, spec.input_ranges);
  const Eigen::MatrixXd ps = ScaleRows(plan, spec.input_ranges);
  const std::vector<double> yh(ys.data(), ys.data() + ys.size());
  const std::vector<double> uh(us.data(), us.data() + us.size());
  const std::vector<double> pv(ps.data(), ps.data() + ps.size());

  std::vector<FuzzyStepInfo> infos(static_cast<size_t>(steps));
  prediction->resize(ny, steps);
  if (jacobian != nullptr) {
    // Up to 64 plan elements the gradients live on the stack.
    if (nu * steps <= 64) {
      PredictWithJacobian<SmallJet>(rules_, yh, uh, pv, steps, options_.search, prediction,
                                    jacobian, &infos);
    } else {
      PredictWithJacobian<Jet<>>(rules_, yh, uh, pv, steps, options_.search, prediction, jacobian,
                                 &infos);
    }
  } else {
    std::vector<double> out(static_cast<size_t>(ny) * steps);
    SimulateRawRules(rules_, yh.data(), uh.data(), pv.data(), steps, out.data(), infos.data(),
                     options_.search);
    for (int i = 0; i < steps; ++i) {
      for (int r = 0; r < ny; ++r) {
        (*prediction)(r, i) = Unscale(out[static_cast<size_t>(ny) * i + r],
                                      spec.output_ranges[static_cast<size_t>(r)]);
      }
    }
  }
  if (quality != nullptr) {
    quality->coverage.resize(steps);
    quality->extrapolated_steps = 0;
    for (int i = 0; i < steps; ++i) {
      quality->coverage[i] = infos[static_cast<size_t>(i)].coverage;
      if (infos[static_cast<size_t>(i)].extrapolated) ++quality->extrapolated_steps;
    }
  }
  return absl::OkStatus();
}

}  // namespace fmpc
