// fmpc.v1.Historian on the gRPC callback API. Ingest is one reactor per stream that hands each
// batch to the store's writer thread (SampleStore::IngestAsync) and answers after the last
// commit; Query and ListTags run on the storage work queue. Roles: historian (or admin).
#ifndef FMPC_SERVER_HISTORIAN_SERVICE_H_
#define FMPC_SERVER_HISTORIAN_SERVICE_H_

#include "fmpc/v1/historian.grpc.pb.h"
#include "server/service_context.h"

namespace fmpc {

class HistorianService final : public fmpc::v1::Historian::CallbackService {
 public:
  explicit HistorianService(const ServiceContext* context) : context_(context) {}

  grpc::ServerReadReactor<fmpc::v1::IngestBatch>* Ingest(
      grpc::CallbackServerContext* context, fmpc::v1::IngestResponse* response) override;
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
