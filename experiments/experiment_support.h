// The pieces every experiment of `fmpc-plant experiment` is made of, all through fmpc-server:
//   Identify      an identification run (APRBS, plants/dcs IdentifyToHistorian) streamed to
//                 Historian.Ingest; returns the stamped range and the trajectories;
//   BuildModel    Models.CreateModel (replacing a model of the same name) + RebuildRuleSet over
//                 a historian range; returns the BuildStatistics (|R|, |S|, D, bytes, seconds);
//   RunController a closed-loop scenario with every NMPC move from Control.OptimizeMove
//                 (RemoteNmpcController, no window: the server reads the historian) or the local
//                 PID/PI (DesignPid, SIMC or SIMC refined on the scenario's IAE), every sample
//                 streamed — plants/dcs's RunScenarioThroughServer, on a Scenario value so that
//                 --quick can shorten it and every controller of a figure gets the same one;
//   FigureWriter  CSV (one row per sample, columns per controller), gnuplot PNG (pngcairo),
//                 JSON of metrics, one summary line.
// JSON is built as nlohmann::ordered_json (members in the order written) and written on one
// line by WriteJsonFile; a non-finite number is written as null.
// Model specs (MakeSpec) are derived from the plant's tags and ranges and the scenario's
// pairing; the CSTR tuning is deploy/models/cstr.toml's (docs/CONTROL.md).
//
// Thread-safety: none; one experiment at a time per context.
#ifndef FMPC_PLANTS_EXPERIMENTS_EXPERIMENT_SUPPORT_H_
#define FMPC_PLANTS_EXPERIMENTS_EXPERIMENT_SUPPORT_H_

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "client/connection.h"
#include "fmpc/v1/models.pb.h"
#include "nlohmann/json.hpp"
#include "plants/closed_loop.h"
#include "plants/dcs/dcs_session.h"
#include "plants/scenario.h"

namespace fmpc {

// One controller's IAE per controlled output in one closed-loop figure.
struct ControllerIae {
  std::string label;                 // curve name ("fractal NMPC", "PID", …)
  std::vector<std::string> outputs;  // controlled output tags, scenario order
  std::vector<double> iae;           // per output
};

struct ExperimentContext {
  const Connection* connection = nullptr;  // historian + operator + admin (or auth off)
  std::string out;                         // output directory (exists)
  bool quick = false;                      // reduced lengths (the smoke test)
  std::ostream* log = nullptr;             // progress lines; may be null
  // Added to every identification run's APRBS seed (the scenario's or the figure's): the
  // same design excited afresh (`--seeds`). 0 = the published run.
  uint64_t seed_offset = 0;
  // When set, every closed-loop figure appends its controllers' IAE here.
  std::vector<ControllerIae>* iae = nullptr;
};

// How the NMPC of a rule model meets the measured outputs.
enum class Estimation {
  // The paper's: the incremental χ restarts from the measured y_k (DISTURBANCE_HANDLING_NONE)
  // and moves are nearly free (move weights 1e-4 to 1e-6 of the output weights).
  kPaper,
  // For a loop measured with heavy noise: the server's observer (DISTURBANCE_HANDLING_OBSERVER,
  // its default gains) keeps the noise out of the predictor's window, and a move suppression of
  // kNoisyMoveSuppression times each output weight keeps what noise reaches the disturbance
  // estimate from driving the inputs.
  kObserverAndMoveSuppression,
};

// Move weight per output weight of kObserverAndMoveSuppression, both on scaled units: a move
// of 1 % of an input's span costs as much as an error of √3 ≈ 1.7 % of an output's span.
inline constexpr double kNoisyMoveSuppression = 3.0;

// How the χ{S} of a CONTEXT model chooses its local data (FractalOptions.bandwidth).
enum class ChiNeighbourhood {
  // The nearest 16 representatives, the farthest of them setting the bandwidth: piecewise
  // smooth in the plan (solved by Ipopt).
  kRanked,
  // Every representative within the fixed bandwidth kSmoothChiBandwidth: continuously
  // differentiable in the plan (solved by the SQP, docs/CONTROL.md).
  kSmooth,
};
inline constexpr double kSmoothChiBandwidth = 0.5;

// What a rule-based NMPC model is built as (the ablation axes of the figures).
struct SpecChoice {
  std::string name;  // server model name
  fmpc::v1::PredictorVariant predictor = fmpc::v1::PREDICTOR_VARIANT_CONTEXT;
  fmpc::v1::SimilarityMode mode = fmpc::v1::SIMILARITY_MODE_JOINT;
  fmpc::v1::TNorm t_norm = fmpc::v1::TNORM_MIN;
  Estimation estimation = Estimation::kPaper;  // raw rules: always eq. 7's bias
  ChiNeighbourhood chi = ChiNeighbourhood::kRanked;
};

// The model spec for `scenario`'s controlled outputs and manipulated inputs.
absl::StatusOr<fmpc::v1::ModelSpec> MakeSpec(const Scenario& scenario, const SpecChoice& choice);

struct IdentifyRun {
  std::vector<double> center, amplitude, disturbance_values;
  int samples = 0;
  uint64_t seed = 0;
};
absl::StatusOr<IdentifySummary> Identify(const ExperimentContext& ctx, const std::string& plant,
                                         const IdentifyRun& run);

// Creates (replacing) the model and builds + activates a rule set from [from_us, to_us].
// mode_override: UNSPECIFIED = the spec's.
absl::StatusOr<fmpc::v1::BuildStatistics> BuildModel(
    const ExperimentContext& ctx, const fmpc::v1::ModelSpec& spec, int64_t from_us, int64_t to_us,
    fmpc::v1::SimilarityMode mode_override = fmpc::v1::SIMILARITY_MODE_UNSPECIFIED,
    bool create = true);

struct ControllerRun {
  std::string label;  // curve name in the figure ("fractal NMPC", "PID", …)
  ClosedLoopResult result;
  std::string tuning;  // controller tuning / model description
  std::optional<RemoteNmpcStats> nmpc;
  // Members appended to this controller's JSON object (an object; may be empty).
  nlohmann::ordered_json extra_json = nlohmann::ordered_json::object();
};

// kind: "nmpc" (model required), "pid", "pi"; tune: "simc" | "iae" (pid/pi).
absl::StatusOr<ControllerRun> RunController(const ExperimentContext& ctx, const Scenario& scenario,
                                            const std::string& label, const std::string& kind,
                                            const std::string& model, const std::string& tune);

// The scenario with --quick applied (duration cut to `quick_duration` if shorter).
Scenario Shortened(Scenario s, bool quick, double quick_duration);

// Writes NAME.csv, NAME.gp, NAME.png, NAME.json under ctx.out and returns the summary line.
// The members of `extra_json` (an object, may be empty) follow the figure's own in NAME.json.
absl::StatusOr<std::string> WriteClosedLoopFigure(const ExperimentContext& ctx,
                                                  const Scenario& scenario, const std::string& name,
                                                  const std::string& title,
                                                  const std::vector<ControllerRun>& runs,
                                                  const nlohmann::ordered_json& extra_json);

// The colour ("#RRGGBB") of a controller in every figure, by the kind its label names
// ("fractal NMPC", "raw-rule NMPC", "physical-model NMPC", "PID", "PI", "ARX"); grey otherwise.
std::string ControllerColour(absl::string_view label);

// Runs gnuplot on NAME.gp (writes NAME.png). INTERNAL when gnuplot fails or is missing.
absl::Status RunGnuplot(const ExperimentContext& ctx, const std::string& name,
                        const std::string& script);

// {"label", "controller", "tuning", "outputs": [{"name", "iae", "ise", "max_deviation",
// "settling_time"}], "inputs": [{"name", "travel", "clamped_samples"}]}, for the NMPC then
// "moves", "fallbacks", "rule_set_version", "optimize_p50_ms", "solve_median_ms",
// "solve_max_ms"; then run.extra_json's members.
nlohmann::ordered_json MetricsJsonOf(const ControllerRun& run);

// Writes `json` to `path` (overwriting) on one line and a newline; invalid UTF-8 in a string is
// replaced, never thrown on. INTERNAL if the file cannot be written.
absl::Status WriteJsonFile(const std::string& path, const nlohmann::ordered_json& json);

void Progress(const ExperimentContext& ctx, const std::string& line);

}  // namespace fmpc

#endif  // FMPC_PLANTS_EXPERIMENTS_EXPERIMENT_SUPPORT_H_
