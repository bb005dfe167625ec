#include "bench/plants/nmpc_workloads.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <span>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/fractal/fractal_reducer.h"
#include "core/rules/raw_rule_set.h"
#include "core/timeseries/scaling.h"
#include "plants/column.h"
#include "plants/cstr.h"
#include "testing/cstr_fractal_tuning.h"

namespace fmpc {
namespace {

// Scales trajectories by the model's tag ranges and fills the spec and ranges.
IdentifiedData Scale(const PlantModel& model, const std::vector<Trajectory>& runs, double ts) {
  IdentifiedData data;
  for (const Tag& t : model.outputs()) {
    data.spec.output_tags.push_back(t.name);
    data.spec.output_ranges.push_back(EngineeringRange{t.lo, t.hi});
  }
  for (const Tag& t : model.inputs()) {
    data.spec.input_tags.push_back(t.name);
    data.spec.input_ranges.push_back(EngineeringRange{t.lo, t.hi});
  }
  data.spec.ts_us = static_cast<int64_t>(ts * 1e6);
  data.spec.output_order = 3;
  data.spec.input_order = 3;
  for (const Trajectory& tr : runs) {
    data.segments.push_back(
        ScaledSegment{ScaleColumns(tr.y_measured.transpose(), data.spec.output_ranges),
                      ScaleColumns(tr.u.transpose(), data.spec.input_ranges)});
  }
  return data;
}

NmpcOptions Base(int nc, double move_weight, int nu, DisturbanceModel disturbance) {
  NmpcOptions o;
  o.horizon = 10;
  o.control_horizon = nc;
  o.move_weight = Eigen::VectorXd::Constant(nu, move_weight);
  o.disturbance = disturbance;
  // The tests use 2 s; under load on the shared machine that wall-clock cap bound in some calls
  // and made the recorded loops (and iteration counts) differ from run to run. 60 s lets every
  // solve end on Ipopt's own criteria (max_iterations 100), so the workload is reproducible.
  o.time_budget_s = 60.0;
  return o;
}

// Wraps the NmpcController and keeps each request exactly as NmpcController::Move builds it.
class RecordingController final : public Controller {
 public:
  RecordingController(NmpcController* inner, RecordedLoop* out) : inner_(inner), out_(out) {}
  std::string name() const override { return inner_->name(); }
  std::string tuning_description() const override { return inner_->tuning_description(); }
  int output_order() const override { return inner_->output_order(); }
  int input_order() const override { return inner_->input_order(); }
  int setpoint_preview() const override { return inner_->setpoint_preview(); }

  absl::Status Reset(const ControllerContext& context) override {
    FMPC_RETURN_IF_ERROR(inner_->Reset(context));
    outputs_ = context.controlled_outputs;
    inputs_ = context.manipulated_inputs;
    FillInputBounds(context.constraints, inputs_, &out_->options);
    return absl::OkStatus();
  }

  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) override {
    out_->requests.push_back(ChannelRequest(input, outputs_, inputs_, out_->options.horizon));
    const double c0 = ThreadCpuUs();
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<Eigen::VectorXd> u = inner_->Move(input);
    const auto t1 = std::chrono::steady_clock::now();
    out_->move_cpu_us.push_back(ThreadCpuUs() - c0);
    out_->move_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    return u;
  }

 private:
  NmpcController* inner_;
  RecordedLoop* out_;
  std::vector<int> outputs_, inputs_;
};

// NMPC on a fractal rule set with `nu` inputs: Nc = 3, a small move weight, no disturbance
// model, ramp screening on.
NmpcControllerOptions FractalController(std::string name, int nu) {
  NmpcControllerOptions co;
  co.name = std::move(name);
  co.nmpc = Base(3, 1e-9, nu, DisturbanceModel::kNone);
  co.screen_ramps = true;
  return co;
}

}  // namespace

absl::StatusOr<IdentifiedData> IdentifyCstr(int samples) {
  FMPC_ASSIGN_OR_RETURN(Scenario s, FindScenario("ident_cstr"));
  s.initial_input = Eigen::VectorXd::Constant(1, 420.0);
  s.excitation->amplitude = Eigen::VectorXd::Constant(1, 15.0);
  s.excitation->disturbance_values = {1.0};
  s.excitation->segment_duration = samples * s.sample_period;
  FMPC_ASSIGN_OR_RETURN(std::vector<Trajectory> runs, RunIdentification(s));
  CstrModel model;
  return Scale(model, runs, s.sample_period);
}

absl::StatusOr<IdentifiedData> IdentifyColumn(double minutes) {
  FMPC_ASSIGN_OR_RETURN(Scenario s, FindScenario("ident_column"));
  s.excitation->disturbance_values = {0.3};
  s.excitation->segment_duration = minutes;
  FMPC_ASSIGN_OR_RETURN(std::vector<Trajectory> runs, RunIdentification(s));
  ColumnModel model;
  return Scale(model, runs, s.sample_period);
}

absl::StatusOr<FractalBuild> BuildFractal(const IdentifiedData& data, const FractalOptions& reduce,
                                          const ChiOptions& chi) {
  IncrementalLayout layout;
  layout.ny = data.spec.ny();
  layout.nu = data.spec.nu();
  FMPC_ASSIGN_OR_RETURN(IncrementalRules rules, ExtractIncrementalRules(data.segments, layout));
  FMPC_ASSIGN_OR_RETURN(FractalRuleSet s, ReduceRules(rules, reduce));
  FractalBuild out;
  out.rules = rules.size();
  out.representatives = s.size();
  FMPC_ASSIGN_OR_RETURN(out.predictor,
                        FractalRulePredictor::Create(std::move(s), data.spec.output_ranges,
                                                     data.spec.input_ranges, chi));
  return out;
}

absl::StatusOr<std::unique_ptr<RawRulePredictor>> BuildRaw(const IdentifiedData& data, TNorm t_norm,
                                                           double beta) {
  ModelSpec spec = data.spec;
  spec.rules.t_norm = t_norm;
  if (beta > 0.0) spec.rules.beta = beta;
  const int ny = data.spec.ny();
  const int nu = data.spec.nu();
  std::vector<Eigen::MatrixXd> segs;
  for (const ScaledSegment& s : data.segments) {
    Eigen::MatrixXd m(s.y.rows(), ny + nu);
    m << s.y, s.u;
    segs.push_back(std::move(m));
  }
  FMPC_ASSIGN_OR_RETURN(RawRuleSet r1,
                        RawRuleSet::BuildFromScaled(spec, std::span<const Eigen::MatrixXd>(segs)));
  return std::make_unique<RawRulePredictor>(std::move(r1));
}

NmpcControllerOptions CstrFractalController() { return FractalController("nmpc-fractal", 1); }

NmpcControllerOptions CstrRawController() {
  NmpcControllerOptions co;
  co.name = "nmpc-raw-r1";
  co.nmpc = Base(3, 1e-7, 1, DisturbanceModel::kBias);
  return co;
}

FractalOptions ColumnReduceOptions() { return testing::CstrReduceOptions(); }

ChiOptions ColumnChiOptions() {
  ChiOptions c;
  c.variant = ChiVariant::kLocalLinear;
  return c;
}

NmpcControllerOptions ColumnFractalController() {
  return FractalController("nmpc-fractal-column", 2);
}

absl::StatusOr<RecordedLoop> RecordClosedLoop(const Scenario& scenario, Predictor* predictor,
                                              NmpcControllerOptions options) {
  RecordedLoop out;
  out.options = options.nmpc;
  // As NmpcController::Reset: the controller's screening flag turns on core Nmpc's.
  out.options.screen_ramps = options.nmpc.screen_ramps || options.screen_ramps;
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<NmpcController> c,
                        NmpcController::Create(predictor, std::move(options)));
  RecordingController recorder(c.get(), &out);
  FMPC_ASSIGN_OR_RETURN(out.result, RunClosedLoop(scenario, recorder));
  out.stats = c->stats();
  return out;
}

std::string CheckMove(const NmpcOptions& options, const NmpcRequest& request,
                      const NmpcResult& result) {
  const Eigen::VectorXd& u = result.move;
  if (u.size() != request.last_input.size()) return "move has the wrong size";
  for (Eigen::Index c = 0; c < u.size(); ++c) {
    const double tol = 1e-9 * std::max(1.0, std::abs(u[c]));
    if (!std::isfinite(u[c])) return absl::StrCat("move[", c, "] is not finite");
    if (u[c] < options.u_min[c] - tol || u[c] > options.u_max[c] + tol) {
      return absl::StrCat("move[", c, "] = ", u[c], " outside [", options.u_min[c], ", ",
                          options.u_max[c], "]");
    }
    if (std::abs(u[c] - request.last_input[c]) > options.du_max[c] + tol) {
      return absl::StrCat("move[", c, "] = ", u[c], " is more than du_max = ", options.du_max[c],
                          " from u_{k-1} = ", request.last_input[c]);
    }
  }
  return "";
}

double ThreadCpuUs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(v.size() - 1, lo + 1);
  const double f = pos - static_cast<double>(lo);
  return v[lo] * (1.0 - f) + v[hi] * f;
}

}  // namespace fmpc
