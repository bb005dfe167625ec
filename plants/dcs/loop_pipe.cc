#include "plants/dcs/loop_pipe.h"

#include <memory>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/dcs_bridge.h"
#include "core/base/status_macros.h"
#include "fmpc/v1/loop.pb.h"
#include "plants/dcs/historian_stream.h"
#include "plants/plant_registry.h"
#include "plants/scenario.h"

namespace fmpc {
namespace {

class PipeController final : public Controller {
 public:
  PipeController(std::istream* answers, std::ostream* samples, int64_t start_us, int64_t ts_us,
                 int preroll)
      : answers_(answers),
        samples_(samples),
        start_us_(start_us),
        ts_us_(ts_us),
        preroll_(preroll) {}

  std::string name() const override { return "nmpc-loop"; }
  std::string tuning_description() const override { return "moves from `fmpc loop`"; }
  absl::Status Reset(const ControllerContext& context) override {
    context_ = context;
    return absl::OkStatus();
  }

  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& in) override {
    if (in.k == 0) {
      for (int j = -preroll_; j < 0; ++j) {
        FMPC_RETURN_IF_ERROR(
            Exchange(j, context_.initial_output, context_.initial_input, context_.initial_setpoint)
                .status());
      }
    }
    FMPC_ASSIGN_OR_RETURN(const fmpc::v1::LoopAnswer answer,
                          Exchange(in.k, in.y, in.last_u, in.setpoint));
    Eigen::VectorXd u = in.last_u;
    if (answer.hold()) {
      ++holds_;
      return u;
    }
    const auto& tags = context_.model->inputs();
    for (int i : context_.manipulated_inputs) {
      const auto m = answer.move().find(tags[static_cast<size_t>(i)].name);
      if (m == answer.move().end()) {
        return absl::DataLossError(absl::StrCat("answer to sample ", in.k, ": no move for ",
                                                tags[static_cast<size_t>(i)].name));
      }
      u(i) = m->second;
    }
    ++moves_;
    return u;
  }

  int lines() const { return lines_; }
  int moves() const { return moves_; }
  int holds() const { return holds_; }

 private:
  absl::StatusOr<fmpc::v1::LoopAnswer> Exchange(int k, const Eigen::VectorXd& y,
                                                const Eigen::VectorXd& last_u,
                                                const Eigen::VectorXd& setpoint) {
    const PlantModel& model = *context_.model;
    fmpc::v1::LoopSample sample;
    sample.set_time_us(start_us_ + k * ts_us_);
    for (int i = 0; i < model.ny(); ++i) {
      (*sample.mutable_values())[model.outputs()[static_cast<size_t>(i)].name] = y(i);
    }
    for (int i = 0; i < model.nu(); ++i) {
      (*sample.mutable_values())[model.inputs()[static_cast<size_t>(i)].name] = last_u(i);
    }
    for (int i : context_.controlled_outputs) {
      (*sample.mutable_set_points())[model.outputs()[static_cast<size_t>(i)].name] = setpoint(i);
    }
    *samples_ << LoopSampleLine(sample) << '\n';
    samples_->flush();
    ++lines_;
    std::string line;
    if (!std::getline(*answers_, line)) {
      return absl::DataLossError(absl::StrCat("sample ", k, ": the answers ended (bridge gone)"));
    }
    absl::StatusOr<fmpc::v1::LoopAnswer> answer = ParseLoopAnswer(line);
    if (!answer.ok()) {
      return absl::DataLossError(
          absl::StrCat("answer to sample ", k, ": ", answer.status().message()));
    }
    return answer;
  }

  std::istream* answers_;
  std::ostream* samples_;
  int64_t start_us_, ts_us_;
  int preroll_;
  ControllerContext context_;
  int lines_ = 0, moves_ = 0, holds_ = 0;
};

}  // namespace

absl::StatusOr<LoopPipeResult> RunLoopPipe(const LoopPipeOptions& options, std::istream& answers,
                                           std::ostream& samples) {
  FMPC_ASSIGN_OR_RETURN(const Scenario scenario, FindScenario(options.scenario));
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  FMPC_ASSIGN_OR_RETURN(const int64_t ts_us, SamplePeriodUs(*model, scenario.sample_period));
  if (options.preroll < 0) {
    return absl::InvalidArgumentError(absl::StrCat("preroll: must be >= 0, got ", options.preroll));
  }
  int64_t start = options.start_us;
  if (start == 0) {
    start = FloorToGrid(NowUs(), ts_us) + (options.preroll + 10) * ts_us;
  } else {
    FMPC_RETURN_IF_ERROR(CheckStartOnGrid(start, ts_us));
  }
  PipeController controller(&answers, &samples, start, ts_us, options.preroll);
  LoopPipeResult out;
  FMPC_ASSIGN_OR_RETURN(out.result, RunClosedLoop(scenario, controller));
  out.start_us = start;
  out.lines = controller.lines();
  out.moves = controller.moves();
  out.holds = controller.holds();
  return out;
}

}  // namespace fmpc
