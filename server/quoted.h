// Client text (tags, model names) as a status message echoes it: in single quotes, control
// bytes written as \xNN, and cut after kMaxQuotedBytes bytes (at a UTF-8 boundary) with the
// full length added — "'TI-101'", "'xxxx…'… (1000000 bytes)". gRPC sends a status message in
// the trailing metadata, whose size the client limits (8 KiB by default): echoing a 1 MB tag
// whole turned a NOT_FOUND into the client's RESOURCE_EXHAUSTED "received initial metadata
// size exceeds limit". Every server message that repeats a client string goes through Quoted.
#ifndef FMPC_SERVER_QUOTED_H_
#define FMPC_SERVER_QUOTED_H_

#include <cstddef>
#include <string>

#include "absl/strings/string_view.h"

namespace fmpc {

inline constexpr std::size_t kMaxQuotedBytes = 64;

std::string Quoted(absl::string_view client_text);

// `text` cut to at most `max_bytes` bytes at a UTF-8 boundary (the whole text if it fits).
absl::string_view CutAtUtf8Boundary(absl::string_view text, std::size_t max_bytes);

}  // namespace fmpc

#endif  // FMPC_SERVER_QUOTED_H_
