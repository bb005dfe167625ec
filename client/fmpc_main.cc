// fmpc: the admin CLI of fmpc-server. Tables for people, --json for scripts; on error the
// server's status code and message on stderr and exit code 1 (2 for a bad command line). The
// commands are in client/cli/ by group (commands.h); this file holds the global options.
//
//   fmpc health
//   fmpc model create --spec cstr.toml | --name N --output TAG:LO:HI --input TAG:LO:HI --ts S
//   fmpc model list | show NAME | delete NAME | reset NAME
//   fmpc moves MODEL [--last N]
//   fmpc rules rebuild MODEL [--from T --to T] [--mode joint|outputs] [--no-activate] [--force]
//   fmpc rules list MODEL | activate MODEL VERSION | rollback MODEL | stats MODEL [VERSION]
//   fmpc ingest --csv FILE [--batch N] [--keep-first] [--time-unit U] [--tz Z] [--quality-codes C]
//   fmpc query TAG... [--from T --to T --limit N] | fmpc tags [PREFIX]
//   fmpc predict MODEL --horizon N --input TAG=V[,V...]... | --plan-file F [--window-file F]
//   fmpc move MODEL --setpoint TAG=V... [--window-file F]
//   fmpc loop MODEL [--setpoint TAG=V...]   (LoopSample lines in, LoopAnswer lines out)
// Connection: --server/$FMPC_SERVER, --token/$FMPC_TOKEN, --ca-cert/$FMPC_CA_CERT (see
// client/connection.h).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>

#include "client/cli/cli.h"
#include "client/cli/commands.h"
#include "client/cli/connection_flags.h"
#include "fmpc/version.h"

namespace {

int Run(int argc, char** argv) {
  using fmpc::cli::Globals;
  Globals g;
  CLI::App app{"fmpc: admin CLI of fmpc-server"};
  app.set_version_flag("--version", std::string("fmpc ") + FMPC_VERSION);
  app.require_subcommand(1);
  // Global options anywhere on the line (`fmpc model show cstr --json`): a subcommand passes the
  // options it does not know up to its parent; subcommands inherit this.
  app.fallthrough();
  // --help shows each option's default (subcommands inherit the option defaults).
  app.option_defaults()->always_capture_default();
  fmpc::cli::AddConnectionFlags(app, g.client);
  app.add_flag("--insecure", g.client.allow_insecure,
               "allow a token over plaintext beyond loopback");
  app.add_flag("--json", g.json, "machine-readable output (proto3 JSON)");
  app.add_option("--timeout", g.timeout_s, "seconds per call")->check(CLI::Range(1, 86400));
  fmpc::cli::Cli cli(&g);
  fmpc::cli::ControlCommands control(&app, &cli);
  fmpc::cli::ModelCommands models(&app, &cli);
  fmpc::cli::HistorianCommands historian(&app, &cli);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version exit 0; a bad command line 2
  }
  return cli.result().ok() ? 0 : fmpc::cli::Fail(cli.result());
}

}  // namespace

// The whole program, so that an exception (std::bad_alloc, an escape from a library) ends it
// with a message and exit code 1 instead of std::terminate.
int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fmpc: unexpected exception: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "fmpc: unexpected exception\n");
  }
  return 1;
}
