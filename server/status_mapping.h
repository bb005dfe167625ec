// The one place where an absl::Status becomes a grpc::Status. absl and gRPC status codes are
// numerically equal (both follow google.rpc.Code); codes outside 0..16 become UNKNOWN.
// Every handler finishes with ToGrpcStatus(status); nothing else in server/ constructs a
// grpc::Status from an absl one.
//
// The message is cut after kMaxStatusMessageBytes bytes (at a UTF-8 boundary, saying so): it
// travels in trailing metadata, which clients limit in size. Server messages quote client text
// through Quoted (server/quoted.h); this cap covers what comes from below (storage, core).
#ifndef FMPC_SERVER_STATUS_MAPPING_H_
#define FMPC_SERVER_STATUS_MAPPING_H_

#include <grpcpp/support/status.h>

#include <cstddef>

#include "absl/status/status.h"

namespace fmpc {

inline constexpr std::size_t kMaxStatusMessageBytes = 1024;

grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace fmpc

#endif  // FMPC_SERVER_STATUS_MAPPING_H_
