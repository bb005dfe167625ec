// Closed-loop Controllers (plants/closed_loop.h) that act as a DCS in front of fmpc-server, so
// that RunClosedLoop drives them and their metrics are those of the in-process runs.
//
// RemoteNmpcController, one sample k:
//   1. RunRecorder::Record streams y_k (and u_{k−1} as applied; the steady-state pre-roll at
//      k = 0) in one finished Historian.Ingest call;
//   2. Control.OptimizeMove is asked with NO window: the server reads y_{k−n} … y_k and
//      u_{k−m} … u_{k−1} from the historian (read-your-writes), with set_point_trajectory =
//      r_{k+1} … r_{k+N0} (the scenario's known schedule, as the in-process NmpcController
//      previews it; set_points = r_k only without a preview);
//   3. the answer's window_end_timestamp_us must be t_k (otherwise the server did not see the
//      sample just written: FAILED_PRECONDITION), and its move by tag becomes u_k.
// The model's output and input tags must be plant tags (the DCS's names); plant inputs the
// model does not move are held.
//
// StreamingController wraps a local controller (the PID/PI baselines, which run in the DCS)
// and streams every sample the same way, asking the server nothing.
//
// Ownership: connections and the recorder are not owned and must outlive the controller.
// Thread-safety: none (one controller per run).
#ifndef FMPC_PLANTS_DCS_REMOTE_NMPC_CONTROLLER_H_
#define FMPC_PLANTS_DCS_REMOTE_NMPC_CONTROLLER_H_

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/connection.h"
#include "fmpc/v1/models.pb.h"
#include "plants/closed_loop.h"
#include "plants/dcs/historian_stream.h"

namespace fmpc {

struct RemoteNmpcOptions {
  std::string model;                    // server model name
  const Connection* control = nullptr;  // operator (or admin) role
  RunRecorder* recorder = nullptr;
  // Deadline of each OptimizeMove call (the server's solver cap is min(model cap, deadline −
  // margin)).
  std::chrono::milliseconds deadline{10000};
};

// Per-run figures of the calls (since the last Reset).
struct RemoteNmpcStats {
  int moves = 0;
  int rung_count[6] = {0, 0, 0, 0, 0, 0};  // by fmpc.v1.FallbackRung number (1 = full solve)
  int screened = 0;                        // moves where a screened ramp replaced the solver's plan
  int64_t rule_set_version = 0;
  std::vector<double> round_trip_ms;  // per OptimizeMove call, wall clock
  std::vector<double> solve_ms;       // per call, the server's SolverSummary.solve_time_us

  int fallbacks() const { return moves - rung_count[1]; }
  double RoundTripQuantileMs(double q) const;  // 0 when no call was made
};

class RemoteNmpcController final : public Controller {
 public:
  // Reads the model (Models.GetModel). Errors: INVALID_ARGUMENT (missing connection, recorder
  // or model name), NOT_FOUND (no such model), the call's status otherwise.
  static absl::StatusOr<std::unique_ptr<RemoteNmpcController>> Create(RemoteNmpcOptions options);

  std::string name() const override { return "nmpc"; }
  // "server model cstr (N0=10, Nc=3, predictor …): …" from the stored spec.
  std::string tuning_description() const override;
  int setpoint_preview() const override { return horizon_; }

  // Maps the model's tags onto the plant's. INVALID_ARGUMENT naming a model tag the plant
  // does not have.
  absl::Status Reset(const ControllerContext& context) override;
  // Errors: the Ingest or OptimizeMove status, prefixed with the sample number.
  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) override;

  const fmpc::v1::ModelSpec& spec() const { return spec_; }
  const RemoteNmpcStats& stats() const { return stats_; }
  int preroll() const;  // samples of steady-state history the window needs: max(n, m) + 1

 private:
  RemoteNmpcController(RemoteNmpcOptions options, fmpc::v1::ModelSpec spec);

  RemoteNmpcOptions options_;
  fmpc::v1::ModelSpec spec_;
  int horizon_ = 10;
  std::vector<int> outputs_;  // plant output index of each model output
  std::vector<int> inputs_;   // plant input index of each model input
  RemoteNmpcStats stats_;
};

class StreamingController final : public Controller {
 public:
  // Neither pointer may be null; neither is owned.
  StreamingController(Controller* inner, RunRecorder* recorder)
      : inner_(inner), recorder_(recorder) {}

  std::string name() const override { return inner_->name(); }
  std::string tuning_description() const override { return inner_->tuning_description(); }
  int output_order() const override { return inner_->output_order(); }
  int input_order() const override { return inner_->input_order(); }
  int setpoint_preview() const override { return inner_->setpoint_preview(); }
  absl::Status Reset(const ControllerContext& context) override;
  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) override;

 private:
  Controller* inner_;
  RunRecorder* recorder_;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_DCS_REMOTE_NMPC_CONTROLLER_H_
