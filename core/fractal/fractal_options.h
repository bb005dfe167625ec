// Options of the fractal operator S = τ{R} (Algorithm 1, eq. 10; docs/DESIGN.md §4).
//
// All values are dimensionless: they apply to rules in scaled units (see incremental_rules.h).
//
// Thread-safety: value type.
#ifndef FMPC_CORE_FRACTAL_FRACTAL_OPTIONS_H_
#define FMPC_CORE_FRACTAL_FRACTAL_OPTIONS_H_

#include "absl/status/status.h"

namespace fmpc {

// Which part of X = [o | h | c] must be a scaled copy for two rules to be similar.
enum class SimilarityMode {
  // The paper: rules are grouped by their quantized control pattern c ("same control actions");
  // inside a group x = [o | h] is compared.
  kOutputs = 0,
  // Beyond the paper: x = [o | h | c] is compared, no grouping. Exact for linear time-invariant
  // plants, whose increment equations are homogeneous.
  kJoint = 1,
};

struct FractalOptions {
  SimilarityMode mode = SimilarityMode::kJoint;
  // ε of eq. 10: x and x′ are similar when ‖x − M x′‖ ≤ ε ‖x‖ with M = ⟨x, x′⟩/⟨x′, x′⟩, i.e.
  // when the sine of their angle is at most ε. Must be in (0, 1).
  double epsilon = 0.05;
  // η, the noise floor: a rule whose ‖h‖ (and, in joint mode, also ‖c‖) is below η is
  // quiescent: never scaled, merged only with rules within η of it (unscaled). Must be >= 0.
  double eta = 1e-4;
  // If true the scale M must be positive (the response to a move is not assumed odd).
  bool positive_scale_only = false;
  // Outputs mode: the control pattern c is quantized as round(c_i / control_quantum); rules
  // with equal quantized patterns form one group. Must be > 0 (ignored in joint mode).
  double control_quantum = 0.01;
  // If > 0: the absolute input level u_k is a context, quantized in bands of this width
  // (floor(u_k / band) per input); rules merge only inside one band. 0 disables it. Must be >= 0.
  double context_band = 0.0;
  // If false, S does not keep the absorbed scales (8 bytes per rule of R): τ then reports the
  // overall fractal dimension in its summary and S is ≈ |R|/|S| times smaller than R (Table 3).
  // Not stored in the blob (a decoded set simply has no scales).
  bool keep_scales = true;

  // INVALID_ARGUMENT naming the field ("epsilon: must be in (0, 1), got 0").
  absl::Status Validate() const;
};

}  // namespace fmpc

#endif  // FMPC_CORE_FRACTAL_FRACTAL_OPTIONS_H_
