// fmpc-server --db PATH|POSTGRESQL [--listen ADDR] [--http-listen ADDR] [--config FILE]
// [--insecure]
//             [--log-level LEVEL] [--replica-name NAME]
//
// Exit codes: 0 after a clean drain on SIGTERM/SIGINT; 2 for a bad command line or config;
// 1 when the server cannot start (database, port).
#include <pthread.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>

#include "fmpc/version.h"
#include "server/config.h"
#include "server/logging.h"
#include "server/server.h"

namespace {

// What the command line gives; empty strings leave the config file's value (or the default).
struct CommandLine {
  std::string config_path;
  std::string db;
  std::string listen;
  std::string http_listen;
  std::string log_level;
  std::string replica_name;
  bool insecure = false;
  int drain_seconds = 30;
};

void AddOptions(CLI::App* app, CommandLine* cl) {
  app->set_version_flag("--version", std::string("fmpc-server ") + FMPC_VERSION);
  app->option_defaults()->always_capture_default();  // --help shows the defaults
  app->add_option("--config", cl->config_path, "TOML configuration file")->check(CLI::ExistingFile);
  app->add_option("--db", cl->db,
                  "SQLite database file, or a PostgreSQL database shared by replicas "
                  "(postgresql://... URL or libpq's host=... dbname=...; overrides db and "
                  "[storage] url in the config)");
  app->add_option("--listen", cl->listen,
                  "host:port, [v6]:port or unix:/path (default 127.0.0.1:50051)");
  app->add_option("--http-listen", cl->http_listen,
                  "HTTP port for GET /metrics and the operator page /, host:port (default off; "
                  "loopback unless --insecure)");
  app->add_flag("--insecure", cl->insecure,
                "allow a non-loopback listener without TLS and tokens (never in production)");
  app->add_option("--log-level", cl->log_level, "trace, debug, info, warn, error");
  app->add_option("--replica-name", cl->replica_name,
                  "this server's name among the replicas on one database (default "
                  "hostname:pid)");
  app->add_option("--drain-seconds", cl->drain_seconds,
                  "grace period for in-flight calls on SIGTERM")
      ->check(CLI::Range(0, 3600));
}

// The config file (if any) with the command line's overrides, validated.
absl::StatusOr<fmpc::ServerConfig> ConfigFrom(const CommandLine& cl) {
  fmpc::ServerConfig config;
  if (!cl.config_path.empty()) {
    absl::StatusOr<fmpc::ServerConfig> loaded = fmpc::LoadServerConfig(cl.config_path);
    if (!loaded.ok()) return loaded.status();
    config = *std::move(loaded);
  }
  if (!cl.db.empty()) fmpc::SetDatabase(cl.db, &config);
  if (!cl.listen.empty()) config.listen = cl.listen;
  if (!cl.http_listen.empty()) config.http_listen = cl.http_listen;
  if (!cl.log_level.empty()) config.log_level = cl.log_level;
  if (!cl.replica_name.empty()) config.replica_name = cl.replica_name;
  if (cl.insecure) config.insecure = true;
  if (absl::Status valid = config.Validate(); !valid.ok()) return valid;
  return config;
}

// Serves until SIGTERM or SIGINT, then drains for `drain_seconds`. Returns 1 when the server
// cannot start; after a clean drain the process ends here with exit code 0.
int ServeUntilStopped(const fmpc::ServerConfig& config, int drain_seconds) {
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

int Run(int argc, char** argv) {
  CLI::App app{"fmpc-server: fractal rule-based models and NMPC over gRPC"};
  CommandLine cl;
  AddOptions(&app, &cl);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version exit 0; a bad command line 2
  }
  absl::StatusOr<fmpc::ServerConfig> config = ConfigFrom(cl);
  if (!config.ok()) {
    std::fprintf(stderr, "fmpc-server: %s\n", std::string(config.status().message()).c_str());
    return 2;
  }
  fmpc::InitLogging(config->log_level);
  return ServeUntilStopped(*config, cl.drain_seconds);
}

}  // namespace

// The whole program, so that an exception (std::bad_alloc, an escape from a library) ends it
// with a message and exit code 1 instead of std::terminate.
int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fmpc-server: unexpected exception: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "fmpc-server: unexpected exception\n");
  }
  return 1;
}
