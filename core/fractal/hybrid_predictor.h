// The hybrid predictor (docs/DESIGN.md §4, the variants of χ): the raw rule set R1 and the
// fractal set S blended step by step by R1's coverage,
//   ŷ_{k+i} = w_i ŷ^{R1}_{k+i} + (1 − w_i) ŷ^{S}_{k+i},   w_i = coverage of R1 at step i.
// R1 knows the operating level but not the disturbance; S is disturbance-invariant but blind
// to the level: where R1's rules cover the window it is trusted, elsewhere S answers.
// Jacobian: w_i is held constant (the coverage's own derivative is ignored), so it is exact
// where R1's coverage is flat (0 or 1, or clipped) and an approximation elsewhere.
// Caveat measured on the CSTR (docs/MODEL.md): after a disturbance R1 often still covers the
// window (the levels look familiar) while predicting wrongly, so the hybrid inherits R1's bias
// off design; use it where disturbances are small and S where they are not.
//
// Thread-safety: Predict is const and safe to call concurrently if both parts are.
#ifndef FMPC_CORE_FRACTAL_HYBRID_PREDICTOR_H_
#define FMPC_CORE_FRACTAL_HYBRID_PREDICTOR_H_

#include <memory>

#include "absl/status/statusor.h"
#include "core/nmpc/predictor.h"

namespace fmpc {

class HybridRulePredictor : public Predictor {
 public:
  // INVALID_ARGUMENT if either is null or their ny, nu, n or m differ.
  static absl::StatusOr<std::unique_ptr<HybridRulePredictor>> Create(
      std::shared_ptr<const Predictor> raw, std::shared_ptr<const Predictor> fractal);

  int ny() const override { return raw_->ny(); }
  int nu() const override { return raw_->nu(); }
  int output_order() const override { return raw_->output_order(); }
  int input_order() const override { return raw_->input_order(); }

  // Errors: those of the two parts. quality->coverage is the blend of the parts' coverages;
  // a step counts as extrapolated when both parts extrapolated it.
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override;

 private:
  HybridRulePredictor(std::shared_ptr<const Predictor> raw,
                      std::shared_ptr<const Predictor> fractal)
      : raw_(std::move(raw)), fractal_(std::move(fractal)) {}
  std::shared_ptr<const Predictor> raw_, fractal_;
};

}  // namespace fmpc

#endif  // FMPC_CORE_FRACTAL_HYBRID_PREDICTOR_H_
