#include "core/model/noise.h"

#include <algorithm>
#include <cmath>

namespace fmpc {

std::vector<double> EstimateOutputNoise(const ModelSpec& spec,
                                        std::span<const AlignedSegment> segments) {
  std::vector<double> sigma(static_cast<size_t>(spec.ny()), 0.0);
  for (int r = 0; r < spec.ny(); ++r) {
    const double span = spec.output_ranges[static_cast<size_t>(r)].span();
    std::vector<double> second;
    for (const AlignedSegment& s : segments) {
      for (Eigen::Index k = 1; k + 1 < s.rows(); ++k) {
        const double d2 = s.values(k + 1, r) - 2.0 * s.values(k, r) + s.values(k - 1, r);
        if (std::isfinite(d2)) second.push_back(std::abs(d2) / span);
      }
    }
    if (second.empty()) continue;
    auto mid = second.begin() + static_cast<std::ptrdiff_t>(second.size() / 2);
    std::nth_element(second.begin(), mid, second.end());
    sigma[static_cast<size_t>(r)] = 1.4826 * *mid / std::sqrt(6.0);
  }
  return sigma;
}

}  // namespace fmpc
