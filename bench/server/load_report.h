// Output of fmpc-bench: one JSON line for scripts (deploy/bench.sh) and a short table for humans.
//
// JSON: exactly one line, keys in this order (the first seven are the stable contract):
//   {"rpc":"health","clients":8,"p50_us":212,"p90_us":380,"p99_us":911,"rps":31250.4,"errors":0,
//    "samples_per_s":...        (ingest only: acknowledged samples per second)
//    "calls":..., "seconds":..., "mean_us":..., "max_us":..., "channels":"per-thread",
//    "load_avg_1m":...,         (the machine's 1-minute load average at the end, -1 if unknown)
//    "errors_by_code":{"UNAVAILABLE":3}, "late_calls":0,
//    "by_rpc":{"ingest":{"calls":..,"errors":..,"p50_us":..,"p99_us":..,"max_us":..},...}
//                               (mix only; samples_per_s/samples appear for mix too),
//    "first_error":"..."}
// Latencies are integers in µs (histogram buckets, see latency_histogram.h), rates calls or
// samples per second of the measured window.
#ifndef FMPC_BENCH_SERVER_LOAD_REPORT_H_
#define FMPC_BENCH_SERVER_LOAD_REPORT_H_

#include <string>

#include "bench/server/load_generator.h"

namespace fmpc {

// One line, no trailing newline.
std::string FormatJsonReport(const LoadResult& result, double load_average);
// Several lines for a terminal, ending in a newline.
std::string FormatTextReport(const LoadResult& result, double load_average);
// The 1-minute load average from getloadavg(), or -1 when unavailable.
double OneMinuteLoadAverage();

}  // namespace fmpc

#endif  // FMPC_BENCH_SERVER_LOAD_REPORT_H_
