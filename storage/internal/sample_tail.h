// SampleTail: the newest samples of the tags that are read, kept in memory, so that the
// latest-window reads behind every Predict and OptimizeMove are answered without a read
// transaction on the file.
//
// The tail is a cache of the file, never a second source of truth:
// - a tag is tracked from its first query on: BeginLoad marks it, the caller reads its newest
//   points from the file in a read transaction started after BeginLoad, FinishLoad installs them;
// - every committed Ingest is applied after its COMMIT and before it is acknowledged, in commit
//   order (Apply, writer thread). Commits that arrive while a tag loads are kept and replayed on
//   the loaded points; replaying a commit the file read already saw changes nothing, because
//   "replace" and "keep first" give the same state when applied again;
// - each tracked tag knows `complete_from_us`: every stored sample at or after it is in memory.
//   TryAnswer answers only a query whose result lies wholly in that part, else the file does.
// So an acknowledged sample is seen by the next read on any thread, as with the file alone.
//
// Thread-safety: every method may be called from any thread; Apply must be called in commit
// order (the store's single writer thread does).
#ifndef FMPC_STORAGE_INTERNAL_SAMPLE_TAIL_H_
#define FMPC_STORAGE_INTERNAL_SAMPLE_TAIL_H_

#include <atomic>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"
#include "storage/sample_store.h"

namespace fmpc::internal {

class SampleTail {
 public:
  // Keeps at most `points_per_tag` points (>= 1) of at most `max_tags` tags (>= 0).
  SampleTail(int points_per_tag, int max_tags);

  int points_per_tag() const { return points_per_tag_; }

  // After COMMIT, in commit order: the valid samples of one Ingest, each batch sorted by tag
  // (PrepareBatches' output).
  void Apply(const std::vector<SampleBatch>& committed);

  // True when the caller should load `tag` now: it is neither tracked nor loading and there is
  // room. The caller then reads the tag's newest points_per_tag() points from the file and calls
  // FinishLoad, or AbandonLoad if the read failed.
  bool BeginLoad(const std::string& tag);
  // `newest` ascending; `all` when they are every point the tag has.
  void FinishLoad(const std::string& tag, std::vector<StoredPoint> newest, bool all);
  void AbandonLoad(const std::string& tag);

  // The answer the file would give, when memory holds all of it; nullopt otherwise. The query
  // must be valid (ValidateQuery).
  std::optional<std::vector<TagSeries>> TryAnswer(const SampleQuery& query) const;

  // Tags tracked (loaded), and queries answered from memory so far.
  int tracked_tags() const;
  int64_t answered() const { return answered_.load(std::memory_order_relaxed); }

 private:
  struct Write {
    StoredPoint point;
    DuplicatePolicy policy;
  };
  struct Track {
    bool loading = true;
    std::vector<Write> pending;      // Commits seen while loading, replayed by FinishLoad.
    std::deque<StoredPoint> points;  // Ascending timestamps.
    int64_t complete_from_us = 0;    // Every stored sample with timestamp >= this is in points.
  };

  void Insert(Track& track, const StoredPoint& point, DuplicatePolicy policy) const;
  static std::optional<TagSeries> Series(const Track& track, const SampleQuery& query,
                                         const std::string& tag);

  const int points_per_tag_;
  const int max_tags_;
  mutable std::atomic<int64_t> answered_{0};
  mutable absl::Mutex mu_;
  absl::flat_hash_map<std::string, Track> tracks_ ABSL_GUARDED_BY(mu_);
};

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_INTERNAL_SAMPLE_TAIL_H_
