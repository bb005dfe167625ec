#include "bench/server/load_report.h"

#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/round.h"
#include "nlohmann/json.hpp"

namespace fmpc {

double OneMinuteLoadAverage() {
  double load[1] = {0.0};
  return getloadavg(load, 1) == 1 ? load[0] : -1.0;
}

std::string FormatJsonReport(const LoadResult& r, double load_average) {
  nlohmann::ordered_json out;
  out["rpc"] = BenchRpcName(r.rpc);
  out["clients"] = r.clients;
  out["p50_us"] = r.latency.Percentile(0.50);
  out["p90_us"] = r.latency.Percentile(0.90);
  out["p99_us"] = r.latency.Percentile(0.99);
  out["rps"] = RoundTo(r.CallsPerSecond(), 1);
  out["errors"] = r.errors;
  if (r.rpc == BenchRpc::kIngest || r.rpc == BenchRpc::kMix) {
    out["samples_per_s"] = std::llround(r.SamplesPerSecond());
    out["samples"] = r.samples;
  }
  out["calls"] = r.ok_calls;
  out["seconds"] = RoundTo(r.elapsed_seconds, 3);
  out["mean_us"] = RoundTo(r.latency.mean(), 1);
  out["max_us"] = r.latency.max();
  out["channels"] = ChannelModeName(r.channels);
  out["load_avg_1m"] = RoundTo(load_average, 2);
  out["errors_by_code"] = nlohmann::ordered_json::object();
  for (const auto& [code, count] : r.errors_by_code) out["errors_by_code"][code] = count;
  out["late_calls"] = r.late_calls;
  if (r.rpc == BenchRpc::kMix) {
    nlohmann::ordered_json& by_rpc = out["by_rpc"] = nlohmann::ordered_json::object();
    for (const auto& [rpc, part] : r.by_rpc) {
      by_rpc[rpc] = {{"calls", part.ok_calls},
                     {"errors", part.errors},
                     {"p50_us", part.latency.Percentile(0.50)},
                     {"p99_us", part.latency.Percentile(0.99)},
                     {"max_us", part.latency.max()}};
    }
  }
  out["first_error"] = r.first_error;
  // Replace, not throw, on invalid UTF-8: an error text may carry any bytes.
  return out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

std::string FormatTextReport(const LoadResult& r, double load_average) {
  std::string out = absl::StrFormat(
      "rpc %s, %d client(s), %s channel(s), %.2f s measured, load average %.2f\n",
      BenchRpcName(r.rpc), r.clients, ChannelModeName(r.channels), r.elapsed_seconds, load_average);
  absl::StrAppendFormat(&out, "  latency us   p50 %d   p90 %d   p99 %d   mean %.1f   max %d\n",
                        r.latency.Percentile(0.50), r.latency.Percentile(0.90),
                        r.latency.Percentile(0.99), r.latency.mean(), r.latency.max());
  absl::StrAppendFormat(&out, "  throughput   %.1f calls/s (%d OK calls)\n", r.CallsPerSecond(),
                        r.ok_calls);
  if (r.rpc == BenchRpc::kIngest || r.rpc == BenchRpc::kMix) {
    absl::StrAppendFormat(&out, "  ingest       %.0f samples/s (%d samples acknowledged)\n",
                          r.SamplesPerSecond(), r.samples);
  }
  for (const auto& [rpc, part] : r.by_rpc) {
    absl::StrAppendFormat(&out, "  %-12s %d OK, %d failed, p50 %d us, p99 %d us, max %d us\n", rpc,
                          part.ok_calls, part.errors, part.latency.Percentile(0.50),
                          part.latency.Percentile(0.99), part.latency.max());
  }
  if (r.late_calls > 0) {
    absl::StrAppendFormat(&out, "  late         %d call(s) outlived their deadline by > 1 s\n",
                          r.late_calls);
  }
  absl::StrAppendFormat(&out, "  errors       %d", r.errors);
  for (const auto& [code, count] : r.errors_by_code) {
    absl::StrAppendFormat(&out, "  %s=%d", code, count);
  }
  out += "\n";
  if (!r.first_error.empty()) absl::StrAppend(&out, "  first error  ", r.first_error, "\n");
  return out;
}

}  // namespace fmpc
