// The rule-set blob fuzzers' input: a blob without its CRC-32 trailer.
#ifndef FMPC_FUZZ_BLOB_FUZZING_H_
#define FMPC_FUZZ_BLOB_FUZZING_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/rules/binary_io.h"

namespace fmpc::fuzz {

// Calls `exercise` on the input as given (exercising the checksum and size checks) and with the
// right checksum appended (so that mutations reach the field decoding behind the check).
template <typename Exercise>
void ExerciseAsGivenAndWithCrc(const uint8_t* data, size_t size, Exercise exercise) {
  const std::string body(reinterpret_cast<const char*>(data), size);
  exercise(std::string_view(body));
  std::string blob = body;
  const uint32_t crc = fmpc::Crc32(blob);
  for (int i = 0; i < 4; ++i) blob.push_back(static_cast<char>((crc >> (8 * i)) & 0xFFu));
  exercise(std::string_view(blob));
}

}  // namespace fmpc::fuzz

#endif  // FMPC_FUZZ_BLOB_FUZZING_H_
