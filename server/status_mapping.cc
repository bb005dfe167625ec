#include "server/status_mapping.h"

#include <string>

namespace fmpc {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  const int code = static_cast<int>(status.code());
  // grpc::StatusCode has no value above UNAUTHENTICATED (16); absl may grow codes.
  const grpc::StatusCode grpc_code =
      (code >= 0 && code <= static_cast<int>(grpc::StatusCode::UNAUTHENTICATED))
          ? static_cast<grpc::StatusCode>(code)
          : grpc::StatusCode::UNKNOWN;
  return grpc::Status(grpc_code, std::string(status.message()));
}

}  // namespace fmpc
