// SampleStore: the historian-facing storage interface (tags and samples).
//
// Implementations: SqliteStore (storage/sqlite_store.h, the real file) and MemoryStore
// (storage/testing/memory_store.h, an in-memory fake for tests, in a target of its own). Plain
// C++ types only: the server converts fmpc.v1 messages to and from these in one file.
//
// Semantics (docs/DESIGN.md §8, proto/fmpc/v1/historian.proto):
// - Key (tag, timestamp_us). Duplicates follow DuplicatePolicy (replace by default, or keep the
//   first); samples of one call are applied in call order; out-of-order timestamps are accepted.
// - BAD samples are stored (their value may be NaN, read back as NaN) but never used by windows.
// - Durability and read-your-writes: when Ingest returns OK (or IngestAsync's callback runs with
//   OK), every accepted/replaced sample is committed; every later read on any thread sees it.
//
// Thread-safety: every method may be called from any thread concurrently.
#ifndef FMPC_STORAGE_SAMPLE_STORE_H_
#define FMPC_STORAGE_SAMPLE_STORE_H_

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

// Quality (OPC UA GOOD/UNCERTAIN/BAD) and DuplicatePolicy are core's (core/timeseries/time_grid.h):
// one definition for the whole program. Their numeric values are stored in the file
// (samples.quality) and equal the fmpc.v1 wire values; never renumber.

struct HistorianSample {
  std::string tag;           // 1..kMaxTagBytes bytes, no ASCII control characters.
  int64_t timestamp_us = 0;  // Source timestamp, µs UTC, in [0, kMaxTimestampUs].
  double value = 0.0;        // Engineering units; finite unless quality == kBad.
  Quality quality = Quality::kGood;
};

struct SampleBatch {
  std::vector<HistorianSample>
      samples;  // At most kMaxBatchSamples, else the whole batch is rejected.
  DuplicatePolicy duplicate_policy = DuplicatePolicy::kReplace;
};

inline constexpr size_t kMaxTagBytes = 256;
// Latest accepted sample time, 9999-12-31T23:59:59.999999Z in µs UTC. Bounded so that every
// stored key can be read back: a range's exclusive end (to_us, or the window's newest + 1)
// must stay representable, which INT64_MAX itself is not.
inline constexpr int64_t kMaxTimestampUs = 253'402'300'799'999'999;
inline constexpr size_t kMaxBatchSamples = 100'000;
inline constexpr size_t kMaxReportedIngestErrors = 100;

// One rejected sample; field is "tag", "timestamp_us", "value", "quality" or "samples"
// (sample_index = -1 when the whole batch is rejected).
struct IngestError {
  int32_t batch_index = 0;
  int32_t sample_index = 0;
  std::string field;
  std::string message;  // "value: must be finite unless quality is BAD, got nan".
};

// Counts per outcome: accepted + replaced + kept_first_skipped + rejected == samples.
struct IngestResult {
  int64_t batches = 0;
  int64_t samples = 0;
  int64_t accepted = 0;             // New keys stored.
  int64_t replaced = 0;             // Existing keys overwritten (kReplace).
  int64_t kept_first_skipped = 0;   // Existing keys kept (kKeepFirst).
  int64_t rejected = 0;             // Invalid samples, not stored.
  std::vector<IngestError> errors;  // The first kMaxReportedIngestErrors, in batch order.

  // Adds `other` (the result of a later call in the same stream) to this one, shifting its
  // batch indices by `batch_index_offset`, keeping at most kMaxReportedIngestErrors errors.
  void Add(const IngestResult& other, int32_t batch_index_offset);
};

// One stored point (the tag is on the enclosing series).
struct StoredPoint {
  int64_t timestamp_us = 0;
  double value = 0.0;  // NaN only for BAD samples stored with a NaN value.
  Quality quality = Quality::kGood;

  friend bool operator==(const StoredPoint&, const StoredPoint&) = default;
};

struct TagSeries {
  std::string tag;
  std::vector<StoredPoint> points;  // Strictly monotonic timestamps in the requested order.
  bool truncated = false;           // More points exist in the range than `limit`.
};

enum class SampleOrder { kAscending, kDescending };

struct SampleQuery {
  std::vector<std::string> tags;  // Each at most once; unknown → NOT_FOUND naming the tag.
  int64_t from_us = 0;            // Inclusive, µs UTC.
  int64_t to_us = 0;              // Exclusive, µs UTC; 0 = no upper bound.
  int64_t limit = 0;              // Points per tag, [0, kMaxQueryLimit]; 0 = kDefaultQueryLimit.
  SampleOrder order = SampleOrder::kAscending;  // kDescending + limit = the latest samples.
  bool exclude_bad = false;                     // Leave out BAD samples.
};

inline constexpr int64_t kDefaultQueryLimit = 100'000;
inline constexpr int64_t kMaxQueryLimit = 1'000'000;

struct TagInfo {
  std::string name;
  std::string unit;                // Empty when unknown.
  int64_t created_us = 0;          // First seen, µs UTC (server clock).
  int64_t first_timestamp_us = 0;  // Oldest sample, 0 when the tag has no samples.
  int64_t last_timestamp_us = 0;   // Newest sample, 0 when the tag has no samples.
};

// Validates one sample; the error message names the field ("tag: ...", "value: ...").
// Used by every implementation so that fakes reject exactly what the file rejects.
absl::Status ValidateSample(const HistorianSample& sample);

// A tag name checked as ValidateSample checks a sample's ("tag: ...").
absl::Status ValidateTag(std::string_view tag);

// The blocking Ingest of a store whose writes complete in a callback: runs `submit` with a
// callback and waits until it has run.
absl::StatusOr<IngestResult> AwaitIngest(
    const std::function<void(std::function<void(absl::StatusOr<IngestResult>)>)>& submit);

// Shared by every implementation, so that fakes accept and reject exactly what the file does:
// Removes invalid samples from `batches` (counted as rejected and reported by index, as
// ValidateSample says; an oversized batch is rejected whole) and stable-sorts each batch by
// (tag, timestamp_us), which keeps the order of equal keys. Returns the counts so far
// (batches, samples, rejected, errors).
IngestResult PrepareBatches(std::vector<SampleBatch>& batches);
// INVALID_ARGUMENT naming "tags", "tags[i]", "to_us" or "limit".
absl::Status ValidateQuery(const SampleQuery& query);
// Adds `point`, the next in the query's order, to its answer `series` as every implementation
// does: BAD points left out when the query says so, at most the query's limit (0 = the default),
// `truncated` set at the first point beyond it. False once the answer is complete.
bool AppendQueryPoint(const SampleQuery& query, const StoredPoint& point, TagSeries& series);

class SampleStore {
 public:
  virtual ~SampleStore() = default;

  // Validates every sample (invalid ones are counted and reported, not stored), stores the rest
  // and returns when they are committed. Errors (the whole call failed, nothing of it was
  // committed): UNAVAILABLE (store closed or database busy), RESOURCE_EXHAUSTED (writer queue
  // full for longer than the store's enqueue timeout, or disk full), INTERNAL / DATA_LOSS for
  // SQLite failures. Per-sample problems are never a call error.
  virtual absl::StatusOr<IngestResult> Ingest(std::vector<SampleBatch> batches) = 0;

  // Non-blocking form for callback-API servers: `done` runs exactly once, after COMMIT, on the
  // store's writer thread — or inline, before IngestAsync returns, when the queue is full
  // (RESOURCE_EXHAUSTED), when the store is shutting down (UNAVAILABLE), when every sample was
  // rejected (nothing to commit), and always in MemoryStore. `done` must be quick and must not
  // call blocking methods of this store.
  virtual void IngestAsync(std::vector<SampleBatch> batches,
                           std::function<void(absl::StatusOr<IngestResult>)> done) = 0;

  // Samples per tag in a range, one series per requested tag in request order.
  // Errors: INVALID_ARGUMENT naming "tags", "to_us" or "limit"; NOT_FOUND "tags[i]: unknown tag
  // 'x'".
  virtual absl::StatusOr<std::vector<TagSeries>> Query(const SampleQuery& query) = 0;

  // Tags whose name starts with `prefix` (empty = all), sorted by name.
  virtual absl::StatusOr<std::vector<TagInfo>> ListTags(std::string_view prefix) = 0;

  // Sets the engineering unit of a tag, creating the tag if it is new. INVALID_ARGUMENT for a
  // malformed tag name.
  virtual absl::Status SetTagUnit(std::string_view tag, std::string_view unit) = 0;
};

}  // namespace fmpc

#endif  // FMPC_STORAGE_SAMPLE_STORE_H_
