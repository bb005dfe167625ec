#include "client/model_spec_file.h"

#include <google/protobuf/util/json_util.h>
#include <toml++/toml.h>

#include <fstream>
#include <sstream>
#include <string_view>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace fmpc {

absl::StatusOr<fmpc::v1::ModelSpec> ParseModelSpec(absl::string_view text, bool is_toml,
                                                   absl::string_view source) {
  std::string json(text);
  if (is_toml) {
    try {
      toml::table table = toml::parse(std::string_view(text.data(), text.size()),
                                      std::string_view(source.data(), source.size()));
      std::ostringstream out;
      out << toml::json_formatter{table};
      json = out.str();
    } catch (const toml::parse_error& e) {
      return absl::InvalidArgumentError(
          absl::StrCat(source, ":", e.source().begin.line, ": ", std::string(e.description())));
    }
  }
  fmpc::v1::ModelSpec spec;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &spec, options);
  if (!status.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": ", std::string(status.message().data(), status.message().size())));
  }
  return spec;
}

absl::StatusOr<fmpc::v1::ModelSpec> LoadModelSpecFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("--spec: cannot read '", path, "'"));
  std::stringstream buffer;
  buffer << in.rdbuf();
  return ParseModelSpec(buffer.str(), absl::EndsWith(path, ".toml"), path);
}

absl::StatusOr<fmpc::v1::TagSpec> ParseTagFlag(absl::string_view text, absl::string_view flag) {
  std::vector<std::string> parts = absl::StrSplit(text, ':');
  fmpc::v1::TagSpec tag;
  double lo = 0.0;
  double hi = 0.0;
  if (parts.size() < 3 || parts.size() > 4 || parts[0].empty() ||
      !absl::SimpleAtod(parts[1], &lo) || !absl::SimpleAtod(parts[2], &hi)) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, ": expected TAG:LO:HI[:UNIT], got '", text, "'"));
  }
  tag.set_tag(parts[0]);
  tag.set_range_lo(lo);
  tag.set_range_hi(hi);
  if (parts.size() == 4) tag.set_unit(parts[3]);
  return tag;
}

}  // namespace fmpc
