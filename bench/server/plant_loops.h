// PlantLoops: `fmpc-bench --rpc loops`, a plant's worth of closed loops on one server.
//
// M loops, each its own model "fmpc_bench.loop.<i>" (prepared by PrepareBenchModel when missing:
// the first-order plant y[k+1] = 0.9 y[k] + 0.8 u[k], Ts = 1 s, on tags "<model>.y", "<model>.u",
// the server's default model spec) and its own simulated plant. Every `period`, each loop does
// what a DCS does at a sample: one Ingest (y_k at t_k and the input u_{k-1} applied since
// t_{k-1}), one OptimizeMove with the window from the historian and a set point that steps
// between 3 and 6 every 30 samples, and applies the move to its plant. Sample k of every loop is
// stamped t_k = base + k · Ts (base: the wall clock at the start, so a second run writes new
// keys), whatever the real period, so the server sees a plant sampled at its Ts.
//
// Loop i's samples are due at start + (i / M + k) · period: the loops are spread evenly over the
// period, as a DCS's scan is. One thread per loop; the loops share `channels` channels.
//
// A sample is *missed* when its move is not answered within its period (the answer comes after
// the next sample is due) or when it fails; a loop that falls behind skips the samples whose
// period has already passed, each counted missed. The run holds when no sample is missed and the
// move latency's p99 is at most `p99_fraction` (10 %) of the period.
//
// Errors: INVALID_ARGUMENT for bad options naming the flag; the failing preparation call's status.
#ifndef FMPC_BENCH_SERVER_PLANT_LOOPS_H_
#define FMPC_BENCH_SERVER_PLANT_LOOPS_H_

#include <chrono>
#include <cstdint>
#include <map>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "bench/server/latency_histogram.h"
#include "client/connection.h"

namespace fmpc {

struct PlantLoopsOptions {
  ClientOptions client;
  int models = 10;                         // loops, [1, 2000]
  std::chrono::milliseconds period{1000};  // [10 ms, 60 s]
  double seconds = 60.0;                   // measured, (0, 3600]
  double warmup_seconds = 5.0;             // unrecorded first, [0, 600]
  int channels = 8;                        // shared by the loops, [1, 256]
  std::chrono::milliseconds call_timeout{10000};
  double p99_fraction = 0.10;

  absl::Status Validate() const;  // Errors name the flag ("--models: ...").
};

struct PlantLoopsResult {
  int models = 0;
  std::chrono::milliseconds period{0};
  LatencyHistogram move_latency;    // OptimizeMove, answered samples of the window, µs
  LatencyHistogram ingest_latency;  // Ingest of the same samples, µs
  std::int64_t samples = 0;         // samples due in the measured window, over all loops
  std::int64_t missed = 0;          // of those: late, failed or skipped
  std::map<std::string, std::int64_t> errors_by_code;
  std::string first_error;
  double elapsed_seconds = 0.0;
  double prepare_seconds = 0.0;  // models prepared before the run (0 when all existed)

  // No sample missed and p99 move latency within the fraction of the period.
  bool Held(double p99_fraction) const;
  // One JSON line (docs/BENCHMARKS.md).
  std::string Json(double p99_fraction) const;
};

// Prepares the missing models, then runs the loops.
absl::StatusOr<PlantLoopsResult> RunPlantLoops(const PlantLoopsOptions& options);

}  // namespace fmpc

#endif  // FMPC_BENCH_SERVER_PLANT_LOOPS_H_
