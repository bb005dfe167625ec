// File and JSON output of fmpc-plant: the one place in plants/ that writes files. The models,
// the runner and the tuners return data; this file turns them into CSV and JSON text.
//
// CSV (one row per sample): t, then for every output <name>, <name>_measured, <name>_setpoint,
// then every input <name>, then every disturbance <name>. Engineering units; t in the plant's
// time unit.
#ifndef FMPC_PLANTS_RESULT_WRITER_H_
#define FMPC_PLANTS_RESULT_WRITER_H_

#include <string>

#include "absl/status/status.h"
#include "nlohmann/json.hpp"
#include "plants/closed_loop.h"
#include "plants/column.h"
#include "plants/plant.h"
#include "plants/steady_state.h"

namespace fmpc {

// Writes the CSV to `path` (overwriting). INTERNAL if the file cannot be written.
absl::Status WriteTrajectoryCsv(const std::string& path, const Trajectory& tr,
                                const PlantModel& model);

// JSON is written by nlohmann::json, keys in the order below; a non-finite number is null.
//
// {"scenario":…, "controller":…, "tuning":…, "outputs":[{"name":…, "iae":…, …}], "inputs":[…],
//  "controller_seconds":…, "plant_seconds":…}; callers append their own members.
nlohmann::ordered_json MetricsJson(const ClosedLoopResult& result);

// {"x_D": …, "x_B": …, "trays": [{"tray": 1, "x": …, "y": …, "T_C": …, "L": …, "V": …}, …]}
// with tray 1 at the bottom, flows in gmol/min, temperatures in °C.
nlohmann::ordered_json ColumnSteadyStateJson(const ColumnProfile& profile);
// {"plant": …, "states": {name: value, …}, "outputs": {…}, "inputs": {…}, "disturbances": {…}}
nlohmann::ordered_json SteadyStateJson(const PlantModel& model, const Eigen::VectorXd& u,
                                       const Eigen::VectorXd& d, const SteadyStateSummary& ss);

// `json` on one line (invalid UTF-8 in a string is replaced, never thrown on).
std::string JsonLine(const nlohmann::ordered_json& json);

}  // namespace fmpc

#endif  // FMPC_PLANTS_RESULT_WRITER_H_
