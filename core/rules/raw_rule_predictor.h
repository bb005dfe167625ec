// Multi-step prediction with the raw rule set R1 and its fmpc::Predictor (core/nmpc/predictor.h).
//
// Multi-step (docs/DESIGN.md §4): at step i the antecedent is built from the window
//   y_{k+i} … y_{k+i−n}: measured history where the index is ≤ k, earlier predictions beyond
//   u_{k+i} … u_{k+i−m}: the plan where the index is ≥ k, input history before
// then eq. 8–9 gives ŷ_{k+i+1}; the window shifts by one sample and the prediction is fed back.
//
// SimulateRawRules is the templated core (scaled units, T = double or a Jet); RawRulePredictor
// wraps it with the Predictor contract: engineering units outside, scaling inside, the Jacobian
// with respect to the plan from forward-mode Jets (exact wherever no trapezoid sits at a corner
// and, under TNorm::kMin, no two element memberships tie; the nearest-rule fallback of an
// extrapolated step is locally constant, so its rows are zero), and PredictionQuality filled from
// each step's coverage.
//
// Thread-safety: RawRulePredictor::Predict is const and safe to call concurrently; the rule set
// is shared and immutable.
#ifndef FMPC_CORE_RULES_RAW_RULE_PREDICTOR_H_
#define FMPC_CORE_RULES_RAW_RULE_PREDICTOR_H_

#include <Eigen/Core>
#include <vector>

#include "absl/status/status.h"
#include "core/nmpc/predictor.h"
#include "core/rules/raw_rule_set.h"

namespace fmpc {

// Scaled, column-major, oldest first:
//   y_hist  ny × (n+1)  columns y_{k−n} … y_k       (element [r + ny·col])
//   u_hist  nu × m      columns u_{k−m} … u_{k−1}
//   plan    nu × steps  columns u_k … u_{k+steps−1}
//   out     ny × steps  columns ŷ_{k+1} … ŷ_{k+steps}
// `infos` (steps entries) may be null. Sizes are the caller's responsibility (asserted).
template <typename T>
void SimulateRawRules(const RawRuleSet& rules, const T* y_hist, const T* u_hist, const T* plan,
                      int steps, T* out, FuzzyStepInfo* infos,
                      RuleSearch search = RuleSearch::kIndex) {
  const ModelSpec& spec = rules.spec();
  const int ny = spec.ny(), nu = spec.nu();
  const int n = spec.output_order, m = spec.input_order;
  std::vector<T> z(static_cast<size_t>(spec.antecedent_dim()));
  for (int i = 0; i < steps; ++i) {
    for (int l = 0; l <= n; ++l) {
      const int t = i - l;  // y_{k+t}
      for (int c = 0; c < ny; ++c) {
        z[static_cast<size_t>(spec.OutputIndex(l, c))] =
            t <= 0 ? y_hist[ny * (n + t) + c] : out[ny * (t - 1) + c];
      }
    }
    for (int l = 0; l <= m; ++l) {
      const int t = i - l;  // u_{k+t}
      for (int c = 0; c < nu; ++c) {
        z[static_cast<size_t>(spec.InputIndex(l, c))] =
            t >= 0 ? plan[nu * t + c] : u_hist[nu * (m + t) + c];
      }
    }
    const FuzzyStepInfo info = rules.PredictStep(z.data(), out + ny * i, search);
    if (infos != nullptr) infos[i] = info;
  }
}

class RawRulePredictor : public Predictor {
 public:
  struct Options {
    RuleSearch search = RuleSearch::kIndex;
    int max_steps = 1000;  // longest plan accepted
  };

  // `rules` must be non-empty (a default-constructed set makes every Predict fail with
  // FAILED_PRECONDITION).
  explicit RawRulePredictor(RawRuleSet rules) : RawRulePredictor(std::move(rules), Options()) {}
  RawRulePredictor(RawRuleSet rules, Options options)
      : rules_(std::move(rules)), options_(options) {}

  int ny() const override { return rules_.spec().ny(); }
  int nu() const override { return rules_.spec().nu(); }
  int output_order() const override { return rules_.spec().output_order; }
  int input_order() const override { return rules_.spec().input_order; }

  // See predictor.h. Errors: INVALID_ARGUMENT naming the argument ("history.y: must be 1 × 4,
  // got 1 × 3", "plan(0, 2): must be finite, got nan", "plan: needs 1 to 1000 columns, got 0");
  // FAILED_PRECONDITION for an empty rule set.
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override;

  const RawRuleSet& rules() const { return rules_; }

 private:
  RawRuleSet rules_;
  Options options_;
};

}  // namespace fmpc

#endif  // FMPC_CORE_RULES_RAW_RULE_PREDICTOR_H_
