#include "storage/sample_store.h"

#include <cmath>

#include "absl/strings/str_cat.h"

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

absl::Status ValidateSample(const Sample& sample) {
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
  if (sample.timestamp_us < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("timestamp_us: must be >= 0 (µs since 1970 UTC), got ", sample.timestamp_us));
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
