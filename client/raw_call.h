// Raw bytes as request messages, for callers that must send what a generated stub never would
// (truncated fields, stray bytes, invalid UTF-8): the API tests and the gRPC fuzzer. gRPC 1.51
// has no public blocking generic call, so these use the ones its generated stubs use.
//
// Thread-safety: as the Connection's stubs.
#ifndef FMPC_CLIENT_RAW_CALL_H_
#define FMPC_CLIENT_RAW_CALL_H_

#include <grpcpp/impl/client_unary_call.h>
#include <grpcpp/impl/rpc_method.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/sync_stream.h>

#include <memory>
#include <string>
#include <vector>

#include "client/connection.h"

namespace fmpc {

// `bytes` as the one request message of the unary `method` ("/fmpc.v1.Control/Predict").
inline grpc::Status RawUnaryCall(const Connection& c, const std::string& method,
                                 const std::string& bytes) {
  auto context = c.NewContext();
  grpc::Slice slice(bytes);
  grpc::ByteBuffer response;
  return grpc::internal::BlockingUnaryCall<grpc::ByteBuffer, grpc::ByteBuffer>(
      c.channel().get(),
      grpc::internal::RpcMethod(method.c_str(), grpc::internal::RpcMethod::NORMAL_RPC),
      context.get(), grpc::ByteBuffer(&slice, 1), &response);
}

// Each entry of `messages` as one message of the client stream `method`, then half-close; the
// answer's bytes go to `answer` (on OK).
inline grpc::Status RawClientStream(const Connection& c, const std::string& method,
                                    const std::vector<std::string>& messages, std::string* answer) {
  auto context = c.NewContext();
  grpc::ByteBuffer response;
  std::unique_ptr<grpc::ClientWriter<grpc::ByteBuffer>> writer(
      grpc::internal::ClientWriterFactory<grpc::ByteBuffer>::Create(
          c.channel().get(),
          grpc::internal::RpcMethod(method.c_str(), grpc::internal::RpcMethod::CLIENT_STREAMING),
          context.get(), &response));
  for (const std::string& m : messages) {
    grpc::Slice slice(m);
    if (!writer->Write(grpc::ByteBuffer(&slice, 1))) break;
  }
  writer->WritesDone();
  grpc::Status status = writer->Finish();
  answer->clear();
  std::vector<grpc::Slice> slices;
  if (status.ok() && response.Dump(&slices).ok()) {
    for (const grpc::Slice& s : slices) {
      answer->append(reinterpret_cast<const char*>(s.begin()), s.size());
    }
  }
  return status;
}

}  // namespace fmpc

#endif  // FMPC_CLIENT_RAW_CALL_H_
