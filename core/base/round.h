// Rounding for reports: a value kept to a fixed number of decimals, so that a JSON writer that
// prints the shortest round-trip form shows those decimals and no noise digits.
#ifndef FMPC_CORE_BASE_ROUND_H_
#define FMPC_CORE_BASE_ROUND_H_

#include <cmath>

namespace fmpc {

// `v` rounded half away from zero to `decimals` decimals (0 to 9); non-finite values unchanged.
inline double RoundTo(double v, int decimals) {
  if (!std::isfinite(v)) return v;
  const double scale = std::pow(10.0, decimals);
  return std::round(v * scale) / scale;
}

}  // namespace fmpc

#endif  // FMPC_CORE_BASE_ROUND_H_
