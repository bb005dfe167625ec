// Historian service: fmpc.v1 messages ↔ storage types (storage/sample_store.h). The one file
// where historian protos meet the store. Sample validation itself is the store's
// (fmpc::ValidateSample), so the server rejects exactly what the file would.
#ifndef FMPC_SERVER_HISTORIAN_CONVERSION_H_
#define FMPC_SERVER_HISTORIAN_CONVERSION_H_

#include <vector>

#include "absl/status/statusor.h"
#include "fmpc/v1/historian.pb.h"
#include "storage/sample_store.h"

namespace fmpc {

// INVALID_ARGUMENT naming "batches[<batch_index>].duplicate_policy" when it holds a value the
// API does not define (the batch cannot be applied as the client meant). Samples are checked
// one by one later (ValidateSample).
absl::Status CheckBatch(const fmpc::v1::IngestBatch& batch, int32_t batch_index);

// Moves the samples out of `batch` (it is left empty).
SampleBatch FromProto(fmpc::v1::IngestBatch* batch);

void ToProto(const IngestResult& result, fmpc::v1::IngestResponse* out);

// INVALID_ARGUMENT naming "tags", "tags[i]", "to_us", "limit" or "order".
absl::StatusOr<SampleQuery> FromProto(const fmpc::v1::QueryRequest& request);

void ToProto(const std::vector<TagSeries>& series, fmpc::v1::QueryResponse* out);
void ToProto(const std::vector<TagInfo>& tags, fmpc::v1::ListTagsResponse* out);

}  // namespace fmpc

#endif  // FMPC_SERVER_HISTORIAN_CONVERSION_H_
