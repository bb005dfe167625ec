#include "experiments/experiment_command.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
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
#include "experiments/experiment_support.h"
#include "experiments/experiments.h"
#include "experiments/private_server.h"
#include "nlohmann/json.hpp"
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

// Runs one experiment in ctx.out; prints its summary line with the CPU it took.
absl::Status RunOne(const ExperimentContext& ctx, const ExperimentEntry& entry, pid_t server) {
  const auto start = std::chrono::steady_clock::now();
  const double cpu_plant = OwnCpuSeconds(), cpu_server = ProcessCpuSeconds(server);
  absl::StatusOr<std::string> line = entry.run(ctx);
  if (!line.ok()) return line.status();
  // CPU of this process (plants, PID/PI, the physical-model NMPC) and of the private server
  // (historian, rebuilds, every OptimizeMove): the machine may be shared, wall time is not.
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << *line
            << absl::StrFormat(" (%.1f s wall, CPU %.1f s plant + %.1f s server, load %s)", secs,
                               OwnCpuSeconds() - cpu_plant, ProcessCpuSeconds(server) - cpu_server,
                               LoadAverage())
            << std::endl;
  return absl::OkStatus();
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The IAE of controller `label`, output j, in one seed's runs; seed 0's when that seed did not
// run it (a controller that does not use the identification data runs once).
double SeedIae(const std::vector<ControllerIae>& seed, const ControllerIae& first, size_t j) {
  for (const ControllerIae& c : seed) {
    if (c.label == first.label) return c.iae[j];
  }
  return first.iae[j];
}

// NAME_seeds.json: per controller and output, the IAE of every seed, the median and the worst
// (the largest); one line per controller and output on stdout.
absl::Status WriteSeedSummary(const std::string& path, const std::string& name,
                              const std::vector<std::vector<ControllerIae>>& seeds) {
  const int n = static_cast<int>(seeds.size());
  nlohmann::ordered_json offsets = nlohmann::ordered_json::array();
  for (int s = 0; s < n; ++s) offsets.push_back(s);
  nlohmann::ordered_json controllers = nlohmann::ordered_json::array();
  for (const ControllerIae& first : seeds[0]) {
    nlohmann::ordered_json outputs = nlohmann::ordered_json::array();
    for (size_t j = 0; j < first.outputs.size(); ++j) {
      std::vector<double> iae;
      for (const std::vector<ControllerIae>& seed : seeds) iae.push_back(SeedIae(seed, first, j));
      const double median = Median(iae);
      const double worst = *std::max_element(iae.begin(), iae.end());
      outputs.push_back(
          {{"name", first.outputs[j]}, {"iae", iae}, {"median", median}, {"worst", worst}});
      std::cout << absl::StrFormat("%s %d seeds | %s %s IAE median %.4g, worst %.4g", name, n,
                                   first.label, first.outputs[j], median, worst)
                << std::endl;
    }
    controllers.push_back({{"label", first.label}, {"outputs", std::move(outputs)}});
  }
  return WriteJsonFile(path, {{"experiment", name},
                              {"seed_offsets", std::move(offsets)},
                              {"controllers", std::move(controllers)}});
}

// The experiment once per seed offset 0 … seeds−1: offset 0 in ctx.out, the others in
// ctx.out/seeds/<offset>/; then the summary.
absl::Status RunSeeds(const ExperimentContext& base, const ExperimentEntry& entry, int seeds,
                      pid_t server) {
  std::vector<std::vector<ControllerIae>> runs(static_cast<size_t>(seeds));
  for (int s = 0; s < seeds; ++s) {
    ExperimentContext ctx = base;
    ctx.seed_offset = static_cast<uint64_t>(s);
    ctx.iae = &runs[static_cast<size_t>(s)];
    if (s > 0) {
      ctx.out = absl::StrCat(base.out, "/seeds/", s);
      std::error_code ec;
      std::filesystem::create_directories(ctx.out, ec);
      if (ec) {
        return absl::InternalError(absl::StrCat("cannot create ", ctx.out, ": ", ec.message()));
      }
    }
    FMPC_RETURN_IF_ERROR(RunOne(ctx, entry, server));
    if (ctx.iae->empty()) return absl::InternalError("--seeds: a seed ran no closed loop");
  }
  return WriteSeedSummary(absl::StrCat(base.out, "/", entry.name, "_seeds.json"), entry.name, runs);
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
  if (args.seeds > 1) {
    // `all --seeds N` repeats the closed-loop figures only; a named one must be one.
    std::erase_if(selected, [](const ExperimentEntry& e) { return !e.closed_loop; });
    if (selected.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--seeds: ", args.name,
                       " is not a closed-loop figure (fig7, fig8, fig9, fig11 … fig14)"));
    }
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
    std::cerr << absl::StrFormat("[%zu/%zu] %s ... (load %s)", i + 1, selected.size(),
                                 selected[i].name, LoadAverage())
              << std::endl;
    absl::Status one = args.seeds > 1 ? RunSeeds(ctx, selected[i], args.seeds, server.pid())
                                      : RunOne(ctx, selected[i], server.pid());
    if (!one.ok()) {
      status = absl::Status(one.code(), absl::StrCat(selected[i].name, ": ", one.message()));
      std::cerr << absl::StrFormat("[%zu/%zu] %s FAILED: %s", i + 1, selected.size(),
                                   selected[i].name, one.message())
                << std::endl;
      if (selected.size() == 1) break;
      continue;  // `all` goes on with the next experiment and fails at the end
    }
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
  e->add_option("--seeds", args->seeds,
                "run each closed-loop figure with N identification seeds (offsets 0 … N-1), "
                "report the median and the worst IAE in NAME_seeds.json")
      ->check(CLI::Range(1, 50))
      ->capture_default_str();
  e->callback([args] {
    const absl::Status s = RunExperimentCommand(*args);
    if (!s.ok()) std::cerr << "fmpc-plant experiment: " << s.message() << std::endl;
    throw CLI::RuntimeError(s.ok() ? 0 : 1);
  });
}

}  // namespace fmpc
