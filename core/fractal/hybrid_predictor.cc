#include "core/fractal/hybrid_predictor.h"

#include <algorithm>
#include <utility>

#include "core/base/status_macros.h"

namespace fmpc {

absl::StatusOr<std::unique_ptr<HybridRulePredictor>> HybridRulePredictor::Create(
    std::shared_ptr<const Predictor> raw, std::shared_ptr<const Predictor> fractal) {
  if (raw == nullptr) return absl::InvalidArgumentError("raw: must not be null");
  if (fractal == nullptr) return absl::InvalidArgumentError("fractal: must not be null");
  if (raw->ny() != fractal->ny() || raw->nu() != fractal->nu() ||
      raw->output_order() != fractal->output_order() ||
      raw->input_order() != fractal->input_order()) {
    return absl::InvalidArgumentError(
        "fractal: ny, nu, output_order and input_order must equal the raw predictor's");
  }
  return std::unique_ptr<HybridRulePredictor>(
      new HybridRulePredictor(std::move(raw), std::move(fractal)));
}

absl::Status HybridRulePredictor::Predict(const History& history, const Eigen::MatrixXd& plan,
                                          Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                          PredictionQuality* quality) const {
  if (prediction == nullptr) return absl::InvalidArgumentError("prediction: must not be null");
  Eigen::MatrixXd p_raw, p_fr, j_raw, j_fr;
  PredictionQuality q_raw, q_fr;
  Eigen::MatrixXd* jr = jacobian != nullptr ? &j_raw : nullptr;
  Eigen::MatrixXd* jf = jacobian != nullptr ? &j_fr : nullptr;
  FMPC_RETURN_IF_ERROR(raw_->Predict(history, plan, &p_raw, jr, &q_raw));
  FMPC_RETURN_IF_ERROR(fractal_->Predict(history, plan, &p_fr, jf, &q_fr));
  const int steps = static_cast<int>(plan.cols()), ny_ = ny();
  prediction->resize(ny_, steps);
  if (jacobian != nullptr) jacobian->resize(j_raw.rows(), j_raw.cols());
  if (quality != nullptr) {
    quality->coverage.resize(steps);
    quality->extrapolated_steps = 0;
  }
  for (int i = 0; i < steps; ++i) {
    const double w = std::clamp(q_raw.coverage.size() > i ? q_raw.coverage[i] : 0.0, 0.0, 1.0);
    prediction->col(i) = w * p_raw.col(i) + (1.0 - w) * p_fr.col(i);
    if (jacobian != nullptr) {
      jacobian->middleRows(Eigen::Index{ny_} * i, ny_) =
          w * j_raw.middleRows(Eigen::Index{ny_} * i, ny_) +
          (1.0 - w) * j_fr.middleRows(Eigen::Index{ny_} * i, ny_);
    }
    if (quality != nullptr) {
      const double cf = q_fr.coverage.size() > i ? q_fr.coverage[i] : 0.0;
      quality->coverage[i] = w * w + (1.0 - w) * cf;
      if (w == 0.0 && cf == 0.0) ++quality->extrapolated_steps;
    }
  }
  return absl::OkStatus();
}

}  // namespace fmpc
