#include "server/historian_service.h"

#include <grpcpp/support/proto_buffer_reader.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "core/base/status_macros.h"
#include "server/call_auth.h"
#include "server/grpc_handoff.h"
#include "server/historian_conversion.h"
#include "server/metrics.h"
#include "server/status_mapping.h"
#include "server/unary_call.h"

namespace fmpc {
namespace {

// Batch `index` of a stream from its bytes: INVALID_ARGUMENT naming it when the bytes do not
// parse or a field holds a value the API does not define. Leaves `bytes` empty.
absl::StatusOr<SampleBatch> ParseBatch(grpc::ByteBuffer* bytes, int32_t index) {
  fmpc::v1::IngestBatch batch;
  const std::size_t size = bytes->Length();
  bool parsed;
  {
    grpc::ProtoBufferReader reader(bytes);
    parsed = batch.ParseFromZeroCopyStream(&reader) && reader.status().ok();
  }
  bytes->Clear();
  if (!parsed) {
    return absl::InvalidArgumentError(
        absl::StrCat("batches[", index, "]: cannot parse as ",
                     fmpc::v1::IngestBatch::descriptor()->full_name(), " (", size,
                     " bytes); the batches before it are committed, it and every later one are "
                     "not"));
  }
  FMPC_RETURN_IF_ERROR(CheckBatch(batch, index));
  return FromProto(&batch);
}

// One Ingest stream. Reads a batch, hands it to the writer thread and reads the next one while
// it commits, with at most `max_in_flight` batches outstanding (beyond that the reactor stops
// reading: HTTP/2 flow control then slows the client). Answers once the client has half-closed
// and every batch has committed, or at the first store error, or — once the batches already
// handed over have committed — at the first batch that is not a valid IngestBatch.
class IngestReactor final : public grpc::ServerReadReactor<grpc::ByteBuffer> {
 public:
  IngestReactor(const ServiceContext* context, grpc::CallbackServerContext* call,
                grpc::ByteBuffer* response)
      : context_(context), response_(response), start_(std::chrono::steady_clock::now()) {
    absl::StatusOr<Principal> principal =
        AuthorizeCall(*context, *call, Access::kHistorian, "Historian.Ingest");
    if (!principal.ok()) {
      ReleaseToGrpc(this);
      Finish(ToGrpcStatus(principal.status()));
      return;
    }
    principal_ = principal->name;
    ReleaseToGrpc(this);
    StartRead(&batch_);
  }

  void OnReadDone(bool ok) override {
    AcquireFromGrpc(this);
    if (!ok) {
      EndReading(absl::OkStatus());
      return;
    }
    int32_t index;
    {
      absl::MutexLock lock(&mu_);
      // After a store error the answer is already decided: drop what still arrives.
      if (finished_ || !error_.ok()) return;
      index = batches_received_;
    }
    absl::StatusOr<SampleBatch> batch = ParseBatch(&batch_, index);
    if (!batch.ok()) {
      EndReading(batch.status());
      return;
    }
    {
      absl::MutexLock lock(&mu_);
      ++batches_received_;
      ++in_flight_;
    }
    std::vector<SampleBatch> batches;
    batches.push_back(*std::move(batch));
    // `done` may run inline (queue full) or on the writer thread before this returns.
    context_->samples->IngestAsync(std::move(batches),
                                   [this, index](absl::StatusOr<IngestResult> result) {
                                     OnCommitted(index, std::move(result));
                                   });
    bool read_more;
    {
      absl::MutexLock lock(&mu_);
      read_more =
          !finished_ && error_.ok() && in_flight_ < context_->ingest_batches_in_flight_per_stream;
      if (!read_more && !finished_ && error_.ok()) waiting_for_room_ = true;
    }
    if (read_more) {
      ReleaseToGrpc(this);
      StartRead(&batch_);
    }
  }

  void OnDone() override {
    AcquireFromGrpc(this);
    delete this;
  }

 private:
  // No more reads: the client half-closed (`why` OK) or sent a batch that is not valid.
  void EndReading(absl::Status why) {
    bool finish;
    {
      absl::MutexLock lock(&mu_);
      reading_done_ = true;
      if (error_.ok() && !why.ok()) {
        error_ = std::move(why);
        invalid_batch_ = true;
      }
      finish = ShouldFinishLocked();
    }
    if (finish) FinishNow();
  }

  // Runs on the store's writer thread: must stay quick.
  void OnCommitted(int32_t index, absl::StatusOr<IngestResult> result) {
    bool resume = false;
    bool finish = false;
    {
      absl::MutexLock lock(&mu_);
      --in_flight_;
      if (result.ok()) {
        total_.Add(*result, index);
      } else if (error_.ok() || invalid_batch_) {
        // A store error outranks an invalid batch: "the batches before it are committed" would
        // no longer be true.
        error_ = result.status();
        invalid_batch_ = false;
      }
      if (waiting_for_room_ && error_.ok()) {
        waiting_for_room_ = false;
        resume = true;
      }
      finish = ShouldFinishLocked();
    }
    if (resume) {
      ReleaseToGrpc(this);
      StartRead(&batch_);
    }
    if (finish) FinishNow();
  }

  bool ShouldFinishLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (finished_ || in_flight_ > 0) return false;
    if (!reading_done_ && error_.ok()) return false;
    finished_ = true;
    return true;
  }

  void FinishNow() {
    absl::Status status;
    IngestResult total;
    {
      absl::MutexLock lock(&mu_);
      status = error_;
      total = total_;
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    if (status.ok()) {
      fmpc::v1::IngestResponse response;
      ToProto(total, &response);
      const std::string bytes = response.SerializeAsString();
      grpc::Slice slice(bytes);
      *response_ = grpc::ByteBuffer(&slice, 1);
      if (context_->metrics != nullptr) context_->metrics->RecordIngestedSamples(total.accepted);
      spdlog::info(
          "event=ingest_done client={} batches={} samples={} accepted={} replaced={} "
          "kept_first={} rejected={} seconds={:.3f}",
          principal_, total.batches, total.samples, total.accepted, total.replaced,
          total.kept_first_skipped, total.rejected, seconds);
    } else {
      spdlog::warn("event=ingest_failed client={} code={} message=\"{}\"", principal_,
                   absl::StatusCodeToString(status.code()), std::string(status.message()));
    }
    ReleaseToGrpc(this);
    Finish(ToGrpcStatus(status));
  }

  const ServiceContext* context_;
  grpc::ByteBuffer* response_;
  const std::chrono::steady_clock::time_point start_;
  std::string principal_;
  // Only touched by OnReadDone and the StartRead that follows it: reads are never concurrent.
  grpc::ByteBuffer batch_;

  absl::Mutex mu_;
  int32_t batches_received_ ABSL_GUARDED_BY(mu_) = 0;
  int in_flight_ ABSL_GUARDED_BY(mu_) = 0;
  bool reading_done_ ABSL_GUARDED_BY(mu_) = false;
  bool waiting_for_room_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool invalid_batch_ ABSL_GUARDED_BY(mu_) = false;  // error_ is a batch that was not valid
  absl::Status error_ ABSL_GUARDED_BY(mu_);
  IngestResult total_ ABSL_GUARDED_BY(mu_);
};

}  // namespace

grpc::ServerReadReactor<grpc::ByteBuffer>* HistorianService::Ingest(
    grpc::CallbackServerContext* context, grpc::ByteBuffer* response) {
  return new IngestReactor(context_, context, response);
}

grpc::ServerUnaryReactor* HistorianService::Query(grpc::CallbackServerContext* context,
                                                  const fmpc::v1::QueryRequest* request,
                                                  fmpc::v1::QueryResponse* response) {
  auto query = std::make_shared<SampleQuery>();
  SampleStore* store = context_->samples;
  return RunUnaryOnStorage(
      *context_, context, Access::kHistorian, "Historian.Query",
      [&]() -> absl::Status {
        absl::StatusOr<SampleQuery> parsed = FromProto(*request);
        if (!parsed.ok()) return parsed.status();
        *query = *std::move(parsed);
        return absl::OkStatus();
      },
      [store, query, response]() -> absl::Status {
        absl::StatusOr<std::vector<TagSeries>> series = store->Query(*query);
        if (series.ok()) ToProto(*series, response);
        return series.status();
      });
}

grpc::ServerUnaryReactor* HistorianService::ListTags(grpc::CallbackServerContext* context,
                                                     const fmpc::v1::ListTagsRequest* request,
                                                     fmpc::v1::ListTagsResponse* response) {
  SampleStore* store = context_->samples;
  return RunUnaryOnStorage(
      *context_, context, Access::kHistorian, "Historian.ListTags", [] { return absl::OkStatus(); },
      [store, request, response]() -> absl::Status {
        absl::StatusOr<std::vector<TagInfo>> tags = store->ListTags(request->prefix());
        if (tags.ok()) ToProto(*tags, response);
        return tags.status();
      });
}

}  // namespace fmpc
