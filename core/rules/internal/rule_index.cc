#include "core/rules/internal/rule_index.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>
#include <utility>

namespace fmpc::internal {
namespace {

struct FlatPoints {
  const double* data;
  size_t n;
  size_t dim;

  size_t kdtree_get_point_count() const { return n; }
  double kdtree_get_pt(uint32_t i, size_t d) const { return data[dim * i + d]; }
  template <class Box>
  bool kdtree_get_bbox(Box& /*box*/) const {
    return false;
  }
};

// The box-excess metric of the header comment, in nanoflann's metric interface.
struct BoxExcess {
  using ElementType = double;
  using DistanceType = double;

  const FlatPoints& pts;
  const double* r;

  BoxExcess(const FlatPoints& points, const double* support) : pts(points), r(support) {}

  double evalMetric(const double* q, uint32_t j, size_t dim) const {
    const double* p = pts.data + pts.dim * j;
    double e = 0.0;
    for (size_t i = 0; i < dim; ++i) {
      const double x = std::max(0.0, std::abs(q[i] - p[i]) - r[i]);
      e += x * x;
    }
    return e;
  }
  // Lower bound, in dimension i, for every point beyond the cutting plane at b.
  double accum_dist(double a, double b, size_t i) const {
    const double x = std::max(0.0, std::abs(a - b) - r[i]);
    return x * x;
  }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<BoxExcess, FlatPoints, -1, uint32_t>;

double MaxNorm(const double* q, const double* p, size_t dim) {
  double m = 0.0;
  for (size_t i = 0; i < dim; ++i) m = std::max(m, std::abs(q[i] - p[i]));
  return m;
}

bool InsideBox(const double* q, const double* p, const double* hw, size_t dim) {
  for (size_t i = 0; i < dim; ++i) {
    if (!(std::abs(q[i] - p[i]) < hw[i])) return false;
  }
  return true;
}

// nanoflann result set collecting every point with metric value below `radius`; `filter`
// (when set) is the exact box test applied before a point is kept.
class CollectResultSet {
 public:
  CollectResultSet(double radius, std::vector<uint32_t>* out) : radius_(radius), out_(out) {}
  void FilterToBox(const FlatPoints* pts, const double* q, const double* hw) {
    pts_ = pts;
    q_ = q;
    hw_ = hw;
  }
  bool full() const { return true; }
  double worstDist() const { return radius_; }
  size_t size() const { return out_->size(); }
  bool addPoint(double /*dist*/, uint32_t j) {
    if (pts_ == nullptr || InsideBox(q_, pts_->data + pts_->dim * j, hw_, pts_->dim)) {
      out_->push_back(j);
    }
    return true;
  }

 private:
  double radius_;
  std::vector<uint32_t>* out_;
  const FlatPoints* pts_ = nullptr;
  const double* q_ = nullptr;
  const double* hw_ = nullptr;
};

// nanoflann keeps points with metric < radius; this admits the points with metric exactly at
// the bound (and absorbs rounding in the sums): the exact filters decide afterwards.
double Inflate(double r) { return r * (1.0 + 1e-9) + 1e-300; }

}  // namespace

struct RuleIndex::Tree {
  FlatPoints pts;
  KdTree tree;
  Tree(const double* p, size_t n, int dim, const double* support)
      : pts{p, n, static_cast<size_t>(dim)},
        tree(static_cast<size_t>(dim), pts, nanoflann::KDTreeSingleIndexAdaptorParams(16),
             support) {}
};

RuleIndex::RuleIndex(const double* points, size_t n, int dim, std::vector<double> support)
    : points_(points), n_(n), dim_(dim), support_(std::move(support)) {
  assert(n >= 1 && dim >= 1 && support_.size() == static_cast<size_t>(dim));
  tree_ = std::make_unique<Tree>(points, n, dim, support_.data());
  memory_bytes_ = tree_->tree.usedMemory(tree_->tree) + support_.capacity() * sizeof(double);
}

RuleIndex::~RuleIndex() = default;

std::unique_ptr<RuleIndex> RuleIndex::BuildReordered(double* points, size_t n, int dim,
                                                     std::vector<double> support,
                                                     std::vector<uint32_t>* perm) {
  auto index = std::make_unique<RuleIndex>(points, n, dim, std::move(support));
  std::vector<uint32_t>& v_acc = index->tree_->tree.vAcc;
  *perm = v_acc;
  const size_t d = static_cast<size_t>(dim);
  const std::vector<double> old(points, points + n * d);
  for (size_t k = 0; k < n; ++k) {
    std::copy_n(old.data() + d * (*perm)[k], d, points + d * k);
  }
  // The nodes refer to ranges of v_acc, so after moving point v_acc[k] to position k the tree is
  // unchanged once v_acc is the identity.
  for (size_t k = 0; k < n; ++k) v_acc[k] = static_cast<uint32_t>(k);
  return index;
}

void RuleIndex::InBox(const double* query, std::vector<uint32_t>* out) const {
  out->clear();
  CollectResultSet result(Inflate(0.0), out);
  result.FilterToBox(&tree_->pts, query, support_.data());
  tree_->tree.findNeighbors(result, query, nanoflann::SearchParams(32, 0.0f, false));
  std::sort(out->begin(), out->end());
}

void RuleIndex::InBoxLinear(const double* query, std::vector<uint32_t>* out) const {
  out->clear();
  const size_t dim = static_cast<size_t>(dim_);
  for (size_t j = 0; j < n_; ++j) {
    if (InsideBox(query, points_ + dim * j, support_.data(), dim)) {
      out->push_back(static_cast<uint32_t>(j));
    }
  }
}

uint32_t RuleIndex::NearestMaxNorm(const double* query, double* distance) const {
  const size_t dim = static_cast<size_t>(dim_);
  uint32_t first = 0;
  double first_e = 0.0;
  tree_->tree.knnSearch(query, 1, &first, &first_e);
  const double bound = MaxNorm(query, points_ + dim * first, dim);
  double e_bound = 0.0;
  for (size_t i = 0; i < dim; ++i) {
    const double x = std::max(0.0, bound - support_[i]);
    e_bound += x * x;
  }
  std::vector<uint32_t> ball;
  CollectResultSet result(Inflate(e_bound), &ball);
  tree_->tree.findNeighbors(result, query, nanoflann::SearchParams(32, 0.0f, false));
  uint32_t best = first;
  double best_d = bound;
  for (uint32_t j : ball) {
    const double d = MaxNorm(query, points_ + dim * j, dim);
    if (d < best_d || (d == best_d && j < best)) {
      best = j;
      best_d = d;
    }
  }
  *distance = best_d;
  return best;
}

void RuleIndex::NearestInMetric(const double* query, size_t k, std::vector<uint32_t>* out) const {
  k = std::min(k, n_);
  out->assign(k, 0);
  std::vector<double> dist(k);
  const size_t found = tree_->tree.knnSearch(query, k, out->data(), dist.data());
  out->resize(found);
}

uint32_t RuleIndex::NearestMaxNormLinear(const double* query, double* distance) const {
  const size_t dim = static_cast<size_t>(dim_);
  uint32_t best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t j = 0; j < n_; ++j) {
    const double d = MaxNorm(query, points_ + dim * j, dim);
    if (d < best_d) {
      best = static_cast<uint32_t>(j);
      best_d = d;
    }
  }
  *distance = best_d;
  return best;
}

}  // namespace fmpc::internal
