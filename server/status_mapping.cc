#include "server/status_mapping.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "server/quoted.h"

namespace fmpc {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  const int code = static_cast<int>(status.code());
  // grpc::StatusCode has no value above UNAUTHENTICATED (16); absl may grow codes.
  const grpc::StatusCode grpc_code =
      (code >= 0 && code <= static_cast<int>(grpc::StatusCode::UNAUTHENTICATED))
          ? static_cast<grpc::StatusCode>(code)
          : grpc::StatusCode::UNKNOWN;
  const absl::string_view message = status.message();
  const absl::string_view shown = CutAtUtf8Boundary(message, kMaxStatusMessageBytes);
  if (shown.size() == message.size()) return grpc::Status(grpc_code, std::string(message));
  return grpc::Status(grpc_code,
                      absl::StrCat(shown, "… (message cut, ", message.size(), " bytes)"));
}

}  // namespace fmpc
