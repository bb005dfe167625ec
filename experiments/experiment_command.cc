#include "experiments/experiment_command.h"

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "experiments/experiments.h"
#include "experiments/private_server.h"
#include "plants/dcs/historian_stream.h"

namespace fmpc {
namespace {

// user + system CPU seconds of this process.
double OwnCpuSeconds() {
  rusage r{};
  ::getrusage(RUSAGE_SELF, &r);
  return static_cast<double>(r.ru_utime.tv_sec + r.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(r.ru_utime.tv_usec + r.ru_stime.tv_usec);
}

// user + system CPU seconds of a child still running (/proc/PID/stat, fields 14 and 15); 0 when
// it cannot be read (no private server).
double ProcessCpuSeconds(pid_t pid) {
  if (pid <= 0) return 0.0;
  std::ifstream f(absl::StrCat("/proc/", pid, "/stat"));
  std::string stat;
  std::getline(f, stat);
  const size_t close = stat.rfind(')');
  if (close == std::string::npos) return 0.0;
  std::istringstream rest(stat.substr(close + 2));
  std::string field;
  double ticks = 0.0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14 || i == 15) ticks += std::atof(field.c_str());
  }
  return ticks / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

std::string LoadAverage() {
  std::ifstream f("/proc/loadavg");
  double one = 0.0;
  f >> one;
  return absl::StrFormat("%.1f", one);
}

}  // namespace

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
  if (ec)
    return absl::InternalError(absl::StrCat("--out: cannot create ", args.out, ": ", ec.message()));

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
  const double cpu_plant0 = OwnCpuSeconds(), cpu_server0 = ProcessCpuSeconds(server.pid());
  absl::Status status;
  for (size_t i = 0; i < selected.size(); ++i) {
    const auto start = std::chrono::steady_clock::now();
    const double cpu_plant = OwnCpuSeconds(), cpu_server = ProcessCpuSeconds(server.pid());
    std::cerr << absl::StrFormat("[%zu/%zu] %s ... (load %s)", i + 1, selected.size(),
                                 selected[i].name, LoadAverage())
              << std::endl;
    absl::StatusOr<std::string> line = selected[i].run(ctx);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    // CPU of this process (plants, PID/PI, the physical-model NMPC) and of the private server
    // (historian, rebuilds, every OptimizeMove): the machine may be shared, wall time is not.
    const std::string cpu = absl::StrFormat(
        "%.1f s wall, CPU %.1f s plant + %.1f s server, load %s", secs, OwnCpuSeconds() - cpu_plant,
        ProcessCpuSeconds(server.pid()) - cpu_server, LoadAverage());
    if (!line.ok()) {
      status = absl::Status(line.status().code(),
                            absl::StrCat(selected[i].name, ": ", line.status().message()));
      std::cerr << absl::StrFormat("[%zu/%zu] %s FAILED after %.1f s: %s", i + 1, selected.size(),
                                   selected[i].name, secs, line.status().message())
                << std::endl;
      if (selected.size() == 1) break;
      continue;  // `all` goes on with the next experiment and fails at the end
    }
    std::cout << *line << " (" << cpu << ")" << std::endl;
  }
  std::cerr << absl::StrFormat(
                   "done in %.1f s wall, CPU %.1f s plant + %.1f s server, load %s",
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                   OwnCpuSeconds() - cpu_plant0, ProcessCpuSeconds(server.pid()) - cpu_server0,
                   LoadAverage())
            << std::endl;
  connection.reset();
  FMPC_RETURN_IF_ERROR(server.Stop());
  return status;
}

void AddExperimentCommand(CLI::App& app) {
  auto args = std::make_shared<ExperimentArgs>();
  CLI::App* e =
      app.add_subcommand("experiment",
                         "reproduce a figure/table of the paper through fmpc-server (fig5 … fig14, "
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
