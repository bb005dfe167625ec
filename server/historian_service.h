// fmpc.v1.Historian on the gRPC callback API. Ingest is one reactor per stream that hands each
// batch to the store's writer thread (SampleStore::IngestAsync) and answers after the last
// commit; Query and ListTags run on the storage work queue. Roles: historian (or admin).
//
// Ingest is registered raw (bytes in, bytes out) and parses each batch itself. With the
// generated codec a batch that does not parse ends the read loop exactly as the client's
// half-close does (OnReadDone(false) in both cases, grpc 1.51), so the server could not tell a
// corrupt stream from a complete one and answered OK for what it had read. Parsing here lets
// the stream fail with INVALID_ARGUMENT naming the batch. Query and ListTags keep the generated
// codec; their unparseable requests are answered by server/request_parse_interceptor.h.
#ifndef FMPC_SERVER_HISTORIAN_SERVICE_H_
#define FMPC_SERVER_HISTORIAN_SERVICE_H_

#include <grpcpp/support/byte_buffer.h>

#include "fmpc/v1/historian.grpc.pb.h"
#include "server/service_context.h"

namespace fmpc {

using HistorianServiceBase =
    fmpc::v1::Historian::WithRawCallbackMethod_Ingest<fmpc::v1::Historian::WithCallbackMethod_Query<
        fmpc::v1::Historian::WithCallbackMethod_ListTags<fmpc::v1::Historian::Service>>>;

class HistorianService final : public HistorianServiceBase {
 public:
  explicit HistorianService(const ServiceContext* context) : context_(context) {}

  using HistorianServiceBase::Ingest;  // the generated sync overload stays disabled
  // Each message read is a serialized fmpc.v1.IngestBatch; `response` receives a serialized
  // fmpc.v1.IngestResponse.
  grpc::ServerReadReactor<grpc::ByteBuffer>* Ingest(grpc::CallbackServerContext* context,
                                                    grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* Query(grpc::CallbackServerContext* context,
                                  const fmpc::v1::QueryRequest* request,
                                  fmpc::v1::QueryResponse* response) override;
  grpc::ServerUnaryReactor* ListTags(grpc::CallbackServerContext* context,
                                     const fmpc::v1::ListTagsRequest* request,
                                     fmpc::v1::ListTagsResponse* response) override;

 private:
  const ServiceContext* context_;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_HISTORIAN_SERVICE_H_
