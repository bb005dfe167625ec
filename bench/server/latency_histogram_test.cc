#include "bench/server/latency_histogram.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

namespace fmpc {
namespace {

TEST(LatencyHistogram, EmptyHistogramReportsZeros) {
  LatencyHistogram h;
  EXPECT_EQ(h.count(), 0);
  EXPECT_EQ(h.Percentile(0.5), 0);
  EXPECT_EQ(h.min(), 0);
  EXPECT_EQ(h.max(), 0);
  EXPECT_EQ(h.mean(), 0.0);
}

TEST(LatencyHistogram, SmallValuesAreExactNearestRank) {
  LatencyHistogram h;
  for (int v = 1; v <= 100; ++v) h.Record(v);
  EXPECT_EQ(h.count(), 100);
  EXPECT_EQ(h.Percentile(0.50), 50);
  EXPECT_EQ(h.Percentile(0.90), 90);
  // 0.99 · 100 is 99.000000000000014 in binary; the nearest rank is still 99, not 100.
  EXPECT_EQ(h.Percentile(0.99), 99);
  EXPECT_EQ(h.Percentile(0.995), 100);
  EXPECT_EQ(h.Percentile(0.0), 1);
  EXPECT_EQ(h.Percentile(1.0), 100);
  EXPECT_DOUBLE_EQ(h.mean(), 50.5);
}

TEST(LatencyHistogram, QuantileOutsideUnitIntervalIsClamped) {
  LatencyHistogram h;
  h.Record(10);
  h.Record(20);
  EXPECT_EQ(h.Percentile(-1.0), 10);
  EXPECT_EQ(h.Percentile(2.0), 20);
}

TEST(LatencyHistogram, BucketsTileTheRangeWithBoundedRelativeWidth) {
  const int n = LatencyHistogram::NumBuckets();
  EXPECT_EQ(LatencyHistogram::BucketLow(0), 0);
  for (int i = 0; i + 1 < n; ++i) {
    ASSERT_EQ(LatencyHistogram::BucketHigh(i) + 1, LatencyHistogram::BucketLow(i + 1)) << i;
    const std::int64_t low = LatencyHistogram::BucketLow(i);
    const std::int64_t width = LatencyHistogram::BucketHigh(i) - low + 1;
    if (low >= 128) {
      ASSERT_LE(width * 64, low) << i;  // width <= low / 64
    }
  }
  EXPECT_EQ(LatencyHistogram::BucketIndex(LatencyHistogram::kMaxTrackableUs), n - 1);
  EXPECT_GE(LatencyHistogram::BucketHigh(n - 1), LatencyHistogram::kMaxTrackableUs);
}

TEST(LatencyHistogram, EveryValueFallsInsideItsBucket) {
  std::mt19937_64 rng(7);
  std::vector<std::int64_t> values = {0, 1, 127, 128, 129, 255, 256, 1000, 65535, 65536};
  for (int i = 0; i < 10000; ++i) {
    values.push_back(static_cast<std::int64_t>(rng() % (std::uint64_t{1} << (i % 40 + 1))));
  }
  for (const std::int64_t v : values) {
    const int b = LatencyHistogram::BucketIndex(v);
    ASSERT_LE(LatencyHistogram::BucketLow(b), v) << v;
    ASSERT_GE(LatencyHistogram::BucketHigh(b), v) << v;
  }
}

TEST(LatencyHistogram, LargeValuePercentilesWithinOneBucketAboveExact) {
  LatencyHistogram h;
  for (int v = 1; v <= 100000; ++v) h.Record(v);
  for (const double q : {0.5, 0.9, 0.99, 0.999}) {
    const auto exact = static_cast<std::int64_t>(q * 100000);
    const std::int64_t reported = h.Percentile(q);
    EXPECT_GE(reported, exact) << q;
    EXPECT_LE(static_cast<double>(reported), static_cast<double>(exact) * (1.0 + 1.0 / 64)) << q;
  }
  EXPECT_EQ(h.Percentile(1.0), 100000);  // clamped to the exact max
}

TEST(LatencyHistogram, MergeEqualsRecordingEverythingInOne) {
  std::mt19937_64 rng(11);
  std::lognormal_distribution<double> latency(6.0, 1.0);  // median ≈ 400 µs, long tail
  LatencyHistogram all;
  std::vector<LatencyHistogram> parts(4);
  for (int i = 0; i < 20000; ++i) {
    const auto v = static_cast<std::int64_t>(latency(rng));
    all.Record(v);
    parts[static_cast<std::size_t>(i % 4)].Record(v);
  }
  LatencyHistogram merged;
  for (const auto& p : parts) merged.Merge(p);
  EXPECT_EQ(merged.count(), all.count());
  EXPECT_EQ(merged.min(), all.min());
  EXPECT_EQ(merged.max(), all.max());
  EXPECT_NEAR(merged.mean(), all.mean(), 1e-9 * all.mean());
  for (const double q : {0.0, 0.5, 0.9, 0.99, 0.999, 1.0}) {
    EXPECT_EQ(merged.Percentile(q), all.Percentile(q)) << q;
  }
}

TEST(LatencyHistogram, MergeIntoEmptyTakesExtremesOfOther) {
  LatencyHistogram a;
  LatencyHistogram b;
  b.Record(500);
  b.Record(700);
  a.Merge(b);
  EXPECT_EQ(a.min(), 500);
  EXPECT_EQ(a.max(), 700);
  a.Merge(LatencyHistogram());  // merging an empty one changes nothing
  EXPECT_EQ(a.count(), 2);
  EXPECT_EQ(a.min(), 500);
}

TEST(LatencyHistogram, NegativeRecordedAsZeroAndHugeClamped) {
  LatencyHistogram h;
  h.Record(-5);
  h.Record(LatencyHistogram::kMaxTrackableUs * 4);
  EXPECT_EQ(h.min(), 0);
  EXPECT_EQ(h.max(), LatencyHistogram::kMaxTrackableUs);
  EXPECT_EQ(h.clamped(), 1);
}

}  // namespace
}  // namespace fmpc
