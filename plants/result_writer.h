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
#include "plants/closed_loop.h"
#include "plants/column.h"
#include "plants/plant.h"
#include "plants/steady_state.h"

namespace fmpc {

// Writes the CSV to `path` (overwriting). INTERNAL if the file cannot be written.
absl::Status WriteTrajectoryCsv(const std::string& path, const Trajectory& tr,
                                const PlantModel& model);

// {"scenario":…, "controller":…, "tuning":…, "outputs":[{"name":…, "iae":…, …}], "inputs":[…]}
// plus `extra` (already JSON members, without braces; may be empty).
std::string MetricsJson(const ClosedLoopResult& result, const std::string& extra);

// {"x_D": …, "x_B": …, "trays": [{"tray": 1, "x": …, "y": …, "T_C": …, "L": …, "V": …}, …]}
// with tray 1 at the bottom, flows in gmol/min, temperatures in °C.
std::string ColumnSteadyStateJson(const ColumnProfile& profile);
// {"plant": …, "states": {name: value, …}, "outputs": {…}, "inputs": {…}, "disturbances": {…}}
std::string SteadyStateJson(const PlantModel& model, const Eigen::VectorXd& u,
                            const Eigen::VectorXd& d, const SteadyStateSummary& ss);

// A JSON string literal with the necessary escapes.
std::string JsonString(const std::string& s);

}  // namespace fmpc

#endif  // FMPC_PLANTS_RESULT_WRITER_H_
