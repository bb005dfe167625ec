#include "core/model/model_definition.h"

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {

const char* PredictorKindName(PredictorKind kind) {
  switch (kind) {
    case PredictorKind::kAverage:
      return "average";
    case PredictorKind::kLocalLinear:
      return "local_linear";
    case PredictorKind::kContext:
      return "context";
    case PredictorKind::kHybrid:
      return "hybrid";
    case PredictorKind::kRaw:
      return "raw";
    case PredictorKind::kArx:
      return "arx";
    case PredictorKind::kScheduledLinear:
      return "scheduled_linear";
    case PredictorKind::kLocalModelNetwork:
      return "local_model_network";
    case PredictorKind::kAuto:
      return "auto";
  }
  return "unknown";
}

absl::Status ModelDefinition::Validate() const {
  FMPC_RETURN_IF_ERROR(spec.Validate());
  if (max_hold_us <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("max_hold_us: must be > 0, got ", max_hold_us));
  }
  absl::Status s = reduction.Validate();
  if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat("reduction.", s.message()));
  s = chi.Validate();
  if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat("chi.", s.message()));
  s = lmn.Validate();
  if (!s.ok()) return s;
  s = validation.Validate();
  if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat("validation.", s.message()));
  if (max_horizon < 1 || max_horizon > kMaxPlanSteps) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_horizon: must be in [1, ", kMaxPlanSteps, "], got ", max_horizon));
  }
  const bool context = predictor == PredictorKind::kContext;
  const bool scheduled = predictor == PredictorKind::kScheduledLinear;
  if (context && !(chi.context_width > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "chi.context_width: the context predictor needs one > 0, got ", chi.context_width));
  }
  if (!context && !scheduled && (chi.context_width > 0.0 || chi.context_filter > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(chi.context_width > 0.0 ? "chi.context_width" : "chi.context_filter",
                     ": applies to the context and scheduled_linear predictors only, not ",
                     PredictorKindName(predictor)));
  }
  const bool local_fit =
      predictor == PredictorKind::kLocalLinear || context || predictor == PredictorKind::kHybrid;
  if (!local_fit && chi.neighbors != 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "chi.neighbors: applies to the local_linear, context and hybrid predictors only, not ",
        PredictorKindName(predictor)));
  }
  if (!local_fit && chi.bandwidth != 0.0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "chi.bandwidth: applies to the local_linear, context and hybrid predictors only, not ",
        PredictorKindName(predictor)));
  }
  if (!local_fit && !scheduled && chi.increment_noise != 0.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("chi.increment_noise: applies to the predictors that fit χ locally, not ",
                     PredictorKindName(predictor)));
  }
  return absl::OkStatus();
}

}  // namespace fmpc
