// The heater in closed loop through `fmpc loop`, as a user wires it: `fmpc-plant pipe` (the plant
// as the DCS) and the bridge joined by a FIFO in /bin/sh. Shared by the bridge and web tests.
#ifndef FMPC_TESTS_E2E_HEATER_LOOP_H_
#define FMPC_TESTS_E2E_HEATER_LOOP_H_

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <string>

#include "absl/strings/str_cat.h"
#include "plants/dcs/dcs_session.h"
#include "plants/dcs/historian_stream.h"
#include "tests/e2e/e2e_server.h"

namespace fmpc::testing {

// The heater's identification run in the historian and model "heater" made from its tags,
// ranges and Ts only (server defaults), rebuilt.
inline ::testing::AssertionResult PrepareHeaterModel(E2eServer& e2e) {
  IdentifyOptions id;
  id.plant = "heater";
  if (absl::Status s = IdentifyToHistorian(*e2e.historian, id).status(); !s.ok()) {
    return ::testing::AssertionFailure() << s;
  }
  CommandResult created = RunCommand(e2e.Cli(
      "model create --name heater --output TI-201:20:100:degC --input HIC-201.OP:0:100:% --ts 10"));
  if (created.exit_code != 0) return ::testing::AssertionFailure() << created.output;
  CommandResult rebuilt = RunCommand(e2e.Cli("rules rebuild heater"));
  if (rebuilt.exit_code != 0) return ::testing::AssertionFailure() << rebuilt.output;
  return ::testing::AssertionSuccess();
}

// Scenario heater_setpoint through `fmpc loop heater`, starting 30 sample periods after
// everything stored. Files in `dir`: metrics.json (the plant's), answers.log (the bridge's
// stdout), plant.err, loop.err.
inline CommandResult RunHeaterLoop(E2eServer& e2e, const std::string& dir) {
  const int64_t ts_us = 10'000'000;
  absl::StatusOr<int64_t> newest = NewestTimestampUs(*e2e.historian, {"TI-201", "HIC-201.OP"});
  if (!newest.ok()) return CommandResult{-1, std::string(newest.status().message())};
  const int64_t start = FloorToGrid(std::max(*newest, NowUs()), ts_us) + 30 * ts_us;
  const std::string fifo = dir + "/answers";
  CommandResult made = RunCommand(absl::StrCat("mkdir -p ", dir, " && mkfifo ", fifo));
  if (made.exit_code != 0) return made;
  return RunCommand(absl::StrCat(FMPC_PLANT_BINARY, " pipe --scenario heater_setpoint --start ",
                                 start, " --metrics ", dir, "/metrics.json < ", fifo, " 2> ", dir,
                                 "/plant.err | ", e2e.Cli("loop heater"), " 2> ", dir,
                                 "/loop.err | tee ", dir, "/answers.log > ", fifo));
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_E2E_HEATER_LOOP_H_
