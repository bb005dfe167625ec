// The shape of every unary handler that needs storage: authorize → validate → run the blocking
// part on the storage work queue → finish with the mapped status. Keeps handlers to a few lines
// and guarantees that no reactor thread ever waits on SQLite.
#ifndef FMPC_SERVER_UNARY_CALL_H_
#define FMPC_SERVER_UNARY_CALL_H_

#include <grpcpp/support/server_callback.h>

#include <utility>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "server/call_auth.h"
#include "server/service_context.h"
#include "server/status_mapping.h"

namespace fmpc {

// `validate` runs inline (cheap checks on the request); `work` runs on the storage queue and
// returns the call's status (it fills the response itself). Both return absl::Status.
template <typename Validate, typename Work>
grpc::ServerUnaryReactor* RunUnaryOnStorage(const ServiceContext& context,
                                            grpc::CallbackServerContext* call, Access access,
                                            absl::string_view rpc_name, Validate validate,
                                            Work work) {
  grpc::ServerUnaryReactor* reactor = call->DefaultReactor();
  absl::StatusOr<Principal> principal = AuthorizeCall(context, *call, access, rpc_name);
  if (!principal.ok()) {
    reactor->Finish(ToGrpcStatus(principal.status()));
    return reactor;
  }
  absl::Status valid = validate();
  if (!valid.ok()) {
    reactor->Finish(ToGrpcStatus(valid));
    return reactor;
  }
  absl::Status submitted = context.storage_queue->TrySubmit(
      [reactor, work = std::move(work)]() mutable { reactor->Finish(ToGrpcStatus(work())); });
  if (!submitted.ok()) reactor->Finish(ToGrpcStatus(submitted));
  return reactor;
}

}  // namespace fmpc

#endif  // FMPC_SERVER_UNARY_CALL_H_
