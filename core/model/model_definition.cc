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
  s = validation.Validate();
  if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat("validation.", s.message()));
  const bool context = predictor == PredictorKind::kContext;
  if (context != (chi.context_width > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "chi.context_width: ", context ? "the context predictor needs one > 0"
                                       : "applies to the context predictor only",
        ", got ", chi.context_width, " with predictor ", PredictorKindName(predictor)));
  }
  return absl::OkStatus();
}

}  // namespace fmpc
