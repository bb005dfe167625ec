#include "plants/plant_registry.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "plants/column.h"
#include "plants/cstr.h"
#include "plants/heater.h"
#include "plants/jacketed_cstr.h"
#include "plants/wiener_hammerstein.h"

namespace fmpc {

absl::StatusOr<std::unique_ptr<PlantModel>> MakePlantModel(std::string_view name) {
  if (name == "cstr") return std::make_unique<CstrModel>();
  if (name == "jacketed_cstr") return std::make_unique<JacketedCstrModel>();
  if (name == "column") return std::make_unique<ColumnModel>();
  if (name == "heater") return std::make_unique<HeaterModel>();
  if (name == "wiener_hammerstein") return std::make_unique<WienerHammersteinModel>();
  return absl::NotFoundError(absl::StrCat("plant: unknown name \"", std::string(name),
                                          "\"; expected one of ",
                                          absl::StrJoin(PlantNames(), ", ")));
}

std::vector<std::string> PlantNames() {
  return {"cstr", "jacketed_cstr", "column", "heater", "wiener_hammerstein"};
}

}  // namespace fmpc
