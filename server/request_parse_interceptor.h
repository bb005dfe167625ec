// Answers a request message that does not parse with INVALID_ARGUMENT naming it
// ("request: cannot parse as fmpc.v1.PredictRequest") instead of gRPC's own UNIMPLEMENTED with
// an empty message, for every method whose request is read before the handler runs (unary and
// server-streaming: every fmpc.v1 method except Historian.Ingest, which parses its batches
// itself, server/historian_service.h).
//
// Why an interceptor: in grpc 1.51 a callback handler whose request fails to deserialize is
// never called; gRPC answers UNIMPLEMENTED itself. The interceptor sees that failure directly
// (the received message it is shown is null) and rewrites only that call's status.
#ifndef FMPC_SERVER_REQUEST_PARSE_INTERCEPTOR_H_
#define FMPC_SERVER_REQUEST_PARSE_INTERCEPTOR_H_

#include <grpcpp/support/server_interceptor.h>

#include <string>

namespace fmpc {

// The message for a request of `method` ("/fmpc.v1.Control/Predict") that does not parse; names
// the request type when the method is in the generated descriptor pool.
std::string UnparseableRequestMessage(const std::string& method);

class RequestParseInterceptorFactory final
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_REQUEST_PARSE_INTERCEPTOR_H_
