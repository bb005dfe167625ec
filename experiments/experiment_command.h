// `fmpc-plant experiment NAME --out DIR [--server ADDR] [--token T] [--server-binary PATH]
// [--quick] [--seeds N]`: registers the subcommand on fmpc-plant's CLI11 app
// (plants/fmpc_plant_main.cc calls AddExperimentCommand once). NAME is fig5 … fig14, table3 or all.
// Without --server a private fmpc-server (private_server.h) is started for the run and stopped at
// its end. With --seeds N each experiment runs N times, the identification excited afresh with
// APRBS seeds offset 0 … N−1 (offset 0 is the published run, written to --out as without the
// option; the others to --out/seeds/<offset>/), and NAME_seeds.json gives every closed-loop
// controller's IAE per seed with the median and the worst. The physical-model NMPC uses no
// identification data and runs with offset 0 only; its value stands for every seed.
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
  int seeds = 1;
};

// Runs the experiment(s); prints one summary line each to stdout, progress to stderr.
absl::Status RunExperimentCommand(const ExperimentArgs& args);

void AddExperimentCommand(CLI::App& app);

}  // namespace fmpc

#endif  // FMPC_PLANTS_EXPERIMENTS_EXPERIMENT_COMMAND_H_
