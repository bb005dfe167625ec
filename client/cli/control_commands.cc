#include <cstdio>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "client/cli/commands.h"
#include "client/cli/printers.h"
#include "client/dcs_bridge.h"
#include "client/table.h"
#include "core/base/status_macros.h"
#include "fmpc/v1/control.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"

namespace fmpc::cli {

namespace v1 = fmpc::v1;

ControlCommands::ControlCommands(CLI::App* app, Cli* cli) : cli_(cli) {
  app->add_subcommand("health", "grpc.health.v1 check of the whole server")
      ->callback(cli_->Run([this] { return Health(); }));
  AddPredict(app);
  AddMove(app);
  AddMovesAndLoop(app);
}

absl::Status ControlCommands::Health() const {
  using grpc::health::v1::HealthCheckResponse;
  grpc::health::v1::HealthCheckRequest request;
  HealthCheckResponse response;
  auto context = cli_->c().NewContext();
  const grpc::Status s = cli_->c().health().Check(context.get(), request, &response);
  FMPC_RETURN_IF_ERROR(cli_->Answer(s, response, [](const HealthCheckResponse& r) {
    std::cout << HealthCheckResponse::ServingStatus_Name(r.status()) << "\n";
  }));
  return response.status() == HealthCheckResponse::SERVING
             ? absl::OkStatus()
             : absl::UnavailableError("server is not serving");
}

void ControlCommands::AddPredict(CLI::App* app) {
  CLI::App* predict =
      app->add_subcommand("predict", "predict a model's outputs (window from the historian)");
  predict->add_option("MODEL", model_name_)->required();
  predict->add_option("--horizon", horizon_, "steps");
  predict->add_option("--input", planned_, "planned input TAG=V[,V...] (last value held)");
  predict->add_option("--plan-file", plan_file_,
                      "CSV: a header of input tags, one row per step (last value held)");
  predict->add_option("--window-file", window_file_,
                      "CSV window: [timestamp,]TAG... header, one row per period, oldest first "
                      "(default: from the historian)");
  predict->add_option("--version", version_, "rule-set version (default: active)");
  predict->callback(cli_->Run([this] { return Predict(); }));
}

absl::Status ControlCommands::Predict() const {
  v1::PredictRequest request;
  request.set_model(model_name_);
  request.set_horizon(horizon_);
  request.set_rule_set_version(version_);
  for (const auto& p : planned_) {
    FMPC_ASSIGN_OR_RETURN(const auto parsed, ParseTagValues(p, "--input"));
    v1::TagValues* tv = request.add_planned_inputs();
    tv->set_tag(parsed.first);
    for (double v : parsed.second) tv->add_values(v);
  }
  if (!plan_file_.empty()) {
    FMPC_ASSIGN_OR_RETURN(const CsvColumns plan, ReadColumnsFile(plan_file_, "--plan-file"));
    AddTagValues(plan, request.mutable_planned_inputs());
  }
  if (planned_.empty() && plan_file_.empty()) {
    return absl::InvalidArgumentError("--input or --plan-file: give the planned inputs");
  }
  if (!window_file_.empty()) {
    FMPC_ASSIGN_OR_RETURN(*request.mutable_window(), WindowFromFile(window_file_));
  }
  return cli_->Unary(cli_->c().control(), &v1::Control::Stub::Predict, request,
                     [](const v1::PredictResponse& r) {
                       std::vector<std::string> header = {"STEP"};
                       for (const auto& o : r.predicted_outputs()) header.push_back(o.tag());
                       header.push_back("COVERAGE");
                       Table t(header);
                       for (int j = 0; j < r.coverage_size(); ++j) {
                         std::vector<std::string> row = {absl::StrCat(j + 1)};
                         for (const auto& o : r.predicted_outputs()) {
                           row.push_back(Num(o.values(j)));
                         }
                         row.push_back(Num(r.coverage(j)));
                         t.AddRow(row);
                       }
                       t.Print(std::cout);
                       std::cout << "rule set " << r.rule_set_version() << ", window end "
                                 << Time(r.window_end_timestamp_us()) << ", extrapolated steps "
                                 << r.extrapolated_steps() << ", steps outside the trusted range "
                                 << r.out_of_range_steps() << "\n";
                       if (r.extrapolated()) {
                         std::cout << "warning: the model does not know this operating region "
                                      "(steps without data or outside the tags' ranges); do not "
                                      "act on it\n";
                       }
                     });
}

void ControlCommands::AddMove(CLI::App* app) {
  CLI::App* move =
      app->add_subcommand("move", "NMPC move u_k for set points (window from the historian)");
  move->add_option("MODEL", model_name_)->required();
  move->add_option("--setpoint", setpoints_, "TAG=VALUE per output")->required();
  move->add_option("--horizon", move_horizon_, "prediction horizon N0 (0: the model's)")
      ->check(CLI::Range(0, 10000));
  move->add_option("--window-file", window_file_, "CSV window as for predict (default: historian)");
  move->callback(cli_->Run([this] { return Move(); }));
}

absl::Status ControlCommands::Move() const {
  v1::OptimizeMoveRequest request;
  request.set_model(model_name_);
  for (const auto& p : setpoints_) {
    FMPC_ASSIGN_OR_RETURN(const auto parsed, ParseTagValues(p, "--setpoint"));
    v1::TagValue* sp = request.add_set_points();
    sp->set_tag(parsed.first);
    sp->set_value(parsed.second.front());
  }
  if (move_horizon_ > 0) request.mutable_overrides()->set_prediction_horizon(move_horizon_);
  if (!window_file_.empty()) {
    FMPC_ASSIGN_OR_RETURN(*request.mutable_window(), WindowFromFile(window_file_));
  }
  return cli_->Unary(cli_->c().control(), &v1::Control::Stub::OptimizeMove, request,
                     [](const v1::OptimizeMoveResponse& r) {
                       Table t({"INPUT", "MOVE"});
                       for (const auto& mv : r.move()) t.AddRow({mv.tag(), Num(mv.value())});
                       t.Print(std::cout);
                       std::cout << v1::FallbackRung_Name(r.summary().rung()) << ", "
                                 << v1::SolverStatus_Name(r.summary().status()) << ", "
                                 << r.summary().iterations() << " iterations, "
                                 << r.summary().solve_time_us() << " us: " << r.summary().message()
                                 << "\n";
                       std::vector<std::string> d;
                       for (const auto& x : r.estimated_disturbance()) {
                         d.push_back(absl::StrCat(x.tag(), " ", Num(x.value())));
                       }
                       if (!d.empty())
                         std::cout << "estimated disturbance: " << absl::StrJoin(d, ", ") << "\n";
                     });
}

void ControlCommands::AddMovesAndLoop(CLI::App* app) {
  CLI::App* moves = app->add_subcommand("moves", "the recorded moves of a model (audit trail)");
  moves->add_option("MODEL", model_name_)->required();
  moves->add_option("--last", moves_last_, "the newest N moves (printed oldest first)")
      ->check(CLI::Range(1, 10000));
  moves->callback(cli_->Run([this] {
    v1::ListMovesRequest request;
    request.set_model(model_name_);
    request.set_limit(moves_last_);
    return cli_->Unary(cli_->c().control(), &v1::Control::Stub::ListMoves, request,
                       [](const v1::ListMovesResponse& r) { PrintMoves(r); });
  }));
  CLI::App* loop = app->add_subcommand(
      "loop", "DCS bridge: LoopSample JSON lines on stdin, one LoopAnswer line per sample out");
  loop->add_option("MODEL", model_name_)->required();
  loop->add_option("--setpoint", setpoints_, "TAG=VALUE in force until a line sets its own");
  loop->add_option("--horizon", move_horizon_, "prediction horizon N0 (0: the model's)")
      ->check(CLI::Range(0, 10000));
  loop->callback(cli_->Run([this] { return Loop(); }));
}

absl::Status ControlCommands::Loop() const {
  BridgeOptions options;
  options.model = model_name_;
  options.horizon = move_horizon_;
  for (const auto& p : setpoints_) {
    FMPC_ASSIGN_OR_RETURN(const auto parsed, ParseTagValues(p, "--setpoint"));
    options.set_points[parsed.first] = parsed.second.front();
  }
  FMPC_ASSIGN_OR_RETURN(const BridgeSummary summary,
                        RunDcsBridge(cli_->c(), options, std::cin, std::cout));
  std::fprintf(stderr, "fmpc loop: %lld lines, %lld moves\n", static_cast<long long>(summary.lines),
               static_cast<long long>(summary.moves));
  return absl::OkStatus();
}

}  // namespace fmpc::cli
