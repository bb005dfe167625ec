// `fmpc-plant experiment NAME --out DIR [--server ADDR] [--token T] [--server-binary PATH]
// [--quick]`: registers the subcommand on fmpc-plant's CLI11 app (plants/fmpc_plant_main.cc
// calls AddExperimentCommand once). NAME is fig5 … fig14, table3 or all. Without --server a
// private fmpc-server (private_server.h) is started for the run and stopped at its end.
//
// The subcommand runs from its CLI11 callback and ends the parse with CLI::RuntimeError(code)
// (code 0 on success), so that main's own dispatch is not reached: CLI11_PARSE returns the code.
#ifndef FMPC_PLANTS_EXPERIMENTS_EXPERIMENT_COMMAND_H_
#define FMPC_PLANTS_EXPERIMENTS_EXPERIMENT_COMMAND_H_

#include <string>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"

namespace fmpc {

struct ExperimentArgs {
  std::string name, out, server, token, server_binary;
  bool quick = false;
};

// Runs the experiment(s); prints one summary line each to stdout, progress to stderr.
absl::Status RunExperimentCommand(const ExperimentArgs& args);

void AddExperimentCommand(CLI::App& app);

}  // namespace fmpc

#endif  // FMPC_PLANTS_EXPERIMENTS_EXPERIMENT_COMMAND_H_
