// The least-squares ARX(n, m) with constant: the linear baseline a user would fit to the same
// data, built in every model build, scored beside the rule model and servable on its own.
//
//   y_{k+1} = Σ_{i=0..n} A_i y_{k−i} + Σ_{j=0..m} B_j u_{k−j} + c
//
// with the orders of the model (the regressors of R1's antecedent plus a constant). The fit is
// ordinary least squares over every window of every segment, in scaled units (tags of very
// different magnitudes weigh alike), by a Householder QR of the regressor matrix accumulated in
// blocks of kArxBlockRows rows (lagged outputs are nearly collinear, and the normal equations
// would square that condition number; the blocks bound the memory), solved in the minimum-norm
// sense (orders longer than the plant's, or an input that never moved, leave many exact fits:
// the smallest is the least sensitive to windows the data never showed). Returned in
// engineering units as a LinearPredictor (core/nmpc/linear_predictor.h).
//
// Thread-safety: free functions.
#ifndef FMPC_CORE_MODEL_ARX_H_
#define FMPC_CORE_MODEL_ARX_H_

#include <span>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "core/nmpc/linear_predictor.h"
#include "core/rules/model_spec.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

inline constexpr int kArxBlockRows = 4096;

// Segments' columns: the spec's outputs, then its inputs (engineering units). FAILED_PRECONDITION
// when the segments hold no full window.
absl::StatusOr<LinearPredictor> FitArx(const ModelSpec& spec,
                                       std::span<const AlignedSegment> segments);

// A versioned, checksummed encoding of the coefficients (core/rules/binary_io.h).
std::string EncodeArx(const LinearPredictor& arx);
// DATA_LOSS / INVALID_ARGUMENT / UNIMPLEMENTED from the reader; INVALID_ARGUMENT when the
// orders or sizes differ from the spec's.
absl::StatusOr<LinearPredictor> DecodeArx(std::string_view blob, const ModelSpec& spec);

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_ARX_H_
