#include "server/models_conversion.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/nmpc/problem.h"
#include "core/rules/model_spec.h"
#include "server/quoted.h"
#include "storage/sample_store.h"

namespace fmpc {
namespace {

using fmpc::v1::TagSpec;

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

absl::Status CheckNonNegative(absl::string_view field, double value) {
  if (!std::isfinite(value) || value < 0.0) {
    return Invalid(field, absl::StrCat("must be finite and >= 0, got ", value));
  }
  return absl::OkStatus();
}

absl::Status CheckTags(absl::string_view list,
                       const google::protobuf::RepeatedPtrField<TagSpec>& tags, bool required,
                       std::set<std::string>* seen) {
  if (required && tags.empty()) return Invalid(absl::StrCat("spec.", list), "at least one tag");
  // The rule core's limit per list (it sizes every rule by the tag counts).
  if (tags.size() > ::fmpc::ModelSpec::kMaxTags) {
    return Invalid(
        absl::StrCat("spec.", list),
        absl::StrCat("at most ", ::fmpc::ModelSpec::kMaxTags, " tags, got ", tags.size()));
  }
  for (int i = 0; i < tags.size(); ++i) {
    const std::string field = absl::StrCat("spec.", list, "[", i, "]");
    const TagSpec& t = tags[i];
    if (t.tag().empty() || t.tag().size() > kMaxTagBytes) {
      return Invalid(absl::StrCat(field, ".tag"),
                     absl::StrCat("must be 1..", kMaxTagBytes, " bytes"));
    }
    // The historian's rule for tag names (ValidateSample), checked here so that the message
    // names the spec's field rather than the store's.
    for (char c : t.tag()) {
      const auto byte = static_cast<unsigned char>(c);
      if (byte < 0x20 || byte == 0x7f) {
        return Invalid(
            absl::StrCat(field, ".tag"),
            absl::StrCat("must not contain control characters, got byte ", static_cast<int>(byte)));
      }
    }
    if (!seen->insert(t.tag()).second) {
      return Invalid(absl::StrCat(field, ".tag"),
                     absl::StrCat(Quoted(t.tag()), " appears twice in the model"));
    }
    if (!std::isfinite(t.range_lo()) || !std::isfinite(t.range_hi())) {
      return Invalid(absl::StrCat(field, ".range_lo"), "range must be finite");
    }
    if (!(t.range_hi() > t.range_lo())) {
      return Invalid(absl::StrCat(field, ".range_hi"),
                     absl::StrCat("must be > range_lo, got ", t.range_hi(), " <= ", t.range_lo()));
    }
    if (!std::isfinite(t.range_hi() - t.range_lo())) {
      return Invalid(absl::StrCat(field, ".range_hi"),
                     absl::StrCat("range_hi - range_lo must be finite (every value is scaled by "
                                  "it), got ",
                                  t.range_hi(), " - ", t.range_lo()));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckFractal(const fmpc::v1::FractalOptions& f) {
  if (!fmpc::v1::SimilarityMode_IsValid(f.mode())) {
    return Invalid("spec.fractal.mode", absl::StrCat("unknown value ", f.mode()));
  }
  if (!std::isfinite(f.epsilon()) || f.epsilon() < 0.0 || f.epsilon() >= 1.0) {
    return Invalid("spec.fractal.epsilon",
                   absl::StrCat("must be in (0, 1) (0 = default), got ", f.epsilon()));
  }
  FMPC_RETURN_IF_ERROR(CheckNonNegative("spec.fractal.eta", f.eta()));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("spec.fractal.quantization", f.quantization()));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("spec.fractal.noise_half_width", f.noise_half_width()));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("spec.fractal.context_band", f.context_band()));
  FMPC_RETURN_IF_ERROR(
      CheckNonNegative("spec.fractal.soft_min_temperature", f.soft_min_temperature()));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("spec.fractal.max_hold_s", f.max_hold_s()));
  if (f.max_hold_s() > kMaxDurationS) {
    return Invalid("spec.fractal.max_hold_s",
                   absl::StrCat("must be <= ", kMaxDurationS, " seconds, got ", f.max_hold_s()));
  }
  if (!std::isfinite(f.context_filter()) || f.context_filter() < 0.0 || f.context_filter() > 1.0) {
    return Invalid("spec.fractal.context_filter",
                   absl::StrCat("must be in [0, 1], got ", f.context_filter()));
  }
  if (f.neighbors() < 0 || f.neighbors() > kMaxNeighbors) {
    return Invalid("spec.fractal.neighbors", absl::StrCat("must be in [0, ", kMaxNeighbors,
                                                          "] (0 = default), got ", f.neighbors()));
  }
  FMPC_RETURN_IF_ERROR(CheckNonNegative("spec.fractal.increment_noise", f.increment_noise()));
  if (!(f.bandwidth() >= 0.0 && f.bandwidth() < 1.0)) {
    return Invalid("spec.fractal.bandwidth",
                   absl::StrCat("must be in [0, 1), got ", f.bandwidth()));
  }
  if (f.bandwidth() > 0.0 && f.neighbors() != 0) {
    return Invalid(
        "spec.fractal.neighbors",
        "leave it 0 with a bandwidth: the bandwidth takes every representative inside it");
  }
  return absl::OkStatus();
}

// An option that the chosen predictor would ignore is an error, not a silent no-op.
absl::Status CheckOptionsApply(const fmpc::v1::ModelSpec& spec) {
  const fmpc::v1::PredictorVariant p = spec.predictor();
  const fmpc::v1::FractalOptions& f = spec.fractal();
  const std::string name = fmpc::v1::PredictorVariant_Name(p);
  const bool context =
      p == fmpc::v1::PREDICTOR_VARIANT_CONTEXT || p == fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR;
  const bool local_fit =
      p == fmpc::v1::PREDICTOR_VARIANT_UNSPECIFIED || p == fmpc::v1::PREDICTOR_VARIANT_AUTO ||
      p == fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR || p == fmpc::v1::PREDICTOR_VARIANT_CONTEXT ||
      p == fmpc::v1::PREDICTOR_VARIANT_HYBRID;
  auto refuse = [&name](const char* field, const char* applies) {
    return Invalid(absl::StrCat("spec.fractal.", field),
                   absl::StrCat("applies to ", applies, " only, not ", name));
  };
  if (!context && f.context_band() != 0.0)
    return refuse("context_band", "CONTEXT and SCHEDULED_LINEAR");
  if (!context && f.context_filter() != 0.0) {
    return refuse("context_filter", "CONTEXT and SCHEDULED_LINEAR");
  }
  if (!local_fit && f.neighbors() != 0) {
    return refuse("neighbors", "LOCAL_LINEAR, CONTEXT, HYBRID and AUTO");
  }
  if (!local_fit && f.bandwidth() != 0.0) {
    return refuse("bandwidth", "LOCAL_LINEAR, CONTEXT, HYBRID and AUTO");
  }
  if (!local_fit && p != fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR &&
      f.increment_noise() != 0.0) {
    return refuse("increment_noise", "LOCAL_LINEAR, CONTEXT, HYBRID, SCHEDULED_LINEAR and AUTO");
  }
  return absl::OkStatus();
}

const TagSpec* FindTag(const google::protobuf::RepeatedPtrField<TagSpec>& tags,
                       const std::string& name) {
  for (const TagSpec& t : tags) {
    if (t.tag() == name) return &t;
  }
  return nullptr;
}

}  // namespace

absl::Status CheckModelName(absl::string_view name, absl::string_view field) {
  if (name.empty() || name.size() > 128) {
    return Invalid(field, absl::StrCat("must be 1..128 bytes, got ", name.size()));
  }
  for (char c : name) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '.' && c != '-') {
      return Invalid(field, absl::StrCat("only [A-Za-z0-9_.-] allowed, got ", Quoted(name)));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckTagValue(absl::string_view field, double value, const TagSpec& tag) {
  const double span = tag.range_hi() - tag.range_lo();
  const double lo = tag.range_lo() - kMaxScaledMagnitude * span;
  const double hi = tag.range_hi() + kMaxScaledMagnitude * span;
  if (!std::isfinite(value)) return Invalid(field, absl::StrCat("must be finite, got ", value));
  if (value < lo || value > hi) {
    return Invalid(field, absl::StrCat("must be within ", kMaxScaledMagnitude,
                                       " spans of the tag's range, i.e. in [", lo, ", ", hi,
                                       "], got ", value));
  }
  return absl::OkStatus();
}

absl::Status CheckWeights(absl::string_view field,
                          const google::protobuf::RepeatedField<double>& weights, int expected,
                          absl::string_view what) {
  if (!weights.empty() && weights.size() != expected) {
    return Invalid(field, absl::StrCat("must be empty or have one weight per ", what, " (",
                                       expected, "), got ", weights.size()));
  }
  for (int i = 0; i < weights.size(); ++i) {
    FMPC_RETURN_IF_ERROR(CheckNonNegative(absl::StrCat(field, "[", i, "]"), weights[i]));
  }
  return absl::OkStatus();
}

absl::Status CheckSolverCaps(int max_iterations, double max_solve_time_ms,
                             absl::string_view prefix) {
  if (max_iterations < 0 || max_iterations > kMaxSolverIterations) {
    return Invalid(absl::StrCat(prefix, "max_iterations"),
                   absl::StrCat("must be in [0, ", kMaxSolverIterations,
                                "] (0 = server default), got ", max_iterations));
  }
  if (!std::isfinite(max_solve_time_ms) || max_solve_time_ms < 0.0 ||
      max_solve_time_ms > kMaxSolveTimeMs) {
    return Invalid(absl::StrCat(prefix, "max_solve_time_ms"),
                   absl::StrCat("must be in [0, ", kMaxSolveTimeMs,
                                "] ms (0 = server default), got ", max_solve_time_ms));
  }
  return absl::OkStatus();
}

absl::Status CheckInputLimits(
    const google::protobuf::RepeatedPtrField<fmpc::v1::InputLimits>& limits,
    const fmpc::v1::ModelSpec& spec, absl::string_view prefix) {
  for (int i = 0; i < limits.size(); ++i) {
    const fmpc::v1::InputLimits& l = limits[i];
    const std::string field = absl::StrCat(prefix, "input_limits[", i, "]");
    const TagSpec* tag = FindTag(spec.inputs(), l.tag());
    if (tag == nullptr) {
      return Invalid(absl::StrCat(field, ".tag"),
                     absl::StrCat(Quoted(l.tag()), " is not an input"));
    }
    if (l.has_u_min())
      FMPC_RETURN_IF_ERROR(CheckTagValue(absl::StrCat(field, ".u_min"), l.u_min(), *tag));
    if (l.has_u_max())
      FMPC_RETURN_IF_ERROR(CheckTagValue(absl::StrCat(field, ".u_max"), l.u_max(), *tag));
    // An absent bound is the tag's range end: u_min = 460 alone on a [0, 1] input is as
    // empty a box as u_min = 460, u_max = 1.
    const double u_min = l.has_u_min() ? l.u_min() : tag->range_lo();
    const double u_max = l.has_u_max() ? l.u_max() : tag->range_hi();
    if (!(u_max > u_min)) {
      if (l.has_u_max()) {
        return Invalid(absl::StrCat(field, ".u_max"),
                       absl::StrCat("must be > u_min", l.has_u_min() ? "" : " (the tag's range_lo)",
                                    ", got ", u_max, " <= ", u_min));
      }
      return Invalid(
          absl::StrCat(field, ".u_min"),
          absl::StrCat("must be < u_max (the tag's range_hi), got ", u_min, " >= ", u_max));
    }
    const double span = tag->range_hi() - tag->range_lo();
    if (l.has_du_max() && !(std::isfinite(l.du_max()) && l.du_max() > 0.0 &&
                            l.du_max() <= kMaxScaledMagnitude * span)) {
      return Invalid(absl::StrCat(field, ".du_max"),
                     absl::StrCat("must be finite, > 0 and <= ", kMaxScaledMagnitude * span, " (",
                                  kMaxScaledMagnitude, " spans), got ", l.du_max()));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckOutputLimits(
    const google::protobuf::RepeatedPtrField<fmpc::v1::OutputLimits>& limits,
    const fmpc::v1::ModelSpec& spec, absl::string_view prefix) {
  for (int i = 0; i < limits.size(); ++i) {
    const fmpc::v1::OutputLimits& l = limits[i];
    const std::string field = absl::StrCat(prefix, "output_limits[", i, "]");
    const TagSpec* tag = FindTag(spec.outputs(), l.tag());
    if (tag == nullptr) {
      return Invalid(absl::StrCat(field, ".tag"),
                     absl::StrCat(Quoted(l.tag()), " is not an output"));
    }
    if ((l.has_y_min() && std::isnan(l.y_min())) || (l.has_y_max() && std::isnan(l.y_max()))) {
      return Invalid(absl::StrCat(field, ".y_min"), "limits must not be NaN");
    }
    // ±inf is "no limit"; a finite limit must lie in the tag's envelope.
    if (l.has_y_min() && std::isfinite(l.y_min())) {
      FMPC_RETURN_IF_ERROR(CheckTagValue(absl::StrCat(field, ".y_min"), l.y_min(), *tag));
    }
    if (l.has_y_max() && std::isfinite(l.y_max())) {
      FMPC_RETURN_IF_ERROR(CheckTagValue(absl::StrCat(field, ".y_max"), l.y_max(), *tag));
    }
    if (l.has_y_min() && l.has_y_max() && !(l.y_max() >= l.y_min())) {
      return Invalid(absl::StrCat(field, ".y_max"), "must be >= y_min");
    }
    FMPC_RETURN_IF_ERROR(CheckNonNegative(absl::StrCat(field, ".slack_weight"), l.slack_weight()));
  }
  return absl::OkStatus();
}

// The observer's gains apply to OBSERVER only (the server default when unset); ranges as
// NmpcOptions::Validate's, checked here so that the message names the request field.
absl::Status CheckObserverGains(const fmpc::v1::NmpcOptions& o, absl::string_view prefix) {
  if (!o.has_observer_state_gain() && !o.has_observer_disturbance_gain()) return absl::OkStatus();
  const std::string field = absl::StrCat(
      prefix, o.has_observer_state_gain() ? "observer_state_gain" : "observer_disturbance_gain");
  if (o.disturbance_handling() != fmpc::v1::DISTURBANCE_HANDLING_UNSPECIFIED &&
      o.disturbance_handling() != fmpc::v1::DISTURBANCE_HANDLING_OBSERVER) {
    return Invalid(field,
                   absl::StrCat("applies to DISTURBANCE_HANDLING_OBSERVER only, not ",
                                fmpc::v1::DisturbanceHandling_Name(o.disturbance_handling())));
  }
  const ObserverGains defaults;
  const double state = o.has_observer_state_gain() ? o.observer_state_gain() : defaults.state;
  const double disturbance =
      o.has_observer_disturbance_gain() ? o.observer_disturbance_gain() : defaults.disturbance;
  if (!(state >= 0.0 && state <= 1.0)) {
    return Invalid(absl::StrCat(prefix, "observer_state_gain"),
                   absl::StrCat("must be in [0, 1], got ", state));
  }
  if (!(disturbance > 0.0 && disturbance <= 1.0)) {
    return Invalid(absl::StrCat(prefix, "observer_disturbance_gain"),
                   absl::StrCat("must be in (0, 1], got ", disturbance));
  }
  if (state + disturbance > 1.0) {
    return Invalid(field, absl::StrCat("observer_state_gain + observer_disturbance_gain must be "
                                       "<= 1, got ",
                                       state, " + ", disturbance));
  }
  return absl::OkStatus();
}

absl::Status ValidateNmpcOptions(const fmpc::v1::NmpcOptions& o, const fmpc::v1::ModelSpec& spec,
                                 absl::string_view prefix) {
  const int n0 = o.prediction_horizon() == 0 ? kDefaultPredictionHorizon : o.prediction_horizon();
  if (o.prediction_horizon() < 0 || o.prediction_horizon() > 200) {
    return Invalid(absl::StrCat(prefix, "prediction_horizon"),
                   absl::StrCat("must be in [1, 200] (0 = default), got ", o.prediction_horizon()));
  }
  if (o.control_horizon() < 0 || o.control_horizon() > n0) {
    return Invalid(absl::StrCat(prefix, "control_horizon"),
                   absl::StrCat("must be in [1, ", n0, "] (0 = N0), got ", o.control_horizon()));
  }
  FMPC_RETURN_IF_ERROR(CheckWeights(absl::StrCat(prefix, "output_weights"), o.output_weights(),
                                    spec.outputs_size(), "output"));
  FMPC_RETURN_IF_ERROR(CheckWeights(absl::StrCat(prefix, "move_weights"), o.move_weights(),
                                    spec.inputs_size(), "input"));
  FMPC_RETURN_IF_ERROR(CheckInputLimits(o.input_limits(), spec, prefix));
  FMPC_RETURN_IF_ERROR(CheckOutputLimits(o.output_limits(), spec, prefix));
  if (!fmpc::v1::MoveSolver_IsValid(o.solver())) {
    return Invalid(absl::StrCat(prefix, "solver"), absl::StrCat("unknown value ", o.solver()));
  }
  if (!fmpc::v1::DisturbanceHandling_IsValid(o.disturbance_handling())) {
    return Invalid(absl::StrCat(prefix, "disturbance_handling"),
                   absl::StrCat("unknown value ", o.disturbance_handling()));
  }
  if (o.has_stall_iterations() && (o.stall_iterations() < 0 || o.stall_iterations() > 10000)) {
    return Invalid(absl::StrCat(prefix, "stall_iterations"),
                   absl::StrCat("must be in [0, 10000], got ", o.stall_iterations()));
  }
  FMPC_RETURN_IF_ERROR(CheckObserverGains(o, prefix));
  return CheckSolverCaps(o.max_iterations(), o.max_solve_time_ms(), prefix);
}

absl::Status ValidateModelSpec(const fmpc::v1::ModelSpec& spec) {
  FMPC_RETURN_IF_ERROR(CheckModelName(spec.name(), "spec.name"));
  std::set<std::string> seen;
  FMPC_RETURN_IF_ERROR(CheckTags("outputs", spec.outputs(), true, &seen));
  FMPC_RETURN_IF_ERROR(CheckTags("inputs", spec.inputs(), true, &seen));
  FMPC_RETURN_IF_ERROR(CheckTags("disturbances", spec.disturbances(), false, &seen));
  // The time grid counts whole microseconds: a shorter period would be 0 µs.
  if (!std::isfinite(spec.sample_period_s()) || spec.sample_period_s() < kMinSamplePeriodS ||
      spec.sample_period_s() > kMaxDurationS) {
    return Invalid("spec.sample_period_s",
                   absl::StrCat("must be in [", kMinSamplePeriodS, ", ", kMaxDurationS,
                                "] seconds, got ", spec.sample_period_s()));
  }
  // Both 0: CreateModel chooses them from the history.
  if (spec.output_order() != 0 || spec.input_order() != 0) {
    if (spec.output_order() < 1 || spec.output_order() > 20) {
      return Invalid("spec.output_order",
                     absl::StrCat("must be in [1, 20] (or 0 with input_order 0: chosen from the "
                                  "history), got ",
                                  spec.output_order()));
    }
    if (spec.input_order() < 1 || spec.input_order() > 20) {
      return Invalid("spec.input_order",
                     absl::StrCat("must be in [1, 20] (or 0 with output_order 0: chosen from the "
                                  "history), got ",
                                  spec.input_order()));
    }
  }
  FMPC_RETURN_IF_ERROR(CheckFractal(spec.fractal()));
  if (!fmpc::v1::PredictorVariant_IsValid(spec.predictor())) {
    return Invalid("spec.predictor", absl::StrCat("unknown value ", spec.predictor()));
  }
  FMPC_RETURN_IF_ERROR(CheckOptionsApply(spec));
  if (!fmpc::v1::TNorm_IsValid(spec.t_norm())) {
    return Invalid("spec.t_norm", absl::StrCat("unknown value ", spec.t_norm()));
  }
  const fmpc::v1::ValidationOptions& v = spec.validation();
  if (v.has_holdout_fraction() && !(v.holdout_fraction() >= 0.0 && v.holdout_fraction() <= 0.9)) {
    return Invalid("spec.validation.holdout_fraction",
                   absl::StrCat("must be in [0, 0.9], got ", v.holdout_fraction()));
  }
  FMPC_RETURN_IF_ERROR(CheckNonNegative("spec.validation.gate_margin", v.gate_margin()));
  return ValidateNmpcOptions(spec.nmpc(), spec, "spec.nmpc.");
}

fmpc::v1::ModelSpec WithServerDefaults(fmpc::v1::ModelSpec spec) {
  auto* f = spec.mutable_fractal();
  if (f->mode() == fmpc::v1::SIMILARITY_MODE_UNSPECIFIED)
    f->set_mode(fmpc::v1::SIMILARITY_MODE_JOINT);
  if (f->epsilon() == 0.0) f->set_epsilon(kDefaultEpsilon);
  if (f->soft_min_temperature() == 0.0) f->set_soft_min_temperature(kDefaultSoftMinTemperature);
  if (f->max_hold_s() == 0.0) f->set_max_hold_s(3.0 * spec.sample_period_s());
  if (spec.predictor() == fmpc::v1::PREDICTOR_VARIANT_UNSPECIFIED) {
    spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_AUTO);
  }
  if (spec.t_norm() == fmpc::v1::TNORM_UNSPECIFIED) spec.set_t_norm(fmpc::v1::TNORM_MIN);
  if (!spec.validation().has_holdout_fraction()) {
    spec.mutable_validation()->set_holdout_fraction(kDefaultHoldoutFraction);
  }
  auto* n = spec.mutable_nmpc();
  if (n->prediction_horizon() == 0) n->set_prediction_horizon(kDefaultPredictionHorizon);
  if (n->control_horizon() == 0) n->set_control_horizon(n->prediction_horizon());
  if (n->disturbance_handling() == fmpc::v1::DISTURBANCE_HANDLING_UNSPECIFIED) {
    n->set_disturbance_handling(fmpc::v1::DISTURBANCE_HANDLING_OBSERVER);
  }
  return spec;
}

namespace {

int64_t ToMicros(double seconds) { return std::llround(seconds * 1e6); }

// Only outputs and inputs enter the rules and the window (measured disturbances are carried in
// the spec but neither R1 nor R2 uses them yet), so a missing disturbance tag never blocks.
fmpc::ModelSpec ToRuleSpec(const v1::ModelSpec& spec) {
  fmpc::ModelSpec core;
  for (const TagSpec& t : spec.outputs()) {
    core.output_tags.push_back(t.tag());
    core.output_ranges.push_back({t.range_lo(), t.range_hi()});
  }
  for (const TagSpec& t : spec.inputs()) {
    core.input_tags.push_back(t.tag());
    core.input_ranges.push_back({t.range_lo(), t.range_hi()});
  }
  core.ts_us = ToMicros(spec.sample_period_s());
  core.output_order = spec.output_order();
  core.input_order = spec.input_order();
  if (spec.fractal().quantization() > 0.0) {
    core.rules.quantization_step = spec.fractal().quantization();
  }
  core.rules.alpha = spec.fractal().noise_half_width();
  switch (spec.t_norm()) {
    case fmpc::v1::TNORM_PRODUCT:
      core.rules.t_norm = fmpc::TNorm::kProduct;
      break;
    case fmpc::v1::TNORM_SOFT_MIN:
      core.rules.t_norm = fmpc::TNorm::kSoftMin;
      break;
    default:
      core.rules.t_norm = fmpc::TNorm::kMin;
  }
  // The proto gives a temperature; the core's soft-min takes its inverse, a sharpness.
  const double temperature = spec.fractal().soft_min_temperature();
  if (temperature > 0.0) core.rules.softmin_sharpness = std::clamp(1.0 / temperature, 1.0, 1000.0);
  return core;
}

}  // namespace

PredictorKind PredictorKindFromProto(fmpc::v1::PredictorVariant variant) {
  switch (variant) {
    case fmpc::v1::PREDICTOR_VARIANT_AVERAGE:
      return PredictorKind::kAverage;
    case fmpc::v1::PREDICTOR_VARIANT_CONTEXT:
      return PredictorKind::kContext;
    case fmpc::v1::PREDICTOR_VARIANT_HYBRID:
      return PredictorKind::kHybrid;
    case fmpc::v1::PREDICTOR_VARIANT_RAW:
      return PredictorKind::kRaw;
    case fmpc::v1::PREDICTOR_VARIANT_ARX:
      return PredictorKind::kArx;
    case fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR:
      return PredictorKind::kScheduledLinear;
    case fmpc::v1::PREDICTOR_VARIANT_LOCAL_MODEL_NETWORK:
      return PredictorKind::kLocalModelNetwork;
    case fmpc::v1::PREDICTOR_VARIANT_AUTO:
      return PredictorKind::kAuto;
    default:
      return PredictorKind::kLocalLinear;
  }
}

fmpc::v1::PredictorVariant ToProtoVariant(PredictorKind kind) {
  switch (kind) {
    case PredictorKind::kAverage:
      return fmpc::v1::PREDICTOR_VARIANT_AVERAGE;
    case PredictorKind::kLocalLinear:
      return fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR;
    case PredictorKind::kContext:
      return fmpc::v1::PREDICTOR_VARIANT_CONTEXT;
    case PredictorKind::kHybrid:
      return fmpc::v1::PREDICTOR_VARIANT_HYBRID;
    case PredictorKind::kRaw:
      return fmpc::v1::PREDICTOR_VARIANT_RAW;
    case PredictorKind::kArx:
      return fmpc::v1::PREDICTOR_VARIANT_ARX;
    case PredictorKind::kScheduledLinear:
      return fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR;
    case PredictorKind::kLocalModelNetwork:
      return fmpc::v1::PREDICTOR_VARIANT_LOCAL_MODEL_NETWORK;
    case PredictorKind::kAuto:
      return fmpc::v1::PREDICTOR_VARIANT_AUTO;
  }
  return fmpc::v1::PREDICTOR_VARIANT_UNSPECIFIED;
}

constexpr double kDefaultContextBand = 0.1;

SimilarityMode SimilarityModeFromProto(int mode) {
  return mode == fmpc::v1::SIMILARITY_MODE_OUTPUTS ? SimilarityMode::kOutputs
                                                   : SimilarityMode::kJoint;
}

absl::StatusOr<ModelDefinition> ToModelDefinition(const fmpc::v1::ModelSpec& spec,
                                                  int max_horizon) {
  ModelDefinition d;
  d.max_horizon = max_horizon;
  d.spec = ToRuleSpec(spec);
  const fmpc::v1::FractalOptions& f = spec.fractal();
  d.max_hold_us = ToMicros(f.max_hold_s() > 0.0 ? f.max_hold_s() : 3.0 * spec.sample_period_s());
  d.reduction.mode = SimilarityModeFromProto(f.mode());
  d.reduction.epsilon = f.epsilon();
  // η 0: the noise floor comes from the data (at least kDefaultEta).
  d.reduction.eta = f.eta() > 0.0 ? f.eta() : kDefaultEta;
  d.eta_from_noise = f.eta() == 0.0;
  d.reduction.positive_scale_only = f.positive_scale_only();
  if (f.quantization() > 0.0) d.reduction.control_quantum = f.quantization();
  // The input-level context acts in χ only: banding τ by it as well keeps more representatives
  // and controls worse (docs/CONTROL.md), so S is built unbanded.
  d.reduction.context_band = 0.0;
  d.predictor = PredictorKindFromProto(spec.predictor());
  if (d.predictor == PredictorKind::kContext || d.predictor == PredictorKind::kScheduledLinear) {
    d.chi.context_width = f.context_band() > 0.0 ? f.context_band() : kDefaultContextBand;
    d.chi.context_filter = f.context_filter();
  }
  d.chi.neighbors = f.neighbors();
  d.chi.bandwidth = f.bandwidth();
  d.chi.increment_noise = f.increment_noise();
  d.validation.holdout_fraction = spec.validation().has_holdout_fraction()
                                      ? spec.validation().holdout_fraction()
                                      : kDefaultHoldoutFraction;
  d.validation.horizon = spec.nmpc().prediction_horizon() > 0 ? spec.nmpc().prediction_horizon()
                                                              : kDefaultPredictionHorizon;
  FMPC_RETURN_IF_ERROR(d.Validate());
  return d;
}

std::vector<std::string> ModelTags(const fmpc::v1::ModelSpec& spec) {
  std::vector<std::string> tags;
  for (const TagSpec& t : spec.outputs()) tags.push_back(t.tag());
  for (const TagSpec& t : spec.inputs()) tags.push_back(t.tag());
  for (const TagSpec& t : spec.disturbances()) tags.push_back(t.tag());
  return tags;
}

std::vector<TagUnit> ModelTagUnits(const fmpc::v1::ModelSpec& spec) {
  std::vector<TagUnit> out;
  for (const auto* list : {&spec.outputs(), &spec.inputs(), &spec.disturbances()}) {
    for (const TagSpec& t : *list) out.push_back(TagUnit{t.tag(), t.unit()});
  }
  return out;
}

absl::Status ToProto(const ModelRecord& record, fmpc::v1::Model* out) {
  if (!out->mutable_spec()->ParseFromString(record.spec)) {
    return absl::InternalError(
        absl::StrCat("model '", record.name, "': stored spec does not parse"));
  }
  out->set_created_us(record.created_us);
  out->set_updated_us(record.updated_us);
  out->set_active_rule_set_version(record.active_version);
  return absl::OkStatus();
}

void ToProto(const RuleSetInfo& info, fmpc::v1::BuildStatistics* out) {
  out->set_rule_set_version(info.version);
  out->set_raw_rule_count(info.stats.raw_rule_count);
  out->set_incremental_rule_count(info.stats.incremental_rule_count);
  out->set_fractal_rule_count(info.stats.fractal_rule_count);
  out->set_quiescent_rule_count(info.stats.quiescent_rule_count);
  out->set_fractal_dimension(info.stats.fractal_dimension);
  out->set_r_blob_bytes(info.r_blob_bytes);
  out->set_s_blob_bytes(info.s_blob_bytes);
  out->set_r_memory_bytes(info.stats.r_memory_bytes);
  out->set_s_memory_bytes(info.stats.s_memory_bytes);
  out->set_build_seconds(info.stats.build_seconds);
  out->set_mode(fmpc::v1::SimilarityMode_IsValid(info.mode)
                    ? static_cast<fmpc::v1::SimilarityMode>(info.mode)
                    : fmpc::v1::SIMILARITY_MODE_UNSPECIFIED);
  out->set_samples_used(info.stats.samples_used);
  out->set_segments(info.stats.segments);
  out->set_activated(info.active);
  // Stored by this server; a version stored before validation existed has none.
  if (!info.validation.empty()) (void)out->mutable_validation()->ParseFromString(info.validation);
}

namespace {

void ToProto(const OutputErrors& e, const std::string& tag, double span,
             fmpc::v1::PredictionErrors* out) {
  out->set_tag(tag);
  out->set_span(span);
  out->set_one_step(e.one_step);
  out->set_horizon(e.horizon);
  out->set_free_run(e.free_run);
}

void ToProto(const PredictorScore& score, const ModelDefinition& definition,
             fmpc::v1::PredictorScore* out) {
  for (size_t r = 0; r < score.outputs.size(); ++r) {
    ToProto(score.outputs[r], definition.spec.output_tags[r],
            definition.spec.output_ranges[r].span(), out->add_outputs());
  }
  ToProto(score.worst_pct, "", 0.0, out->mutable_worst_percent_of_span());
}

}  // namespace

void ToProto(const ValidationReport& report, const GateVerdict& verdict,
             const ModelDefinition& definition, fmpc::v1::ValidationReport* out) {
  out->set_validated(report.validated);
  out->set_note(report.note);
  out->set_fit_rows(report.fit_rows);
  out->set_holdout_rows(report.holdout_rows);
  out->set_holdout_from_us(report.holdout_from_us);
  out->set_horizon(report.horizon);
  if (report.validated) {
    ToProto(report.model, definition, out->mutable_model());
    ToProto(report.arx, definition, out->mutable_arx());
    if (report.has_active) ToProto(report.active, definition, out->mutable_active());
  }
  out->set_gate_passed(verdict.pass);
  out->set_gate_reason(verdict.reason);
}

void ToProto(const RuleSetInfo& info, fmpc::v1::RuleSetInfo* out) {
  out->set_version(info.version);
  out->set_created_us(info.created_us);
  out->set_from_us(info.from_us);
  out->set_to_us(info.to_us);
  out->set_active(info.active);
  ToProto(info, out->mutable_statistics());
}

}  // namespace fmpc
