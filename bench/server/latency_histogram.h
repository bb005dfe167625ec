// LatencyHistogram: an HdrHistogram-like log-bucket histogram of call latencies in microseconds,
// one per load-generator thread, merged at the end of a run.
//
// Buckets: every value below 2^kSubBucketBits (= 128 µs) has its own bucket; above that, each
// power-of-two range [2^e, 2^(e+1)) is split into 2^(kSubBucketBits-1) = 64 equal sub-buckets, so a
// bucket's width is at most 1/64 of its lower bound (relative error of a reported percentile
// < 1.6 %). Values above kMaxTrackableUs (about 12.7 days) are clamped to it and counted in
// `clamped()`. Memory: NumBuckets() = 2241 int64 counters (17.5 KiB).
//
// Percentiles follow the "nearest rank" definition: Percentile(q) is the smallest bucket bound v
// such that at least ceil(q · count) recorded samples are <= v (rank 1 for q = 0); the value is
// the upper bound of that bucket clamped to [min(), max()], so it is never below the exact
// order statistic and never more than one bucket width above it.
//
// Thread-safety: none; give each thread its own histogram and Merge() after joining.
#ifndef FMPC_BENCH_SERVER_LATENCY_HISTOGRAM_H_
#define FMPC_BENCH_SERVER_LATENCY_HISTOGRAM_H_

#include <cstdint>
#include <vector>

namespace fmpc {

class LatencyHistogram {
 public:
  static constexpr int kSubBucketBits = 7;
  static constexpr std::int64_t kMaxTrackableUs = std::int64_t{1} << 40;

  LatencyHistogram();

  // Records one latency, µs. Negative values (a clock that stepped) are recorded as 0.
  void Record(std::int64_t micros);
  // Adds every count of `other` to this histogram.
  void Merge(const LatencyHistogram& other);

  // Nearest-rank percentile, µs, for q in [0, 1] (clamped); 0 when nothing was recorded.
  std::int64_t Percentile(double q) const;

  std::int64_t count() const { return count_; }
  // Exact extremes and mean of the recorded values, µs (after clamping); 0 when empty.
  std::int64_t min() const { return count_ == 0 ? 0 : min_; }
  std::int64_t max() const { return count_ == 0 ? 0 : max_; }
  double mean() const;
  // Number of values that were above kMaxTrackableUs.
  std::int64_t clamped() const { return clamped_; }

  // Bucket arithmetic, public for tests: the bucket of a value in [0, kMaxTrackableUs] and the
  // inclusive value range [BucketLow(i), BucketHigh(i)] of bucket i.
  static int BucketIndex(std::int64_t micros);
  static std::int64_t BucketLow(int index);
  static std::int64_t BucketHigh(int index);
  static int NumBuckets();

 private:
  std::vector<std::int64_t> counts_;
  std::int64_t count_ = 0;
  std::int64_t min_ = 0;
  std::int64_t max_ = 0;
  double sum_ = 0.0;
  std::int64_t clamped_ = 0;
};

}  // namespace fmpc

#endif  // FMPC_BENCH_SERVER_LATENCY_HISTOGRAM_H_
