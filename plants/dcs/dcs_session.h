// The two jobs a DCS does against fmpc-server, as functions the `fmpc-plant identify` / `run`
// subcommands and the end-to-end test call.
//
// IdentifyToHistorian: the plant's identification scenario (ident_<plant>, open-loop APRBS,
// scenario.h) with optional overrides, simulated and streamed to Historian.Ingest. The segments
// (one per excitation disturbance value) are laid out in the past and end at `end_us` (default:
// now, floored to the Ts grid), separated by a gap of `gap_samples` sample periods — longer than
// the server's default hold of 3·Ts, so that rules never span two segments. A later run (which
// stamps after the newest stored sample) therefore never overlaps the identification data.
//
// RunThroughServer: a closed-loop scenario with nmpc (RemoteNmpcController: every move from
// Control.OptimizeMove) or pid/pi (designed and run locally by DesignPid/MultiLoopPid, tuned by
// SIMC or SIMC refined on the scenario's IAE as in docs/CONTROL.md), streaming every sample.
// t_0 = the first grid instant at least `gap_samples`·Ts after both the newest stored sample of
// the plant's tags and the wall clock, so that the server's window never reaches back into older
// data; the run itself is simulated as fast as the server answers (not paced to the wall clock).
//
// Connections: `historian` needs the historian role (Ingest, ListTags); `control` the operator
// role (GetModel, OptimizeMove). An admin token serves both. Neither is owned.
#ifndef FMPC_PLANTS_DCS_DCS_SESSION_H_
#define FMPC_PLANTS_DCS_DCS_SESSION_H_

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/connection.h"
#include "plants/closed_loop.h"
#include "plants/dcs/remote_nmpc_controller.h"
#include "plants/pid_controller.h"
#include "plants/plant.h"
#include "plants/scenario.h"

namespace fmpc {

struct IdentifyOptions {
  std::string plant;     // plant_registry.h name
  std::string scenario;  // empty = "ident_" + plant
  // Overrides of the scenario's excitation (empty / 0 = the scenario's): the operating point of
  // the manipulated inputs (one value per manipulated input, engineering units), the APRBS
  // amplitude per manipulated input, the disturbance value of each segment, the samples per
  // segment, the APRBS seed.
  std::vector<double> center;
  std::vector<double> amplitude;
  std::vector<double> disturbance_values;
  int samples = 0;
  uint64_t seed = 0;
  int64_t end_us = 0;    // stamp of the last sample; 0 = now (floored to the grid)
  int gap_samples = 10;  // sample periods between segments, > 3
};

struct IdentifySummary {
  std::string scenario;
  int segments = 0;
  int64_t samples_sent = 0;  // historian samples (tags × rows)
  int64_t from_us = 0;       // first stamp
  int64_t to_us = 0;         // last stamp
  std::vector<Trajectory> trajectories;
};

// Errors: NOT_FOUND (unknown plant or scenario), INVALID_ARGUMENT naming the option (sizes,
// a scenario of another plant or without excitation), the Ingest call's status.
absl::StatusOr<IdentifySummary> IdentifyToHistorian(const Connection& historian,
                                                    const IdentifyOptions& options);

struct DcsRunOptions {
  std::string plant;
  std::string scenario;
  std::string controller = "nmpc";            // nmpc | pid | pi
  std::string model;                          // server model (nmpc only)
  std::string tune = "iae";                   // pid/pi: simc | iae
  std::chrono::milliseconds deadline{10000};  // per OptimizeMove call
  int64_t start_us = 0;  // t_0; 0 = automatic (see the file comment); else a grid multiple
  int gap_samples = 10;
};

struct DcsRunSummary {
  ClosedLoopResult result;
  int64_t start_us = 0;
  int64_t samples_sent = 0;
  int64_t ingest_calls = 0;
  std::string design;                   // pid/pi: DesignPid's description
  std::optional<RemoteNmpcStats> nmpc;  // nmpc only
  std::string nmpc_tuning;              // nmpc only: the controller's tuning_description()
};

// Errors: NOT_FOUND (unknown plant, scenario or model), INVALID_ARGUMENT naming the option,
// FAILED_PRECONDITION (model without an active rule set, or a window that is not the sample
// just written), the calls' statuses prefixed with the sample number.
absl::StatusOr<DcsRunSummary> RunThroughServer(const Connection& historian,
                                               const Connection& control,
                                               const DcsRunOptions& options);

// RunThroughServer's closed loop on a Scenario value of `model`'s plant (the caller's, e.g.
// shortened): options.plant and options.scenario are not read and the other options are not
// checked (RunThroughServer checks them), apart from start_us. pid/pi are designed with `pid`,
// its type and tune_by_iae set from options.controller and options.tune.
absl::StatusOr<DcsRunSummary> RunScenarioThroughServer(
    const Connection& historian, const Connection& control, const PlantModel& model,
    const Scenario& scenario, const DcsRunOptions& options, PidDesignOptions pid = {});

// "fig7 nmpc output=R iae=0.6172 ise=… max_dev=… settling_s=… input=T_i travel=… clamped=…
//  samples_sent=… ingest_calls=…" plus, for nmpc, "moves=… fallbacks=… screened=… rule_set=…
//  optimize_p50_ms=… optimize_max_ms=…": one key=value line (first controlled output and
//  manipulated input).
std::string SummaryLine(const DcsRunSummary& summary);

}  // namespace fmpc

#endif  // FMPC_PLANTS_DCS_DCS_SESSION_H_
