#include "server/call_auth.h"

#include <grpcpp/server_context.h>
#include <spdlog/spdlog.h>

#include <string>

namespace fmpc {

absl::StatusOr<Principal> AuthorizeCall(const ServiceContext& service,
                                        const grpc::CallbackServerContext& context, Access access,
                                        absl::string_view rpc_name) {
  if (service.ready != nullptr && !service.ready->load()) {
    return absl::UnavailableError("server: not serving (starting or shutting down); retry later");
  }
  absl::string_view header;
  const auto& metadata = context.client_metadata();
  auto it = metadata.find("authorization");
  if (it != metadata.end()) header = absl::string_view(it->second.data(), it->second.size());
  absl::StatusOr<Principal> principal = service.authenticator->Check(header, access, rpc_name);
  if (!principal.ok()) {
    spdlog::warn("event=auth_refused rpc={} peer={} code={}", std::string(rpc_name), context.peer(),
                 absl::StatusCodeToString(principal.status().code()));
  }
  return principal;
}

}  // namespace fmpc
