#include "bench/server/plant_loops.h"

#include <algorithm>
#include <atomic>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "bench/server/bench_fixture.h"
#include "bench/server/load_generator.h"
#include "bench/server/load_report.h"
#include "core/base/round.h"
#include "core/base/status_macros.h"
#include "nlohmann/json.hpp"

namespace fmpc {
namespace {

using Clock = std::chrono::steady_clock;

constexpr std::int64_t kTsUs = 1'000'000;  // The bench model's sample period.
constexpr int kHistorySamples = 5;         // Written before the first move: a full window.

std::string LoopModel(int i) { return absl::StrCat("fmpc_bench.loop.", i); }

// What one loop measured in the window.
struct LoopTally {
  LatencyHistogram move_latency;
  LatencyHistogram ingest_latency;
  std::int64_t samples = 0;
  std::int64_t missed = 0;
  std::map<std::string, std::int64_t> errors_by_code;
  std::string first_error;
};

// One loop: its plant, its tags and the calls of one sample.
class Loop {
 public:
  Loop(const Connection& connection, int index, std::int64_t base_us, const PlantLoopsOptions& o)
      : connection_(connection),
        model_(LoopModel(index)),
        base_us_(base_us),
        timeout_(o.call_timeout) {}

  // The samples before the first move (u held, y at its steady state).
  absl::Status WriteHistory() {
    y_ = 8.0 * u_;  // Steady state of y = 0.9 y + 0.8 u.
    for (int j = 0; j < kHistorySamples; ++j) {
      FMPC_RETURN_IF_ERROR(Ingest(k_, k_ - 1));
      ++k_;
    }
    return absl::OkStatus();
  }

  // Sample k: y_k and u_{k-1} to the historian, the move, the plant's step. Records the
  // latencies; returns the failure, if any.
  absl::Status Step(LoopTally& tally, bool record) {
    const Clock::time_point written = Clock::now();
    FMPC_RETURN_IF_ERROR(Ingest(k_, k_ - 1));
    if (record) tally.ingest_latency.Record(Micros(Clock::now() - written));
    fmpc::v1::OptimizeMoveRequest request;
    request.set_model(model_);
    fmpc::v1::TagValue* sp = request.add_set_points();
    sp->set_tag(model_ + ".y");
    sp->set_value((k_ / 30) % 2 == 0 ? 3.0 : 6.0);
    fmpc::v1::OptimizeMoveResponse response;
    auto context = connection_.NewContext(timeout_);
    const Clock::time_point t0 = Clock::now();
    const grpc::Status s = connection_.control().OptimizeMove(context.get(), request, &response);
    if (!s.ok()) return Failed("OptimizeMove", s);
    if (record) tally.move_latency.Record(Micros(Clock::now() - t0));
    if (response.move_size() > 0) u_ = std::clamp(response.move(0).value(), 0.0, 1.0);
    y_ = 0.9 * y_ + 0.8 * u_;
    ++k_;
    return absl::OkStatus();
  }

  // Skips one sample (the loop fell behind): the plant goes on with u held.
  void Skip() {
    y_ = 0.9 * y_ + 0.8 * u_;
    ++k_;
  }

 private:
  static std::int64_t Micros(Clock::duration d) {
    return std::chrono::duration_cast<std::chrono::microseconds>(d).count();
  }
  static absl::Status Failed(const char* rpc, const grpc::Status& s) {
    return absl::Status(static_cast<absl::StatusCode>(s.error_code()),
                        absl::StrCat(rpc, ": ", s.error_message()));
  }

  absl::Status Ingest(std::int64_t y_at, std::int64_t u_at) {
    fmpc::v1::IngestBatch batch;
    batch.set_duplicate_policy(fmpc::v1::DUPLICATE_POLICY_REPLACE);
    fmpc::v1::Sample* y = batch.add_samples();
    y->set_tag(model_ + ".y");
    y->set_timestamp_us(base_us_ + y_at * kTsUs);
    y->set_value(y_);
    if (u_at >= 0) {
      fmpc::v1::Sample* u = batch.add_samples();
      u->set_tag(model_ + ".u");
      u->set_timestamp_us(base_us_ + u_at * kTsUs);
      u->set_value(u_);
    }
    fmpc::v1::IngestResponse response;
    auto context = connection_.NewContext(timeout_);
    auto writer = connection_.historian().Ingest(context.get(), &response);
    writer->Write(batch);
    writer->WritesDone();
    const grpc::Status s = writer->Finish();
    if (!s.ok()) return Failed("Ingest", s);
    if (response.rejected() > 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("Ingest: ", response.rejected(), " samples rejected"));
    }
    return absl::OkStatus();
  }

  const Connection& connection_;
  const std::string model_;
  const std::int64_t base_us_;
  const std::chrono::milliseconds timeout_;
  std::int64_t k_ = 0;
  double u_ = 0.5;
  double y_ = 4.0;
};

void CountError(const absl::Status& s, LoopTally& tally) {
  ++tally.errors_by_code[std::string(absl::StatusCodeToString(s.code()))];
  if (tally.first_error.empty()) {
    tally.first_error = absl::StrCat(absl::StatusCodeToString(s.code()), ": ", s.message());
  }
}

// Runs loop `index` until `end`: a sample is due every period from its phase; samples due before
// `record_from` are not recorded.
void RunLoop(Loop& loop, Clock::time_point first_due, Clock::time_point record_from,
             Clock::time_point end, Clock::duration period, LoopTally& tally) {
  for (Clock::time_point due = first_due; due < end; due += period) {
    const bool record = due >= record_from;
    if (Clock::now() >= due + period) {  // This sample's period is over: skipped.
      loop.Skip();
      if (record) {
        ++tally.samples;
        ++tally.missed;
      }
      continue;
    }
    std::this_thread::sleep_until(due);
    const absl::Status s = loop.Step(tally, record);
    if (!record) continue;
    ++tally.samples;
    if (!s.ok()) {
      ++tally.missed;
      CountError(s, tally);
    } else if (Clock::now() > due + period) {
      ++tally.missed;
    }
  }
}

// Prepares the models that are missing, four at a time.
absl::Status PrepareModels(const Connection& connection, int models) {
  std::atomic<int> next{0};
  absl::Mutex mu;
  absl::Status first;
  std::vector<std::thread> threads;
  for (int t = 0; t < std::min(models, 4); ++t) {
    threads.emplace_back([&] {
      for (int i = next++; i < models; i = next++) {
        const absl::Status s = PrepareBenchModel(connection, LoopModel(i));
        absl::MutexLock lock(&mu);
        if (!s.ok() && first.ok()) first = s;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  return first;
}

}  // namespace

absl::Status PlantLoopsOptions::Validate() const {
  if (models < 1 || models > 2000) {
    return absl::InvalidArgumentError(absl::StrCat("--models: must be in [1, 2000], got ", models));
  }
  if (period < std::chrono::milliseconds(10) || period > std::chrono::milliseconds(60000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--period-ms: must be in [10, 60000], got ", period.count()));
  }
  FMPC_RETURN_IF_ERROR(ValidateRunLength(seconds, warmup_seconds));
  if (channels < 1 || channels > 256) {
    return absl::InvalidArgumentError(
        absl::StrCat("channels: must be in [1, 256], got ", channels));
  }
  return absl::OkStatus();
}

bool PlantLoopsResult::Held(double p99_fraction) const {
  const double limit_us = p99_fraction * static_cast<double>(period.count()) * 1000.0;
  return samples > 0 && missed == 0 &&
         static_cast<double>(move_latency.Percentile(0.99)) <= limit_us;
}

std::string PlantLoopsResult::Json(double p99_fraction) const {
  nlohmann::ordered_json out;
  out["rpc"] = "loops";
  out["models"] = models;
  out["period_ms"] = static_cast<int>(period.count());
  out["samples"] = samples;
  out["missed"] = missed;
  out["move_p50_us"] = move_latency.Percentile(0.5);
  out["move_p99_us"] = move_latency.Percentile(0.99);
  out["move_max_us"] = move_latency.max();
  out["ingest_p50_us"] = ingest_latency.Percentile(0.5);
  out["ingest_p99_us"] = ingest_latency.Percentile(0.99);
  out["moves_per_s"] = RoundTo(
      elapsed_seconds > 0 ? static_cast<double>(move_latency.count()) / elapsed_seconds : 0.0, 1);
  out["held"] = Held(p99_fraction);
  out["p99_limit_fraction"] = RoundTo(p99_fraction, 3);
  out["seconds"] = RoundTo(elapsed_seconds, 3);
  out["prepare_seconds"] = RoundTo(prepare_seconds, 1);
  out["errors_by_code"] = nlohmann::ordered_json::object();
  for (const auto& [code, n] : errors_by_code) out["errors_by_code"][code] = n;
  out["first_error"] = first_error;
  // Replace, not throw, on invalid UTF-8: an error text may carry any bytes.
  return out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

absl::StatusOr<PlantLoopsResult> RunPlantLoops(const PlantLoopsOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  std::vector<std::unique_ptr<Connection>> connections;
  for (int c = 0; c < std::min(options.channels, options.models); ++c) {
    absl::StatusOr<std::unique_ptr<Connection>> connection = Connection::Connect(options.client);
    if (!connection.ok()) return connection.status();
    connections.push_back(*std::move(connection));
  }
  PlantLoopsResult result;
  result.models = options.models;
  result.period = options.period;
  const Clock::time_point prepare_start = Clock::now();
  FMPC_RETURN_IF_ERROR(PrepareModels(*connections.front(), options.models));
  result.prepare_seconds = std::chrono::duration<double>(Clock::now() - prepare_start).count();

  const std::int64_t base_us = absl::ToUnixMicros(absl::Now());
  std::vector<std::unique_ptr<Loop>> loops;
  for (int i = 0; i < options.models; ++i) {
    loops.push_back(std::make_unique<Loop>(
        *connections[static_cast<std::size_t>(i) % connections.size()], i, base_us, options));
    FMPC_RETURN_IF_ERROR(loops.back()->WriteHistory());
  }
  const Clock::duration period = options.period;
  const Clock::time_point start = Clock::now() + std::chrono::milliseconds(100);
  const auto seconds = [](double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
  };
  const Clock::time_point record_from = start + seconds(options.warmup_seconds);
  const Clock::time_point end = record_from + seconds(options.seconds);
  std::vector<LoopTally> tallies(loops.size());
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < loops.size(); ++i) {
    const Clock::time_point first_due =
        start + period * static_cast<std::int64_t>(i) / static_cast<std::int64_t>(loops.size());
    threads.emplace_back(
        [&, i, first_due] { RunLoop(*loops[i], first_due, record_from, end, period, tallies[i]); });
  }
  for (std::thread& t : threads) t.join();
  result.elapsed_seconds = options.seconds;
  for (const LoopTally& t : tallies) {
    result.move_latency.Merge(t.move_latency);
    result.ingest_latency.Merge(t.ingest_latency);
    result.samples += t.samples;
    result.missed += t.missed;
    for (const auto& [code, n] : t.errors_by_code) result.errors_by_code[code] += n;
    if (result.first_error.empty()) result.first_error = t.first_error;
  }
  return result;
}

}  // namespace fmpc
