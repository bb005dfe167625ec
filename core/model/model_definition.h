// ModelDefinition: everything the model pipeline needs to know about one model, in core terms.
//
// A definition names the model's output and input tags with their engineering ranges, the
// sample period Ts, the orders n and m (the core/rules ModelSpec), the resampling hold, the
// options of τ (FractalOptions) and χ (ChiOptions), which predictor serves the model, and how
// a build validates itself. The
// service converts its request messages into a definition once; the experiments, benchmarks and
// tests build the same definition directly. Every later step —
// BuildModel, MakePredictor, WindowAt (core/model/model_pipeline.h) — reads only this.
//
// Measured disturbance tags are not part of the definition: neither R1 nor R2 uses them, so a
// missing disturbance tag never blocks a build or a window.
//
// Units: ranges, Ts and the hold are in engineering units and µs; every tolerance in the τ, χ and
// rule options is dimensionless (scaled units, core/timeseries/scaling.h).
//
// Thread-safety: value types.
#ifndef FMPC_CORE_MODEL_MODEL_DEFINITION_H_
#define FMPC_CORE_MODEL_MODEL_DEFINITION_H_

#include <algorithm>
#include <cstdint>
#include <string_view>

#include "absl/status/status.h"
#include "core/fractal/fractal_options.h"
#include "core/fractal/fractal_predictor.h"
#include "core/model/local_model_network.h"
#include "core/model/validation.h"
#include "core/rules/model_spec.h"

namespace fmpc {

// Which operator answers Predict for the model.
enum class PredictorKind : uint8_t {
  kAverage = 0,      // χ{S}, the paper's eq. 9
  kLocalLinear = 1,  // χ{S}, weighted local least squares over the best-matching representatives
  kContext = 2,      // kLocalLinear restricted by the input-level context kernel
  kHybrid = 3,       // R1 and χ{S} blended by R1's coverage
  kRaw = 4,          // R1 with fuzzy inference (eq. 8–9)
  kArx = 5,          // the least-squares ARX(n, m) with constant every build fits (arx.h)
  kScheduledLinear = 6,    // χ{S}, the local-linear fit scheduled on the input-level context only
  kLocalModelNetwork = 7,  // the anchored local model network (local_model_network.h)
  // Whichever of kLocalModelNetwork, kLocalLinear and kArx predicts the build's held-out part
  // best (model_pipeline.h); the kind chosen is stored with the version (ModelEncodings::served).
  kAuto = 8,
};

// Lower-case name for messages ("local_linear").
const char* PredictorKindName(PredictorKind kind);

struct ModelDefinition {
  // Output and input tags, ranges, Ts, orders and the rule options of R1.
  ModelSpec spec;
  // Longest hold of a tag's last value when resampling onto the Ts grid, µs (> 0); a longer gap
  // splits the data into segments. Conventionally 3·Ts.
  int64_t max_hold_us = 0;
  // τ{R2}.
  FractalOptions reduction;
  // When true, a build raises reduction.eta to the norm that 90 % of increment vectors made of
  // the measurement noise estimated on the fit rows (noise.h) stay below: differences the noise
  // alone makes are not told apart, so a noisy run is reduced instead of kept whole.
  bool eta_from_noise = false;
  // χ{S}. `chi.variant` is derived from `predictor` by MakePredictor. A context kernel
  // (`chi.context_width` > 0) belongs to kContext (which needs one) and kScheduledLinear; the
  // local fit's options (`chi.neighbors`, `chi.increment_noise`) to the predictors that fit
  // (kLocalLinear, kContext, kHybrid; kScheduledLinear takes increment_noise too).
  ChiOptions chi;
  PredictorKind predictor = PredictorKind::kLocalLinear;
  // The local model network every build fits beside S and the ARX (its max_horizon is
  // max_horizon below).
  LocalModelNetworkOptions lmn;
  // The hold-out a build fits without and scores on (validation.h).
  ValidationOptions validation;
  // Longest plan the served predictor accepts, steps, in [1, kMaxPlanSteps]: the one limit
  // MakePredictor gives χ{S} and R1 (the ARX has none). The service sets its own
  // (ServerConfig.max_horizon), so that it refuses longer requests itself, naming `horizon`.
  int max_horizon = 200;
  static constexpr int kMaxPlanSteps = 100000;

  int ny() const { return spec.ny(); }
  int nu() const { return spec.nu(); }
  // max(n, m): the longest lag a window or a rule reaches back.
  int lag() const { return std::max(spec.output_order, spec.input_order); }

  // INVALID_ARGUMENT naming the field (the spec's, "max_hold_us", "reduction.epsilon", ...).
  absl::Status Validate() const;
};

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_MODEL_DEFINITION_H_
