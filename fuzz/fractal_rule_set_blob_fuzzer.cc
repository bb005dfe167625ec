// Fractal rule-set blob decoding (core/fractal/fractal_rule_set.h DecodeFractalRuleSet), as the
// server does for every stored rule set it loads. The input is a blob without its CRC-32 trailer
// (see fuzz/blob_fuzzing.h for why). A blob that decodes must be consistent and
// round-trip through EncodeFractalRuleSet.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/fractal/fractal_rule_set.h"
#include "fuzz/blob_fuzzing.h"
#include "fuzz/fuzz_check.h"

namespace {

using ::fmpc::fuzz::Check;

void Exercise(std::string_view blob) {
  absl::StatusOr<fmpc::FractalRuleSet> set = fmpc::DecodeFractalRuleSet(blob);
  if (!set.ok()) {
    Check(!set.status().message().empty());
    return;
  }
  Check(set->CheckConsistent().ok());
  // Decode(Encode(s)) reproduces s (the header's promise). Encode(Decode(b)) == b is not
  // promised: the fuzzer found blobs whose fields decode to valid values that re-encode to other
  // bytes (see docs/SANITIZERS_AND_FUZZING.md).
  const std::string encoded = fmpc::EncodeFractalRuleSet(*set);
  absl::StatusOr<fmpc::FractalRuleSet> again = fmpc::DecodeFractalRuleSet(encoded);
  Check(again.ok() && fmpc::EncodeFractalRuleSet(*again) == encoded);
  (void)set->rules_represented();
  (void)set->group_count();
  (void)set->AsRules();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fmpc::fuzz::ExerciseAsGivenAndWithCrc(data, size, Exercise);
  return 0;
}
