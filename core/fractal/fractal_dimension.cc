#include "core/fractal/fractal_dimension.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fmpc {

namespace {

// Keeps the finite, non-zero scales of `v` as magnifications ≥ 1 (in place) and sorts them.
void ToSortedMagnifications(std::vector<double>& v) {
  size_t kept = 0;
  for (const double m : v) {
    const double a = std::abs(m);
    if (!(a > 0.0) || !std::isfinite(a)) continue;
    v[kept++] = a >= 1.0 ? a : 1.0 / a;
  }
  v.resize(kept);
  std::sort(v.begin(), v.end());
}

// D from sorted magnifications, the same arithmetic (hence the same bits) whether or not the
// plot is kept. With `plot` null, `mag` is overwritten (τ's summary: no copy, no plot arrays).
double SlopeOfSorted(std::vector<double>& mag, DimensionPlot* plot) {
  // N(M) counts every removal with magnification ≤ M: take the last of equal values.
  auto last_of_equal = [&](size_t i) { return i + 1 >= mag.size() || mag[i + 1] != mag[i]; };
  size_t p = 0;
  double mx = 0.0, my = 0.0;
  if (plot != nullptr) {
    for (size_t i = 0; i < mag.size(); ++i) {
      if (!last_of_equal(i)) continue;
      plot->ln_m.push_back(std::log(mag[i]));
      plot->ln_n.push_back(std::log(static_cast<double>(i + 1)));
    }
    p = plot->ln_m.size();
    for (size_t i = 0; i < p; ++i) {
      mx += plot->ln_m[i];
      my += plot->ln_n[i];
    }
  } else {
    // ln M replaces M where a distinct magnification ends; -1 (ln M ≥ 0) marks the others.
    for (size_t i = 0; i < mag.size(); ++i) {
      const bool keep = last_of_equal(i);
      if (!keep) {
        mag[i] = -1.0;
        continue;
      }
      mag[i] = std::log(mag[i]);
      mx += mag[i];
      my += std::log(static_cast<double>(i + 1));
      ++p;
    }
  }
  if (p < 2) return std::numeric_limits<double>::quiet_NaN();
  mx /= static_cast<double>(p);
  my /= static_cast<double>(p);
  double sxy = 0.0, sxx = 0.0;
  auto add = [&](double lm, double ln) {
    sxy += (lm - mx) * (ln - my);
    sxx += (lm - mx) * (lm - mx);
  };
  if (plot != nullptr) {
    for (size_t i = 0; i < p; ++i) add(plot->ln_m[i], plot->ln_n[i]);
  } else {
    for (size_t i = 0; i < mag.size(); ++i) {
      if (mag[i] >= 0.0) add(mag[i], std::log(static_cast<double>(i + 1)));
    }
  }
  return sxx > 0.0 ? sxy / sxx : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

DimensionPlot DimensionFromScales(const std::vector<double>& scales) {
  std::vector<double> mag = scales;
  ToSortedMagnifications(mag);
  DimensionPlot plot;
  plot.removed = static_cast<int64_t>(mag.size());
  plot.dimension = SlopeOfSorted(mag, &plot);
  return plot;
}

double DimensionOfScalesInPlace(std::vector<double>* scales) {
  ToSortedMagnifications(*scales);
  return SlopeOfSorted(*scales, nullptr);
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
