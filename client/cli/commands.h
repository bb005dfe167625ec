// The command groups of `fmpc`, each registering its subcommands on the app. A group object
// holds the options its commands bind and must outlive the app's parse (main keeps them).
//
//   ModelCommands      model create | list | show | delete | reset; rules rebuild | list |
//                      activate | rollback | stats
//   HistorianCommands  ingest --csv; query; tags
//   ControlCommands    health; predict; move; moves; loop (the DCS bridge)
#ifndef FMPC_CLIENT_CLI_COMMANDS_H_
#define FMPC_CLIENT_CLI_COMMANDS_H_

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "client/cli/cli.h"
#include "client/historian_import.h"
#include "fmpc/v1/models.pb.h"

namespace fmpc::cli {

class ModelCommands {
 public:
  ModelCommands(CLI::App* app, Cli* cli);

 private:
  void AddCreate(CLI::App* model);
  void AddReadAndDelete(CLI::App* model);
  void AddRebuild(CLI::App* rules);
  void AddVersions(CLI::App* rules);
  absl::Status Create() const;
  absl::Status Rebuild() const;
  absl::Status Stats() const;
  void PrintActivation(const fmpc::v1::ActivationResponse& r) const;

  Cli* cli_;
  std::string model_name_, spec_path_, name_, mode_ = "joint", predictor_, orders_;
  std::vector<std::string> outputs_, inputs_;
  double ts_ = 0.0;
  int n_ = 0, m_ = 0;
  std::string from_text_, to_text_, rebuild_mode_;
  bool no_activate_ = false, force_ = false;
  int64_t version_ = 0;
};

class HistorianCommands {
 public:
  HistorianCommands(CLI::App* app, Cli* cli);

 private:
  void AddIngest(CLI::App* app);
  void AddQuery(CLI::App* app);
  absl::Status Ingest();
  absl::Status Query() const;

  Cli* cli_;
  std::string csv_path_, time_unit_ = "auto", time_zone_, quality_codes_ = "auto";
  CsvImportOptions import_options_;
  std::vector<std::string> tags_;
  std::string from_text_, to_text_, prefix_;
  int limit_ = 0, last_ = 0;
};

class ControlCommands {
 public:
  ControlCommands(CLI::App* app, Cli* cli);

 private:
  void AddPredict(CLI::App* app);
  void AddMove(CLI::App* app);
  void AddMovesAndLoop(CLI::App* app);
  absl::Status Health() const;
  absl::Status Predict() const;
  absl::Status Move() const;
  absl::Status Loop() const;

  Cli* cli_;
  std::string model_name_, window_file_, plan_file_;
  std::vector<std::string> planned_, setpoints_;
  int horizon_ = 10, move_horizon_ = 0, moves_last_ = 20;
  int64_t version_ = 0;
};

}  // namespace fmpc::cli

#endif  // FMPC_CLIENT_CLI_COMMANDS_H_
