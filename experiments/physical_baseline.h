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

// Which disturbance the physical model holds.
enum class PhysicalModelCase {
  kDesign,  // the scenario's initial one: the model is wrong after the disturbance event
  // The plant's after every disturbance step of the scenario, from the design case's steady
  // state: the true model, which separates model error from what the loop itself does.
  kTrue,
};

// The closed loop on `scenario` (5 samples with --quick), labelled "physical-model NMPC" (with
// kTrue "physical-model NMPC, true model"); its JSON adds the moves, fallbacks, per-move cost
// (Ipopt iterations, predictions, CVODES steps) and the CPU and wall time. It is the longest
// single run of `all`, so it prints a progress line every 50 moves besides the summary line.
absl::StatusOr<ControllerRun> PhysicalModelRun(
    const ExperimentContext& ctx, const Scenario& scenario,
    PhysicalModelCase which = PhysicalModelCase::kDesign);

}  // namespace fmpc

#endif  // FMPC_PLANTS_EXPERIMENTS_PHYSICAL_BASELINE_H_
