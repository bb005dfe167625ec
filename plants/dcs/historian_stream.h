// The DCS side of the historian: a plant's measured outputs and applied inputs, under the plant's
// own tag names, on the model's Ts grid, written to Historian.Ingest of fmpc-server.
//
// Time: sample k of a run or identification segment is stamped t_k = start_us + k·Ts_us (µs UTC).
// start_us must be a multiple of Ts_us so that every stamp lies on the server's grid (the grid is
// anchored at the Unix epoch, core/timeseries/time_grid.h): a value stamped exactly on a grid
// instant is the value of that instant, so the server's window is the DCS's samples unchanged.
// The input u_k applied over [t_k, t_{k+1}) is stamped t_k, the convention of the rules and of
// the server's window (row k−1 holds the input applied during [k−1, k)).
//
// Read-your-writes: the server guarantees it only for samples of a *finished* Ingest call, so
// Flush() finishes one call; whatever was added before Flush() returned OK is seen by the next
// OptimizeMove.
//
// Thread-safety: none; one stream per run. The Connection is not owned and must outlive it.
#ifndef FMPC_PLANTS_DCS_HISTORIAN_STREAM_H_
#define FMPC_PLANTS_DCS_HISTORIAN_STREAM_H_

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/connection.h"
#include "fmpc/v1/historian.pb.h"
#include "plants/closed_loop.h"
#include "plants/plant.h"

namespace fmpc {

// µs per unit of the plant's time_unit() ("s", "min", "h"). INVALID_ARGUMENT for another unit.
absl::StatusOr<int64_t> PlantTimeUnitUs(const PlantModel& model);

// The plant's sample period in µs. INVALID_ARGUMENT unless it is a positive whole number of µs.
absl::StatusOr<int64_t> SamplePeriodUs(const PlantModel& model, double sample_period);

// The wall clock, µs UTC.
int64_t NowUs();

// The newest grid instant at or before t_us (floor to a multiple of ts_us).
int64_t FloorToGrid(int64_t t_us, int64_t ts_us);

// INVALID_ARGUMENT naming start_us unless it is a grid instant (a multiple of ts_us).
absl::Status CheckStartOnGrid(int64_t start_us, int64_t ts_us);

// One Health.Check with a short deadline: UNAVAILABLE "server X: unreachable (...)" when the
// server cannot be reached, FAILED_PRECONDITION when it answers NOT_SERVING.
absl::Status CheckReachable(const Connection& connection,
                            std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));

// The newest stored timestamp over `tags` (Historian.ListTags), or 0 when none is stored.
absl::StatusOr<int64_t> NewestTimestampUs(const Connection& historian,
                                          const std::vector<std::string>& tags);

// The later of the wall clock and the newest stored sample of the plant's tags (every output and
// input), floored to the ts_us grid: a run stamped after it overlaps nothing stored, and the
// server's window of its first sample reaches back into no older run.
absl::StatusOr<int64_t> StoredOrNowGridUs(const Connection& historian, const PlantModel& model,
                                          int64_t ts_us);

class HistorianStream {
 public:
  // `historian` needs the historian (or admin) role. batch_size: samples per IngestBatch.
  HistorianStream(const Connection* historian, const PlantModel& model, int batch_size = 20000);

  // Queue every output (all ny, in the model's order) or every input at t_us.
  void AddOutputs(int64_t t_us, const Eigen::VectorXd& y);
  void AddInputs(int64_t t_us, const Eigen::VectorXd& u);

  // One Ingest call with everything queued, finished before returning (nothing queued: no call).
  // Errors: the call's status (UNAVAILABLE, PERMISSION_DENIED, …), or INTERNAL naming the first
  // sample the server rejected.
  absl::Status Flush();

  int64_t samples_sent() const { return samples_sent_; }
  int64_t ingest_calls() const { return ingest_calls_; }
  const std::vector<std::string>& output_tags() const { return output_tags_; }
  const std::vector<std::string>& input_tags() const { return input_tags_; }

 private:
  void Add(const std::vector<std::string>& tags, int64_t t_us, const Eigen::VectorXd& v);

  const Connection* historian_;
  int batch_size_;
  std::vector<std::string> output_tags_, input_tags_;
  std::vector<fmpc::v1::Sample> pending_;
  int64_t samples_sent_ = 0;
  int64_t ingest_calls_ = 0;
};

// Streams a closed-loop run sample by sample, as a DCS does (used by the controllers of
// remote_nmpc_controller.h):
//   Record(k = 0): the pre-roll — `preroll` samples of the initial steady state (y, u) at
//                  t_{−preroll} … t_{−1}, the history the in-process runner pads with — then y_0;
//   Record(k):     u_{k−1} (as applied, ControllerInput::last_u) at t_{k−1} and y_k at t_k;
//   Finish(tr):    u_{N−1}, y_N and u_N, which no Move sees.
// Each call is one finished Ingest call.
class RunRecorder {
 public:
  // `stream` is not owned. start_us: t_0, a multiple of ts_us.
  RunRecorder(HistorianStream* stream, int64_t start_us, int64_t ts_us, int preroll);

  void Reset(const ControllerContext& context);
  absl::Status Record(const ControllerInput& input);
  absl::Status Finish(const Trajectory& trajectory);

  int64_t TimeUs(int k) const { return start_us_ + k * ts_us_; }
  int64_t start_us() const { return start_us_; }
  HistorianStream& stream() { return *stream_; }

 private:
  HistorianStream* stream_;
  int64_t start_us_, ts_us_;
  int preroll_;
  Eigen::VectorXd initial_y_, initial_u_;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_DCS_HISTORIAN_STREAM_H_
