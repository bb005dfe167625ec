// An identification run as a historian holds it, and the model spec a user writes for a plant:
// the inputs of model validation (bench/plants/model_validation.cc, tests/plants).
//
// Thread-safety: free functions.
#ifndef FMPC_PLANTS_IDENTIFICATION_H_
#define FMPC_PLANTS_IDENTIFICATION_H_

#include <cstdint>

#include "absl/status/statusor.h"
#include "core/rules/model_spec.h"
#include "core/timeseries/time_grid.h"
#include "plants/scenario.h"

namespace fmpc {

// The first segment of the identification scenario run at disturbance value `disturbance` with
// APRBS seed `seed`, on the Ts grid: columns are the measured outputs, then the inputs (u_k held
// over [t_k, t_{k+1})). FAILED_PRECONDITION for a scenario without an excitation.
absl::StatusOr<AlignedSegment> IdentificationSegment(Scenario scenario, double disturbance,
                                                     uint64_t seed);

// The scenario's plant as a model: every output and input tag with its range, the scenario's
// Ts, orders n and m. NOT_FOUND for an unknown plant.
absl::StatusOr<ModelSpec> PlantModelSpec(const Scenario& scenario, int n, int m);

}  // namespace fmpc

#endif  // FMPC_PLANTS_IDENTIFICATION_H_
