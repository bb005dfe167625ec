#include "storage/sample_store.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/notification.h"

namespace fmpc {

void IngestResult::Add(const IngestResult& other, int32_t batch_index_offset) {
  batches += other.batches;
  samples += other.samples;
  accepted += other.accepted;
  replaced += other.replaced;
  kept_first_skipped += other.kept_first_skipped;
  rejected += other.rejected;
  for (const IngestError& e : other.errors) {
    if (errors.size() >= kMaxReportedIngestErrors) break;
    IngestError shifted = e;
    shifted.batch_index += batch_index_offset;
    errors.push_back(std::move(shifted));
  }
}

namespace {

void AddError(IngestResult& result, int32_t batch, int32_t sample, std::string field,
              std::string message) {
  if (result.errors.size() >= kMaxReportedIngestErrors) return;
  result.errors.push_back(IngestError{batch, sample, std::move(field), std::move(message)});
}

}  // namespace

IngestResult PrepareBatches(std::vector<SampleBatch>& batches) {
  IngestResult result;
  result.batches = static_cast<int64_t>(batches.size());
  for (size_t b = 0; b < batches.size(); ++b) {
    SampleBatch& batch = batches[b];
    const auto batch_index = static_cast<int32_t>(b);
    const auto n = static_cast<int64_t>(batch.samples.size());
    result.samples += n;
    if (batch.samples.size() > kMaxBatchSamples) {
      result.rejected += n;
      AddError(result, batch_index, -1, "samples",
               absl::StrCat("samples: at most ", kMaxBatchSamples, " per batch, got ", n));
      batch.samples.clear();
      continue;
    }
    size_t kept = 0;
    for (size_t i = 0; i < batch.samples.size(); ++i) {
      absl::Status s = ValidateSample(batch.samples[i]);
      if (!s.ok()) {
        ++result.rejected;
        const absl::string_view msg = s.message();
        AddError(result, batch_index, static_cast<int32_t>(i),
                 std::string(msg.substr(0, msg.find(':'))), std::string(msg));
        continue;
      }
      if (kept != i) batch.samples[kept] = std::move(batch.samples[i]);
      ++kept;
    }
    batch.samples.resize(kept);
    // Key order makes the writer's inserts local in the B-tree (neighbouring keys share leaf
    // pages). Stable, so equal keys keep their order and duplicates resolve as sent.
    std::stable_sort(batch.samples.begin(), batch.samples.end(),
                     [](const HistorianSample& x, const HistorianSample& y) {
                       if (x.tag != y.tag) return x.tag < y.tag;
                       return x.timestamp_us < y.timestamp_us;
                     });
  }
  return result;
}

bool AppendQueryPoint(const SampleQuery& query, const StoredPoint& point, TagSeries& series) {
  if (query.exclude_bad && point.quality == Quality::kBad) return true;
  const int64_t limit = query.limit == 0 ? kDefaultQueryLimit : query.limit;
  if (static_cast<int64_t>(series.points.size()) == limit) {
    series.truncated = true;
    return false;
  }
  series.points.push_back(point);
  return true;
}

absl::Status ValidateQuery(const SampleQuery& q) {
  if (q.tags.empty()) return absl::InvalidArgumentError("tags: must name at least one tag");
  for (size_t i = 0; i < q.tags.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (q.tags[i] == q.tags[j]) {
        return absl::InvalidArgumentError(
            absl::StrCat("tags[", i, "]: '", q.tags[i], "' is listed twice"));
      }
    }
  }
  if (q.to_us != 0 && q.to_us <= q.from_us) {
    return absl::InvalidArgumentError(
        absl::StrCat("to_us: must be 0 (no bound) or > from_us (", q.from_us, "), got ", q.to_us));
  }
  if (q.limit < 0 || q.limit > kMaxQueryLimit) {
    return absl::InvalidArgumentError(
        absl::StrCat("limit: must be in [0, ", kMaxQueryLimit, "], got ", q.limit));
  }
  return absl::OkStatus();
}

absl::Status ValidateTag(std::string_view tag) {
  HistorianSample probe;
  probe.tag = std::string(tag);
  return ValidateSample(probe);
}

absl::StatusOr<IngestResult> AwaitIngest(
    const std::function<void(std::function<void(absl::StatusOr<IngestResult>)>)>& submit) {
  absl::Notification finished;
  absl::StatusOr<IngestResult> result;
  submit([&](absl::StatusOr<IngestResult> r) {
    result = std::move(r);
    finished.Notify();
  });
  finished.WaitForNotification();
  return result;
}

absl::Status ValidateSample(const HistorianSample& sample) {
  if (sample.tag.empty() || sample.tag.size() > kMaxTagBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("tag: must be 1..", kMaxTagBytes, " bytes, got ", sample.tag.size()));
  }
  for (char c : sample.tag) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte < 0x20 || byte == 0x7f) {
      return absl::InvalidArgumentError(absl::StrCat(
          "tag: must not contain control characters, got byte ", static_cast<int>(byte)));
    }
  }
  if (sample.timestamp_us < 0 || sample.timestamp_us > kMaxTimestampUs) {
    return absl::InvalidArgumentError(absl::StrCat(
        "timestamp_us: must be in [0, ", kMaxTimestampUs,
        "] (µs UTC, 1970-01-01 to 9999-12-31T23:59:59.999999Z), got ", sample.timestamp_us));
  }
  const int quality = static_cast<int>(sample.quality);
  if (quality < 0 || quality > 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("quality: must be GOOD (0), UNCERTAIN (1) or BAD (2), got ", quality));
  }
  if (sample.quality != Quality::kBad && !std::isfinite(sample.value)) {
    return absl::InvalidArgumentError(
        absl::StrCat("value: must be finite unless quality is BAD, got ", sample.value));
  }
  return absl::OkStatus();
}

}  // namespace fmpc
