#include "core/model/supported_predictor.h"

namespace fmpc {

absl::Status SupportedPredictor::Predict(const History& history, const Eigen::MatrixXd& plan,
                                         Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                         PredictionQuality* quality) const {
  Eigen::MatrixXd own;
  Eigen::MatrixXd* out = prediction != nullptr ? prediction : &own;
  absl::Status status = ForwardingPredictor::Predict(history, plan, out, jacobian, nullptr);
  if (!status.ok() || quality == nullptr) return status;
  support_->CoverageAlong(history, plan, *out, quality);
  return absl::OkStatus();
}

}  // namespace fmpc
