// The operator page on fmpc-server's HTTP port (server/http_endpoint.h):
//
//   GET  /                                the page (server/web/operator_page.html, built in; no
//                                         external resources): per model the trends of outputs,
//                                         set points, the newest predicted trajectory, inputs and
//                                         moves; the newest moves with solver status, rung and
//                                         coverage; rule-set versions with their validation;
//                                         server health. It refreshes itself every 2 s.
//   POST /api/v1/<service>/<method>       a JSON gateway to the read-only RPCs (proto3 JSON body
//                                         in, proto3 JSON out, snake_case field names):
//                                         fmpc.v1.Models/{ListModels,GetModel,ListRuleSets},
//                                         fmpc.v1.Control/ListMoves,
//                                         fmpc.v1.Historian/{Query,ListTags},
//                                         grpc.health.v1.Health/Check.
//
// The gateway calls the gRPC server in process with the request's Authorization header as the
// call's metadata, so the page reads exactly what that token may read and every check, limit and
// metric of the gRPC side applies unchanged. Errors: the gRPC status as an HTTP status (400, 401,
// 403, 404, 429, 503, else 500) with {"code": NAME, "message": TEXT}; a body that is not JSON of
// the request message is 400 naming the method.
//
// Thread-safety: the handlers may run on any thread.
#ifndef FMPC_SERVER_OPERATOR_PAGE_H_
#define FMPC_SERVER_OPERATOR_PAGE_H_

#include <grpcpp/channel.h>

#include <memory>
#include <vector>

#include "server/http_endpoint.h"

namespace fmpc {

// `channel` reaches this server (grpc::Server::InProcessChannel); shared by the routes.
std::vector<HttpRoute> OperatorPageRoutes(const std::shared_ptr<grpc::Channel>& channel);

}  // namespace fmpc

#endif  // FMPC_SERVER_OPERATOR_PAGE_H_
