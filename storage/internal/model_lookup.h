// A model's row as the writer sees it, shared by the rule-set and the move-audit halves of
// SqliteStore.
#ifndef FMPC_STORAGE_INTERNAL_MODEL_LOOKUP_H_
#define FMPC_STORAGE_INTERNAL_MODEL_LOOKUP_H_

#include <cstdint>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "storage/internal/writer.h"

namespace fmpc::internal {

struct ModelKey {
  int64_t id = 0;
  int64_t active_version = 0;
};

// NOT_FOUND "model: no model named 'NAME'".
absl::Status NoSuchModel(std::string_view name);

// Writer thread: the model's id and active version, or NoSuchModel.
absl::StatusOr<ModelKey> FindModel(WriteContext& ctx, std::string_view name);

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_INTERNAL_MODEL_LOOKUP_H_
