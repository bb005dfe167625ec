// The fuzz targets' contract check: a broken promise aborts, so that libFuzzer and
// fmpc_fuzz_smoke report the input that broke it.
#ifndef FMPC_FUZZ_FUZZ_CHECK_H_
#define FMPC_FUZZ_FUZZ_CHECK_H_

#include <cstdlib>

namespace fmpc::fuzz {

inline void Check(bool ok) {
  if (!ok) std::abort();
}

}  // namespace fmpc::fuzz

#endif  // FMPC_FUZZ_FUZZ_CHECK_H_
