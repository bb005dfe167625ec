#include "core/timeseries/time_grid.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>

#include "absl/strings/str_cat.h"

namespace fmpc {
namespace {

struct Entry {
  int64_t t;
  double value;
  bool usable;
};

// Closed interval of µs during which a tag (or all tags) has a held value.
struct Interval {
  int64_t a;
  int64_t b;
};

// Floor and ceiling division for a possibly negative numerator and a positive divisor.
int64_t FloorDiv(int64_t x, int64_t d) {
  int64_t q = x / d;
  if ((x % d != 0) && (x < 0)) --q;
  return q;
}
int64_t CeilDiv(int64_t x, int64_t d) { return -FloorDiv(-x, d); }

bool InRange(int64_t v) { return v >= -kMaxAbsTimestampUs && v <= kMaxAbsTimestampUs; }

absl::Status CheckSample(const Sample& s, size_t i, int num_tags, const GridOptions& options) {
  if (s.tag < 0 || s.tag >= num_tags) {
    return absl::InvalidArgumentError(
        absl::StrCat("samples[", i, "].tag: must be in [0, ", num_tags, "), got ", s.tag));
  }
  if (!InRange(s.timestamp_us)) {
    return absl::InvalidArgumentError(absl::StrCat("samples[", i,
                                                   "].timestamp_us: must be within ±",
                                                   kMaxAbsTimestampUs, ", got ", s.timestamp_us));
  }
  if (static_cast<uint8_t>(s.quality) > static_cast<uint8_t>(Quality::kBad)) {
    return absl::InvalidArgumentError(
        absl::StrCat("samples[", i, "].quality: must be GOOD, UNCERTAIN or BAD, got ",
                     static_cast<int>(s.quality)));
  }
  if (!std::isfinite(s.value) && options.non_finite == NonFinitePolicy::kReject) {
    return absl::InvalidArgumentError(
        absl::StrCat("samples[", i, "].value: must be finite, got ", s.value));
  }
  return absl::OkStatus();
}

// Validity intervals of one tag, sorted, disjoint and not adjacent.
std::vector<Interval> HoldIntervals(const std::vector<Entry>& e, int64_t max_hold) {
  std::vector<Interval> out;
  for (size_t i = 0; i < e.size(); ++i) {
    if (!e[i].usable) continue;
    int64_t end = e[i].t + max_hold;
    // The next sample (usable or a gap) ends this one's hold.
    if (i + 1 < e.size()) end = std::min(end, e[i + 1].t - 1);
    if (!out.empty() && e[i].t <= out.back().b + 1) {
      out.back().b = std::max(out.back().b, end);
    } else {
      out.push_back({e[i].t, end});
    }
  }
  return out;
}

std::vector<Interval> Intersect(const std::vector<Interval>& x, const std::vector<Interval>& y) {
  std::vector<Interval> out;
  size_t i = 0, j = 0;
  while (i < x.size() && j < y.size()) {
    const int64_t a = std::max(x[i].a, y[j].a);
    const int64_t b = std::min(x[i].b, y[j].b);
    if (a <= b) out.push_back({a, b});
    if (x[i].b < y[j].b) {
      ++i;
    } else {
      ++j;
    }
  }
  return out;
}

// Sorts by (tag, timestamp), applies the duplicate policy and classifies usability.
std::vector<std::vector<Entry>> SortedEntries(std::span<const Sample> samples, int num_tags,
                                              const GridOptions& options,
                                              AlignmentSummary* summary) {
  std::vector<uint32_t> order(samples.size());
  std::iota(order.begin(), order.end(), 0u);
  // Stable, so that among duplicates the input order decides which one wins.
  std::stable_sort(order.begin(), order.end(), [&](uint32_t l, uint32_t r) {
    if (samples[l].tag != samples[r].tag) return samples[l].tag < samples[r].tag;
    return samples[l].timestamp_us < samples[r].timestamp_us;
  });
  std::vector<std::vector<Entry>> per_tag(static_cast<size_t>(num_tags));
  for (size_t k = 0; k < order.size(); ++k) {
    const Sample& s = samples[order[k]];
    std::vector<Entry>& e = per_tag[static_cast<size_t>(s.tag)];
    bool usable =
        s.quality == Quality::kGood || (s.quality == Quality::kUncertain && options.use_uncertain);
    if (!usable) ++summary->bad;
    if (usable && !std::isfinite(s.value)) {
      ++summary->non_finite;
      usable = false;
    }
    const Entry entry{s.timestamp_us, s.value, usable};
    if (!e.empty() && e.back().t == s.timestamp_us) {
      ++summary->duplicates;
      if (options.duplicates == DuplicatePolicy::kReplace) e.back() = entry;
      continue;
    }
    e.push_back(entry);
  }
  return per_tag;
}

}  // namespace

absl::Status GridOptions::Validate() const {
  if (ts_us <= 0 || ts_us > kMaxAbsTimestampUs) {
    return absl::InvalidArgumentError(
        absl::StrCat("ts_us: must be in [1, ", kMaxAbsTimestampUs, "], got ", ts_us));
  }
  if (max_hold_us < 0 || max_hold_us > kMaxAbsTimestampUs) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_hold_us: must be in [0, ", kMaxAbsTimestampUs, "], got ", max_hold_us));
  }
  if (!InRange(origin_us)) {
    return absl::InvalidArgumentError(
        absl::StrCat("origin_us: must be within ±", kMaxAbsTimestampUs, ", got ", origin_us));
  }
  if (min_segment_rows < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_segment_rows: must be ≥ 1, got ", min_segment_rows));
  }
  if (max_rows < 1) {
    return absl::InvalidArgumentError(absl::StrCat("max_rows: must be ≥ 1, got ", max_rows));
  }
  return absl::OkStatus();
}

namespace {

// A maximal run of grid indices [g0, g1] at which every tag holds a value.
struct GridRun {
  int64_t g0;
  int64_t g1;
};

absl::Status CheckCall(std::span<const Sample> samples, int num_tags, const GridOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (num_tags < 1 || num_tags > kMaxGridTags) {
    return absl::InvalidArgumentError(
        absl::StrCat("num_tags: must be in [1, ", kMaxGridTags, "], got ", num_tags));
  }
  if (samples.empty()) return absl::InvalidArgumentError("samples: must not be empty");
  if (samples.size() > UINT32_MAX) {
    return absl::InvalidArgumentError(
        absl::StrCat("samples: at most ", UINT32_MAX, " per call, got ", samples.size()));
  }
  return absl::OkStatus();
}

// Checks every sample and counts those older than the previous sample of their tag.
absl::Status CheckSamples(std::span<const Sample> samples, int num_tags, const GridOptions& options,
                          AlignmentSummary* summary) {
  std::vector<int64_t> last_seen(static_cast<size_t>(num_tags), INT64_MIN);
  for (size_t i = 0; i < samples.size(); ++i) {
    if (absl::Status s = CheckSample(samples[i], i, num_tags, options); !s.ok()) return s;
    int64_t& last = last_seen[static_cast<size_t>(samples[i].tag)];
    if (samples[i].timestamp_us < last) ++summary->out_of_order;
    last = std::max(last, samples[i].timestamp_us);
  }
  return absl::OkStatus();
}

// The intervals during which every tag holds a value.
absl::StatusOr<std::vector<Interval>> CommonIntervals(
    const std::vector<std::vector<Entry>>& per_tag, const GridOptions& options) {
  std::vector<Interval> common;
  for (int tag = 0; tag < static_cast<int>(per_tag.size()); ++tag) {
    std::vector<Interval> iv =
        HoldIntervals(per_tag[static_cast<size_t>(tag)], options.max_hold_us);
    if (iv.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("samples: tag ", tag, " has no usable sample (GOOD",
                       options.use_uncertain ? " or UNCERTAIN" : "", " with a finite value)"));
    }
    common = tag == 0 ? std::move(iv) : Intersect(common, iv);
  }
  return common;
}

// The grid-index runs of the intervals; instants one period apart join even when a sub-period
// gap lies between them, because the grid never looks inside it.
std::vector<GridRun> GridRuns(const std::vector<Interval>& common, const GridOptions& options) {
  std::vector<GridRun> runs;
  for (const Interval& iv : common) {
    const int64_t g0 = CeilDiv(iv.a - options.origin_us, options.ts_us);
    const int64_t g1 = FloorDiv(iv.b - options.origin_us, options.ts_us);
    if (g0 > g1) continue;
    if (!runs.empty() && g0 == runs.back().g1 + 1) {
      runs.back().g1 = g1;
    } else {
      runs.push_back({g0, g1});
    }
  }
  return runs;
}

// The segment of `rows` grid instants from index g0: each tag's last value held. `cursor` is
// each tag's position in its entries, advanced monotonically over the segments in order.
AlignedSegment FillSegment(const std::vector<std::vector<Entry>>& per_tag, int64_t g0, int64_t rows,
                           const GridOptions& options, std::vector<size_t>* cursor) {
  const int num_tags = static_cast<int>(per_tag.size());
  AlignedSegment seg;
  seg.ts_us = options.ts_us;
  seg.start_us = options.origin_us + g0 * options.ts_us;
  seg.values.resize(rows, num_tags);
  for (int tag = 0; tag < num_tags; ++tag) {
    const std::vector<Entry>& e = per_tag[static_cast<size_t>(tag)];
    size_t& p = (*cursor)[static_cast<size_t>(tag)];
    for (int64_t r = 0; r < rows; ++r) {
      const int64_t t = seg.time_us(r);
      while (p + 1 < e.size() && e[p + 1].t <= t) ++p;
      assert(e[p].usable && e[p].t <= t && t - e[p].t <= options.max_hold_us);
      seg.values(r, tag) = e[p].value;
    }
  }
  return seg;
}

// The segments of the runs long enough to keep, within max_rows in total.
absl::StatusOr<std::vector<AlignedSegment>> Segments(const std::vector<GridRun>& runs,
                                                     const std::vector<std::vector<Entry>>& per_tag,
                                                     const GridOptions& options,
                                                     AlignmentSummary* summary) {
  std::vector<AlignedSegment> out;
  int64_t total_rows = 0;
  std::vector<size_t> cursor(per_tag.size(), 0);
  for (const GridRun& run : runs) {
    const int64_t rows = run.g1 - run.g0 + 1;
    if (rows < options.min_segment_rows) {
      ++summary->short_segments_dropped;
      continue;
    }
    total_rows += rows;
    if (total_rows > options.max_rows) {
      return absl::ResourceExhaustedError(
          absl::StrCat("max_rows: the aligned output needs more than ", options.max_rows, " rows"));
    }
    out.push_back(FillSegment(per_tag, run.g0, rows, options, &cursor));
  }
  summary->segments = static_cast<int64_t>(out.size());
  summary->rows = total_rows;
  return out;
}

}  // namespace

absl::StatusOr<std::vector<AlignedSegment>> AlignToGrid(std::span<const Sample> samples,
                                                        int num_tags, const GridOptions& options,
                                                        AlignmentSummary* summary) {
  if (absl::Status s = CheckCall(samples, num_tags, options); !s.ok()) return s;
  AlignmentSummary local;
  AlignmentSummary* sum = summary != nullptr ? summary : &local;
  *sum = AlignmentSummary{};
  sum->samples_in = static_cast<int64_t>(samples.size());
  if (absl::Status s = CheckSamples(samples, num_tags, options, sum); !s.ok()) return s;
  const std::vector<std::vector<Entry>> per_tag = SortedEntries(samples, num_tags, options, sum);
  absl::StatusOr<std::vector<Interval>> common = CommonIntervals(per_tag, options);
  if (!common.ok()) return common.status();
  return Segments(GridRuns(*common, options), per_tag, options, sum);
}

}  // namespace fmpc
