// Fig. 13's physical-model baseline (Economou et al. 1986): NMPC on the plant's own ODEs with
// the disturbance of the design case (the scenario's initial disturbance), eq. 7 bias and no
// on-line identification, with the rule models' NMPC settings. It needs no identification data
// and runs in this process (plants/physical_model_predictor.h), not through fmpc-server.
#ifndef FMPC_PLANTS_EXPERIMENTS_PHYSICAL_BASELINE_H_
#define FMPC_PLANTS_EXPERIMENTS_PHYSICAL_BASELINE_H_

#include "absl/status/statusor.h"
#include "experiments/experiment_support.h"
#include "plants/scenario.h"

namespace fmpc {

// The closed loop on `scenario` (5 samples with --quick), labelled "physical-model NMPC"; its
// JSON adds the moves, fallbacks, per-move cost (Ipopt iterations, predictions, CVODES steps)
// and the CPU and wall time. It is the longest single run of `all`, so it prints a progress
// line every 50 moves besides the summary line.
absl::StatusOr<ControllerRun> PhysicalModelRun(const ExperimentContext& ctx,
                                               const Scenario& scenario);

}  // namespace fmpc

#endif  // FMPC_PLANTS_EXPERIMENTS_PHYSICAL_BASELINE_H_
