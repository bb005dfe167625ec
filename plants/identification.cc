#include "plants/identification.h"

#include <memory>
#include <vector>

#include "core/base/status_macros.h"
#include "plants/closed_loop.h"
#include "plants/plant_registry.h"

namespace fmpc {

absl::StatusOr<AlignedSegment> IdentificationSegment(Scenario scenario, double disturbance,
                                                     uint64_t seed) {
  if (!scenario.excitation.has_value()) {
    return absl::FailedPreconditionError(scenario.name + ": not an identification scenario");
  }
  scenario.excitation->disturbance_values = {disturbance};
  scenario.excitation->seed = seed;
  FMPC_ASSIGN_OR_RETURN(std::vector<Trajectory> runs, RunIdentification(scenario));
  const Trajectory& tr = runs.front();
  AlignedSegment seg;
  seg.ts_us = static_cast<int64_t>(scenario.sample_period * 1e6);
  seg.values.resize(tr.y_measured.cols(), tr.y_measured.rows() + tr.u.rows());
  seg.values << tr.y_measured.transpose(), tr.u.transpose();
  return seg;
}

absl::StatusOr<ModelSpec> PlantModelSpec(const Scenario& scenario, int n, int m) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> plant, MakePlantModel(scenario.plant));
  ModelSpec spec;
  for (const Tag& t : plant->outputs()) {
    spec.output_tags.push_back(t.name);
    spec.output_ranges.push_back({t.lo, t.hi});
  }
  for (const Tag& t : plant->inputs()) {
    spec.input_tags.push_back(t.name);
    spec.input_ranges.push_back({t.lo, t.hi});
  }
  spec.ts_us = static_cast<int64_t>(scenario.sample_period * 1e6);
  spec.output_order = n;
  spec.input_order = m;
  return spec;
}

}  // namespace fmpc
