#include "server/logging.h"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

namespace fmpc {

void InitLogging(const std::string& level) {
  auto logger = spdlog::stderr_logger_mt("fmpc-server");
  spdlog::set_default_logger(logger);
  // %E would be epoch seconds; ISO UTC time is easier to correlate with historian timestamps.
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%fZ level=%l %v", spdlog::pattern_time_type::utc);
  spdlog::level::level_enum parsed = spdlog::level::from_str(level);
  if (parsed == spdlog::level::off && level != "off") parsed = spdlog::level::info;
  spdlog::set_level(parsed);
  spdlog::flush_on(spdlog::level::info);
}

std::string LogQuote(absl::string_view value) {
  bool needs = value.empty();
  for (char c : value) needs = needs || c == ' ' || c == '"' || c == '=' || c == '\n';
  if (!needs) return std::string(value);
  std::string out = "\"";
  for (char c : value) {
    if (c == '"' || c == '\\') out.push_back('\\');
    out.push_back(c == '\n' ? ' ' : c);
  }
  out.push_back('"');
  return out;
}

}  // namespace fmpc
