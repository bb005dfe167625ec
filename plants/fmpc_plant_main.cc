// fmpc-plant: the plant simulators from the command line.
//
//   fmpc-plant simulate --plant cstr --scenario fig7 --controller pid --out DIR [--tune iae]
//   fmpc-plant steady-state --plant column --json [--scenario fig11]
//   fmpc-plant identify --plant cstr --server 127.0.0.1:50051 [--samples 4000 --center 420
//                       --amplitude 15 --disturbance 1.0]
//   fmpc-plant run --plant cstr --scenario fig7 --controller nmpc|pid|pi --server ADDR
//                  --model cstr [--token T] [--out DIR]
//   fmpc-plant pipe --scenario heater_setpoint [--start T --preroll 10 --metrics FILE --out DIR]
//
// identify and run are the plant as a DCS in front of fmpc-server (plants/dcs/dcs_session.h):
// every sample goes to Historian.Ingest; nmpc moves come from Control.OptimizeMove. run prints
// one key=value summary line (or --json, the metrics JSON of simulate).
//
// pipe is the plant at the other end of `fmpc loop` (plants/dcs/loop_pipe.h): LoopSample lines on
// stdout, LoopAnswer lines read from stdin, e.g.
//   mkfifo answers; fmpc-plant pipe --scenario heater_setpoint < answers | fmpc loop heater >
//   answers
// It prints the summary line on stderr and writes the metrics JSON to --metrics.
//
// simulate writes DIR/<scenario>_<controller>.csv (result_writer.h) and prints the metrics and
// the tuning used as JSON; identification scenarios (--controller none) write one CSV per
// excitation segment. Errors go to stderr with a non-zero exit code.
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/timestamp.h"
#include "core/base/status_macros.h"
#include "experiments/experiment_command.h"
#include "fmpc/version.h"
#include "plants/closed_loop.h"
#include "plants/column.h"
#include "plants/dcs/dcs_session.h"
#include "plants/dcs/historian_stream.h"
#include "plants/dcs/loop_pipe.h"
#include "plants/pid_controller.h"
#include "plants/plant_registry.h"
#include "plants/result_writer.h"
#include "plants/scenario.h"
#include "plants/steady_state.h"

namespace fmpc {
namespace {

// Open loop: holds the initial input (for --controller none on a regulation scenario).
class HoldController final : public Controller {
 public:
  std::string name() const override { return "none"; }
  std::string tuning_description() const override { return "inputs held at the initial values"; }
  absl::Status Reset(const ControllerContext&) override { return absl::OkStatus(); }
  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& in) override { return in.last_u; }
};

struct SimulateArgs {
  std::string plant, scenario, controller = "pid", out, tune = "simc";
  double tau_c_factor = 1.0;
  double travel_weight = 0.0;
  int max_evaluations = 150;
};

absl::Status Simulate(const SimulateArgs& a) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(a.plant));
  FMPC_ASSIGN_OR_RETURN(Scenario scenario, FindScenario(a.scenario));
  if (scenario.plant != a.plant) {
    return absl::InvalidArgumentError(absl::StrCat("--scenario: ", a.scenario, " is for plant ",
                                                   scenario.plant, ", not ", a.plant));
  }
  if (a.controller != "pid" && a.controller != "pi" && a.controller != "none") {
    return absl::InvalidArgumentError(
        absl::StrCat("--controller: expected pid, pi or none, got \"", a.controller, "\""));
  }
  if (a.tune != "simc" && a.tune != "iae") {
    return absl::InvalidArgumentError(
        absl::StrCat("--tune: expected simc or iae, got \"", a.tune, "\""));
  }
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec)
    return absl::InternalError(absl::StrCat("--out: cannot create ", a.out, ": ", ec.message()));
  if (scenario.excitation.has_value()) {
    if (a.controller != "none") {
      return absl::InvalidArgumentError(absl::StrCat(
          "--controller: ", a.scenario, " is an open-loop identification run; use none"));
    }
    FMPC_ASSIGN_OR_RETURN(std::vector<Trajectory> segs, RunIdentification(scenario));
    nlohmann::ordered_json files = nlohmann::ordered_json::array();
    for (size_t i = 0; i < segs.size(); ++i) {
      const std::string path = absl::StrCat(a.out, "/", a.scenario, "_segment", i, ".csv");
      FMPC_RETURN_IF_ERROR(WriteTrajectoryCsv(path, segs[i], *model));
      files.push_back(path);
    }
    const nlohmann::ordered_json summary = {
        {"scenario", a.scenario}, {"segments", segs.size()}, {"files", std::move(files)}};
    std::cout << JsonLine(summary) << std::endl;
    return absl::OkStatus();
  }
  std::unique_ptr<Controller> controller;
  nlohmann::ordered_json extra = nlohmann::ordered_json::object();
  if (a.controller == "none") {
    controller = std::make_unique<HoldController>();
  } else {
    PidDesignOptions o;
    o.type = a.controller == "pi" ? PidType::kPi : PidType::kPid;
    o.tau_c_factor = a.tau_c_factor;
    o.tune_by_iae = a.tune == "iae";
    o.travel_weight = a.travel_weight;
    o.tuner.max_evaluations = a.max_evaluations;
    FMPC_ASSIGN_OR_RETURN(PidDesign design, DesignPid(scenario, o));
    extra["design"] = design.ToString(*model);
    if (o.tune_by_iae) extra["tuner"] = design.tuner.message;
    controller = std::make_unique<MultiLoopPid>(a.controller, design.loops);
  }
  FMPC_ASSIGN_OR_RETURN(ClosedLoopResult r, RunClosedLoop(scenario, *controller));
  const std::string path = absl::StrCat(a.out, "/", a.scenario, "_", a.controller, ".csv");
  FMPC_RETURN_IF_ERROR(WriteTrajectoryCsv(path, r.trajectory, *model));
  extra["csv"] = path;
  nlohmann::ordered_json metrics = MetricsJson(r);
  metrics.update(extra);
  std::cout << JsonLine(metrics) << std::endl;
  return absl::OkStatus();
}

absl::Status SteadyState(const std::string& plant, const std::string& scenario_name, bool json) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(plant));
  Eigen::VectorXd u = model->nominal_input();
  Eigen::VectorXd d = model->nominal_disturbance();
  SteadyStateOptions options;
  if (!scenario_name.empty()) {
    // The scenario's starting point (after its trims) instead of the nominal one.
    FMPC_ASSIGN_OR_RETURN(Scenario scenario, FindScenario(scenario_name));
    if (scenario.plant != plant) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--scenario: ", scenario_name, " is for plant ", scenario.plant, ", not ", plant));
    }
    FMPC_ASSIGN_OR_RETURN(OperatingPoint op, InitialOperatingPoint(scenario, *model));
    u = op.u;
    d = op.d;
    options.initial_state = op.x;
  }
  FMPC_ASSIGN_OR_RETURN(SteadyStateSummary ss, SolveSteadyState(*model, u, d, options));
  if (ss.termination != SteadyStateSummary::Termination::kConverged) {
    return absl::InternalError(absl::StrCat("steady state: ", ss.message));
  }
  if (plant == "column") {
    const auto& col = static_cast<const ColumnModel&>(*model);
    FMPC_ASSIGN_OR_RETURN(ColumnProfile p, col.Profile(ss.x, u, d));
    if (json) {
      std::cout << JsonLine(ColumnSteadyStateJson(p)) << std::endl;
    } else {
      std::cout << absl::StrFormat(
          "L %.2f  V %.2f  x_F %.4f  ->  x_D %.6f  x_B %.6f  D %.1f  "
          "B %.1f gmol/min\n",
          u[0], u[1], d[0], p.x_d, p.x[0], p.distillate, p.bottoms);
      std::cout << "tray      x       y    T/degC        L        V\n";
      for (size_t n = 1; n < p.x.size(); ++n) {
        std::cout << absl::StrFormat("%4d  %.4f  %.4f  %8.3f  %7.0f  %7.0f\n", n, p.x[n], p.y[n],
                                     p.temperature[n] - 273.15, p.liquid[n], p.vapour[n]);
      }
    }
    return absl::OkStatus();
  }
  if (json) {
    std::cout << JsonLine(SteadyStateJson(*model, u, d, ss)) << std::endl;
  } else {
    for (int i = 0; i < model->nx(); ++i) {
      std::cout << absl::StrFormat("%-6s %12.6f %s\n", model->states()[i].name, ss.x[i],
                                   model->states()[i].unit);
    }
  }
  return absl::OkStatus();
}

// Where the DCS sends: --server/--token (or FMPC_SERVER/FMPC_TOKEN); --historian-token, when
// given, is used for the historian calls instead (a DCS with separate historian and operator
// tokens).
struct ServerArgs {
  std::string server, token, historian_token, ca_cert;
};

struct Connections {
  std::unique_ptr<Connection> historian, control;
};

absl::StatusOr<Connections> ConnectToServer(const ServerArgs& a) {
  ClientOptions o;
  o.server = a.server;
  o.token = a.token;
  o.ca_cert_path = a.ca_cert;
  o.ApplyEnvironment();
  Connections c;
  FMPC_ASSIGN_OR_RETURN(c.control, Connection::Connect(o));
  if (!a.historian_token.empty()) o.token = a.historian_token;
  FMPC_ASSIGN_OR_RETURN(c.historian, Connection::Connect(o));
  FMPC_RETURN_IF_ERROR(CheckReachable(*c.control));
  return c;
}

absl::Status IdentifyCommand(const ServerArgs& server, const IdentifyOptions& o, bool json) {
  // Plant and scenario are checked before the network is touched.
  FMPC_RETURN_IF_ERROR(MakePlantModel(o.plant).status());
  FMPC_ASSIGN_OR_RETURN(Connections c, ConnectToServer(server));
  FMPC_ASSIGN_OR_RETURN(IdentifySummary s, IdentifyToHistorian(*c.historian, o));
  if (json) {
    const nlohmann::ordered_json summary = {{"scenario", s.scenario},
                                            {"segments", s.segments},
                                            {"samples_sent", s.samples_sent},
                                            {"from_us", s.from_us},
                                            {"to_us", s.to_us}};
    std::cout << JsonLine(summary) << std::endl;
  } else {
    std::cout << absl::StrFormat(
                     "%s segments=%d samples_sent=%d from=%s to=%s from_us=%d "
                     "to_us=%d",
                     s.scenario, s.segments, s.samples_sent, FormatTimestampUs(s.from_us),
                     FormatTimestampUs(s.to_us), s.from_us, s.to_us)
              << std::endl;
  }
  return absl::OkStatus();
}

absl::Status RunCommand(const ServerArgs& server, const DcsRunOptions& o, const std::string& out,
                        bool json) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(o.plant));
  FMPC_ASSIGN_OR_RETURN(Scenario scenario, FindScenario(o.scenario));
  if (scenario.plant != o.plant) {
    return absl::InvalidArgumentError(absl::StrCat("--scenario: ", o.scenario, " is for plant ",
                                                   scenario.plant, ", not ", o.plant));
  }
  if (!out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    if (ec) {
      return absl::InternalError(absl::StrCat("--out: cannot create ", out, ": ", ec.message()));
    }
  }
  FMPC_ASSIGN_OR_RETURN(Connections c, ConnectToServer(server));
  FMPC_ASSIGN_OR_RETURN(DcsRunSummary s, RunThroughServer(*c.historian, *c.control, o));
  nlohmann::ordered_json metrics = MetricsJson(s.result);
  metrics["start_us"] = s.start_us;
  metrics["samples_sent"] = s.samples_sent;
  if (!s.design.empty()) metrics["design"] = s.design;
  if (!out.empty()) {
    const std::string path = absl::StrCat(out, "/", o.scenario, "_", o.controller, ".csv");
    FMPC_RETURN_IF_ERROR(WriteTrajectoryCsv(path, s.result.trajectory, *model));
    metrics["csv"] = path;
  }
  if (json) {
    std::cout << JsonLine(metrics) << std::endl;
  } else {
    std::cout << SummaryLine(s) << std::endl;
  }
  return absl::OkStatus();
}

struct PipeArgs {
  LoopPipeOptions options;
  std::string start, metrics, out;
};

absl::Status PipeCommand(PipeArgs a) {
  if (!a.start.empty()) {
    FMPC_ASSIGN_OR_RETURN(a.options.start_us, ParseTimestampUs(a.start, "--start"));
  }
  FMPC_ASSIGN_OR_RETURN(const LoopPipeResult r, RunLoopPipe(a.options, std::cin, std::cout));
  nlohmann::ordered_json metrics = MetricsJson(r.result);
  metrics["start_us"] = r.start_us;
  metrics["lines"] = r.lines;
  metrics["moves"] = r.moves;
  metrics["holds"] = r.holds;
  if (!a.out.empty()) {
    FMPC_ASSIGN_OR_RETURN(const Scenario scenario, FindScenario(a.options.scenario));
    FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
    std::error_code ec;
    std::filesystem::create_directories(a.out, ec);
    const std::string path = absl::StrCat(a.out, "/", r.result.scenario, "_loop.csv");
    FMPC_RETURN_IF_ERROR(WriteTrajectoryCsv(path, r.result.trajectory, *model));
    metrics["csv"] = path;
  }
  const std::string json = JsonLine(metrics);
  if (!a.metrics.empty()) {
    std::ofstream f(a.metrics);
    f << json << "\n";
    if (!f) return absl::InternalError(absl::StrCat("--metrics: cannot write ", a.metrics));
  }
  std::cerr << json << std::endl;
  return absl::OkStatus();
}

void AddServerOptions(CLI::App* app, ServerArgs* a) {
  app->add_option("--server", a->server,
                  "fmpc-server host:port (default $FMPC_SERVER or "
                  "127.0.0.1:50051)");
  app->add_option("--token", a->token,
                  "bearer token (default $FMPC_TOKEN); admin, or operator "
                  "with --historian-token");
  app->add_option("--historian-token", a->historian_token,
                  "token for Historian calls when it differs from --token");
  app->add_option("--ca-cert", a->ca_cert, "PEM CA file: TLS (default $FMPC_CA_CERT)");
}

constexpr char kPlants[] = "cstr | jacketed_cstr | column | heater | wiener_hammerstein";

// The subcommands: each Add* registers one whose callback runs it and keeps its status for
// main's exit code. The object holds the options and outlives the parse.
struct PlantCommands {
  absl::Status status;
  SimulateArgs sim;
  std::string ss_plant, ss_scenario;
  bool ss_json = false;
  ServerArgs id_server;
  IdentifyOptions id;
  std::string id_end;
  bool id_json = false;
  ServerArgs run_server;
  DcsRunOptions run;
  std::string run_out;
  bool run_json = false;
  int deadline_ms = 10000;
  PipeArgs pipe;

  void AddSimulate(CLI::App& app) {
    CLI::App* s = app.add_subcommand("simulate", "run a scenario in closed loop (or open loop)");
    s->add_option("--plant", sim.plant, kPlants)->required();
    s->add_option("--scenario", sim.scenario, "fig7 … fig14, heater_setpoint, ident_*")->required();
    s->add_option("--controller", sim.controller, "pid | pi | none");
    s->add_option("--out", sim.out, "output directory for the trajectory CSV")->required();
    s->add_option("--tune", sim.tune,
                  "simc (step test + SIMC) | iae (SIMC refined on the scenario)");
    s->add_option("--tau-c-factor", sim.tau_c_factor, "SIMC tau_c as a multiple of the delay");
    s->add_option("--max-evaluations", sim.max_evaluations, "IAE tuner budget");
    s->add_option("--travel-weight", sim.travel_weight,
                  "IAE tuning: add this weight x (input travel / span) to the cost");
    s->callback([this] { status = Simulate(sim); });
  }

  void AddSteadyState(CLI::App& app) {
    CLI::App* st = app.add_subcommand("steady-state", "print the nominal steady state");
    st->add_option("--plant", ss_plant, kPlants)->required();
    st->add_option("--scenario", ss_scenario, "print this scenario's (trimmed) starting point");
    st->add_flag("--json", ss_json, "JSON output");
    st->callback([this] { status = SteadyState(ss_plant, ss_scenario, ss_json); });
  }

  void AddIdentify(CLI::App& app) {
    CLI::App* ident =
        app.add_subcommand("identify", "stream an identification run (APRBS) to the historian");
    ident->add_option("--plant", id.plant, kPlants)->required();
    ident->add_option("--scenario", id.scenario, "identification scenario (default ident_PLANT)");
    AddServerOptions(ident, &id_server);
    ident->add_option("--disturbance", id.disturbance_values,
                      "disturbance value of each segment (repeatable; default the scenario's)");
    ident->add_option("--samples", id.samples, "samples per segment (default the scenario's)");
    ident->add_option("--center", id.center,
                      "operating point of each manipulated input, engineering units");
    ident->add_option("--amplitude", id.amplitude, "APRBS amplitude of each manipulated input");
    ident->add_option("--seed", id.seed, "APRBS seed (default the scenario's)");
    ident->add_option("--end", id_end, "stamp of the last sample, µs or RFC 3339 (default now)");
    ident->add_flag("--json", id_json, "JSON output");
    ident->callback([this] {
      if (!id_end.empty()) {
        absl::StatusOr<int64_t> end = ParseTimestampUs(id_end, "--end");
        status = end.status();
        if (!end.ok()) return;
        id.end_us = *end;
      }
      status = IdentifyCommand(id_server, id, id_json);
    });
  }

  void AddRun(CLI::App& app) {
    CLI::App* r = app.add_subcommand("run", "run a scenario in closed loop through fmpc-server");
    r->add_option("--plant", run.plant, kPlants)->required();
    r->add_option("--scenario", run.scenario, "fig7 … fig14, heater_setpoint")->required();
    r->add_option("--controller", run.controller, "nmpc (Control.OptimizeMove) | pid | pi (local)");
    r->add_option("--model", run.model, "server model (required with nmpc)");
    AddServerOptions(r, &run_server);
    r->add_option("--out", run_out, "output directory for the trajectory CSV");
    r->add_option("--tune", run.tune, "pid/pi: simc | iae (SIMC refined on the scenario, default)");
    r->add_option("--deadline-ms", deadline_ms, "deadline of each OptimizeMove call");
    r->add_flag("--json", run_json, "print the metrics JSON instead of the summary line");
    r->callback([this] {
      run.deadline = std::chrono::milliseconds(deadline_ms);
      status = RunCommand(run_server, run, run_out, run_json);
    });
  }

  void AddPipe(CLI::App& app) {
    CLI::App* p = app.add_subcommand(
        "pipe",
        "the plant at the other end of `fmpc loop`: LoopSample lines out, LoopAnswer lines in");
    p->add_option("--scenario", pipe.options.scenario, "closed-loop scenario, e.g. heater_setpoint")
        ->required();
    p->add_option("--start", pipe.start,
                  "t_0, µs or RFC 3339 (default now + preroll + 10 periods)");
    p->add_option("--preroll", pipe.options.preroll, "steady-state lines before sample 0")
        ->check(CLI::Range(0, 100000));
    p->add_option("--metrics", pipe.metrics, "write the metrics JSON here");
    p->add_option("--out", pipe.out, "output directory for the trajectory CSV");
    p->callback([this] { status = PipeCommand(pipe); });
  }
};

}  // namespace
}  // namespace fmpc

namespace {

int Run(int argc, char** argv) {
  CLI::App app{
      "fmpc-plant: simulators of the paper's CSTR, jacketed CSTR and column, and of plants of a "
      "user's own (heater, wiener_hammerstein)"};
  app.set_version_flag("--version", std::string("fmpc-plant ") + FMPC_VERSION);
  app.option_defaults()->always_capture_default();  // --help shows the defaults
  app.require_subcommand(1);
  fmpc::PlantCommands commands;
  commands.AddSimulate(app);
  commands.AddSteadyState(app);
  commands.AddIdentify(app);
  commands.AddRun(app);
  commands.AddPipe(app);
  fmpc::AddExperimentCommand(app);  // `experiment`: runs from its callback (experiments/)
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version exit 0; a bad command line 2
  }
  if (!commands.status.ok()) {
    std::cerr << "fmpc-plant: " << commands.status.message() << std::endl;
    return 1;
  }
  return 0;
}

}  // namespace

// The whole program, so that an exception (std::bad_alloc, an escape from a library) ends it
// with a message and exit code 1 instead of std::terminate.
int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fmpc-plant: unexpected exception: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "fmpc-plant: unexpected exception\n");
  }
  return 1;
}
