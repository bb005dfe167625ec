// Four floats in one 16-byte register (GCC/Clang vector extension: SSE on x86-64, NEON on
// ARM, plain code elsewhere), with unaligned loads and stores. Private to core/fractal.
#ifndef FMPC_CORE_FRACTAL_INTERNAL_FLOAT4_H_
#define FMPC_CORE_FRACTAL_INTERNAL_FLOAT4_H_

#include <cstring>

namespace fmpc::internal {

typedef float Float4 __attribute__((vector_size(16)));
typedef int Int4 __attribute__((vector_size(16)));

inline Float4 Load4(const float* p) {
  Float4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void Store4(float* p, Float4 v) { std::memcpy(p, &v, sizeof v); }
inline Float4 Broadcast4(float x) { return Float4{x, x, x, x}; }
inline Float4 Min4(Float4 a, Float4 b) { return a < b ? a : b; }
inline Float4 Max4(Float4 a, Float4 b) { return a > b ? a : b; }
// True if any lane of a comparison result is set.
inline bool Any4(Int4 m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }

}  // namespace fmpc::internal

#endif  // FMPC_CORE_FRACTAL_INTERNAL_FLOAT4_H_
