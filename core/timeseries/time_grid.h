// Resampling historian samples onto the model's sample grid (docs/DESIGN.md §3).
//
// Input: historian samples (tag index, source timestamp in µs UTC, value, OPC UA quality), in any
// order, possibly with duplicates. Output: a list of aligned segments; each is a matrix whose
// rows are consecutive grid instants t_g = origin + g·Ts and whose columns are the tags, plus the
// time of its first row. Values are in the tags' engineering units (scaling is the caller's job,
// see scaling.h).
//
// Rules, per tag:
//   - The value at a grid instant t is the last usable sample with timestamp ≤ t ("last value
//     held"), provided t − timestamp ≤ max_hold. Samples exactly on a grid instant count for it.
//   - A BAD sample (or, with the default policy, a non-finite value; or UNCERTAIN when
//     use_uncertain is false) is a gap: it ends the hold of the value before it.
//   - Duplicates (same tag and timestamp): the one later in the input wins (kReplace, the
//     service's default) or the first one (kKeepFirst).
// A grid instant belongs to the output only when every tag has a value there; maximal runs of such
// instants are the segments. Consequently a gap longer than max_hold (or a BAD sample) in any tag
// splits the series. Rules built from segments must never span two segments.
//
// The grid is anchored at `origin_us` (default the Unix epoch), so that two calls over different
// windows of the same data produce instants on the same grid.
//
// Errors (INVALID_ARGUMENT, naming the field): num_tags outside [1, kMaxGridTags]; ts_us ≤ 0;
// max_hold_us < 0; samples empty; samples[i].tag outside [0, num_tags); samples[i].quality not an
// enumerator; |timestamp| > kMaxAbsTimestampUs; samples[i].value non-finite under
// NonFinitePolicy::kReject; a tag with no usable sample. RESOURCE_EXHAUSTED when the output would
// exceed max_rows. A result with no segment (the tags never overlap) is OK and empty; the summary
// says why.
//
// Thread-safety: a pure function.
#ifndef FMPC_CORE_TIMESERIES_TIME_GRID_H_
#define FMPC_CORE_TIMESERIES_TIME_GRID_H_

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"

namespace fmpc {

// OPC UA quality classes (the severity bits of a StatusCode).
enum class Quality : uint8_t { kGood = 0, kUncertain = 1, kBad = 2 };

struct Sample {
  int tag = 0;               // index into the model's tag list
  int64_t timestamp_us = 0;  // source timestamp, µs since the Unix epoch, UTC
  double value = 0.0;        // engineering units
  Quality quality = Quality::kGood;
};

// Timestamps, the hold, Ts and the origin beyond ±2^61 µs (±73,000 years) are refused so that
// no time arithmetic overflows.
inline constexpr int64_t kMaxAbsTimestampUs = int64_t{1} << 61;

// Most tags one call aligns (each costs memory before any sample is looked at).
inline constexpr int kMaxGridTags = 65536;

enum class DuplicatePolicy { kReplace, kKeepFirst };
enum class NonFinitePolicy { kTreatAsBad, kReject };

struct GridOptions {
  int64_t ts_us = 0;          // sample period Ts, µs, > 0
  int64_t max_hold_us = 0;    // longest a value is held, µs, ≥ 0 (e.g. 3·Ts)
  int64_t origin_us = 0;      // grid anchor: instants are origin + g·Ts
  bool use_uncertain = true;  // UNCERTAIN samples are used (true) or are gaps (false)
  DuplicatePolicy duplicates = DuplicatePolicy::kReplace;
  NonFinitePolicy non_finite = NonFinitePolicy::kTreatAsBad;
  int64_t min_segment_rows = 1;   // shorter segments are dropped (counted in the summary)
  int64_t max_rows = 50'000'000;  // total output rows, a guard against absurd requests

  absl::Status Validate() const;
};

struct AlignedSegment {
  int64_t start_us = 0;    // time of row 0 (a grid instant)
  int64_t ts_us = 0;       // row spacing
  Eigen::MatrixXd values;  // rows = grid instants, columns = tags (engineering units)

  int64_t rows() const { return values.rows(); }
  int64_t time_us(int64_t row) const { return start_us + row * ts_us; }
};

struct AlignmentSummary {
  int64_t samples_in = 0;
  int64_t bad = 0;           // BAD quality, plus UNCERTAIN when not used
  int64_t non_finite = 0;    // NaN/Inf values treated as gaps
  int64_t duplicates = 0;    // samples dropped by the duplicate policy
  int64_t out_of_order = 0;  // samples older than the previous sample of the same tag in input
  int64_t segments = 0;      // segments returned
  int64_t rows = 0;          // total rows returned
  int64_t short_segments_dropped = 0;
};

// See the file comment. `summary` may be null.
absl::StatusOr<std::vector<AlignedSegment>> AlignToGrid(std::span<const Sample> samples,
                                                        int num_tags, const GridOptions& options,
                                                        AlignmentSummary* summary = nullptr);

}  // namespace fmpc

#endif  // FMPC_CORE_TIMESERIES_TIME_GRID_H_
