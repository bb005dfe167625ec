#include "client/cli/cli.h"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/timestamp.h"
#include "core/base/status_macros.h"
#include "proto/proto_json.h"

namespace fmpc::cli {

void PrintJson(const google::protobuf::Message& message) {
  std::cout << ToProtoJson(message, JsonLayout::kIndented);
}

std::string Num(double v) { return absl::StrFormat("%.6g", v); }
std::string Time(int64_t us) { return us == 0 ? "-" : FormatTimestampUs(us); }

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "fmpc: %s: %s\n", absl::StatusCodeToString(status.code()).c_str(),
               std::string(status.message()).c_str());
  return 1;
}

absl::Status Cli::Connect() {
  ClientOptions options = globals_->client;
  options.ApplyEnvironment();
  options.default_timeout = std::chrono::seconds(globals_->timeout_s);
  FMPC_ASSIGN_OR_RETURN(connection_, Connection::Connect(options));
  return absl::OkStatus();
}

std::function<void()> Cli::Run(std::function<absl::Status()> body) {
  return [this, body = std::move(body)] {
    result_ = Connect();
    if (result_.ok()) result_ = body();
  };
}

absl::StatusOr<std::pair<std::string, std::vector<double>>> ParseTagValues(const std::string& text,
                                                                           const char* flag) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, ": expected TAG=V[,V...], got '", text, "'"));
  }
  std::vector<double> values;
  for (absl::string_view part : absl::StrSplit(text.substr(eq + 1), ',')) {
    double v = 0.0;
    if (!absl::SimpleAtod(part, &v)) {
      return absl::InvalidArgumentError(
          absl::StrCat(flag, ": '", part, "' is not a number in '", text, "'"));
    }
    values.push_back(v);
  }
  return std::make_pair(text.substr(0, eq), values);
}

absl::StatusOr<CsvColumns> ReadColumnsFile(const std::string& path, const char* flag) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(flag, ": cannot read '", path, "'"));
  return ReadCsvColumns(&in, path);
}

void AddTagValues(const CsvColumns& columns,
                  google::protobuf::RepeatedPtrField<fmpc::v1::TagValues>* out) {
  for (std::size_t j = 0; j < columns.tags.size(); ++j) {
    fmpc::v1::TagValues* tv = out->Add();
    tv->set_tag(columns.tags[j]);
    for (double v : columns.values[j]) tv->add_values(v);
  }
}

absl::StatusOr<fmpc::v1::Window> WindowFromFile(const std::string& path) {
  FMPC_ASSIGN_OR_RETURN(CsvColumns columns, ReadColumnsFile(path, "--window-file"));
  fmpc::v1::Window window;
  AddTagValues(columns, window.mutable_series());
  window.set_end_timestamp_us(columns.last_timestamp_us.value_or(0));
  return window;
}

}  // namespace fmpc::cli
