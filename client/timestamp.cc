#include "client/timestamp.h"

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"

namespace fmpc {

absl::StatusOr<std::int64_t> ParseTimestampUs(absl::string_view text, absl::string_view field) {
  const absl::string_view trimmed = absl::StripAsciiWhitespace(text);
  if (trimmed.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": empty"));
  }
  std::int64_t us = 0;
  if (absl::SimpleAtoi(trimmed, &us)) {
    if (us < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": must be >= 0 µs since 1970-01-01Z, got ", us));
    }
    return us;
  }
  absl::Time time;
  std::string error;
  if (!absl::ParseTime(absl::RFC3339_full, std::string(trimmed), &time, &error)) {
    return absl::InvalidArgumentError(absl::StrCat(
        field, ": expected µs since the epoch or RFC 3339 like 2026-12-14T01:00:00Z, got '",
        trimmed, "'"));
  }
  us = absl::ToUnixMicros(time);
  if (us < 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": before 1970-01-01Z: '", trimmed, "'"));
  }
  return us;
}

std::string FormatTimestampUs(std::int64_t timestamp_us) {
  return absl::FormatTime("%Y-%m-%dT%H:%M:%E6SZ", absl::FromUnixMicros(timestamp_us),
                          absl::UTCTimeZone());
}

}  // namespace fmpc
