// The one function every handler calls first. UNAVAILABLE while the server is not ready (models
// still loading, or draining after SIGTERM: health then says NOT_SERVING, and a call that
// arrives is refused rather than started). Otherwise reads "authorization" from the call's
// metadata and checks it with the server's Authenticator (server/auth.h). Logs refusals with
// the RPC name and the peer, never the token.
#ifndef FMPC_SERVER_CALL_AUTH_H_
#define FMPC_SERVER_CALL_AUTH_H_

#include <grpcpp/support/server_callback.h>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/auth.h"
#include "server/service_context.h"

namespace fmpc {

absl::StatusOr<Principal> AuthorizeCall(const ServiceContext& service,
                                        const grpc::CallbackServerContext& context, Access access,
                                        absl::string_view rpc_name);

}  // namespace fmpc

#endif  // FMPC_SERVER_CALL_AUTH_H_
