#include "server/metrics.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace fmpc {

std::string EscapeLabelValue(absl::string_view value) {
  std::string out;
  out.reserve(value.size());
  for (char c : value) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '"') {
      out += "\\\"";
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

void Metrics::RecordRpc(absl::string_view method, absl::string_view code, double seconds) {
  absl::MutexLock lock(&mu_);
  ++requests_[{std::string(method), std::string(code)}];
  Histogram& h = durations_[std::string(method)];
  size_t b = 0;
  while (b < kDurationBuckets.size() && seconds > kDurationBuckets[b]) ++b;
  if (b < kDurationBuckets.size()) ++h.buckets[b];
  ++h.count;
  h.sum += seconds;
}

void Metrics::RecordIngestedSamples(int64_t accepted) {
  absl::MutexLock lock(&mu_);
  ingested_ += accepted;
}

void Metrics::RecordSolve(absl::string_view status, absl::string_view rung, int64_t iterations) {
  absl::MutexLock lock(&mu_);
  ++solves_[{std::string(status), std::string(rung)}];
  iterations_ += iterations;
}

namespace {

void Header(std::string* out, absl::string_view name, absl::string_view type,
            absl::string_view help) {
  absl::StrAppend(out, "# HELP ", name, " ", help, "\n# TYPE ", name, " ", type, "\n");
}

std::string Number(double v) { return absl::StrFormat("%.17g", v); }

}  // namespace

std::string Metrics::Render(const MetricsSnapshot& snapshot) const {
  std::string out;
  absl::MutexLock lock(&mu_);
  Header(&out, "fmpc_rpc_requests_total", "counter", "Finished gRPC calls by method and code.");
  for (const auto& [key, n] : requests_) {
    absl::StrAppend(&out, "fmpc_rpc_requests_total{method=\"", EscapeLabelValue(key.first),
                    "\",code=\"", EscapeLabelValue(key.second), "\"} ", n, "\n");
  }
  Header(&out, "fmpc_rpc_duration_seconds", "histogram",
         "gRPC call duration from acceptance to status, seconds.");
  for (const auto& [method, h] : durations_) {
    const std::string m = EscapeLabelValue(method);
    int64_t cumulative = 0;
    for (size_t b = 0; b < kDurationBuckets.size(); ++b) {
      cumulative += h.buckets[b];
      absl::StrAppend(&out, "fmpc_rpc_duration_seconds_bucket{method=\"", m, "\",le=\"",
                      Number(kDurationBuckets[b]), "\"} ", cumulative, "\n");
    }
    absl::StrAppend(&out, "fmpc_rpc_duration_seconds_bucket{method=\"", m, "\",le=\"+Inf\"} ",
                    h.count, "\n", "fmpc_rpc_duration_seconds_sum{method=\"", m, "\"} ",
                    Number(h.sum), "\n", "fmpc_rpc_duration_seconds_count{method=\"", m, "\"} ",
                    h.count, "\n");
  }
  Header(&out, "fmpc_ingest_samples_total", "counter", "Samples accepted by Ingest.");
  absl::StrAppend(&out, "fmpc_ingest_samples_total ", ingested_, "\n");
  Header(&out, "fmpc_solves_total", "counter", "OptimizeMove answers by solver status and rung.");
  for (const auto& [key, n] : solves_) {
    absl::StrAppend(&out, "fmpc_solves_total{status=\"", EscapeLabelValue(key.first), "\",rung=\"",
                    EscapeLabelValue(key.second), "\"} ", n, "\n");
  }
  Header(&out, "fmpc_solver_iterations_total", "counter",
         "Ipopt iterations of the OptimizeMove answers.");
  absl::StrAppend(&out, "fmpc_solver_iterations_total ", iterations_, "\n");
  Header(&out, "fmpc_queue_depth", "gauge", "Jobs waiting in a server queue.");
  for (const auto& [queue, depth] : snapshot.queue_depths) {
    absl::StrAppend(&out, "fmpc_queue_depth{queue=\"", EscapeLabelValue(queue), "\"} ", depth,
                    "\n");
  }
  Header(&out, "fmpc_model_active_rule_set_version", "gauge",
         "The active rule-set version of each loaded model (0: none).");
  for (const auto& [model, version] : snapshot.active_rule_set_versions) {
    absl::StrAppend(&out, "fmpc_model_active_rule_set_version{model=\"", EscapeLabelValue(model),
                    "\"} ", version, "\n");
  }
  Header(&out, "fmpc_models", "gauge", "Models loaded by the server.");
  absl::StrAppend(&out, "fmpc_models ", snapshot.active_rule_set_versions.size(), "\n");
  return out;
}

}  // namespace fmpc
