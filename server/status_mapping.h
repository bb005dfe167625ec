// The one place where an absl::Status becomes a grpc::Status. absl and gRPC status codes are
// numerically equal (both follow google.rpc.Code); codes outside 0..16 become UNKNOWN.
// Every handler finishes with ToGrpcStatus(status); nothing else in server/ constructs a
// grpc::Status from an absl one.
#ifndef FMPC_SERVER_STATUS_MAPPING_H_
#define FMPC_SERVER_STATUS_MAPPING_H_

#include <grpcpp/support/status.h>

#include "absl/status/status.h"

namespace fmpc {

grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace fmpc

#endif  // FMPC_SERVER_STATUS_MAPPING_H_
