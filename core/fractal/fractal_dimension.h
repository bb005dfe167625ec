// Experimental fractal dimension of S (Definition 2, eq. 12; Fig. 5).
//
// Every scale M absorbed by a representative is oriented as a magnification ≥ 1 (|M|, or 1/|M|
// if |M| < 1). N(M) = number of rules removed with magnification ≤ M; D = least-squares slope of
// ln N(M) against ln M over the distinct magnifications. Reported overall and per group (per
// control pattern in outputs mode, per context band in joint mode with a context).
//
// Thread-safety: pure functions.
#ifndef FMPC_CORE_FRACTAL_FRACTAL_DIMENSION_H_
#define FMPC_CORE_FRACTAL_FRACTAL_DIMENSION_H_

#include <cstdint>
#include <vector>

#include "core/fractal/fractal_rule_set.h"

namespace fmpc {

struct DimensionPlot {
  // D of eq. 12; NaN when fewer than two distinct magnifications exist (no slope).
  double dimension = 0.0;
  int64_t removed = 0;       // rules removed (scales considered)
  std::vector<double> ln_m;  // ln M at each distinct magnification, ascending
  std::vector<double> ln_n;  // ln N(M) there
};

struct FractalDimensionReport {
  DimensionPlot overall;
  std::vector<DimensionPlot> per_group;  // indexed like FractalRuleSet::group
};

// D and the Fig. 5 points from a list of absorbed (signed) scales. Zero or non-finite scales are
// ignored (they cannot come out of τ).
DimensionPlot DimensionFromScales(const std::vector<double>& scales);
// DimensionFromScales(*scales).dimension, bit for bit, without a copy or the plot: overwrites
// *scales (τ's summary when it does not keep the scales).
double DimensionOfScalesInPlace(std::vector<double>* scales);

FractalDimensionReport ComputeFractalDimension(const FractalRuleSet& set);

}  // namespace fmpc

#endif  // FMPC_CORE_FRACTAL_FRACTAL_DIMENSION_H_
