// ModelSpec: what a rule-based model is built from and predicts (docs/DESIGN.md §3–4).
//
// A model names its output tags y (ny ≥ 1), input tags u (nu ≥ 1) and optional measured
// disturbance tags, the sample period Ts, the orders n (outputs) and m (inputs), and an
// engineering range per tag. The raw rule set R1 built from it has
//   antecedent a = [y_k … y_{k−n}, u_k … u_{k−m}]   (ny·(n+1) + nu·(m+1) scaled elements)
//   consequent c = y_{k+1}                           (ny scaled elements)
// with the exact element order given by AntecedentIndex below (outputs before inputs, newest lag
// first, channels fastest). The fmpc::Predictor orders follow: History::y has n+1 columns,
// History::u has m columns (u_k comes from the plan).
//
// Measured disturbance tags are carried (names and ranges, validated) so that the service and the
// fractal context can use them; R1's antecedent does not include them.
//
// Column order of aligned data (time_grid.h) for a model: AllTags() = outputs, inputs,
// disturbances. RawRuleSet::Build expects segments in that column order.
//
// All tolerances in RuleOptions are dimensionless (scaled units, see core/timeseries/scaling.h).
// The fractal options (τ, χ: ε, η, modes) live in core/fractal/, not here.
//
// Thread-safety: value types.
#ifndef FMPC_CORE_RULES_MODEL_SPEC_H_
#define FMPC_CORE_RULES_MODEL_SPEC_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/timeseries/scaling.h"

namespace fmpc {

// The rule membership's t-norm over the per-element memberships μ_i (eq. 8).
enum class TNorm : uint8_t {
  kMin = 0,      // min_i μ_i: the paper's; not differentiable where two elements tie
  kProduct = 1,  // Π_i μ_i: smooth inside the trapezoids' linear parts
  // The power mean M_{−κ}(μ) = ((1/D) Σ_i μ_i^{−κ})^{−1/κ}, computed as exp of a log-sum-exp
  // soft-min of log μ_i with sharpness κ = RuleOptions::softmin_sharpness. It lies in
  // [min μ, min μ · D^{1/κ}] ∩ [0, 1], is 1 where every μ_i = 1, 0 where any μ_i = 0 (so its
  // support is the same box as min's), tends to min as κ → ∞, and is smooth where all μ_i > 0.
  kSoftMin = 2,
};

struct RuleOptions {
  // Antecedent quantization step q (scaled units, > 0). Unset: every window is its own rule.
  // Set: antecedents are snapped to the grid round(a/q)·q and rules in one cell merge.
  std::optional<double> quantization_step;
  // Measurement-noise half-width α (scaled, ≥ 0): the trapezoid's flat top, eq. 8.
  double alpha = 0.0;
  // Triangular half-width β (scaled, ≥ 0): the trapezoid falls from 1 at α to 0 at α + β.
  // Unset: β = q when quantized; otherwise β is derived from the data at build time as the median
  // over rules of the max-norm distance to the nearest other rule (the rules' typical spread),
  // and stored with the rule set.
  std::optional<double> beta;
  TNorm t_norm = TNorm::kMin;
  // κ for TNorm::kSoftMin (> 0, ≤ 1000). Larger is closer to min and less smooth.
  double softmin_sharpness = 20.0;

  absl::Status Validate() const;
};

struct ModelSpec {
  std::vector<std::string> output_tags;              // y, ny ≥ 1
  std::vector<std::string> input_tags;               // u, nu ≥ 1
  std::vector<std::string> disturbance_tags;         // measured d, optional
  std::vector<EngineeringRange> output_ranges;       // one per output tag
  std::vector<EngineeringRange> input_ranges;        // one per input tag
  std::vector<EngineeringRange> disturbance_ranges;  // one per disturbance tag
  int64_t ts_us = 0;                                 // sample period Ts, µs, > 0
  int output_order = 0;  // n ≥ 0: y_k … y_{k−n} in the antecedent (n ≤ kMaxOrder)
  int input_order = 0;   // m ≥ 0: u_k … u_{k−m} in the antecedent (m ≤ kMaxOrder)
  RuleOptions rules;

  static constexpr int kMaxOrder = 64;
  static constexpr int kMaxTags = 256;

  // INVALID_ARGUMENT naming the field ("output_tags: must not be empty", "input_ranges[1]
  // (FIC-7): hi must be greater than lo, ...", "rules.alpha: must be finite and ≥ 0, got -1").
  // Tag names must be non-empty and unique across y, u and d.
  absl::Status Validate() const;

  int ny() const { return static_cast<int>(output_tags.size()); }
  int nu() const { return static_cast<int>(input_tags.size()); }
  int nd() const { return static_cast<int>(disturbance_tags.size()); }
  // ny·(n+1) + nu·(m+1).
  int antecedent_dim() const { return ny() * (output_order + 1) + nu() * (input_order + 1); }
  // Element of the antecedent holding y_{k−lag}[channel] (lag ∈ [0, n]) ...
  int OutputIndex(int lag, int channel) const { return lag * ny() + channel; }
  // ... and u_{k−lag}[channel] (lag ∈ [0, m]).
  int InputIndex(int lag, int channel) const {
    return ny() * (output_order + 1) + lag * nu() + channel;
  }

  // Outputs, inputs, disturbances: the column order of aligned data for this model.
  std::vector<std::string> AllTags() const;
  std::vector<EngineeringRange> AllRanges() const;
};

}  // namespace fmpc

#endif  // FMPC_CORE_RULES_MODEL_SPEC_H_
