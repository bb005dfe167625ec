// LoadGenerator: the closed-loop gRPC load behind `fmpc-bench` (start here; the CLI is
// fmpc_bench_main.cc, the output format load_report.h).
//
// Model of the load: `clients` threads, each issuing one call at a time back to back (closed
// loop: the next call starts when the previous one has finished, so offered load = what the
// server sustains). Every thread first runs `warmup_seconds` of unrecorded calls (connection
// set-up, server caches, SQLite page cache), then `seconds` of recorded calls. A call that starts
// before the end of the measured window is completed and recorded (rates are over the time from
// the first recorded call's start to the last one's end); latency is the wall time of
// the blocking stub call (for ingest: open stream, write the batch, half-close, response), µs,
// from the steady clock.
//
// RPCs:
//   kHealth    grpc.health.v1.Health/Check with an empty service name: the transport floor. A
//              response other than SERVING counts as an error "NOT_SERVING".
//   kIngest    fmpc.v1.Historian/Ingest, one client stream per call carrying one IngestBatch of
//              `batch` samples (DUPLICATE_POLICY_REPLACE) spread round-robin over `ingest_tags`
//              shared tags "fmpc_bench.ingest.<j>". Timestamps are unique across threads and
//              calls: on each tag, thread t's k-th sample has base + k · clients + t µs, where
//              base = the wall clock at the start of the run (so a later run on the same
//              database writes new keys: one run advances a tag by far less than its duration).
//              A response whose accepted + replaced != batch counts as an error "REJECTED".
//   kPredict   fmpc.v1.Control/Predict of `horizon` steps with every input held at the middle of
//              its engineering range.
//   kOptimize  fmpc.v1.Control/OptimizeMove with every set point at the middle of its range.
//   kMix       ingest, predict and optimize interleaved on every thread by the weights
//              `mix_weights` (default 1:1:1: a fixed cycle, each thread starting at its own
//              offset), with per-RPC counts and latencies in LoadResult::by_rpc. Needs --model.
//   For predict/optimize the window comes from the historian (the server's default) or, with
//   window_from_request, a synthetic window (every value at the middle of its tag's range) is
//   sent in every request.
//
// Channels: kPerThread (default) gives every thread its own channel with its own TCP
// connection (a local subchannel pool, otherwise gRPC would let equal channels share one
// connection); kShared uses one channel for all threads (one HTTP/2 connection, calls
// multiplexed). docs/BENCHMARKS.md has the measurement behind the default.
//
// Errors: Run() returns INVALID_ARGUMENT for bad options (naming the flag), UNAVAILABLE when
// the server cannot be reached (one health check with a 5 s deadline before any load),
// NOT_FOUND / FAILED_PRECONDITION when the model is unknown or has no active rule set, and the
// server's status when a single probe call of the measured RPC fails (so a run never reports
// only errors). Errors during the run are counted per status code in LoadResult.
//
// Bounds: clients in [1, 256], seconds in (0, 3600], warmup in [0, 600], batch in [1, 100000],
// every call has a deadline (call_timeout). Only the given address is contacted.
//
// Thread-safety: Run() is a blocking call that owns all its threads; it may be called from one
// thread at a time per LoadGenerator (the object holds no state between runs).
#ifndef FMPC_BENCH_SERVER_LOAD_GENERATOR_H_
#define FMPC_BENCH_SERVER_LOAD_GENERATOR_H_

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "bench/server/latency_histogram.h"
#include "client/connection.h"

namespace fmpc {

enum class BenchRpc { kHealth, kPredict, kOptimize, kIngest, kMix };
enum class ChannelMode { kPerThread, kShared };

// "health", "predict", "optimize", "ingest", "mix"; INVALID_ARGUMENT naming --rpc otherwise.
absl::StatusOr<BenchRpc> ParseBenchRpc(absl::string_view name);
absl::string_view BenchRpcName(BenchRpc rpc);
// "per-thread", "shared"; INVALID_ARGUMENT naming --channels otherwise.
absl::StatusOr<ChannelMode> ParseChannelMode(absl::string_view name);
absl::string_view ChannelModeName(ChannelMode mode);

// The measured window and the warm-up of a run, as fmpc-bench's flags: seconds in (0, 3600],
// warm-up in [0, 600]; INVALID_ARGUMENT naming --seconds or --warmup.
absl::Status ValidateRunLength(double seconds, double warmup_seconds);

struct LoadOptions {
  ClientOptions client;  // server, token, TLS; ApplyEnvironment() is the caller's choice
  BenchRpc rpc = BenchRpc::kHealth;
  std::string model;            // required for predict / optimize
  int clients = 1;              // threads, [1, 256]
  double seconds = 5.0;         // measured window per thread, s, (0, 3600]
  double warmup_seconds = 1.0;  // unrecorded calls first, s, [0, 600]
  int batch = 10000;            // ingest: samples per call, [1, 100000]
  int ingest_tags = 4;          // ingest: tags the samples are spread over, [1, 1000]
  int horizon = 10;             // predict: steps, [1, 200]
  bool window_from_request = false;
  ChannelMode channels = ChannelMode::kPerThread;
  std::chrono::milliseconds call_timeout{10000};  // deadline of every call, [1 ms, 600 s]
  // mix: relative weights of ingest, predict, optimize, each in [0, 100], sum >= 1.
  int mix_weights[3] = {1, 1, 1};

  // Checks every field; errors name the flag ("--clients: must be in [1, 256], got 0").
  absl::Status Validate() const;
};

// One RPC's share of a mix run.
struct RpcTally {
  LatencyHistogram latency;  // OK calls, µs
  std::int64_t ok_calls = 0;
  std::int64_t errors = 0;
  void Merge(const RpcTally& other) {
    latency.Merge(other.latency);
    ok_calls += other.ok_calls;
    errors += other.errors;
  }
};

struct LoadResult {
  BenchRpc rpc = BenchRpc::kHealth;
  int clients = 0;
  ChannelMode channels = ChannelMode::kPerThread;
  LatencyHistogram latency;  // OK calls of the measured window only, µs
  std::int64_t ok_calls = 0;
  std::int64_t errors = 0;                             // failed calls of the measured window
  std::map<std::string, std::int64_t> errors_by_code;  // "UNAVAILABLE" → count, …
  std::string first_error;   // "CODE: message" of the first failed call, empty if none
  std::int64_t samples = 0;  // ingest: samples acknowledged (accepted + replaced) in the window
  // Calls (OK or not) that took longer than call_timeout + 1 s: a deadline not honoured.
  std::int64_t late_calls = 0;
  // mix only: per RPC ("ingest", "predict", "optimize").
  std::map<std::string, RpcTally> by_rpc;
  // Measured window: the first recorded call's start to the last recorded call's end, s.
  double elapsed_seconds = 0.0;

  // OK calls per second over the measured window; 0 when nothing ran.
  double CallsPerSecond() const;
  // Acknowledged samples per second (ingest); 0 otherwise.
  double SamplesPerSecond() const;
};

class LoadGenerator {
 public:
  explicit LoadGenerator(LoadOptions options) : options_(std::move(options)) {}

  // Validates, probes the server (see the header comment), runs the load, merges the threads.
  absl::StatusOr<LoadResult> Run();

 private:
  LoadOptions options_;
};

}  // namespace fmpc

#endif  // FMPC_BENCH_SERVER_LOAD_GENERATOR_H_
