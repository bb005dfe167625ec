// fmpc-server's Prometheus metrics, rendered in the text exposition format (version 0.0.4) for
// GET /metrics on the HTTP port (server/http_endpoint.h). Names follow Prometheus conventions:
//
//   fmpc_rpc_requests_total{method,code}          counter, every finished gRPC call
//   fmpc_rpc_duration_seconds{method}             histogram, acceptance to status
//   fmpc_ingest_samples_total                     counter, samples accepted by Ingest
//   fmpc_solves_total{status,rung}                counter, OptimizeMove answers
//   fmpc_solver_iterations_total                  counter, Ipopt iterations of those answers
//   fmpc_queue_depth{queue}                       gauge, at scrape time (storage, solver)
//   fmpc_model_active_rule_set_version{model}     gauge, at scrape time (0: none)
//   fmpc_models                                   gauge, models loaded
//
// Thread-safety: every method may be called from any thread.
#ifndef FMPC_SERVER_METRICS_H_
#define FMPC_SERVER_METRICS_H_

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"

namespace fmpc {

// What is read at scrape time rather than counted.
struct MetricsSnapshot {
  std::vector<std::pair<std::string, int64_t>> queue_depths;              // queue → depth
  std::vector<std::pair<std::string, int64_t>> active_rule_set_versions;  // model → version
};

class Metrics {
 public:
  // Upper bounds of the duration histogram, seconds (+Inf is implied).
  static constexpr std::array<double, 14> kDurationBuckets = {
      0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10};

  // One finished call: its full method ("/fmpc.v1.Control/OptimizeMove"), status code name
  // ("OK", "INVALID_ARGUMENT") and duration.
  void RecordRpc(absl::string_view method, absl::string_view code, double seconds);
  void RecordIngestedSamples(int64_t accepted);
  // One OptimizeMove answer: the SolverStatus and FallbackRung names and its iterations.
  void RecordSolve(absl::string_view status, absl::string_view rung, int64_t iterations);

  std::string Render(const MetricsSnapshot& snapshot) const;

 private:
  struct Histogram {
    std::array<int64_t, kDurationBuckets.size()> buckets{};  // not cumulative
    int64_t count = 0;
    double sum = 0.0;
  };
  mutable absl::Mutex mu_;
  std::map<std::pair<std::string, std::string>, int64_t> requests_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, Histogram> durations_ ABSL_GUARDED_BY(mu_);
  std::map<std::pair<std::string, std::string>, int64_t> solves_ ABSL_GUARDED_BY(mu_);
  int64_t ingested_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t iterations_ ABSL_GUARDED_BY(mu_) = 0;
};

// A label value as the exposition format writes it: backslash, double quote and newline escaped.
std::string EscapeLabelValue(absl::string_view value);

}  // namespace fmpc

#endif  // FMPC_SERVER_METRICS_H_
