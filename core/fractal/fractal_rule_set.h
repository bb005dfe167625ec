// The fractal rule set S = τ{R} (Definition 3, eq. 13) and its stored form (Table 3).
//
// Every representative is an R2 rule of R (the larger-norm member of its similarity class)
// together with what it absorbed: the number of rules it stands for and the scales M of eq. 10
// (x_removed ≈ M · x_representative, so |M| ≤ 1 up to ε) of each rule it removed. Quiescent
// representatives (see FractalOptions::eta) absorb unscaled and record no scale.
//
// Units: scaled (see incremental_rules.h). Representatives are ordered by group, then
// non-quiescent before quiescent, then by decreasing norm: the order is part of the result
// (τ is order-independent, so this order does not depend on the order of R).
//
// Thread-safety: value type; const methods may be called concurrently.
#ifndef FMPC_CORE_FRACTAL_FRACTAL_RULE_SET_H_
#define FMPC_CORE_FRACTAL_FRACTAL_RULE_SET_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "core/fractal/fractal_options.h"
#include "core/fractal/incremental_rules.h"

namespace fmpc {

struct FractalRuleSet {
  IncrementalLayout layout;
  FractalOptions options;  // the options τ ran with (χ reads ε, η, the mode and the quantum)

  Eigen::MatrixXd x;               // dim × S: representative X = [o | h | c]
  Eigen::MatrixXd u_level;         // nu × S: its u_k (scaled), the input-level context
  Eigen::MatrixXd y_level;         // ny × S: its y_k (scaled)
  std::vector<int64_t> count;      // S: rules represented, itself included (≥ 1)
  std::vector<uint8_t> quiescent;  // S: 1 if quiescent
  std::vector<int32_t> group;      // S: group index into group_keys
  // Group keys, group_key_size integers per group (outputs mode: the quantized control pattern,
  // then one context band index per input if context_band > 0; joint mode: the bands only).
  int group_key_size = 0;
  std::vector<int64_t> group_keys;
  // Absorbed scales M, representative s owning [scale_offsets[s], scale_offsets[s+1]); sorted
  // ascending per representative.
  std::vector<double> scales;
  std::vector<int64_t> scale_offsets;  // S + 1 entries

  int size() const { return static_cast<int>(x.cols()); }
  int group_count() const {
    return group_key_size == 0 ? (x.cols() > 0 ? 1 : 0)
                               : static_cast<int>(group_keys.size()) / group_key_size;
  }
  // Total rules of R represented (Σ count).
  int64_t rules_represented() const;
  // Bytes held in memory (Table 3 column "set S").
  long long bytes() const;
  // The representatives as an R2 rule set (for τ{τ{R}} and for inspection).
  IncrementalRules AsRules() const;
  // INVALID_ARGUMENT if any array size is inconsistent with layout and size() (used by Decode).
  absl::Status CheckConsistent() const;
};

// Stored form: a core/rules/binary_io.h blob, magic "FRS\0", format version 1, CRC-32;
// Decode(Encode(s)) reproduces s bit for bit. Errors from Decode: INVALID_ARGUMENT for a wrong
// magic or inconsistent data, DATA_LOSS for truncation or a bad checksum, UNIMPLEMENTED for a
// newer format version.
std::string EncodeFractalRuleSet(const FractalRuleSet& set);
absl::StatusOr<FractalRuleSet> DecodeFractalRuleSet(std::string_view blob);

}  // namespace fmpc

#endif  // FMPC_CORE_FRACTAL_FRACTAL_RULE_SET_H_
