// fmpc-bench: closed-loop load generator for fmpc-server (docs/BENCHMARKS.md).
//
//   fmpc-bench --server ADDR [--token T] [--ca-cert F] --rpc health|predict|optimize|ingest
//              [--model NAME] --clients N --seconds S [--warmup S] [--batch N] [--json]
//
// Exit codes: 0 when the run finished and no call failed; 1 when the run could not start
// (unreachable server, unknown model, probe call failed) or some calls failed; 2 for a bad
// command line.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "bench/server/load_generator.h"
#include "bench/server/load_report.h"

int main(int argc, char** argv) {
  CLI::App app{"fmpc-bench: closed-loop gRPC load generator for fmpc-server"};
  fmpc::LoadOptions options;
  std::string rpc_name;
  std::string channels_name = "per-thread";
  bool tls = false;
  bool json = false;
  int timeout_ms = 10000;
  app.add_option("--server", options.client.server,
                 "host:port (default $FMPC_SERVER or 127.0.0.1:50051)");
  app.add_option("--token", options.client.token, "bearer token (default $FMPC_TOKEN)");
  app.add_option("--ca-cert", options.client.ca_cert_path,
                 "PEM CA file; turns TLS on (default $FMPC_CA_CERT)");
  app.add_flag("--tls", tls, "TLS with the system roots");
  app.add_option("--tls-server-name", options.client.tls_server_name,
                 "name checked in the server certificate");
  app.add_option("--rpc", rpc_name, "health | predict | optimize | ingest")->required();
  app.add_option("--model", options.model, "model name (predict, optimize)");
  app.add_option("--clients", options.clients, "client threads, closed loop")->required();
  app.add_option("--seconds", options.seconds, "measured window, s")->required();
  app.add_option("--warmup", options.warmup_seconds, "unrecorded warm-up, s (default 1)");
  app.add_option("--batch", options.batch, "ingest: samples per call (default 10000)");
  app.add_option("--ingest-tags", options.ingest_tags,
                 "ingest: tags the samples are spread over (default 4)");
  app.add_option("--horizon", options.horizon, "predict: steps (default 10)");
  app.add_flag("--window-from-request", options.window_from_request,
               "predict/optimize: send a synthetic window instead of reading the historian");
  app.add_option("--channels", channels_name, "per-thread (default) | shared");
  app.add_option("--timeout-ms", timeout_ms, "deadline of every call, ms (default 10000)");
  app.add_flag("--json", json, "print one JSON line");
  CLI11_PARSE(app, argc, argv);

  options.client.tls = tls;
  options.client.ApplyEnvironment();
  options.call_timeout = std::chrono::milliseconds(timeout_ms);
  absl::StatusOr<fmpc::BenchRpc> rpc = fmpc::ParseBenchRpc(rpc_name);
  absl::StatusOr<fmpc::ChannelMode> channels = fmpc::ParseChannelMode(channels_name);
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

  absl::StatusOr<fmpc::LoadResult> result = fmpc::LoadGenerator(options).Run();
  if (!result.ok()) {
    std::fprintf(stderr, "fmpc-bench: %s: %s\n",
                 absl::StatusCodeToString(result.status().code()).c_str(),
                 std::string(result.status().message()).c_str());
    return 1;
  }
  const double load = fmpc::OneMinuteLoadAverage();
  if (json) {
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
