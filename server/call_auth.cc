#include "server/call_auth.h"

#include <spdlog/spdlog.h>

#include <string>

#include <grpcpp/server_context.h>

namespace fmpc {

absl::StatusOr<Principal> AuthorizeCall(const Authenticator& authenticator,
                                        const grpc::CallbackServerContext& context, Access access,
                                        absl::string_view rpc_name) {
  absl::string_view header;
  const auto& metadata = context.client_metadata();
  auto it = metadata.find("authorization");
  if (it != metadata.end()) header = absl::string_view(it->second.data(), it->second.size());
  absl::StatusOr<Principal> principal = authenticator.Check(header, access, rpc_name);
  if (!principal.ok()) {
    spdlog::warn("event=auth_refused rpc={} peer={} code={}", std::string(rpc_name),
                 context.peer(), absl::StatusCodeToString(principal.status().code()));
  }
  return principal;
}

}  // namespace fmpc
