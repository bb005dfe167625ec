// Fractal rule-set blob decoding (core/fractal/fractal_rule_set.h DecodeFractalRuleSet), as the
// server does for every stored rule set it loads. The input is a blob without its CRC-32 trailer
// (see raw_rule_set_blob_fuzzer.cc for why). A blob that decodes must be consistent and
// round-trip through EncodeFractalRuleSet.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/fractal/fractal_rule_set.h"
#include "core/rules/binary_io.h"

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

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
  const std::string body(reinterpret_cast<const char*>(data), size);
  Exercise(body);
  std::string blob = body;
  const uint32_t crc = fmpc::Crc32(blob);
  for (int i = 0; i < 4; ++i) blob.push_back(static_cast<char>((crc >> (8 * i)) & 0xFFu));
  Exercise(blob);
  return 0;
}
