// Timestamps as people type them and as the API carries them (int64 µs since the Unix epoch,
// UTC). Accepted text: an integer (already µs UTC), or RFC 3339 with an explicit offset or "Z",
// optional fractional seconds down to µs ("2026-12-14T01:00:00Z", "2026-12-14T02:00:00.25+01:00").
// A date-time without an offset is refused: a historian must never guess a time zone.
#ifndef FMPC_CLIENT_TIMESTAMP_H_
#define FMPC_CLIENT_TIMESTAMP_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace fmpc {

// Errors: INVALID_ARGUMENT naming `field`.
absl::StatusOr<std::int64_t> ParseTimestampUs(absl::string_view text,
                                              absl::string_view field = "timestamp");

// As ParseTimestampUs, and also a time relative to `now_us` as people type it on a command line:
// "now", or "-" then a positive number and a unit s, m, h or d ("-90s", "-1h", "-1.5d").
absl::StatusOr<std::int64_t> ParseTimeArgUs(absl::string_view text, absl::string_view field,
                                            std::int64_t now_us);

// RFC 3339 in UTC with microseconds, e.g. "2026-12-14T01:00:00.000250Z".
std::string FormatTimestampUs(std::int64_t timestamp_us);

}  // namespace fmpc

#endif  // FMPC_CLIENT_TIMESTAMP_H_
