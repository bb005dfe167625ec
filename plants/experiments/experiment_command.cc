#include "plants/experiments/experiment_command.h"

#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "plants/dcs/historian_stream.h"
#include "plants/experiments/experiments.h"
#include "plants/experiments/private_server.h"

namespace fmpc {

absl::Status RunExperimentCommand(const ExperimentArgs& args) {
  std::vector<ExperimentEntry> selected;
  std::string names;
  for (const ExperimentEntry& e : Experiments()) {
    absl::StrAppend(&names, names.empty() ? "" : ", ", e.name);
    if (args.name == "all" || args.name == e.name) selected.push_back(e);
  }
  if (selected.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("NAME: expected one of ", names, " or all, got \"", args.name, "\""));
  }
  std::error_code ec;
  std::filesystem::create_directories(args.out, ec);
  if (ec) return absl::InternalError(absl::StrCat("--out: cannot create ", args.out, ": ", ec.message()));

  PrivateServer server;
  ClientOptions o;
  o.server = args.server;
  o.token = args.token;
  if (args.server.empty()) {
    FMPC_ASSIGN_OR_RETURN(const std::string binary, FindServerBinary(args.server_binary));
    FMPC_RETURN_IF_ERROR(server.Start(binary));
    o.server = server.address();
    std::cerr << "private fmpc-server " << binary << " at " << o.server << std::endl;
  } else {
    o.ApplyEnvironment();
  }
  o.default_timeout = std::chrono::milliseconds(120000);
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<Connection> connection, Connection::Connect(o));
  FMPC_RETURN_IF_ERROR(CheckReachable(*connection));

  ExperimentContext ctx;
  ctx.connection = connection.get();
  ctx.out = args.out;
  ctx.quick = args.quick;
  ctx.log = &std::cerr;
  const auto t0 = std::chrono::steady_clock::now();
  absl::Status status;
  for (size_t i = 0; i < selected.size(); ++i) {
    const auto start = std::chrono::steady_clock::now();
    std::cerr << absl::StrFormat("[%zu/%zu] %s ...", i + 1, selected.size(), selected[i].name)
              << std::endl;
    absl::StatusOr<std::string> line = selected[i].run(ctx);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!line.ok()) {
      status = absl::Status(line.status().code(),
                            absl::StrCat(selected[i].name, ": ", line.status().message()));
      std::cerr << absl::StrFormat("[%zu/%zu] %s FAILED after %.1f s: %s", i + 1,
                                   selected.size(), selected[i].name, secs,
                                   line.status().message())
                << std::endl;
      if (selected.size() == 1) break;
      continue;  // `all` goes on with the next experiment and fails at the end
    }
    std::cout << *line << absl::StrFormat(" (%.1f s)", secs) << std::endl;
  }
  std::cerr << absl::StrFormat(
                   "done in %.1f s",
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count())
            << std::endl;
  connection.reset();
  FMPC_RETURN_IF_ERROR(server.Stop());
  return status;
}

void AddExperimentCommand(CLI::App& app) {
  auto args = std::make_shared<ExperimentArgs>();
  CLI::App* e = app.add_subcommand(
      "experiment", "reproduce a figure/table of the paper through fmpc-server (fig5 … fig14, "
                    "table3, all)");
  e->add_option("NAME", args->name, "fig5 … fig14, table3 or all")->required();
  e->add_option("--out", args->out, "output directory (CSV, PNG, JSON)")->required();
  e->add_option("--server", args->server,
                "fmpc-server host:port (default: start a private server)");
  e->add_option("--token", args->token, "bearer token with --server (default $FMPC_TOKEN)");
  e->add_option("--server-binary", args->server_binary,
                "fmpc-server executable for the private server (default $FMPC_SERVER_BINARY, "
                "then next to fmpc-plant)");
  e->add_flag("--quick", args->quick, "reduced lengths (the smoke test)");
  e->callback([args] {
    const absl::Status s = RunExperimentCommand(*args);
    if (!s.ok()) std::cerr << "fmpc-plant experiment: " << s.message() << std::endl;
    throw CLI::RuntimeError(s.ok() ? 0 : 1);
  });
}

}  // namespace fmpc
