#include "storage/rule_set_repository.h"

#include "absl/strings/str_cat.h"
#include "storage/sample_store.h"

namespace fmpc {

absl::Status ValidateModelName(std::string_view name, std::string_view field) {
  if (name.empty() || name.size() > kMaxModelNameBytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        std::string(field), ": must be 1..", kMaxModelNameBytes, " bytes, got ", name.size()));
  }
  for (char c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '.' || c == '-';
    if (!ok) {
      return absl::InvalidArgumentError(absl::StrCat(
          std::string(field), ": must use only [A-Za-z0-9_.-], got '", std::string(name), "'"));
    }
  }
  return absl::OkStatus();
}

RuleSetInfo InfoOfNewRuleSet(std::string_view model, const NewRuleSet& set, int64_t created_us) {
  RuleSetInfo info;
  info.model = std::string(model);
  info.created_us = created_us;
  info.mode = set.mode;
  info.from_us = set.from_us;
  info.to_us = set.to_us;
  info.stats = set.stats;
  info.r_blob_bytes = static_cast<int64_t>(set.r_blob.size());
  info.s_blob_bytes = static_cast<int64_t>(set.s_blob.size());
  info.validation = set.validation;
  return info;
}

absl::Status ValidateNewModel(std::string_view name, const std::vector<TagUnit>& tags) {
  if (absl::Status s = ValidateModelName(name); !s.ok()) return s;
  for (size_t i = 0; i < tags.size(); ++i) {
    if (absl::Status s = ValidateTag(tags[i].tag); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("tags[", i, "].", s.message()));
    }
  }
  return absl::OkStatus();
}

}  // namespace fmpc
