// Structured logs: one line per event, "TIME level=LEVEL event=NAME key=value ...", UTC, to
// stderr (journald adds its own metadata under systemd). Call sites use spdlog directly with a
// key=value format string: spdlog::info("event=ingest_done samples={} accepted={}", n, a).
// Never log a token or a request payload; log token *names* (Principal::name).
#ifndef FMPC_SERVER_LOGGING_H_
#define FMPC_SERVER_LOGGING_H_

#include <string>

#include "absl/strings/string_view.h"

namespace fmpc {

// Sets the pattern and `level` ("trace" … "error"; anything else means "info").
void InitLogging(const std::string& level);

// Quotes a value for key=value logs when it contains spaces, quotes or '=' (for messages).
std::string LogQuote(absl::string_view value);

}  // namespace fmpc

#endif  // FMPC_SERVER_LOGGING_H_
