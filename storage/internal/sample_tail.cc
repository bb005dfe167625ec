#include "storage/internal/sample_tail.h"

#include <algorithm>
#include <limits>
#include <utility>

namespace fmpc::internal {
namespace {

bool Before(const StoredPoint& p, int64_t timestamp_us) { return p.timestamp_us < timestamp_us; }

}  // namespace

SampleTail::SampleTail(int points_per_tag, int max_tags)
    : points_per_tag_(std::max(points_per_tag, 1)), max_tags_(std::max(max_tags, 0)) {}

void SampleTail::Insert(Track& track, const StoredPoint& point, DuplicatePolicy policy) const {
  if (point.timestamp_us < track.complete_from_us) return;  // Older than memory holds.
  std::deque<StoredPoint>& points = track.points;
  if (points.empty() || points.back().timestamp_us < point.timestamp_us) {
    points.push_back(point);  // The usual case: the newest sample so far.
  } else {
    auto it = std::lower_bound(points.begin(), points.end(), point.timestamp_us, Before);
    if (it != points.end() && it->timestamp_us == point.timestamp_us) {
      if (policy == DuplicatePolicy::kReplace) *it = point;
    } else {
      points.insert(it, point);
    }
  }
  while (static_cast<int>(points.size()) > points_per_tag_) {
    // Nothing is stored between the dropped point and the next one.
    track.complete_from_us = points.front().timestamp_us + 1;
    points.pop_front();
  }
}

void SampleTail::Apply(const std::vector<SampleBatch>& committed) {
  absl::MutexLock lock(&mu_);
  if (tracks_.empty()) return;
  for (const SampleBatch& batch : committed) {
    const std::string* tag = nullptr;
    Track* track = nullptr;
    for (const HistorianSample& s : batch.samples) {
      // Batches are sorted by tag: one lookup per run of equal tags.
      if (tag == nullptr || s.tag != *tag) {
        tag = &s.tag;
        auto it = tracks_.find(s.tag);
        track = it == tracks_.end() ? nullptr : &it->second;
      }
      if (track == nullptr) continue;
      const StoredPoint point{s.timestamp_us, s.value, s.quality};
      if (track->loading) {
        track->pending.push_back(Write{point, batch.duplicate_policy});
      } else {
        Insert(*track, point, batch.duplicate_policy);
      }
    }
  }
}

bool SampleTail::BeginLoad(const std::string& tag) {
  absl::MutexLock lock(&mu_);
  if (tracks_.contains(tag) || static_cast<int>(tracks_.size()) >= max_tags_) return false;
  tracks_.emplace(tag, Track{});
  return true;
}

void SampleTail::FinishLoad(const std::string& tag, std::vector<StoredPoint> newest, bool all) {
  absl::MutexLock lock(&mu_);
  auto it = tracks_.find(tag);
  if (it == tracks_.end() || !it->second.loading) return;
  Track& track = it->second;
  track.complete_from_us = all || newest.empty() ? 0 : newest.front().timestamp_us;
  track.points.assign(newest.begin(), newest.end());
  track.loading = false;
  // Commits after BeginLoad, some of which the read may have seen already (harmless: see the
  // header).
  for (const Write& w : track.pending) Insert(track, w.point, w.policy);
  track.pending = {};
}

void SampleTail::AbandonLoad(const std::string& tag) {
  absl::MutexLock lock(&mu_);
  auto it = tracks_.find(tag);
  if (it != tracks_.end() && it->second.loading) tracks_.erase(it);
}

std::optional<TagSeries> SampleTail::Series(const Track& track, const SampleQuery& query,
                                            const std::string& tag) {
  if (track.loading) return std::nullopt;
  const int64_t to_us = query.to_us == 0 ? std::numeric_limits<int64_t>::max() : query.to_us;
  const auto& points = track.points;
  const auto first = std::lower_bound(points.begin(), points.end(), query.from_us, Before);
  const auto last = std::lower_bound(first, points.end(), to_us, Before);
  // The range reaches below what memory is complete for: only a descending read that fills its
  // limit before getting there can be answered.
  const bool range_in_memory = query.from_us >= track.complete_from_us;
  if (query.order == SampleOrder::kAscending && !range_in_memory) return std::nullopt;
  TagSeries series;
  series.tag = tag;
  auto take = [&](const StoredPoint& p) { return AppendQueryPoint(query, p, series); };
  if (query.order == SampleOrder::kAscending) {
    for (auto it = first; it != last && take(*it); ++it) {
    }
    return series;
  }
  for (auto it = last; it != first;) {
    if (!take(*--it)) return series;
  }
  if (!range_in_memory) return std::nullopt;
  return series;
}

std::optional<std::vector<TagSeries>> SampleTail::TryAnswer(const SampleQuery& query) const {
  absl::ReaderMutexLock lock(&mu_);
  if (tracks_.empty()) return std::nullopt;
  std::vector<TagSeries> out;
  out.reserve(query.tags.size());
  for (const std::string& tag : query.tags) {
    auto it = tracks_.find(tag);
    if (it == tracks_.end()) return std::nullopt;
    std::optional<TagSeries> series = Series(it->second, query, tag);
    if (!series.has_value()) return std::nullopt;
    out.push_back(*std::move(series));
  }
  answered_.fetch_add(1, std::memory_order_relaxed);
  return out;
}

int SampleTail::tracked_tags() const {
  absl::ReaderMutexLock lock(&mu_);
  int n = 0;
  for (const auto& [tag, track] : tracks_) n += track.loading ? 0 : 1;
  return n;
}

}  // namespace fmpc::internal
