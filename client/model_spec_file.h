// Model specs for `fmpc model create`: a TOML or JSON file (chosen by extension: .toml, else
// JSON) whose keys are the fmpc.v1.ModelSpec field names (proto3 JSON mapping; enums by name,
// e.g. mode = "SIMILARITY_MODE_JOINT"). TOML is converted to JSON and parsed by protobuf, so
// both accept exactly the same fields; unknown keys are errors naming the key.
// Example: deploy/models/cstr.toml (the quick start's CSTR model); docs/API.md explains the keys.
#ifndef FMPC_CLIENT_MODEL_SPEC_FILE_H_
#define FMPC_CLIENT_MODEL_SPEC_FILE_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "fmpc/v1/models.pb.h"

namespace fmpc {

// `text` is TOML when `is_toml`, else JSON. INVALID_ARGUMENT with the parser's message.
absl::StatusOr<fmpc::v1::ModelSpec> ParseModelSpec(absl::string_view text, bool is_toml,
                                                   absl::string_view source);
absl::StatusOr<fmpc::v1::ModelSpec> LoadModelSpecFile(const std::string& path);

// "TAG:LO:HI[:UNIT]" → TagSpec (the --output / --input flags). INVALID_ARGUMENT naming `flag`.
absl::StatusOr<fmpc::v1::TagSpec> ParseTagFlag(absl::string_view text, absl::string_view flag);

}  // namespace fmpc

#endif  // FMPC_CLIENT_MODEL_SPEC_FILE_H_
