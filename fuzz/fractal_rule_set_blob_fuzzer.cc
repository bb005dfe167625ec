// Fractal rule-set blob decoding (core/fractal/fractal_rule_set.h DecodeFractalRuleSet), as the
// server does for every stored rule set it loads. The input is a blob without its CRC-32 trailer
// (see raw_rule_set_blob_fuzzer.cc for why). A blob that decodes must be consistent and
// re-encode to itself.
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
  Check(fmpc::EncodeFractalRuleSet(*set) == blob);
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
