#include "server/control_conversion.h"

#include <cmath>
#include <limits>
#include <map>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/models_conversion.h"
#include "server/quoted.h"

namespace fmpc {
namespace {

using fmpc::v1::TagValues;
using google::protobuf::RepeatedPtrField;

absl::Status Invalid(const std::string& field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

// tag → index of the entry in `list`, rejecting unknown and repeated tags.
absl::StatusOr<std::map<std::string, int>> IndexByTag(const RepeatedPtrField<TagValues>& list,
                                                      const std::map<std::string, int>& allowed,
                                                      const std::string& field) {
  std::map<std::string, int> out;
  for (int i = 0; i < list.size(); ++i) {
    const std::string& tag = list[i].tag();
    if (allowed.count(tag) == 0) {
      return Invalid(absl::StrCat(field, "[", i, "].tag"),
                     absl::StrCat(Quoted(tag), " is not a tag of this model here"));
    }
    if (!out.emplace(tag, i).second) {
      return Invalid(absl::StrCat(field, "[", i, "].tag"),
                     absl::StrCat(Quoted(tag), " appears twice"));
    }
  }
  return out;
}

std::map<std::string, int> Positions(const RepeatedPtrField<fmpc::v1::TagSpec>& tags) {
  std::map<std::string, int> out;
  for (int i = 0; i < tags.size(); ++i) out[tags[i].tag()] = i;
  return out;
}

double Span(const fmpc::v1::TagSpec& t) { return t.range_hi() - t.range_lo(); }

// Every field of the overrides on its own, named as the client sent it ("overrides.
// input_limits[0].u_min"), before they are merged into the model's options (where list
// indices no longer match the request's).
absl::Status CheckOverrides(const fmpc::v1::ModelSpec& spec,
                            const fmpc::v1::NmpcOverrides& overrides) {
  FMPC_RETURN_IF_ERROR(CheckWeights("overrides.output_weights", overrides.output_weights(),
                                    spec.outputs_size(), "output"));
  FMPC_RETURN_IF_ERROR(CheckWeights("overrides.move_weights", overrides.move_weights(),
                                    spec.inputs_size(), "input"));
  FMPC_RETURN_IF_ERROR(CheckInputLimits(overrides.input_limits(), spec, "overrides."));
  FMPC_RETURN_IF_ERROR(CheckOutputLimits(overrides.output_limits(), spec, "overrides."));
  return CheckSolverCaps(overrides.has_max_iterations() ? overrides.max_iterations() : 0,
                         overrides.has_max_solve_time_ms() ? overrides.max_solve_time_ms() : 0.0,
                         "overrides.");
}

}  // namespace

absl::StatusOr<Eigen::MatrixXd> PlanFromProto(const fmpc::v1::ModelSpec& spec,
                                              const RepeatedPtrField<TagValues>& planned_inputs,
                                              int horizon) {
  const std::map<std::string, int> inputs = Positions(spec.inputs());
  FMPC_ASSIGN_OR_RETURN(auto index, IndexByTag(planned_inputs, inputs, "planned_inputs"));
  Eigen::MatrixXd plan(spec.inputs_size(), horizon);
  for (const auto& [tag, row] : inputs) {
    auto it = index.find(tag);
    if (it == index.end()) {
      return Invalid("planned_inputs", absl::StrCat("missing input tag ", Quoted(tag)));
    }
    const TagValues& tv = planned_inputs[it->second];
    const std::string field = absl::StrCat("planned_inputs[", it->second, "].values");
    if (tv.values().empty() || tv.values_size() > horizon) {
      return Invalid(
          field, absl::StrCat("needs 1 to horizon = ", horizon, " values, got ", tv.values_size()));
    }
    for (int j = 0; j < horizon; ++j) {
      const int src = std::min(j, tv.values_size() - 1);
      FMPC_RETURN_IF_ERROR(
          CheckTagValue(absl::StrCat(field, "[", src, "]"), tv.values(src), spec.inputs(row)));
      plan(row, j) = tv.values(src);
    }
  }
  return plan;
}

absl::StatusOr<History> HistoryFromProto(const fmpc::v1::ModelSpec& spec,
                                         const fmpc::v1::Window& window) {
  std::map<std::string, int> allowed;
  for (const std::string& tag : ModelTags(spec)) allowed[tag] = 0;
  FMPC_ASSIGN_OR_RETURN(auto index, IndexByTag(window.series(), allowed, "window.series"));
  const int n = spec.output_order();
  const int m = spec.input_order();
  History h;
  h.y.resize(spec.outputs_size(), n + 1);
  h.u.resize(spec.inputs_size(), m);
  auto fill = [&](const fmpc::v1::TagSpec& t, int expected, const char* what,
                  auto&& put) -> absl::Status {
    auto it = index.find(t.tag());
    if (it == index.end()) {
      return Invalid("window.series", absl::StrCat("missing tag ", Quoted(t.tag())));
    }
    const TagValues& tv = window.series(it->second);
    const std::string field = absl::StrCat("window.series[", it->second, "]");
    if (tv.values_size() != expected) {
      return Invalid(field, absl::StrCat("tag ", Quoted(t.tag()), " needs ", expected, " values (",
                                         what, "), got ", tv.values_size()));
    }
    for (int j = 0; j < expected; ++j) {
      FMPC_RETURN_IF_ERROR(CheckTagValue(absl::StrCat(field, ".values[", j, "]"), tv.values(j), t));
      put(j, tv.values(j));
    }
    return absl::OkStatus();
  };
  for (int r = 0; r < spec.outputs_size(); ++r) {
    FMPC_RETURN_IF_ERROR(
        fill(spec.outputs(r), n + 1, "output_order + 1", [&](int j, double v) { h.y(r, j) = v; }));
  }
  for (int c = 0; c < spec.inputs_size(); ++c) {
    FMPC_RETURN_IF_ERROR(
        fill(spec.inputs(c), m, "input_order", [&](int j, double v) { h.u(c, j) = v; }));
  }
  for (const auto& d : spec.disturbances()) {
    if (index.count(d.tag()) == 0) continue;  // optional: the rule predictors do not use them
    FMPC_RETURN_IF_ERROR(fill(d, n + 1, "output_order + 1", [](int, double) {}));
  }
  return h;
}

absl::StatusOr<Eigen::MatrixXd> SetPointsFromProto(
    const fmpc::v1::ModelSpec& spec, const RepeatedPtrField<fmpc::v1::TagValue>& set_points) {
  const std::map<std::string, int> outputs = Positions(spec.outputs());
  Eigen::MatrixXd ys =
      Eigen::MatrixXd::Constant(spec.outputs_size(), 1, std::numeric_limits<double>::quiet_NaN());
  for (int i = 0; i < set_points.size(); ++i) {
    const std::string field = absl::StrCat("set_points[", i, "]");
    auto it = outputs.find(set_points[i].tag());
    if (it == outputs.end()) {
      return Invalid(field + ".tag",
                     absl::StrCat(Quoted(set_points[i].tag()), " is not an output of this model"));
    }
    if (!std::isnan(ys(it->second, 0))) {
      return Invalid(field + ".tag", absl::StrCat(Quoted(set_points[i].tag()), " appears twice"));
    }
    FMPC_RETURN_IF_ERROR(
        CheckTagValue(field + ".value", set_points[i].value(), spec.outputs(it->second)));
    ys(it->second, 0) = set_points[i].value();
  }
  for (const auto& [tag, row] : outputs) {
    if (std::isnan(ys(row, 0))) {
      return Invalid("set_points", absl::StrCat("missing output tag ", Quoted(tag)));
    }
  }
  return ys;
}

absl::StatusOr<Eigen::MatrixXd> SetPointsFromRequest(
    const fmpc::v1::ModelSpec& spec, const RepeatedPtrField<fmpc::v1::TagValue>& set_points,
    const RepeatedPtrField<TagValues>& trajectory, int horizon) {
  if (trajectory.empty()) return SetPointsFromProto(spec, set_points);
  if (!set_points.empty()) {
    return Invalid("set_point_trajectory",
                   "give either set_points or set_point_trajectory, not both");
  }
  const std::map<std::string, int> outputs = Positions(spec.outputs());
  FMPC_ASSIGN_OR_RETURN(auto index, IndexByTag(trajectory, outputs, "set_point_trajectory"));
  Eigen::MatrixXd ys(spec.outputs_size(), horizon);
  for (const auto& [tag, row] : outputs) {
    auto it = index.find(tag);
    if (it == index.end()) {
      return Invalid("set_point_trajectory", absl::StrCat("missing output tag ", Quoted(tag)));
    }
    const TagValues& tv = trajectory[it->second];
    const std::string field = absl::StrCat("set_point_trajectory[", it->second, "].values");
    if (tv.values().empty() || tv.values_size() > horizon) {
      return Invalid(field, absl::StrCat("needs 1 to prediction_horizon = ", horizon,
                                         " values, got ", tv.values_size()));
    }
    for (int j = 0; j < horizon; ++j) {
      const int src = std::min(j, tv.values_size() - 1);
      FMPC_RETURN_IF_ERROR(
          CheckTagValue(absl::StrCat(field, "[", src, "]"), tv.values(src), spec.outputs(row)));
      ys(row, j) = tv.values(src);
    }
  }
  return ys;
}

namespace {

// Each limit of `overrides` replaces the model's limit of the same tag, or is added.
template <typename Limit>
void ReplaceByTag(const RepeatedPtrField<Limit>& overrides, RepeatedPtrField<Limit>* limits) {
  for (const Limit& l : overrides) {
    bool replaced = false;
    for (Limit& existing : *limits) {
      if (existing.tag() == l.tag()) {
        existing = l;
        replaced = true;
      }
    }
    if (!replaced) *limits->Add() = l;
  }
}

// The model's options with the call's overrides applied and the defaults filled in; errors name
// the override.
absl::StatusOr<fmpc::v1::NmpcOptions> MergedOptions(const fmpc::v1::ModelSpec& spec,
                                                    const fmpc::v1::NmpcOverrides& overrides,
                                                    int max_horizon) {
  FMPC_RETURN_IF_ERROR(CheckOverrides(spec, overrides));
  fmpc::v1::NmpcOptions o = spec.nmpc();
  if (overrides.has_prediction_horizon()) {
    if (overrides.prediction_horizon() < 1 || overrides.prediction_horizon() > max_horizon) {
      return Invalid(
          "overrides.prediction_horizon",
          absl::StrCat("must be in [1, ", max_horizon, "], got ", overrides.prediction_horizon()));
    }
    o.set_prediction_horizon(overrides.prediction_horizon());
    if (!overrides.has_control_horizon() && o.control_horizon() > o.prediction_horizon()) {
      o.set_control_horizon(o.prediction_horizon());
    }
  }
  if (overrides.has_control_horizon()) o.set_control_horizon(overrides.control_horizon());
  if (!overrides.output_weights().empty()) *o.mutable_output_weights() = overrides.output_weights();
  if (!overrides.move_weights().empty()) *o.mutable_move_weights() = overrides.move_weights();
  ReplaceByTag(overrides.input_limits(), o.mutable_input_limits());
  ReplaceByTag(overrides.output_limits(), o.mutable_output_limits());
  if (overrides.has_max_iterations()) o.set_max_iterations(overrides.max_iterations());
  if (overrides.has_max_solve_time_ms()) o.set_max_solve_time_ms(overrides.max_solve_time_ms());
  if (overrides.has_screen_ramps()) o.set_screen_ramps(overrides.screen_ramps());
  if (o.prediction_horizon() == 0) o.set_prediction_horizon(kDefaultPredictionHorizon);
  if (o.control_horizon() == 0) o.set_control_horizon(o.prediction_horizon());
  if (overrides.has_control_horizon() &&
      (o.control_horizon() < 1 || o.control_horizon() > o.prediction_horizon())) {
    return Invalid("overrides.control_horizon",
                   absl::StrCat("must be in [1, N0 = ", o.prediction_horizon(), "], got ",
                                o.control_horizon()));
  }
  // The overrides were checked above under their own names and indices, the model's own
  // options at CreateModel: this pass over the merged options is a safety net.
  if (o.prediction_horizon() > max_horizon) {
    return Invalid("overrides.prediction_horizon",
                   absl::StrCat("must be in [1, ", max_horizon, "], got ", o.prediction_horizon()));
  }
  FMPC_RETURN_IF_ERROR(ValidateNmpcOptions(o, spec, "overrides."));
  return o;
}

// Soft output limits in engineering units; slack weights per scaled unit² like the other weights.
SoftOutputLimits SoftLimitsFromProto(const fmpc::v1::NmpcOptions& o,
                                     const fmpc::v1::ModelSpec& spec) {
  const int ny = spec.outputs_size();
  const double inf = std::numeric_limits<double>::infinity();
  SoftOutputLimits s;
  s.y_min = Eigen::VectorXd::Constant(ny, -inf);
  s.y_max = Eigen::VectorXd::Constant(ny, inf);
  s.linear_weight = Eigen::VectorXd::Zero(ny);
  s.quadratic_weight = Eigen::VectorXd::Constant(ny, 1e3);
  const std::map<std::string, int> outputs = Positions(spec.outputs());
  for (const auto& l : o.output_limits()) {
    const int r = outputs.at(l.tag());
    if (l.has_y_min()) s.y_min[r] = l.y_min();
    if (l.has_y_max()) s.y_max[r] = l.y_max();
    const double span = Span(spec.outputs(r));
    if (l.slack_weight() > 0.0) s.quadratic_weight[r] = l.slack_weight() / (span * span);
  }
  return s;
}

// Weights divided by span² (the proto's are per scaled unit), input bounds from the ranges and
// the limits, the default rate limit where none is given.
void WeightsAndInputLimits(const fmpc::v1::NmpcOptions& o, const fmpc::v1::ModelSpec& spec,
                           NmpcOptions* out) {
  const int ny = spec.outputs_size();
  const int nu = spec.inputs_size();
  out->output_weight.resize(ny);
  for (int r = 0; r < ny; ++r) {
    const double w = o.output_weights().empty() ? 1.0 : o.output_weights(r);
    out->output_weight[r] = w / (Span(spec.outputs(r)) * Span(spec.outputs(r)));
  }
  out->move_weight.resize(nu);
  out->u_min.resize(nu);
  out->u_max.resize(nu);
  out->du_max = Eigen::VectorXd::Constant(nu, std::numeric_limits<double>::infinity());
  for (int c = 0; c < nu; ++c) {
    const double w = o.move_weights().empty() ? 0.0 : o.move_weights(c);
    out->move_weight[c] = w / (Span(spec.inputs(c)) * Span(spec.inputs(c)));
    out->u_min[c] = spec.inputs(c).range_lo();
    out->u_max[c] = spec.inputs(c).range_hi();
    // No move larger than the data could have shown the model: a default rate limit.
    out->du_max[c] = kDefaultMoveFractionOfSpan * Span(spec.inputs(c));
  }
  const std::map<std::string, int> inputs = Positions(spec.inputs());
  for (const auto& l : o.input_limits()) {
    const int c = inputs.at(l.tag());
    if (l.has_u_min()) out->u_min[c] = l.u_min();
    if (l.has_u_max()) out->u_max[c] = l.u_max();
    if (l.has_du_max()) out->du_max[c] = l.du_max();
  }
}

}  // namespace

absl::StatusOr<NmpcOptions> NmpcOptionsFromProto(const fmpc::v1::ModelSpec& spec,
                                                 const fmpc::v1::NmpcOverrides& overrides,
                                                 int max_horizon) {
  FMPC_ASSIGN_OR_RETURN(const fmpc::v1::NmpcOptions o, MergedOptions(spec, overrides, max_horizon));
  NmpcOptions out;
  out.horizon = o.prediction_horizon();
  out.control_horizon = o.control_horizon();
  WeightsAndInputLimits(o, spec, &out);
  if (!o.output_limits().empty()) out.soft_limits = SoftLimitsFromProto(o, spec);
  out.disturbance = o.disturbance_handling() == fmpc::v1::DISTURBANCE_HANDLING_BIAS
                        ? DisturbanceModel::kBias
                    : o.disturbance_handling() == fmpc::v1::DISTURBANCE_HANDLING_OBSERVER
                        ? DisturbanceModel::kObserver
                        : DisturbanceModel::kNone;
  if (o.has_observer_state_gain()) out.observer.state = o.observer_state_gain();
  if (o.has_observer_disturbance_gain()) out.observer.disturbance = o.observer_disturbance_gain();
  if (o.max_iterations() > 0) out.max_iterations = o.max_iterations();
  out.time_budget_s =
      (o.max_solve_time_ms() > 0.0 ? o.max_solve_time_ms() : kDefaultMaxSolveTimeMs) / 1000.0;
  out.screen_ramps = o.screen_ramps();
  if (o.has_stall_iterations()) out.stall_iterations = o.stall_iterations();
  out.solver = o.solver() == fmpc::v1::MOVE_SOLVER_SQP     ? MoveSolver::kSqp
               : o.solver() == fmpc::v1::MOVE_SOLVER_IPOPT ? MoveSolver::kIpopt
                                                           : MoveSolver::kAuto;
  return out;
}

void OutputsToProto(const fmpc::v1::ModelSpec& spec, const Eigen::MatrixXd& prediction,
                    RepeatedPtrField<TagValues>* out) {
  for (int r = 0; r < spec.outputs_size() && r < prediction.rows(); ++r) {
    TagValues* tv = out->Add();
    tv->set_tag(spec.outputs(r).tag());
    for (int j = 0; j < prediction.cols(); ++j) tv->add_values(prediction(r, j));
  }
}

namespace {

fmpc::v1::SolverStatus StatusOf(const SolveSummary& s) {
  switch (s.termination) {
    case SolveTermination::kConverged:
      return fmpc::v1::SOLVER_STATUS_CONVERGED;
    case SolveTermination::kIterationLimit:
      return fmpc::v1::SOLVER_STATUS_ITERATION_LIMIT;
    case SolveTermination::kTimeLimit:
      return fmpc::v1::SOLVER_STATUS_TIME_LIMIT;
    case SolveTermination::kStalled:
      return fmpc::v1::SOLVER_STATUS_STALLED;
    default:
      return fmpc::v1::SOLVER_STATUS_FAILED;
  }
}

}  // namespace

void ToProto(const fmpc::v1::ModelSpec& spec, const NmpcResult& result,
             fmpc::v1::OptimizeMoveResponse* out) {
  for (int c = 0; c < spec.inputs_size(); ++c) {
    fmpc::v1::TagValue* mv = out->add_move();
    mv->set_tag(spec.inputs(c).tag());
    mv->set_value(result.move[c]);
    TagValues* plan = out->add_plan();
    plan->set_tag(spec.inputs(c).tag());
    for (int j = 0; j < result.plan.cols(); ++j) plan->add_values(result.plan(c, j));
  }
  OutputsToProto(spec, result.prediction, out->mutable_predicted_outputs());
  for (int j = 0; j < result.quality.coverage.size(); ++j) {
    out->add_coverage(result.quality.coverage[j]);
  }
  for (int r = 0; r < spec.outputs_size(); ++r) {
    fmpc::v1::TagValue* d = out->add_estimated_disturbance();
    d->set_tag(spec.outputs(r).tag());
    d->set_value(result.bias.rows() > r && result.bias.cols() > 0 ? result.bias(r, 0) : 0.0);
  }
  fmpc::v1::SolverSummary* s = out->mutable_summary();
  switch (result.rung) {
    case Rung::kFullSolve:
      s->set_rung(fmpc::v1::FALLBACK_RUNG_FULL_SOLVE);
      s->set_status(StatusOf(result.full_solve));
      s->set_message(result.full_solve.message);
      break;
    case Rung::kRelaxedSolve:
      s->set_rung(fmpc::v1::FALLBACK_RUNG_RELAXED_SOLVE);
      s->set_status(StatusOf(result.relaxed_solve));
      s->set_message(absl::StrCat(result.relaxed_solve.message, "; ", result.fallback_reason));
      break;
    case Rung::kShiftedPlan:
    case Rung::kHoldLastInput:
      s->set_rung(result.rung == Rung::kShiftedPlan ? fmpc::v1::FALLBACK_RUNG_SHIFTED_PLAN
                                                    : fmpc::v1::FALLBACK_RUNG_HOLD_LAST_INPUT);
      s->set_status(fmpc::v1::SOLVER_STATUS_FAILED);
      s->set_message(absl::StrCat(RungName(result.rung), ": ", result.fallback_reason));
      break;
  }
  s->set_screened(result.screened);
  if (result.screened) s->set_message(absl::StrCat(s->message(), "; ramp screening won"));
  s->set_iterations(result.full_solve.iterations + result.relaxed_solve.iterations);
  s->set_solve_time_us(static_cast<int64_t>(result.wall_time_s * 1e6));
  s->set_objective(result.objective);
}

}  // namespace fmpc
