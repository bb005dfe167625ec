// fmpc-bench: closed-loop load generator for fmpc-server (docs/BENCHMARKS.md).
//
//   fmpc-bench --server ADDR [--token T] [--ca-cert F] --rpc health|predict|optimize|ingest|mix
//              [--model NAME] --clients N --seconds S [--warmup S] [--batch N] [--json]
//              [--mix I:P:O] [--prepare-model NAME]
//   fmpc-bench --server ADDR --rpc loops --models M --period-ms P --seconds S [--warmup S]
//              (bench/server/plant_loops.h: M closed loops, one Ingest and one OptimizeMove per
//              period each; prints one JSON line)
//
// Exit codes: 0 when the run finished and no call failed; 1 when the run could not start
// (unreachable server, unknown model, probe call failed) or some calls failed; 2 for a bad
// command line.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <string>

#include "bench/server/bench_fixture.h"
#include "bench/server/load_generator.h"
#include "bench/server/load_report.h"
#include "bench/server/plant_loops.h"
#include "client/cli/connection_flags.h"
#include "fmpc/version.h"

namespace {

// The command line, as parsed; converted into the options of one mode.
struct Flags {
  fmpc::LoadOptions load;
  fmpc::PlantLoopsOptions loops;
  std::string rpc;
  std::string channels = "per-thread";
  std::string mix = "1:1:1";
  std::string prepare_model;
  bool json = false;
  int timeout_ms = 10000;
  int period_ms = 1000;
};

void AddFlags(CLI::App& app, Flags& f) {
  fmpc::LoadOptions& o = f.load;
  fmpc::cli::AddConnectionFlags(app, o.client);
  app.add_option("--tls-server-name", o.client.tls_server_name,
                 "name checked in the server certificate");
  app.add_option("--rpc", f.rpc, "health | predict | optimize | ingest | mix | loops")->required();
  app.add_option("--models", f.loops.models, "loops: closed loops, one model each (default 10)");
  app.add_option("--period-ms", f.period_ms,
                 "loops: sample period of every loop, ms (default 1000)");
  app.add_option("--mix", f.mix, "mix: weights ingest:predict:optimize (default 1:1:1)");
  app.add_option("--model", o.model, "model name (predict, optimize)");
  app.add_option("--clients", o.clients, "client threads, closed loop (not for loops)");
  app.add_option("--seconds", o.seconds, "measured window, s")->required();
  app.add_option("--warmup", o.warmup_seconds, "unrecorded warm-up, s (default 1)");
  app.add_option("--batch", o.batch, "ingest: samples per call (default 10000)");
  app.add_option("--ingest-tags", o.ingest_tags,
                 "ingest: tags the samples are spread over (default 4)");
  app.add_option("--horizon", o.horizon, "predict: steps (default 10)");
  app.add_flag("--window-from-request", o.window_from_request,
               "predict/optimize: send a synthetic window instead of reading the historian");
  app.add_option("--channels", f.channels, "per-thread (default) | shared");
  app.add_option("--timeout-ms", f.timeout_ms, "deadline of every call, ms (default 10000)");
  app.add_flag("--json", f.json, "print one JSON line");
  app.add_option("--prepare-model", f.prepare_model,
                 "first ingest a first-order plant run and build this model unless it exists "
                 "(bench/server/bench_fixture.h)");
}

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "fmpc-bench: %s: %s\n", absl::StatusCodeToString(status.code()).c_str(),
               std::string(status.message()).c_str());
  return code;
}

// Every --rpc but loops: the closed-loop load, after --prepare-model if asked.
int RunLoad(Flags& f) {
  fmpc::LoadOptions& options = f.load;
  if (std::sscanf(f.mix.c_str(), "%d:%d:%d", &options.mix_weights[0], &options.mix_weights[1],
                  &options.mix_weights[2]) != 3) {
    std::fprintf(stderr, "fmpc-bench: --mix: expected I:P:O weights like 2:1:1, got '%s'\n",
                 f.mix.c_str());
    return 2;
  }
  absl::StatusOr<fmpc::BenchRpc> rpc = fmpc::ParseBenchRpc(f.rpc);
  absl::StatusOr<fmpc::ChannelMode> channels = fmpc::ParseChannelMode(f.channels);
  absl::Status valid = !rpc.ok() ? rpc.status() : channels.status();
  if (valid.ok()) {
    options.rpc = *rpc;
    options.channels = *channels;
    valid = options.Validate();
  }
  if (!valid.ok()) {
    std::fprintf(stderr, "fmpc-bench: %s\n", std::string(valid.message()).c_str());
    return 2;
  }
  if (!f.prepare_model.empty()) {
    absl::StatusOr<std::unique_ptr<fmpc::Connection>> connection =
        fmpc::Connection::Connect(options.client);
    absl::Status prepared = connection.ok() ? fmpc::PrepareBenchModel(**connection, f.prepare_model)
                                            : connection.status();
    if (!prepared.ok()) return Fail(1, prepared);
  }
  absl::StatusOr<fmpc::LoadResult> result = fmpc::LoadGenerator(options).Run();
  if (!result.ok()) return Fail(1, result.status());
  const double load = fmpc::OneMinuteLoadAverage();
  if (f.json) {
    std::printf("%s\n", fmpc::FormatJsonReport(*result, load).c_str());
  } else {
    std::printf("%s", fmpc::FormatTextReport(*result, load).c_str());
  }
  if (result->errors > 0) {
    std::fprintf(stderr, "fmpc-bench: %lld call(s) failed; first: %s\n",
                 static_cast<long long>(result->errors), result->first_error.c_str());
    return 1;
  }
  return 0;
}

// --rpc loops: its own run and report (one JSON line either way).
int RunLoops(fmpc::PlantLoopsOptions options) {
  absl::StatusOr<fmpc::PlantLoopsResult> result = fmpc::RunPlantLoops(options);
  if (!result.ok()) {
    return Fail(result.status().code() == absl::StatusCode::kInvalidArgument ? 2 : 1,
                result.status());
  }
  std::printf("%s\n", result->Json(options.p99_fraction).c_str());
  std::int64_t failed = 0;
  for (const auto& [code, n] : result->errors_by_code) failed += n;
  if (failed > 0) {
    std::fprintf(stderr, "fmpc-bench: %lld call(s) failed; first: %s\n",
                 static_cast<long long>(failed), result->first_error.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fmpc-bench: closed-loop gRPC load generator for fmpc-server"};
  app.set_version_flag("--version", std::string("fmpc-bench ") + FMPC_VERSION);
  app.option_defaults()->always_capture_default();  // --help shows the defaults
  Flags flags;
  AddFlags(app, flags);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version exit 0; a bad command line 2
  }
  fmpc::LoadOptions& options = flags.load;
  options.client.ApplyEnvironment();
  options.call_timeout = std::chrono::milliseconds(flags.timeout_ms);
  if (flags.rpc != "loops") return RunLoad(flags);
  fmpc::PlantLoopsOptions& loops = flags.loops;
  loops.client = options.client;
  loops.period = std::chrono::milliseconds(flags.period_ms);
  loops.seconds = options.seconds;
  loops.warmup_seconds = options.warmup_seconds;
  loops.call_timeout = options.call_timeout;
  return RunLoops(loops);
}
