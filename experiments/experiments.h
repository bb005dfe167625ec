// The paper's experiments (Peng & Jang 1996, Figs. 5–14 and Table 3), each run through
// fmpc-server: identification streamed to the historian, rule sets built by RebuildRuleSet,
// every NMPC move from Control.OptimizeMove (experiment_support.h). Each writes NAME.csv,
// NAME.png (gnuplot pngcairo), NAME.json (metrics) under the context's output directory and
// returns its one-line summary. README.md lists what each compares.
#ifndef FMPC_PLANTS_EXPERIMENTS_EXPERIMENTS_H_
#define FMPC_PLANTS_EXPERIMENTS_EXPERIMENTS_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "experiments/experiment_support.h"

namespace fmpc {

using ExperimentFn = std::function<absl::StatusOr<std::string>(const ExperimentContext&)>;

struct ExperimentEntry {
  const char* name;
  ExperimentFn run;
  bool closed_loop = false;  // a closed-loop figure (what --seeds repeats)
};

// In the order `all` runs them (headline claims first: fig7, fig5, fig6, table3, fig10, fig11,
// fig13).
const std::vector<ExperimentEntry>& Experiments();

}  // namespace fmpc

#endif  // FMPC_PLANTS_EXPERIMENTS_EXPERIMENTS_H_
