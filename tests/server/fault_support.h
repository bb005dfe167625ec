// What the kill -9 tests share: an ingest client that records which calls the server
// acknowledged, and the check of the SQLite file afterwards (integrity, every acknowledged sample
// present with its value, every batch all-or-nothing).
//
// The data is a pure function of the call index, so a verifier needs only the indices:
// call c, batch j (of kBatchesPerCall), sample i (of kSamplesPerBatch) on tag "fault.a" has
// timestamp ((c · kBatchesPerCall + j) · kSamplesPerBatch + i) · 1000 µs + 1 and value
// timestamp / 1e6; "fault.b" carries the same timestamps with value + 1.
#ifndef FMPC_TESTS_SERVER_FAULT_SUPPORT_H_
#define FMPC_TESTS_SERVER_FAULT_SUPPORT_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "client/connection.h"
#include "storage/sqlite_store.h"

namespace fmpc::testing {

inline constexpr int kBatchesPerCall = 2;
inline constexpr int kSamplesPerBatch = 200;
inline constexpr char kFaultTagA[] = "fault.a";
inline constexpr char kFaultTagB[] = "fault.b";

inline int64_t FaultTimestamp(int64_t call, int batch, int sample) {
  return ((call * kBatchesPerCall + batch) * kSamplesPerBatch + sample) * 1000 + 1;
}
inline double FaultValue(int64_t timestamp_us) { return static_cast<double>(timestamp_us) / 1e6; }

inline fmpc::v1::IngestBatch FaultBatch(int64_t call, int batch) {
  fmpc::v1::IngestBatch b;
  for (int i = 0; i < kSamplesPerBatch; ++i) {
    const int64_t t = FaultTimestamp(call, batch, i);
    for (int tag = 0; tag < 2; ++tag) {
      fmpc::v1::Sample* s = b.add_samples();
      s->set_tag(tag == 0 ? kFaultTagA : kFaultTagB);
      s->set_timestamp_us(t);
      s->set_value(FaultValue(t) + tag);
    }
  }
  return b;
}

// Runs Ingest calls back to back on its own thread from `first_call` on, until Stop() or the
// first failed call (the server died). A call counts as acknowledged only when its response
// arrived with every sample accepted.
class AckingIngestClient {
 public:
  AckingIngestClient(std::string address, std::string token, int64_t first_call)
      : next_call_(first_call) {
    ClientOptions options;
    options.server = std::move(address);
    options.token = std::move(token);
    options.default_timeout = std::chrono::milliseconds(10000);
    absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
    if (c.ok()) connection_ = *std::move(c);
    thread_ = std::thread([this] { Loop(); });
  }
  ~AckingIngestClient() { Stop(); }

  void Stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }
  // Acknowledged so far (any thread).
  int64_t acked_count() const { return acked_count_.load(); }
  // True once the loop has stopped on an error or an unexpected answer (any thread; the text is
  // in last_error() / unexpected() after Stop()).
  bool stopped_early() const { return stopped_early_.load(); }
  // After Stop(): the acknowledged call indices, the next index never started, and the
  // first unexpected answer (an OK response that did not accept everything), if any.
  const std::vector<int64_t>& acked() const { return acked_; }
  int64_t next_call() const { return next_call_; }
  const std::string& unexpected() const { return unexpected_; }
  const std::string& last_error() const { return last_error_; }

 private:
  void Loop() {
    if (connection_ == nullptr) {
      last_error_ = "cannot create the channel";
      stopped_early_.store(true);
      return;
    }
    while (!stop_.load()) {
      const int64_t call = next_call_++;
      auto context = connection_->NewContext();
      fmpc::v1::IngestResponse response;
      auto writer = connection_->historian().Ingest(context.get(), &response);
      for (int j = 0; j < kBatchesPerCall; ++j) {
        if (!writer->Write(FaultBatch(call, j))) break;
      }
      writer->WritesDone();
      const grpc::Status status = writer->Finish();
      if (!status.ok()) {
        last_error_ =
            absl::StrCat(static_cast<int>(status.error_code()), ": ", status.error_message());
        stopped_early_.store(true);
        return;
      }
      if (response.accepted() + response.replaced() != 2 * kBatchesPerCall * kSamplesPerBatch) {
        unexpected_ = absl::StrCat("call ", call, ": accepted ", response.accepted(), " replaced ",
                                   response.replaced(), " rejected ", response.rejected());
        stopped_early_.store(true);
        return;
      }
      acked_.push_back(call);
      acked_count_.fetch_add(1);
    }
  }

  std::unique_ptr<Connection> connection_;
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> acked_count_{0};
  std::atomic<bool> stopped_early_{false};
  int64_t next_call_;
  std::vector<int64_t> acked_;
  std::string unexpected_;
  std::string last_error_;
  std::thread thread_;
};

// Opens the file (the server must be down), and checks it. Returns "" when everything held,
// else what failed. `acked`: every acknowledged call index; `calls_started`: calls [0, n) may
// have reached the server.
inline std::string VerifyFaultSamples(const std::string& db, const std::vector<int64_t>& acked,
                                      int64_t calls_started, int64_t* stored_samples = nullptr) {
  SqliteStoreOptions options;
  options.path = db;
  options.create_if_missing = false;
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(options);
  if (!store.ok()) return absl::StrCat("reopen failed: ", store.status().ToString());
  absl::StatusOr<std::string> integrity = (*store)->IntegrityCheck();
  if (!integrity.ok())
    return absl::StrCat("integrity_check failed: ", integrity.status().ToString());
  if (*integrity != "ok") return absl::StrCat("integrity_check: ", *integrity);
  if (calls_started == 0) return "";
  std::vector<std::map<int64_t, double>> stored(2);
  for (int tag = 0; tag < 2; ++tag) {
    // Page through: a long run stores more than one query's limit per tag.
    SampleQuery query;
    query.tags = {tag == 0 ? kFaultTagA : kFaultTagB};
    query.limit = kMaxQueryLimit;
    for (bool more = true; more;) {
      absl::StatusOr<std::vector<TagSeries>> series = (*store)->Query(query);
      if (absl::IsNotFound(series.status())) break;  // nothing ever committed
      if (!series.ok()) return absl::StrCat("query failed: ", series.status().ToString());
      for (const StoredPoint& p : (*series)[0].points) stored[tag][p.timestamp_us] = p.value;
      more = (*series)[0].truncated && !(*series)[0].points.empty();
      if (more) query.from_us = (*series)[0].points.back().timestamp_us + 1;
    }
  }
  if (stored_samples != nullptr) {
    *stored_samples = static_cast<int64_t>(stored[0].size() + stored[1].size());
  }
  // Every batch is one store operation: all of it or nothing, on both tags.
  for (int64_t call = 0; call < calls_started; ++call) {
    for (int j = 0; j < kBatchesPerCall; ++j) {
      int present = 0;
      for (int i = 0; i < kSamplesPerBatch; ++i) {
        const int64_t t = FaultTimestamp(call, j, i);
        for (int tag = 0; tag < 2; ++tag) {
          auto it = stored[tag].find(t);
          if (it == stored[tag].end()) continue;
          if (it->second != FaultValue(t) + tag) {
            return absl::StrCat("call ", call, " batch ", j, " sample ", i, " tag ", tag,
                                ": value ", it->second, ", expected ", FaultValue(t) + tag);
          }
          ++present;
        }
      }
      if (present != 0 && present != 2 * kSamplesPerBatch) {
        return absl::StrCat("call ", call, " batch ", j, ": half stored (", present, " of ",
                            2 * kSamplesPerBatch, " samples)");
      }
    }
  }
  for (int64_t call : acked) {
    for (int j = 0; j < kBatchesPerCall; ++j) {
      for (int i = 0; i < kSamplesPerBatch; ++i) {
        const int64_t t = FaultTimestamp(call, j, i);
        if (stored[0].count(t) == 0 || stored[1].count(t) == 0) {
          return absl::StrCat("acknowledged call ", call, " batch ", j, " sample ", i, " (t = ", t,
                              " us) is missing");
        }
      }
    }
  }
  return "";
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_SERVER_FAULT_SUPPORT_H_
