// The measurement noise the data show, per output, from the identification data alone.
//
// A sampled trajectory of a plant whose time constants are long against Ts is smooth: its
// second difference y_{k+1} − 2 y_k + y_{k−1} is small, except for the few samples after an
// input step. White measurement noise of σ adds 6σ² to the second difference's variance. So
// σ̂ = 1.4826 · median |Δ²y| / √6 (the median absolute deviation makes the steps outliers rather
// than signal). For a fast plant the estimate includes some dynamics and is an upper bound.
//
// Thread-safety: free functions.
#ifndef FMPC_CORE_MODEL_NOISE_H_
#define FMPC_CORE_MODEL_NOISE_H_

#include <span>
#include <vector>

#include "core/rules/model_spec.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

// σ̂ per output, scaled units (fraction of the output's span); 0 for an output with fewer than
// 3 rows in every segment. Segments' columns: the spec's outputs first.
std::vector<double> EstimateOutputNoise(const ModelSpec& spec,
                                        std::span<const AlignedSegment> segments);

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_NOISE_H_
