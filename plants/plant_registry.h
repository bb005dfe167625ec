// The plants by name: "cstr" (cstr.h), "jacketed_cstr" (jacketed_cstr.h), "column" (column.h),
// "heater" (heater.h).
#ifndef FMPC_PLANTS_PLANT_REGISTRY_H_
#define FMPC_PLANTS_PLANT_REGISTRY_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "plants/plant.h"

namespace fmpc {

// A fresh model with its default parameters. NOT_FOUND (listing the known names) otherwise.
absl::StatusOr<std::unique_ptr<PlantModel>> MakePlantModel(std::string_view name);
std::vector<std::string> PlantNames();

}  // namespace fmpc

#endif  // FMPC_PLANTS_PLANT_REGISTRY_H_
