#include "core/timeseries/time_grid.h"

#include <algorithm>
#include <limits>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace fmpc {
namespace {

constexpr int64_t kS = 1'000'000;  // one second in µs

GridOptions Options(int64_t ts_s, int64_t hold_s) {
  GridOptions o;
  o.ts_us = ts_s * kS;
  o.max_hold_us = hold_s * kS;
  return o;
}

// Two tags sampled every second from t = 0 to t = n-1 s, values tag*1000 + second.
std::vector<Sample> Regular(int n) {
  std::vector<Sample> s;
  for (int t = 0; t < n; ++t) {
    for (int tag = 0; tag < 2; ++tag) s.push_back({tag, t * kS, tag * 1000.0 + t, Quality::kGood});
  }
  return s;
}

TEST(TimeGrid, RegularDataGivesOneSegmentOnTheGrid) {
  auto r = AlignToGrid(Regular(10), 2, Options(2, 0));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->size(), 1u);
  const AlignedSegment& seg = (*r)[0];
  EXPECT_EQ(seg.start_us, 0);
  EXPECT_EQ(seg.rows(), 5);  // t = 0, 2, 4, 6, 8
  EXPECT_EQ(seg.values.cols(), 2);
  for (int64_t row = 0; row < seg.rows(); ++row) {
    EXPECT_EQ(seg.time_us(row), 2 * row * kS);
    EXPECT_DOUBLE_EQ(seg.values(row, 0), 2.0 * static_cast<double>(row));
    EXPECT_DOUBLE_EQ(seg.values(row, 1), 1000.0 + 2.0 * static_cast<double>(row));
  }
}

TEST(TimeGrid, LastValueIsHeldUpToTheMaximumHold) {
  // Tag 0 every second; tag 1 only at t = 0 and t = 6.
  std::vector<Sample> s;
  for (int t = 0; t <= 8; ++t) s.push_back({0, t * kS, static_cast<double>(t), Quality::kGood});
  s.push_back({1, 0, 50.0, Quality::kGood});
  s.push_back({1, 6 * kS, 60.0, Quality::kGood});
  auto r = AlignToGrid(s, 2, Options(1, 3));
  ASSERT_TRUE(r.ok()) << r.status();
  // Tag 1 held on [0, 3] and [6, 9]; tag 0 lasts to 8 + 3 = 11 → segments [0,3] and [6,9].
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].start_us, 0);
  EXPECT_EQ((*r)[0].rows(), 4);
  EXPECT_DOUBLE_EQ((*r)[0].values(3, 1), 50.0);
  EXPECT_DOUBLE_EQ((*r)[0].values(3, 0), 3.0);
  EXPECT_EQ((*r)[1].start_us, 6 * kS);
  EXPECT_EQ((*r)[1].rows(), 4);
  EXPECT_DOUBLE_EQ((*r)[1].values(3, 0), 8.0);  // tag 0 held from t = 8 at t = 9
  EXPECT_DOUBLE_EQ((*r)[1].values(0, 1), 60.0);
}

TEST(TimeGrid, BadSampleIsAGapThatSplitsTheSeries) {
  std::vector<Sample> s = Regular(10);
  for (Sample& x : s) {
    if (x.tag == 1 && x.timestamp_us == 4 * kS) x.quality = Quality::kBad;
  }
  AlignmentSummary sum;
  auto r = AlignToGrid(s, 2, Options(1, 5), &sum);
  ASSERT_TRUE(r.ok()) << r.status();
  // The BAD sample at t = 4 ends the hold of t = 3, so t = 4 has no value for tag 1.
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].rows(), 4);  // 0..3
  EXPECT_EQ((*r)[1].start_us, 5 * kS);
  EXPECT_EQ(sum.bad, 1);
  EXPECT_EQ(sum.segments, 2);
}

TEST(TimeGrid, UncertainSamplesAreUsedOnlyWhenAllowed) {
  std::vector<Sample> s = Regular(6);
  s[4].quality = Quality::kUncertain;  // tag 0 at t = 2
  GridOptions o = Options(1, 0);
  auto used = AlignToGrid(s, 2, o);
  ASSERT_TRUE(used.ok());
  EXPECT_EQ(used->size(), 1u);
  o.use_uncertain = false;
  auto gap = AlignToGrid(s, 2, o);
  ASSERT_TRUE(gap.ok());
  EXPECT_EQ(gap->size(), 2u);
}

TEST(TimeGrid, OutOfOrderInputGivesTheSameResultAsSorted) {
  const std::vector<Sample> sorted = Regular(50);
  std::vector<Sample> shuffled = sorted;
  std::mt19937 rng(7);
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  AlignmentSummary sum;
  auto a = AlignToGrid(sorted, 2, Options(3, 1));
  auto b = AlignToGrid(shuffled, 2, Options(3, 1), &sum);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), b->size());
  EXPECT_EQ((*a)[0].start_us, (*b)[0].start_us);
  EXPECT_EQ((*a)[0].values, (*b)[0].values);
  EXPECT_GT(sum.out_of_order, 0);
}

TEST(TimeGrid, DuplicatesFollowThePolicy) {
  std::vector<Sample> s = Regular(3);
  s.push_back({0, 1 * kS, -7.0, Quality::kGood});  // later duplicate of tag 0 at t = 1
  GridOptions o = Options(1, 0);
  AlignmentSummary sum;
  auto replace = AlignToGrid(s, 2, o, &sum);
  ASSERT_TRUE(replace.ok());
  EXPECT_DOUBLE_EQ((*replace)[0].values(1, 0), -7.0);
  EXPECT_EQ(sum.duplicates, 1);
  o.duplicates = DuplicatePolicy::kKeepFirst;
  auto keep = AlignToGrid(s, 2, o);
  ASSERT_TRUE(keep.ok());
  EXPECT_DOUBLE_EQ((*keep)[0].values(1, 0), 1.0);
}

TEST(TimeGrid, GridIsAnchoredAtTheOriginForNegativeTimesToo) {
  std::vector<Sample> s;
  for (int t = -7; t <= 7; ++t) s.push_back({0, t * kS, static_cast<double>(t), Quality::kGood});
  GridOptions o = Options(5, 0);
  o.origin_us = 1 * kS;  // instants … −9, −4, 1, 6, 11 …
  auto r = AlignToGrid(s, 1, o);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ((*r)[0].start_us, -4 * kS);
  EXPECT_EQ((*r)[0].rows(), 3);
  EXPECT_DOUBLE_EQ((*r)[0].values(2, 0), 6.0);
}

TEST(TimeGrid, NonFiniteValuesAreGapsOrRejectedByPolicy) {
  std::vector<Sample> s = Regular(10);
  s[9].value = std::numeric_limits<double>::quiet_NaN();  // tag 1 at t = 4
  AlignmentSummary sum;
  auto gap = AlignToGrid(s, 2, Options(1, 0), &sum);
  ASSERT_TRUE(gap.ok());
  EXPECT_EQ(gap->size(), 2u);
  EXPECT_EQ(sum.non_finite, 1);
  GridOptions o = Options(1, 0);
  o.non_finite = NonFinitePolicy::kReject;
  auto rejected = AlignToGrid(s, 2, o);
  EXPECT_EQ(rejected.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(rejected.status().message().find("samples[9].value"), absl::string_view::npos);
}

TEST(TimeGrid, ShortSegmentsAreDroppedAndCounted) {
  std::vector<Sample> s = Regular(10);
  s[5].quality = Quality::kBad;  // tag 1 at t = 2: segments 0..1 and 3..9
  GridOptions o = Options(1, 0);
  o.min_segment_rows = 3;
  AlignmentSummary sum;
  auto r = AlignToGrid(s, 2, o, &sum);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ((*r)[0].start_us, 3 * kS);
  EXPECT_EQ(sum.short_segments_dropped, 1);
}

TEST(TimeGrid, TagsThatNeverOverlapGiveAnEmptyResult) {
  const std::vector<Sample> s = {{0, 0, 1.0, Quality::kGood}, {1, 100 * kS, 2.0, Quality::kGood}};
  auto r = AlignToGrid(s, 2, Options(1, 5));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->empty());
}

TEST(TimeGrid, BadInputIsInvalidArgumentNamingTheField) {
  const std::vector<Sample> good = Regular(4);
  auto expect_error = [](const absl::StatusOr<std::vector<AlignedSegment>>& r,
                         absl::string_view field) {
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
    EXPECT_NE(r.status().message().find(field), absl::string_view::npos) << r.status();
  };
  expect_error(AlignToGrid({}, 2, Options(1, 0)), "samples");
  expect_error(AlignToGrid(good, 2, Options(0, 0)), "ts_us");
  GridOptions neg = Options(1, 0);
  neg.ts_us = -5;
  expect_error(AlignToGrid(good, 2, neg), "ts_us");
  expect_error(AlignToGrid(good, 2, Options(1, -1)), "max_hold_us");
  expect_error(AlignToGrid(good, 0, Options(1, 0)), "num_tags");
  expect_error(AlignToGrid(good, 1 << 30, Options(1, 0)), "num_tags");
  expect_error(AlignToGrid(good, 1, Options(1, 0)), "samples[1].tag");
  std::vector<Sample> far = good;
  far[2].timestamp_us = std::numeric_limits<int64_t>::max();
  expect_error(AlignToGrid(far, 2, Options(1, 0)), "samples[2].timestamp_us");
  std::vector<Sample> bad_quality = good;
  bad_quality[0].quality = static_cast<Quality>(9);
  expect_error(AlignToGrid(bad_quality, 2, Options(1, 0)), "samples[0].quality");
}

TEST(TimeGrid, NoGoodSampleForATagIsInvalidArgument) {
  std::vector<Sample> s = Regular(4);
  for (Sample& x : s) {
    if (x.tag == 1) x.quality = Quality::kBad;
  }
  auto r = AlignToGrid(s, 2, Options(1, 0));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("tag 1"), absl::string_view::npos);
  // A tag with no sample at all is reported the same way.
  auto missing = AlignToGrid(Regular(4), 3, Options(1, 0));
  EXPECT_NE(missing.status().message().find("tag 2"), absl::string_view::npos);
}

// Tag 1 goes BAD between two grid instants and is GOOD again before the next: the grid only
// looks at its instants, sees a value at every one, and keeps one segment.
TEST(TimeGrid, GapShorterThanAPeriodBetweenInstantsDoesNotSplit) {
  std::vector<Sample> s;
  for (int t = 0; t <= 20; t += 2) s.push_back({0, t * kS, 1.0 * t, Quality::kGood});
  s.push_back({1, 0, 5.0, Quality::kGood});
  s.push_back({1, 9 * kS, 0.0, Quality::kBad});  // gap in (8, 10) seen by no instant
  s.push_back({1, 9 * kS + kS / 2, 6.0, Quality::kGood});
  auto r = AlignToGrid(s, 2, Options(2, 20));  // instants every 2 s
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ((*r)[0].rows(), 15);  // t = 0 … 28: tag 1's last value (9.5 s) is held 20 s
  EXPECT_DOUBLE_EQ((*r)[0].values(4, 1), 5.0);  // t = 8
  EXPECT_DOUBLE_EQ((*r)[0].values(5, 1), 6.0);  // t = 10
}

TEST(TimeGrid, HugeOutputIsResourceExhausted) {
  GridOptions o = Options(1, 0);
  o.max_hold_us = int64_t{1} << 60;  // one sample held for ages at 1 µs
  o.ts_us = 1;
  const std::vector<Sample> s = {{0, 0, 1.0, Quality::kGood}};
  auto r = AlignToGrid(s, 1, o);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kResourceExhausted);
}

}  // namespace
}  // namespace fmpc
