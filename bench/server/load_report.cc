#include "bench/server/load_report.h"

#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace fmpc {

std::string JsonQuote(absl::string_view text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          out += absl::StrFormat("\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
        } else {
          out.push_back(c);
        }
    }
  }
  out.push_back('"');
  return out;
}

double OneMinuteLoadAverage() {
  double load[1] = {0.0};
  return getloadavg(load, 1) == 1 ? load[0] : -1.0;
}

std::string FormatJsonReport(const LoadResult& r, double load_average) {
  std::string out = absl::StrFormat(
      "{\"rpc\":%s,\"clients\":%d,\"p50_us\":%d,\"p90_us\":%d,\"p99_us\":%d,\"rps\":%.1f,"
      "\"errors\":%d",
      JsonQuote(BenchRpcName(r.rpc)), r.clients, r.latency.Percentile(0.50),
      r.latency.Percentile(0.90), r.latency.Percentile(0.99), r.CallsPerSecond(), r.errors);
  if (r.rpc == BenchRpc::kIngest || r.rpc == BenchRpc::kMix) {
    absl::StrAppendFormat(&out, ",\"samples_per_s\":%.0f,\"samples\":%d", r.SamplesPerSecond(),
                          r.samples);
  }
  absl::StrAppendFormat(&out,
                        ",\"calls\":%d,\"seconds\":%.3f,\"mean_us\":%.1f,\"max_us\":%d,"
                        "\"channels\":%s,\"load_avg_1m\":%.2f,\"errors_by_code\":{",
                        r.ok_calls, r.elapsed_seconds, r.latency.mean(), r.latency.max(),
                        JsonQuote(ChannelModeName(r.channels)), load_average);
  bool first = true;
  for (const auto& [code, count] : r.errors_by_code) {
    absl::StrAppend(&out, first ? "" : ",", JsonQuote(code), ":", count);
    first = false;
  }
  absl::StrAppend(&out, "},\"late_calls\":", r.late_calls);
  if (r.rpc == BenchRpc::kMix) {
    absl::StrAppend(&out, ",\"by_rpc\":{");
    first = true;
    for (const auto& [rpc, part] : r.by_rpc) {
      absl::StrAppendFormat(&out,
                            "%s%s:{\"calls\":%d,\"errors\":%d,\"p50_us\":%d,\"p99_us\":%d,"
                            "\"max_us\":%d}",
                            first ? "" : ",", JsonQuote(rpc), part.ok_calls, part.errors,
                            part.latency.Percentile(0.50), part.latency.Percentile(0.99),
                            part.latency.max());
      first = false;
    }
    absl::StrAppend(&out, "}");
  }
  absl::StrAppend(&out, ",\"first_error\":", JsonQuote(r.first_error), "}");
  return out;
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
