#include "bench/plants/nmpc_workloads.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <span>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/fractal/fractal_reducer.h"
#include "core/rules/raw_rule_set.h"
#include "plants/column.h"
#include "plants/cstr.h"

namespace fmpc {
namespace {

Eigen::MatrixXd Rows(const Eigen::MatrixXd& m, const std::vector<int>& rows) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(rows.size()), m.cols());
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = m.row(rows[i]);
  return out;
}

Eigen::VectorXd Entries(const Eigen::VectorXd& v, const std::vector<int>& idx) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(idx.size()));
  for (size_t i = 0; i < idx.size(); ++i) out[static_cast<Eigen::Index>(i)] = v[idx[i]];
  return out;
}

// Scales trajectories by the model's tag ranges and fills the spec and ranges.
IdentifiedData Scale(const PlantModel& model, const std::vector<Trajectory>& runs, double ts) {
  IdentifiedData data;
  const int ny = model.ny(), nu = model.nu();
  data.ranges.y_lo.resize(ny);
  data.ranges.y_hi.resize(ny);
  data.ranges.u_lo.resize(nu);
  data.ranges.u_hi.resize(nu);
  for (int r = 0; r < ny; ++r) {
    const Tag& t = model.outputs()[static_cast<size_t>(r)];
    data.ranges.y_lo[r] = t.lo;
    data.ranges.y_hi[r] = t.hi;
    data.spec.output_tags.push_back(t.name);
    data.spec.output_ranges.push_back(EngineeringRange{t.lo, t.hi});
  }
  for (int c = 0; c < nu; ++c) {
    const Tag& t = model.inputs()[static_cast<size_t>(c)];
    data.ranges.u_lo[c] = t.lo;
    data.ranges.u_hi[c] = t.hi;
    data.spec.input_tags.push_back(t.name);
    data.spec.input_ranges.push_back(EngineeringRange{t.lo, t.hi});
  }
  data.spec.ts_us = static_cast<int64_t>(ts * 1e6);
  data.spec.output_order = 3;
  data.spec.input_order = 3;
  for (const Trajectory& tr : runs) {
    ScaledSegment seg;
    const Eigen::Index len = tr.y_measured.cols();
    seg.y.resize(len, ny);
    seg.u.resize(len, nu);
    for (int r = 0; r < ny; ++r) {
      seg.y.col(r) = ((tr.y_measured.row(r).transpose().array() - data.ranges.y_lo[r]) /
                      (data.ranges.y_hi[r] - data.ranges.y_lo[r]))
                         .matrix();
    }
    for (int c = 0; c < nu; ++c) {
      seg.u.col(c) = ((tr.u.row(c).transpose().array() - data.ranges.u_lo[c]) /
                      (data.ranges.u_hi[c] - data.ranges.u_lo[c]))
                         .matrix();
    }
    data.segments.push_back(std::move(seg));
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
    NmpcOptions& o = out_->options;
    if (o.u_min.size() == 0) o.u_min = Entries(context.constraints.u_min, inputs_);
    if (o.u_max.size() == 0) o.u_max = Entries(context.constraints.u_max, inputs_);
    if (o.du_max.size() == 0) o.du_max = Entries(context.constraints.du_max, inputs_);
    return absl::OkStatus();
  }

  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) override {
    NmpcRequest request;
    request.history.y = Rows(input.history.y, outputs_);
    request.history.u = Rows(input.history.u, inputs_);
    request.last_input = Entries(input.last_u, inputs_);
    if (input.setpoint_preview.cols() == out_->options.horizon) {
      request.setpoint = Rows(input.setpoint_preview, outputs_);
    } else {
      request.setpoint = Rows(Eigen::MatrixXd(input.setpoint), outputs_);
    }
    out_->requests.push_back(std::move(request));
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
  layout.ny = static_cast<int>(data.ranges.y_lo.size());
  layout.nu = static_cast<int>(data.ranges.u_lo.size());
  FMPC_ASSIGN_OR_RETURN(IncrementalRules rules, ExtractIncrementalRules(data.segments, layout));
  FMPC_ASSIGN_OR_RETURN(FractalRuleSet s, ReduceRules(rules, reduce));
  FractalBuild out;
  out.rules = rules.size();
  out.representatives = s.size();
  FMPC_ASSIGN_OR_RETURN(out.predictor,
                        FractalRulePredictor::Create(std::move(s), data.ranges, chi));
  return out;
}

absl::StatusOr<std::unique_ptr<RawRulePredictor>> BuildRaw(const IdentifiedData& data, TNorm t_norm,
                                                           double beta) {
  ModelSpec spec = data.spec;
  spec.rules.t_norm = t_norm;
  if (beta > 0.0) spec.rules.beta = beta;
  const int ny = static_cast<int>(data.ranges.y_lo.size());
  const int nu = static_cast<int>(data.ranges.u_lo.size());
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

FractalOptions CstrReduceOptions() {
  FractalOptions o;
  o.mode = SimilarityMode::kJoint;
  o.epsilon = 0.05;
  o.eta = 1e-4;
  return o;
}

ChiOptions CstrChiOptions() {
  ChiOptions c;
  c.variant = ChiVariant::kLocalLinear;
  c.context_width = 0.1;
  c.context_filter = 0.78;
  c.neighbors = 16;
  return c;
}

NmpcControllerOptions CstrFractalController() {
  NmpcControllerOptions co;
  co.name = "nmpc-fractal";
  co.nmpc = Base(3, 1e-9, 1, DisturbanceModel::kNone);
  co.screen_ramps = true;
  return co;
}

NmpcControllerOptions CstrRawController() {
  NmpcControllerOptions co;
  co.name = "nmpc-raw-r1";
  co.nmpc = Base(3, 1e-7, 1, DisturbanceModel::kBias);
  return co;
}

FractalOptions ColumnReduceOptions() { return CstrReduceOptions(); }

ChiOptions ColumnChiOptions() {
  ChiOptions c;
  c.variant = ChiVariant::kLocalLinear;
  return c;
}

NmpcControllerOptions ColumnFractalController() {
  NmpcControllerOptions co;
  co.name = "nmpc-fractal-column";
  co.nmpc = Base(3, 1e-9, 2, DisturbanceModel::kNone);
  co.screen_ramps = true;
  return co;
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
