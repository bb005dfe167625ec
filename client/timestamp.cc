#include "client/timestamp.h"

#include <cmath>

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

absl::StatusOr<std::int64_t> ParseTimeArgUs(absl::string_view text, absl::string_view field,
                                            std::int64_t now_us) {
  const absl::string_view t = absl::StripAsciiWhitespace(text);
  if (t == "now") return now_us;
  if (t.size() < 3 || t.front() != '-' ||
      absl::ascii_isdigit(static_cast<unsigned char>(t.back()))) {
    return ParseTimestampUs(t, field);
  }
  double amount = 0.0;
  const char unit = t.back();
  const double seconds_per = unit == 's'   ? 1.0
                             : unit == 'm' ? 60.0
                             : unit == 'h' ? 3600.0
                             : unit == 'd' ? 86400.0
                                           : 0.0;
  if (seconds_per == 0.0 || !absl::SimpleAtod(t.substr(1, t.size() - 2), &amount) ||
      !(amount > 0.0) || amount * seconds_per > 1e9) {
    return absl::InvalidArgumentError(absl::StrCat(
        field, ": expected a time (µs, RFC 3339, now) or an age like -90s, -15m, -1h, -2d, got '",
        t, "'"));
  }
  return now_us - static_cast<std::int64_t>(std::llround(amount * seconds_per * 1e6));
}

std::string FormatTimestampUs(std::int64_t timestamp_us) {
  return absl::FormatTime("%Y-%m-%dT%H:%M:%E6SZ", absl::FromUnixMicros(timestamp_us),
                          absl::UTCTimeZone());
}

}  // namespace fmpc
