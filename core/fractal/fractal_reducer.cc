#include "core/fractal/fractal_reducer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/fractal/fractal_dimension.h"
#include "core/fractal/internal/direction_tree.h"

namespace fmpc {
namespace {

// Leaf size of the direction tree: a leaf is a contiguous block scanned linearly.
constexpr int kLeafSize = 32;

// Sort key of a segment's rule at position `pos` of the segment's ascending rule list.
struct SortKey {
  double norm;
  uint32_t pos;
};

// How one segment's rules are compared. In scaled mode points are compared by direction
// (sin θ ≤ ε, optionally both signs); otherwise by plain distance ‖x − x′‖ ≤ radius.
struct Similarity {
  bool scaled;
  bool both_signs;
  // With both signs allowed, directions are folded onto the half-sphere x_0 ≥ 0, so that one
  // query finds both x and −x; only a query within the cone's chord of the fold needs its
  // mirror image too.
  bool fold;
  // Exact test in double: cos θ ≥ cos_min (scaled) or ‖x − x′‖² ≤ radius² (unscaled).
  double cos_min;
  // The chord² of the cone on the unit sphere (scaled) or radius² (unscaled).
  double chord_sq;
  // chord_sq inflated for float rounding, the radius² of the tree queries; hits are re-checked.
  double query_sq;
};

Similarity MakeSimilarity(bool scaled, bool both_signs, double epsilon, double radius) {
  Similarity s;
  s.scaled = scaled;
  s.both_signs = both_signs;
  s.fold = scaled && both_signs;
  s.cos_min = std::sqrt(1.0 - epsilon * epsilon);
  s.chord_sq = scaled ? 2.0 - 2.0 * s.cos_min : radius * radius;
  s.query_sq = static_cast<double>(static_cast<float>(s.chord_sq * 1.0001 + 1e-6));
  return s;
}

// The point of rule `rule` with norm n as the tree sees it, written to out[0 … dim): its unit
// direction (scaled) or its raw vector, folded if so. Returns the fold's sign. A leader's query
// is computed by the same expression, hence bit-identical to its stored point.
template <typename VecFn>
double PointOf(const VecFn& vec, uint32_t rule, double n, const Similarity& sim, size_t dim,
               float* out) {
  const double* v = vec(rule).data();
  double inv = sim.scaled ? 1.0 / n : 1.0;
  double sign = 1.0;
  if (sim.fold && v[0] < 0.0) {
    inv = -inv;
    sign = -1.0;
  }
  for (size_t d = 0; d < dim; ++d) out[d] = static_cast<float>(v[d] * inv);
  return sign;
}

// The tree of one segment's points, gathered in ascending (asc) order so that the gathering
// reads R in one sequential pass. Each point carries sign · norm (the fold's sign, its norm).
template <typename VecFn>
internal::DirectionTree<float> PointTree(size_t count, const uint32_t* asc, const SortKey* keys,
                                         int dim, const VecFn& vec, const Similarity& sim) {
  const size_t udim = static_cast<size_t>(dim);
  std::vector<float> pts;
  pts.reserve(count * udim);
  std::vector<double> signed_norm(count);
  std::vector<float> point(udim);
  // keys are in sorted order; the points are gathered in ascending (asc) order.
  for (size_t i = 0; i < count; ++i) signed_norm[keys[i].pos] = keys[i].norm;
  for (size_t k = 0; k < count; ++k) {
    signed_norm[k] *= PointOf(vec, asc[k], signed_norm[k], sim, udim, point.data());
    pts.insert(pts.end(), point.begin(), point.end());
  }
  return internal::DirectionTree<float>(std::move(pts), dim, kLeafSize, std::move(signed_norm),
                                        /*track_slots=*/false);
}

// The queries of the leaders of one segment against its tree. Absorbed points leave the tree,
// so each is tested again only while it is still free. This is τ's whole cost on 10⁶ rules:
// the leaf visit is the innermost loop.
template <typename VecFn>
class LeaderQueries {
 public:
  // `taken` and `scales` as in LeaderCluster.
  LeaderQueries(const uint32_t* asc, int dim, VecFn vec, const Similarity& sim,
                internal::DirectionTree<float>* tree, uint8_t* taken, std::vector<double>* scales)
      : asc_(asc),
        udim_(static_cast<size_t>(dim)),
        vec_(vec),
        sim_(sim),
        tree_(tree),
        taken_(taken),
        scales_(scales),
        query_(udim_) {}

  // Rule asc[a] with norm `norm` leads a cluster: it leaves the tree with every free point in
  // its cone / ball. Returns the number of rules it absorbed.
  int64_t Lead(uint32_t a, double norm) {
    leader_ = a;
    leader_norm_ = norm;
    leader_sign_ = PointOf(vec_, asc_[a], norm, sim_, udim_, query_.data());
    mirror_ = 1.0;
    found_ = 0;
    auto visit = [this](uint32_t begin, uint32_t end, uint32_t leaf) {
      VisitLeaf(begin, end, leaf);
    };
    tree_->ForEachLeafNear(query_.data(), static_cast<float>(sim_.query_sq), visit);
    const double q0 = static_cast<double>(query_[0]);
    if (sim_.fold && q0 * q0 < 1.0001 * sim_.chord_sq + 1e-6) {
      for (size_t d = 0; d < udim_; ++d) query_[d] = -query_[d];
      mirror_ = -1.0;
      tree_->ForEachLeafNear(query_.data(), static_cast<float>(sim_.query_sq), visit);
    }
    return found_;
  }

 private:
  // Removes from the leaf slots [begin, end) the leader and the points it absorbs.
  void VisitLeaf(uint32_t begin, uint32_t end, uint32_t leaf) {
    const float* q = query_.data();
    const uint32_t live_before = end - begin;
    for (uint32_t slot = begin; slot < end;) {
      const uint32_t j = tree_->id(slot);
      const float* pj = tree_->point(slot);
      double d2 = 0.0;
      for (size_t d = 0; d < udim_; ++d) {
        const double diff = static_cast<double>(pj[d]) - static_cast<double>(q[d]);
        d2 += diff * diff;
      }
      if (j == leader_) {  // the leader itself: leaves the tree, owns its cluster
        tree_->RemoveInLeafDeferred(slot, leaf);
        --end;
        continue;
      }
      double scale = 1.0;
      if (!(d2 < sim_.query_sq) || !Absorbs(slot, j, d2, &scale)) {
        ++slot;
        continue;
      }
      taken_[j] = 1;
      ++found_;
      if (sim_.scaled) scales_->push_back(scale);
      tree_->RemoveInLeafDeferred(slot, leaf);
      --end;
    }
    tree_->PropagateRemovals(leaf, live_before - (end - begin));
  }

  // Whether the leader absorbs the point in `slot` (rule asc[j], float distance² d2 from the
  // query), and its scale M. Hits clearly inside the cone (by a margin far above float
  // rounding) are accepted from the float distance, cos θ = 1 − d²/2 on unit vectors, without
  // touching the rules again; only hits near the boundary get the exact double test. Same
  // decisions as testing all in double.
  bool Absorbs(uint32_t slot, uint32_t j, double d2, double* scale) const {
    constexpr double kMargin = 1e-5;
    const double sn = tree_->payload(slot);
    const double sign_j = sn < 0.0 ? -1.0 : 1.0;
    const double norm_j = sn < 0.0 ? -sn : sn;
    if (sim_.scaled && d2 <= sim_.chord_sq - kMargin) {
      *scale = mirror_ * sign_j * leader_sign_ * (1.0 - 0.5 * d2) * norm_j / leader_norm_;
      return true;
    }
    const auto xj = vec_(asc_[j]);
    const auto xl = vec_(asc_[leader_]);
    if (!sim_.scaled) return !((xj - xl).squaredNorm() > sim_.chord_sq);
    const double dot = xj.dot(xl);
    const bool in =
        !(std::abs(dot) < sim_.cos_min * norm_j * leader_norm_) && (sim_.both_signs || dot > 0.0);
    if (in) *scale = dot / (leader_norm_ * leader_norm_);
    return in;
  }

  const uint32_t* asc_;
  const size_t udim_;
  VecFn vec_;
  const Similarity sim_;
  internal::DirectionTree<float>* tree_;
  uint8_t* taken_;
  std::vector<double>* scales_;
  std::vector<float> query_;
  // The current leader: its position in asc, its norm, its fold's sign, and whether the query
  // is its mirror image (-1).
  uint32_t leader_ = 0;
  double leader_norm_ = 1.0, leader_sign_ = 1.0;
  double mirror_ = 1.0;
  int64_t found_ = 0;
};

// Leader clustering of one segment's `count` rules in their sorted order: the first unabsorbed
// one becomes a leader and absorbs every unabsorbed rule within the cone / ball (Similarity).
// The rules are asc[0 … count) (indices into R, ascending); keys[i] is the i-th in sorted order
// (its norm and its position in asc). `vec(r)` is the compared vector of rule r.
// Appends, per cluster in order: its leader's sorted position to `leaders`, the number of rules
// it absorbed to `absorbed` and (scaled mode only) their scales M to `scales`, in the order
// found. `taken` is scratch of at least `count` zeros (left dirty).
template <typename VecFn>
void LeaderCluster(size_t count, const uint32_t* asc, const SortKey* keys, int dim, VecFn vec,
                   bool scaled, bool both_signs, double epsilon, double radius, uint8_t* taken,
                   std::vector<uint32_t>* leaders, std::vector<int64_t>* absorbed,
                   std::vector<double>* scales) {
  if (count == 0) return;
  const Similarity sim = MakeSimilarity(scaled, both_signs, epsilon, radius);
  internal::DirectionTree<float> tree = PointTree(count, asc, keys, dim, vec, sim);
  LeaderQueries<VecFn> queries(asc, dim, vec, sim, &tree, taken, scales);
  for (size_t i = 0; i < count; ++i) {
    const uint32_t a = keys[i].pos;
    if (taken[a]) continue;
    leaders->push_back(static_cast<uint32_t>(i));
    taken[a] = 1;
    absorbed->push_back(queries.Lead(a, keys[i].norm));
  }
}

absl::Status CheckRules(const IncrementalRules& rules) {
  if (absl::Status s = rules.layout.Validate(); !s.ok()) return s;
  const IncrementalLayout& l = rules.layout;
  if (rules.x.cols() == 0) return absl::InvalidArgumentError("rules: empty");
  if (rules.x.rows() != l.dim()) {
    return absl::InvalidArgumentError(
        absl::StrCat("rules.x: expected ", l.dim(), " rows (layout.dim()), got ", rules.x.rows()));
  }
  if (rules.u_level.rows() != l.nu || rules.u_level.cols() != rules.x.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("rules.u_level: expected ", l.nu, " × ",
                                                   rules.x.cols(), ", got ", rules.u_level.rows(),
                                                   " × ", rules.u_level.cols()));
  }
  if (rules.y_level.rows() != l.ny || rules.y_level.cols() != rules.x.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("rules.y_level: expected ", l.ny, " × ",
                                                   rules.x.cols(), ", got ", rules.y_level.rows(),
                                                   " × ", rules.y_level.cols()));
  }
  if (!rules.x.allFinite() || !rules.u_level.allFinite() || !rules.y_level.allFinite()) {
    return absl::InvalidArgumentError("rules: contain NaN or Inf");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status FractalOptions::Validate() const {
  if (!(epsilon > 0.0 && epsilon < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("epsilon: must be in (0, 1), got ", epsilon));
  }
  if (!(eta >= 0.0) || !std::isfinite(eta)) {
    return absl::InvalidArgumentError(absl::StrCat("eta: must be finite and >= 0, got ", eta));
  }
  if (mode == SimilarityMode::kOutputs &&
      !(control_quantum > 0.0 && std::isfinite(control_quantum))) {
    return absl::InvalidArgumentError(
        absl::StrCat("control_quantum: must be > 0 in outputs mode, got ", control_quantum));
  }
  if (!(context_band >= 0.0) || !std::isfinite(context_band)) {
    return absl::InvalidArgumentError(
        absl::StrCat("context_band: must be finite and >= 0, got ", context_band));
  }
  if (mode != SimilarityMode::kOutputs && mode != SimilarityMode::kJoint) {
    return absl::InvalidArgumentError("mode: must be kOutputs or kJoint");
  }
  return absl::OkStatus();
}

namespace {

// The rules' segments: one group per key (control pattern in outputs mode, input level band
// with a context), split into non-quiescent and quiescent rules; segment 2 · group + quiescent.
struct Segmentation {
  int key_size = 0;
  // Ordered map, so group indices follow the keys, not the order of R.
  std::map<std::vector<int64_t>, int32_t> group_of_key;
  std::vector<uint32_t> segment;  // per rule
};

Segmentation SegmentRules(const IncrementalRules& rules, const FractalOptions& options) {
  const IncrementalLayout& l = rules.layout;
  const bool outputs = options.mode == SimilarityMode::kOutputs;
  const int64_t count = rules.size();
  Segmentation out;
  const int key_size = (outputs ? l.c_size() : 0) + (options.context_band > 0.0 ? l.nu : 0);
  out.key_size = key_size;
  out.segment.resize(static_cast<size_t>(count));
  if (key_size == 0) out.group_of_key.emplace(std::vector<int64_t>{}, 0);
  std::vector<int64_t> keys(static_cast<size_t>(count) * static_cast<size_t>(key_size));
  for (int64_t r = 0; key_size > 0 && r < count; ++r) {
    int64_t* key = keys.data() + r * key_size;
    int at = 0;
    if (outputs) {
      for (int i = 0; i < l.c_size(); ++i) {
        key[at++] = std::llround(rules.x(l.c_offset() + i, r) / options.control_quantum);
      }
    }
    if (options.context_band > 0.0) {
      for (int i = 0; i < l.nu; ++i) {
        key[at++] = static_cast<int64_t>(std::floor(rules.u_level(i, r) / options.context_band));
      }
    }
  }
  for (int64_t r = 0; key_size > 0 && r < count; ++r) {
    std::vector<int64_t> key(keys.begin() + r * key_size, keys.begin() + (r + 1) * key_size);
    out.group_of_key.emplace(std::move(key), 0);
  }
  int32_t g = 0;
  for (auto& [key, id] : out.group_of_key) id = g++;
  for (int64_t r = 0; r < count; ++r) {
    int32_t group = 0;
    if (key_size > 0) {
      std::vector<int64_t> key(keys.begin() + r * key_size, keys.begin() + (r + 1) * key_size);
      group = out.group_of_key[key];
    }
    const double hn = rules.x.col(r).segment(l.h_offset(), l.h_size()).norm();
    const double cn = rules.x.col(r).segment(l.c_offset(), l.c_size()).norm();
    const bool quiet = hn < options.eta && (outputs || cn < options.eta);
    out.segment[static_cast<size_t>(r)] = 2 * static_cast<uint32_t>(group) + (quiet ? 1 : 0);
  }
  return out;
}

// The clusters of every segment in order (group, kind, leader position), their absorbed scales
// concatenated in the same order (sorted per representative if kept).
struct Clusters {
  std::vector<int64_t> representative, represented;
  std::vector<uint8_t> quiet;
  std::vector<int32_t> group;
  std::vector<double> scales;
  std::vector<int64_t> scale_offsets = std::vector<int64_t>(1, 0);
  int64_t quiescent_rules = 0;
};

// Leader clustering of each segment. `segmentation.segment`'s memory (already touched) becomes
// the clustering's `taken` flags.
Clusters ClusterSegments(const IncrementalRules& rules, const FractalOptions& options,
                         Segmentation& segmentation) {
  const IncrementalLayout& l = rules.layout;
  const int cmp_dim = options.mode == SimilarityMode::kOutputs ? l.ny + l.h_size() : l.dim();
  const int64_t count = rules.size();
  std::vector<uint32_t>& seg = segmentation.segment;
  const size_t seg_count = 2 * segmentation.group_of_key.size();
  // Each segment's rules in ascending order (a counting sort by segment): asc.
  std::vector<size_t> seg_begin(seg_count + 1, 0);
  for (int64_t r = 0; r < count; ++r) ++seg_begin[seg[static_cast<size_t>(r)] + 1];
  for (size_t sg = 0; sg < seg_count; ++sg) seg_begin[sg + 1] += seg_begin[sg];
  std::vector<uint32_t> asc(static_cast<size_t>(count));
  {
    std::vector<size_t> next(seg_begin.begin(), seg_begin.end() - 1);
    for (int64_t r = 0; r < count; ++r) {
      asc[next[seg[static_cast<size_t>(r)]]++] = static_cast<uint32_t>(r);
    }
  }
  uint8_t* taken = reinterpret_cast<uint8_t*>(seg.data());
  auto vec = [&](int64_t r) { return rules.x.col(r).head(cmp_dim); };
  Clusters out;
  out.scales.reserve(static_cast<size_t>(count));
  std::vector<SortKey> keyed;
  std::vector<uint32_t> leaders;
  std::vector<int64_t> absorbed;
  for (size_t sg = 0; sg < seg_count; ++sg) {
    const size_t begin = seg_begin[sg], end = seg_begin[sg + 1];
    if (begin == end) continue;
    const size_t n = end - begin;
    const uint32_t* members = asc.data() + begin;
    const bool q = (sg & 1) != 0;
    if (q) out.quiescent_rules += static_cast<int64_t>(n);
    // Sorted by decreasing norm, ties lexicographic on X (decreasing), then by index (exact
    // duplicates: interchangeable, but the choice is fixed).
    keyed.clear();
    keyed.reserve(n);
    for (size_t k = 0; k < n; ++k) {
      keyed.push_back(SortKey{vec(members[k]).norm(), static_cast<uint32_t>(k)});
    }
    std::sort(keyed.begin(), keyed.end(), [&](const SortKey& a, const SortKey& b) {
      if (a.norm != b.norm) return a.norm > b.norm;
      const int64_t ra = members[a.pos], rb = members[b.pos];
      for (int d = 0; d < l.dim(); ++d) {
        const double xa = rules.x(d, ra), xb = rules.x(d, rb);
        if (xa != xb) return xa > xb;
      }
      return a.pos < b.pos;
    });
    std::fill(taken, taken + n, uint8_t{0});
    leaders.clear();
    absorbed.clear();
    const size_t scales_before = out.scales.size();
    LeaderCluster(n, members, keyed.data(), cmp_dim, vec, /*scaled=*/!q,
                  !options.positive_scale_only, options.epsilon, options.eta, taken, &leaders,
                  &absorbed, &out.scales);
    size_t at = scales_before;
    for (size_t c = 0; c < leaders.size(); ++c) {
      out.representative.push_back(members[keyed[leaders[c]].pos]);
      out.represented.push_back(1 + absorbed[c]);
      out.quiet.push_back(q ? 1 : 0);
      out.group.push_back(static_cast<int32_t>(sg / 2));
      if (!q) {
        const auto first = out.scales.begin() + static_cast<std::ptrdiff_t>(at);
        at += static_cast<size_t>(absorbed[c]);
        if (options.keep_scales) {
          std::sort(first, out.scales.begin() + static_cast<std::ptrdiff_t>(at));
        }
      }
      out.scale_offsets.push_back(static_cast<int64_t>(at));
    }
  }
  return out;
}

// S from the clusters: each representative's rule, counts, kinds, groups and scales.
FractalRuleSet AssembleSet(const IncrementalRules& rules, const FractalOptions& options,
                           const Segmentation& segmentation, Clusters clusters) {
  const IncrementalLayout& l = rules.layout;
  FractalRuleSet set;
  set.layout = l;
  set.options = options;
  const Eigen::Index s_count = static_cast<Eigen::Index>(clusters.representative.size());
  set.x.resize(l.dim(), s_count);
  set.u_level.resize(l.nu, s_count);
  set.y_level.resize(l.ny, s_count);
  set.count = std::move(clusters.represented);
  set.quiescent = std::move(clusters.quiet);
  set.group = std::move(clusters.group);
  set.group_key_size = segmentation.key_size;
  set.group_keys.reserve(segmentation.group_of_key.size() *
                         static_cast<size_t>(segmentation.key_size));
  for (const auto& [key, id] : segmentation.group_of_key) {
    set.group_keys.insert(set.group_keys.end(), key.begin(), key.end());
  }
  for (Eigen::Index s = 0; s < s_count; ++s) {
    const int64_t r = clusters.representative[static_cast<size_t>(s)];
    set.x.col(s) = rules.x.col(r);
    set.u_level.col(s) = rules.u_level.col(r);
    set.y_level.col(s) = rules.y_level.col(r);
  }
  set.scales = std::move(clusters.scales);
  set.scale_offsets = std::move(clusters.scale_offsets);
  return set;
}

}  // namespace

absl::StatusOr<FractalRuleSet> ReduceRules(const IncrementalRules& rules,
                                           const FractalOptions& options,
                                           ReductionSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (absl::Status s = CheckRules(rules); !s.ok()) return s;
  Segmentation segmentation = SegmentRules(rules, options);
  Clusters clusters = ClusterSegments(rules, options, segmentation);
  const int64_t quiescent_rules = clusters.quiescent_rules;
  FractalRuleSet set = AssembleSet(rules, options, segmentation, std::move(clusters));
  const int64_t quiescent_reps = std::count(set.quiescent.begin(), set.quiescent.end(), 1);
  double dimension = std::numeric_limits<double>::quiet_NaN();
  if (!options.keep_scales) {
    dimension = DimensionOfScalesInPlace(&set.scales);
    set.scales = {};
    std::fill(set.scale_offsets.begin(), set.scale_offsets.end(), 0);
  }
  if (summary != nullptr) {
    const int64_t count = rules.size();
    const int64_t s_count = set.x.cols();
    const int64_t group_count = static_cast<int64_t>(segmentation.group_of_key.size());
    summary->dimension = dimension;
    summary->rules_in = count;
    summary->representatives = s_count;
    summary->quiescent_rules = quiescent_rules;
    summary->quiescent_representatives = quiescent_reps;
    summary->groups = group_count;
    summary->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    summary->message = absl::StrCat("tau: ", count, " rules -> ", s_count, " representatives (",
                                    quiescent_reps, " quiescent) in ", group_count, " groups");
  }
  return set;
}

}  // namespace fmpc
