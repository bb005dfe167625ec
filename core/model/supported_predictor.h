// A predictor whose coverage comes from the data it was fitted on, held by another model: the
// ARX baseline has no notion of where its data lie (its coverage would always be 1), so when it
// is served its coverage is the data density of the local model network fitted on the same rows
// (local_model_network.h), along the ARX's own predicted trajectory. Predictions and Jacobians
// are the inner predictor's, unchanged.
//
// Thread-safety: immutable; Predict may be called from several threads.
#ifndef FMPC_CORE_MODEL_SUPPORTED_PREDICTOR_H_
#define FMPC_CORE_MODEL_SUPPORTED_PREDICTOR_H_

#include <memory>
#include <utility>

#include "core/model/local_model_network.h"
#include "core/nmpc/predictor.h"

namespace fmpc {

class SupportedPredictor final : public ForwardingPredictor {
 public:
  // `support` must have the inner predictor's tags (the same spec).
  SupportedPredictor(std::shared_ptr<const Predictor> inner,
                     std::shared_ptr<const LocalModelNetwork> support)
      : ForwardingPredictor(inner.get()), inner_(std::move(inner)), support_(std::move(support)) {}

  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override;

 private:
  std::shared_ptr<const Predictor> inner_;  // owned here, forwarded to by the base
  std::shared_ptr<const LocalModelNetwork> support_;
};

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_SUPPORTED_PREDICTOR_H_
