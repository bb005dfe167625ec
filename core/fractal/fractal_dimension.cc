#include "core/fractal/fractal_dimension.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fmpc {

DimensionPlot DimensionFromScales(const std::vector<double>& scales) {
  std::vector<double> mag;
  mag.reserve(scales.size());
  for (double m : scales) {
    const double a = std::abs(m);
    if (!(a > 0.0) || !std::isfinite(a)) continue;
    mag.push_back(a >= 1.0 ? a : 1.0 / a);
  }
  std::sort(mag.begin(), mag.end());
  DimensionPlot plot;
  plot.removed = static_cast<int64_t>(mag.size());
  for (size_t i = 0; i < mag.size(); ++i) {
    // N(M) counts every removal with magnification ≤ M: take the last of equal values.
    if (i + 1 < mag.size() && mag[i + 1] == mag[i]) continue;
    plot.ln_m.push_back(std::log(mag[i]));
    plot.ln_n.push_back(std::log(static_cast<double>(i + 1)));
  }
  const size_t p = plot.ln_m.size();
  if (p < 2) {
    plot.dimension = std::numeric_limits<double>::quiet_NaN();
    return plot;
  }
  double mx = 0.0, my = 0.0;
  for (size_t i = 0; i < p; ++i) {
    mx += plot.ln_m[i];
    my += plot.ln_n[i];
  }
  mx /= static_cast<double>(p);
  my /= static_cast<double>(p);
  double sxy = 0.0, sxx = 0.0;
  for (size_t i = 0; i < p; ++i) {
    sxy += (plot.ln_m[i] - mx) * (plot.ln_n[i] - my);
    sxx += (plot.ln_m[i] - mx) * (plot.ln_m[i] - mx);
  }
  plot.dimension = sxx > 0.0 ? sxy / sxx : std::numeric_limits<double>::quiet_NaN();
  return plot;
}

FractalDimensionReport ComputeFractalDimension(const FractalRuleSet& set) {
  FractalDimensionReport report;
  report.overall = DimensionFromScales(set.scales);
  const int groups = set.group_count();
  std::vector<std::vector<double>> per(static_cast<size_t>(groups));
  for (int s = 0; s < set.size(); ++s) {
    const size_t us = static_cast<size_t>(s);
    auto& dst = per[static_cast<size_t>(set.group[us])];
    dst.insert(dst.end(), set.scales.begin() + set.scale_offsets[us],
               set.scales.begin() + set.scale_offsets[us + 1]);
  }
  report.per_group.reserve(per.size());
  for (const auto& scales : per) report.per_group.push_back(DimensionFromScales(scales));
  return report;
}

}  // namespace fmpc
