// Raw rule-set blob decoding (core/rules/raw_rule_set.h RawRuleSet::DecodeBlob), as the server
// does for every stored rule set it loads. The input is a blob without its CRC-32 trailer: the
// fuzzer decodes it as given (exercising the checksum and size checks) and with the right
// checksum appended (so that mutations reach the field decoding behind the check). A blob that
// decodes must round-trip through EncodeBlob and answer a prediction without crashing.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/rules/raw_rule_set.h"
#include "fuzz/blob_fuzzing.h"
#include "fuzz/fuzz_check.h"

namespace {

using ::fmpc::fuzz::Check;

void Exercise(std::string_view blob) {
  absl::StatusOr<fmpc::RawRuleSet> set = fmpc::RawRuleSet::DecodeBlob(blob);
  if (!set.ok()) {
    Check(!set.status().message().empty());
    return;
  }
  // Decode(Encode(s)) reproduces s (the header's promise). Encode(Decode(b)) == b is not
  // promised: the fuzzer found blobs whose fields decode to valid values that re-encode to other
  // bytes (see docs/SANITIZERS_AND_FUZZING.md).
  const std::string encoded = set->EncodeBlob();
  absl::StatusOr<fmpc::RawRuleSet> again = fmpc::RawRuleSet::DecodeBlob(encoded);
  Check(again.ok() && again->EncodeBlob() == encoded);
  if (set->size() == 0) return;
  // The first rule's antecedent, and the origin: one inside, one likely outside the support.
  std::vector<double> y(static_cast<size_t>(set->ny()));
  fmpc::FuzzyStepInfo info;
  const std::span<const double> a = set->antecedent(0);
  const std::vector<double> first(a.begin(), a.end());
  (void)set->Predict(first, y, &info);
  const std::vector<double> origin(static_cast<size_t>(set->dim()), 0.0);
  (void)set->Predict(origin, y, &info, fmpc::RuleSearch::kIndex);
  (void)set->Predict(origin, y, &info, fmpc::RuleSearch::kLinearScan);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fmpc::fuzz::ExerciseAsGivenAndWithCrc(data, size, Exercise);
  return 0;
}
