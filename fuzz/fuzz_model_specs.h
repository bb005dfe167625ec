// Model specs the request fuzzers validate against: fixed, valid, with the server defaults filled
// in (as a stored model is). The first byte of a request fuzzer's input picks one; the rest is
// the serialized request.
#ifndef FMPC_FUZZ_FUZZ_MODEL_SPECS_H_
#define FMPC_FUZZ_FUZZ_MODEL_SPECS_H_

#include <cstddef>
#include <cstdint>

#include "fmpc/v1/models.pb.h"

namespace fmpc::fuzz {

inline constexpr int kFuzzMaxHorizon = 200;  // the server's default max_horizon

// Number of specs; SpecFor(i) for i in [0, kFuzzSpecCount).
inline constexpr int kFuzzSpecCount = 3;
const fmpc::v1::ModelSpec& SpecFor(int index);

// Splits a request fuzzer's input into the spec its byte 0 picks and `request`, parsed from the
// rest. Null when the input is empty or the rest does not parse.
template <typename Request>
const fmpc::v1::ModelSpec* SpecAndRequest(const uint8_t* data, size_t size, Request* request) {
  if (size < 1) return nullptr;
  const fmpc::v1::ModelSpec& spec = SpecFor(data[0] % kFuzzSpecCount);
  if (!request->ParseFromArray(data + 1, static_cast<int>(size - 1))) return nullptr;
  return &spec;
}

}  // namespace fmpc::fuzz

#endif  // FMPC_FUZZ_FUZZ_MODEL_SPECS_H_
