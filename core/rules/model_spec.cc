#include "core/rules/model_spec.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {
namespace {

absl::Status CheckTags(const char* tags_field, const char* ranges_field,
                       const std::vector<std::string>& tags,
                       const std::vector<EngineeringRange>& ranges, bool required,
                       std::set<std::string>* seen) {
  if (required && tags.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(tags_field, ": must not be empty"));
  }
  if (tags.size() > static_cast<size_t>(ModelSpec::kMaxTags)) {
    return absl::InvalidArgumentError(
        absl::StrCat(tags_field, ": at most ", ModelSpec::kMaxTags, " tags, got ", tags.size()));
  }
  if (ranges.size() != tags.size()) {
    return absl::InvalidArgumentError(absl::StrCat(ranges_field, ": must have one range per tag (",
                                                   tags.size(), "), got ", ranges.size()));
  }
  for (size_t i = 0; i < tags.size(); ++i) {
    if (tags[i].empty()) {
      return absl::InvalidArgumentError(absl::StrCat(tags_field, "[", i, "]: must not be empty"));
    }
    if (!seen->insert(tags[i]).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(tags_field, "[", i, "]: duplicate tag \"", tags[i], "\""));
    }
    absl::Status s = ValidateRange(tags[i], ranges[i]);
    if (!s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(ranges_field, "[", i, "] ", s.message()));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status RuleOptions::Validate() const {
  if (quantization_step.has_value() &&
      !(std::isfinite(*quantization_step) && *quantization_step > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "rules.quantization_step: must be finite and > 0 when set, got ", *quantization_step));
  }
  if (!(std::isfinite(alpha) && alpha >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("rules.alpha: must be finite and ≥ 0, got ", alpha));
  }
  if (beta.has_value() && !(std::isfinite(*beta) && *beta >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("rules.beta: must be finite and ≥ 0 when set, got ", *beta));
  }
  if (beta.has_value() && alpha + *beta <= 0.0) {
    return absl::InvalidArgumentError(
        "rules.beta: alpha + beta must be > 0, or no rule can ever fire");
  }
  if (t_norm != TNorm::kMin && t_norm != TNorm::kProduct && t_norm != TNorm::kSoftMin) {
    return absl::InvalidArgumentError(absl::StrCat(
        "rules.t_norm: must be kMin, kProduct or kSoftMin, got ", static_cast<int>(t_norm)));
  }
  if (!(std::isfinite(softmin_sharpness) && softmin_sharpness > 0.0 &&
        softmin_sharpness <= 1000.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("rules.softmin_sharpness: must be in (0, 1000], got ", softmin_sharpness));
  }
  return absl::OkStatus();
}

absl::Status ModelSpec::Validate() const {
  std::set<std::string> seen;
  FMPC_RETURN_IF_ERROR(
      CheckTags("output_tags", "output_ranges", output_tags, output_ranges, true, &seen));
  FMPC_RETURN_IF_ERROR(
      CheckTags("input_tags", "input_ranges", input_tags, input_ranges, true, &seen));
  FMPC_RETURN_IF_ERROR(CheckTags("disturbance_tags", "disturbance_ranges", disturbance_tags,
                                 disturbance_ranges, false, &seen));
  if (ts_us <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("ts_us: must be > 0, got ", ts_us));
  }
  if (output_order < 0 || output_order > kMaxOrder) {
    return absl::InvalidArgumentError(
        absl::StrCat("output_order: must be in [0, ", kMaxOrder, "], got ", output_order));
  }
  if (input_order < 0 || input_order > kMaxOrder) {
    return absl::InvalidArgumentError(
        absl::StrCat("input_order: must be in [0, ", kMaxOrder, "], got ", input_order));
  }
  return rules.Validate();
}

std::vector<std::string> ModelSpec::AllTags() const {
  std::vector<std::string> all = output_tags;
  all.insert(all.end(), input_tags.begin(), input_tags.end());
  all.insert(all.end(), disturbance_tags.begin(), disturbance_tags.end());
  return all;
}

std::vector<EngineeringRange> ModelSpec::AllRanges() const {
  std::vector<EngineeringRange> all = output_ranges;
  all.insert(all.end(), input_ranges.begin(), input_ranges.end());
  all.insert(all.end(), disturbance_ranges.begin(), disturbance_ranges.end());
  return all;
}

}  // namespace fmpc
