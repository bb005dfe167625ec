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

// Below this many points a group is clustered by a plain scan: building a tree costs more.
constexpr int kTreeThreshold = 48;

struct Absorbed {
  int64_t rule;   // index into R
  double scale;   // M of eq. 10 (1 for quiescent)
};

struct Cluster {
  int64_t representative;  // index into R
  std::vector<Absorbed> absorbed;
};

// Leader clustering of the points `members` (indices into R) in the given order: the first
// unabsorbed point becomes a leader and absorbs every unabsorbed point within the cone / ball.
// `vec(i)` is the compared vector of rule i. In scaled mode points are compared by direction
// (sin θ ≤ ε, optionally both signs); otherwise by plain distance ‖x − x′‖ ≤ radius.
template <typename VecFn>
std::vector<Cluster> LeaderCluster(const std::vector<int64_t>& members, int dim, VecFn vec,
                                   bool scaled, bool both_signs, double epsilon, double radius) {
  const size_t count = members.size();
  std::vector<Cluster> clusters;
  if (count == 0) return clusters;
  // Exact test in double: cos θ ≥ cos_min (scaled) or ‖x − x′‖² ≤ radius² (unscaled).
  const double cos_min = std::sqrt(1.0 - epsilon * epsilon);
  std::vector<double> norms(count);
  for (size_t i = 0; i < count; ++i) norms[i] = vec(members[i]).norm();
  // Points as seen by the tree: unit directions (scaled) or raw vectors. With both signs
  // allowed, directions are folded onto the half-sphere x_0 ≥ 0, so that one query finds both
  // x and −x; only a query within the cone's chord of the fold needs its mirror image too.
  const bool fold = scaled && both_signs;
  std::vector<float> pts(count * static_cast<size_t>(dim));
  std::vector<int8_t> sign(count, 1);
  for (size_t i = 0; i < count; ++i) {
    const auto v = vec(members[i]);
    double inv = scaled ? 1.0 / norms[i] : 1.0;
    if (fold && v[0] < 0.0) {
      inv = -inv;
      sign[i] = -1;
    }
    for (int d = 0; d < dim; ++d) pts[i * static_cast<size_t>(dim) + d] = static_cast<float>(v[d] * inv);
  }
  // The chord of the cone on the unit sphere, inflated for float rounding; hits are re-checked.
  const double chord_sq = scaled ? 2.0 - 2.0 * cos_min : radius * radius;
  const float query_sq = static_cast<float>(chord_sq * 1.0001 + 1e-6);
  std::unique_ptr<internal::DirectionTree> tree;
  if (count >= static_cast<size_t>(kTreeThreshold)) {
    tree = std::make_unique<internal::DirectionTree>(std::move(pts), dim);
  }
  // The points, wherever they live now.
  const float* points = tree ? tree->points() : pts.data();
  std::vector<char> taken(count, 0);
  std::vector<uint32_t> hits;
  std::vector<float> query(static_cast<size_t>(dim));
  // Hits clearly inside the cone (by a margin far above float rounding) are accepted from the
  // float distance, cos θ = 1 − d²/2 on unit vectors, without touching the rules again; only
  // hits near the boundary get the exact double test. Same decisions as testing all in double.
  const double margin = 1e-5;
  auto visit = [&](size_t leader, Cluster* cluster, const float* q, double mirror) {
    if (tree) {
      tree->RadiusQuery(q, query_sq, &hits);
    } else {
      hits.clear();
      for (size_t j = 0; j < count; ++j) {
        float d2 = 0.0f;
        for (int d = 0; d < dim; ++d) {
          const float diff = points[j * static_cast<size_t>(dim) + d] - q[d];
          d2 += diff * diff;
        }
        if (d2 < query_sq) hits.push_back(static_cast<uint32_t>(j));
      }
    }
    const auto xl = vec(members[leader]);
    const double nl2 = norms[leader] * norms[leader];
    for (uint32_t j : hits) {
      if (taken[j]) continue;
      double scale = 1.0;
      if (scaled) {
        const float* pj = &points[static_cast<size_t>(j) * static_cast<size_t>(dim)];
        double d2 = 0.0;
        for (int d = 0; d < dim; ++d) {
          const double diff = static_cast<double>(pj[d]) - static_cast<double>(q[d]);
          d2 += diff * diff;
        }
        if (d2 <= chord_sq - margin) {
          scale = mirror * sign[j] * sign[leader] * (1.0 - 0.5 * d2) * norms[j] / norms[leader];
          taken[j] = 1;
          cluster->absorbed.push_back({members[j], scale});
          continue;
        }
      }
      const auto xj = vec(members[j]);
      if (scaled) {
        const double dot = xj.dot(xl);
        if (std::abs(dot) < cos_min * norms[j] * norms[leader]) continue;
        if (!both_signs && dot <= 0.0) continue;
        scale = dot / nl2;
      } else if ((xj - xl).squaredNorm() > chord_sq) {
        continue;
      }
      taken[j] = 1;
      cluster->absorbed.push_back({members[j], scale});
    }
  };
  for (size_t i = 0; i < count; ++i) {
    if (taken[i]) continue;
    taken[i] = 1;
    Cluster cluster{members[i], {}};
    const float* q = &points[i * static_cast<size_t>(dim)];
    visit(i, &cluster, q, 1.0);
    const double q0 = static_cast<double>(q[0]);
    if (fold && q0 * q0 < 1.0001 * chord_sq + 1e-6) {
      for (int d = 0; d < dim; ++d) query[static_cast<size_t>(d)] = -q[d];
      visit(i, &cluster, query.data(), -1.0);
    }
    clusters.push_back(std::move(cluster));
  }
  return clusters;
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
  if (mode == SimilarityMode::kOutputs && !(control_quantum > 0.0 && std::isfinite(control_quantum))) {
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

absl::StatusOr<FractalRuleSet> ReduceRules(const IncrementalRules& rules,
                                           const FractalOptions& options,
                                           ReductionSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (absl::Status s = CheckRules(rules); !s.ok()) return s;
  const IncrementalLayout& l = rules.layout;
  const bool outputs = options.mode == SimilarityMode::kOutputs;
  const int cmp_dim = outputs ? l.ny + l.h_size() : l.dim();
  const int64_t count = rules.size();

  // Group keys: ordered map, so group indices follow the keys, not the order of R.
  const int key_size = (outputs ? l.c_size() : 0) + (options.context_band > 0.0 ? l.nu : 0);
  std::vector<int64_t> keys(static_cast<size_t>(count) * static_cast<size_t>(key_size));
  for (int64_t r = 0; r < count; ++r) {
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
  std::map<std::vector<int64_t>, int32_t> group_of_key;
  std::vector<int32_t> group(static_cast<size_t>(count), 0);
  if (key_size == 0) group_of_key.emplace(std::vector<int64_t>{}, 0);
  for (int64_t r = 0; key_size > 0 && r < count; ++r) {
    std::vector<int64_t> key(keys.begin() + r * key_size, keys.begin() + (r + 1) * key_size);
    group_of_key.emplace(std::move(key), 0);
  }
  {
    int32_t g = 0;
    for (auto& [key, id] : group_of_key) id = g++;
  }
  for (int64_t r = 0; key_size > 0 && r < count; ++r) {
    std::vector<int64_t> key(keys.begin() + r * key_size, keys.begin() + (r + 1) * key_size);
    group[static_cast<size_t>(r)] = group_of_key[key];
  }
  const int32_t group_count = static_cast<int32_t>(group_of_key.size());

  // Members per group and kind; sorted by decreasing norm, ties lexicographic on X.
  std::vector<double> norm(static_cast<size_t>(count));
  std::vector<char> quiet(static_cast<size_t>(count));
  for (int64_t r = 0; r < count; ++r) {
    norm[static_cast<size_t>(r)] = rules.x.col(r).head(cmp_dim).norm();
    const double hn = rules.x.col(r).segment(l.h_offset(), l.h_size()).norm();
    const double cn = rules.x.col(r).segment(l.c_offset(), l.c_size()).norm();
    quiet[static_cast<size_t>(r)] = hn < options.eta && (outputs || cn < options.eta);
  }
  // Packed sort keys (cache-friendly); X is compared only to break exact norm ties.
  struct SortKey {
    int32_t group;
    int32_t quiet;
    double norm;
    int64_t rule;
  };
  std::vector<SortKey> keyed(static_cast<size_t>(count));
  for (int64_t r = 0; r < count; ++r) {
    const size_t ur = static_cast<size_t>(r);
    keyed[ur] = SortKey{group[ur], quiet[ur], norm[ur], r};
  }
  std::sort(keyed.begin(), keyed.end(), [&](const SortKey& a, const SortKey& b) {
    if (a.group != b.group) return a.group < b.group;
    if (a.quiet != b.quiet) return a.quiet < b.quiet;
    if (a.norm != b.norm) return a.norm > b.norm;
    for (int d = 0; d < l.dim(); ++d) {
      const double xa = rules.x(d, a.rule), xb = rules.x(d, b.rule);
      if (xa != xb) return xa > xb;
    }
    return false;
  });
  std::vector<int64_t> order(static_cast<size_t>(count));
  for (size_t i = 0; i < keyed.size(); ++i) order[i] = keyed[i].rule;
  keyed = {};

  auto vec = [&](int64_t r) { return rules.x.col(r).head(cmp_dim); };
  std::vector<Cluster> clusters;
  std::vector<char> cluster_quiet;
  std::vector<int32_t> cluster_group;
  int64_t quiescent_rules = 0;
  size_t begin = 0;
  while (begin < order.size()) {
    const size_t ub = static_cast<size_t>(order[begin]);
    size_t end = begin;
    std::vector<int64_t> members;
    while (end < order.size() && group[static_cast<size_t>(order[end])] == group[ub] &&
           quiet[static_cast<size_t>(order[end])] == quiet[ub]) {
      members.push_back(order[end]);
      ++end;
    }
    const bool q = quiet[ub] != 0;
    if (q) quiescent_rules += static_cast<int64_t>(members.size());
    std::vector<Cluster> part =
        LeaderCluster(members, cmp_dim, vec, /*scaled=*/!q, !options.positive_scale_only,
                      options.epsilon, options.eta);
    for (Cluster& c : part) {
      clusters.push_back(std::move(c));
      cluster_quiet.push_back(q ? 1 : 0);
      cluster_group.push_back(group[ub]);
    }
    begin = end;
  }

  FractalRuleSet set;
  set.layout = l;
  set.options = options;
  const Eigen::Index s_count = static_cast<Eigen::Index>(clusters.size());
  set.x.resize(l.dim(), s_count);
  set.u_level.resize(l.nu, s_count);
  set.y_level.resize(l.ny, s_count);
  set.count.resize(static_cast<size_t>(s_count));
  set.quiescent = std::vector<uint8_t>(cluster_quiet.begin(), cluster_quiet.end());
  set.group = cluster_group;
  set.group_key_size = key_size;
  set.group_keys.reserve(static_cast<size_t>(group_count) * static_cast<size_t>(key_size));
  for (const auto& [key, id] : group_of_key) {
    set.group_keys.insert(set.group_keys.end(), key.begin(), key.end());
  }
  set.scale_offsets.assign(1, 0);
  int64_t quiescent_reps = 0;
  for (Eigen::Index s = 0; s < s_count; ++s) {
    Cluster& c = clusters[static_cast<size_t>(s)];
    set.x.col(s) = rules.x.col(c.representative);
    set.u_level.col(s) = rules.u_level.col(c.representative);
    set.y_level.col(s) = rules.y_level.col(c.representative);
    set.count[static_cast<size_t>(s)] = 1 + static_cast<int64_t>(c.absorbed.size());
    if (cluster_quiet[static_cast<size_t>(s)]) {
      ++quiescent_reps;
    } else {
      std::vector<double> m;
      m.reserve(c.absorbed.size());
      for (const Absorbed& a : c.absorbed) m.push_back(a.scale);
      std::sort(m.begin(), m.end());
      set.scales.insert(set.scales.end(), m.begin(), m.end());
    }
    set.scale_offsets.push_back(static_cast<int64_t>(set.scales.size()));
  }
  double dimension = std::numeric_limits<double>::quiet_NaN();
  if (!options.keep_scales) {
    dimension = DimensionFromScales(set.scales).dimension;
    set.scales = {};
    std::fill(set.scale_offsets.begin(), set.scale_offsets.end(), 0);
  }
  if (summary != nullptr) {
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
