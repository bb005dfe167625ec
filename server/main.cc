// fmpc-server --db PATH [--listen ADDR] [--http-listen ADDR] [--config FILE] [--insecure]
//             [--log-level LEVEL]
//
// Exit codes: 0 after a clean drain on SIGTERM/SIGINT; 2 for a bad command line or config;
// 1 when the server cannot start (database, port).
#include <pthread.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "fmpc/version.h"
#include "server/config.h"
#include "server/logging.h"
#include "server/server.h"

int main(int argc, char** argv) {
  CLI::App app{"fmpc-server: fractal rule-based models and NMPC over gRPC"};
  app.set_version_flag("--version", std::string("fmpc-server ") + FMPC_VERSION);
  app.option_defaults()->always_capture_default();  // --help shows the defaults
  std::string config_path;
  std::string db;
  std::string listen;
  std::string log_level;
  bool insecure = false;
  int drain_seconds = 30;
  app.add_option("--config", config_path, "TOML configuration file")->check(CLI::ExistingFile);
  app.add_option("--db", db, "SQLite database file (overrides db in the config)");
  app.add_option("--listen", listen,
                 "host:port, [v6]:port or unix:/path (default 127.0.0.1:50051)");
  std::string http_listen;
  app.add_option("--http-listen", http_listen,
                 "HTTP port for GET /metrics and the operator page /, host:port (default off; "
                 "loopback unless --insecure)");
  app.add_flag("--insecure", insecure,
               "allow a non-loopback listener without TLS and tokens (never in production)");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  app.add_option("--drain-seconds", drain_seconds, "grace period for in-flight calls on SIGTERM")
      ->check(CLI::Range(0, 3600));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version exit 0; a bad command line 2
  }

  fmpc::ServerConfig config;
  if (!config_path.empty()) {
    absl::StatusOr<fmpc::ServerConfig> loaded = fmpc::LoadServerConfig(config_path);
    if (!loaded.ok()) {
      std::fprintf(stderr, "fmpc-server: %s\n", std::string(loaded.status().message()).c_str());
      return 2;
    }
    config = *std::move(loaded);
  }
  if (!db.empty()) config.db_path = db;
  if (!listen.empty()) config.listen = listen;
  if (!http_listen.empty()) config.http_listen = http_listen;
  if (!log_level.empty()) config.log_level = log_level;
  if (insecure) config.insecure = true;
  if (absl::Status valid = config.Validate(); !valid.ok()) {
    std::fprintf(stderr, "fmpc-server: %s\n", std::string(valid.message()).c_str());
    return 2;
  }
  fmpc::InitLogging(config.log_level);

  // Block the stop signals in every thread (gRPC's and the store's inherit this mask), and wait
  // for them synchronously below: no work in an async signal handler.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  absl::StatusOr<std::unique_ptr<fmpc::FmpcServer>> server = fmpc::FmpcServer::Start(config);
  if (!server.ok()) {
    spdlog::error("event=start_failed code={} message=\"{}\"",
                  absl::StatusCodeToString(server.status().code()),
                  std::string(server.status().message()));
    return 1;
  }
  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  spdlog::info("event=draining signal={}", signal_number == SIGTERM ? "SIGTERM" : "SIGINT");
  (*server)->Shutdown(absl::Seconds(drain_seconds));
  server->reset();
  spdlog::info("event=exit code=0");
  spdlog::shutdown();
  std::fflush(nullptr);
  // Everything the process owns is closed: in-flight calls have finished or been cancelled, the
  // store has committed its queue and checkpointed, the log is flushed. What would remain is
  // gRPC's library teardown at exit (timer and executor threads winding down), which took 2-5 s
  // with a client channel still open and protects nothing: skip it.
  _exit(0);
}
