#include "bench/server/latency_histogram.h"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstdint>

namespace fmpc {
namespace {

constexpr int kExact = 1 << LatencyHistogram::kSubBucketBits;  // values with their own bucket
constexpr int kPerOctave = kExact / 2;                         // sub-buckets per power of two
constexpr int kMaxMsb = 40;                                    // bit index of kMaxTrackableUs

}  // namespace

LatencyHistogram::LatencyHistogram() : counts_(static_cast<std::size_t>(NumBuckets()), 0) {}

int LatencyHistogram::NumBuckets() {
  // kMaxTrackableUs = 2^kMaxMsb is the first value of its octave: the last bucket needed.
  return kExact + (kMaxMsb - LatencyHistogram::kSubBucketBits) * kPerOctave + 1;
}

int LatencyHistogram::BucketIndex(std::int64_t micros) {
  assert(micros >= 0 && micros <= kMaxTrackableUs);
  if (micros < kExact) return static_cast<int>(micros);
  const auto v = static_cast<std::uint64_t>(micros);
  const int msb = 63 - std::countl_zero(v);
  // Keep the top (kSubBucketBits) bits: the leading 1 and kSubBucketBits - 1 bits below it.
  const int shift = msb - (kSubBucketBits - 1);
  const int mantissa = static_cast<int>(v >> shift);  // in [kPerOctave, kExact)
  return kExact + (msb - kSubBucketBits) * kPerOctave + (mantissa - kPerOctave);
}

std::int64_t LatencyHistogram::BucketLow(int index) {
  assert(index >= 0 && index < NumBuckets());
  if (index < kExact) return index;
  const int j = index - kExact;
  const int shift = j / kPerOctave + 1;
  const std::int64_t mantissa = kPerOctave + j % kPerOctave;
  return mantissa << shift;
}

std::int64_t LatencyHistogram::BucketHigh(int index) {
  assert(index >= 0 && index < NumBuckets());
  if (index < kExact) return index;
  const int j = index - kExact;
  const int shift = j / kPerOctave + 1;
  const std::int64_t mantissa = kPerOctave + j % kPerOctave;
  return ((mantissa + 1) << shift) - 1;
}

void LatencyHistogram::Record(std::int64_t micros) {
  if (micros < 0) micros = 0;
  if (micros > kMaxTrackableUs) {
    micros = kMaxTrackableUs;
    ++clamped_;
  }
  ++counts_[static_cast<std::size_t>(BucketIndex(micros))];
  if (count_ == 0) {
    min_ = micros;
    max_ = micros;
  } else {
    min_ = std::min(min_, micros);
    max_ = std::max(max_, micros);
  }
  ++count_;
  sum_ += static_cast<double>(micros);
}

void LatencyHistogram::Merge(const LatencyHistogram& other) {
  if (other.count_ == 0) return;
  for (std::size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
  if (count_ == 0) {
    min_ = other.min_;
    max_ = other.max_;
  } else {
    min_ = std::min(min_, other.min_);
    max_ = std::max(max_, other.max_);
  }
  count_ += other.count_;
  sum_ += other.sum_;
  clamped_ += other.clamped_;
}

double LatencyHistogram::mean() const {
  return count_ == 0 ? 0.0 : sum_ / static_cast<double>(count_);
}

std::int64_t LatencyHistogram::Percentile(double q) const {
  if (count_ == 0) return 0;
  q = std::clamp(q, 0.0, 1.0);
  // q · count is inexact in binary (0.99 · 100 = 99.000000000000014): shave a relative 1e-12 so
  // that an exact rank is not rounded up to the next sample.
  const double exact_rank = q * static_cast<double>(count_);
  const auto rank = std::max<std::int64_t>(
      1, static_cast<std::int64_t>(std::ceil(exact_rank - exact_rank * 1e-12)));
  std::int64_t seen = 0;
  for (std::size_t i = 0; i < counts_.size(); ++i) {
    seen += counts_[i];
    if (seen >= rank) {
      return std::clamp(BucketHigh(static_cast<int>(i)), min_, max_);
    }
  }
  return max_;  // unreachable: the counts sum to count_
}

}  // namespace fmpc
