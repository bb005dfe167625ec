#include "core/rules/internal/rule_index.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>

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

using L2 = nanoflann::L2_Simple_Adaptor<double, FlatPoints, double, uint32_t>;
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<L2, FlatPoints, -1, uint32_t>;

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

// nanoflann result set that keeps only the points inside the box: no (index, distance) pairs
// are stored for the ball's corners.
class BoxResultSet {
 public:
  BoxResultSet(double radius_sq, const FlatPoints& pts, const double* q, const double* hw,
               std::vector<uint32_t>* out)
      : radius_sq_(radius_sq), pts_(pts), q_(q), hw_(hw), out_(out) {}
  bool full() const { return true; }
  double worstDist() const { return radius_sq_; }
  size_t size() const { return out_->size(); }
  bool addPoint(double /*dist*/, uint32_t j) {
    if (InsideBox(q_, pts_.data + pts_.dim * j, hw_, pts_.dim)) out_->push_back(j);
    return true;
  }

 private:
  double radius_sq_;
  const FlatPoints& pts_;
  const double* q_;
  const double* hw_;
  std::vector<uint32_t>* out_;
};

// Collects every point within an L2 ball (distances not needed).
class BallResultSet {
 public:
  BallResultSet(double radius_sq, std::vector<uint32_t>* out) : radius_sq_(radius_sq), out_(out) {}
  bool full() const { return true; }
  double worstDist() const { return radius_sq_; }
  size_t size() const { return out_->size(); }
  bool addPoint(double /*dist*/, uint32_t j) {
    out_->push_back(j);
    return true;
  }

 private:
  double radius_sq_;
  std::vector<uint32_t>* out_;
};

// Slack so that rounding in the L2 sum never drops a point that the exact filter would keep.
double Inflate(double r_sq) { return r_sq * (1.0 + 1e-9) + std::numeric_limits<double>::min(); }

}  // namespace

struct RuleIndex::Tree {
  FlatPoints pts;
  KdTree tree;
  Tree(const double* p, size_t n, int dim)
      : pts{p, n, static_cast<size_t>(dim)},
        tree(static_cast<size_t>(dim), pts, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
};

RuleIndex::RuleIndex(const double* points, size_t n, int dim) : points_(points), n_(n), dim_(dim) {
  assert(n >= 1 && dim >= 1);
  tree_ = std::make_unique<Tree>(points, n, dim);
  memory_bytes_ = tree_->tree.usedMemory(tree_->tree);
}

RuleIndex::~RuleIndex() = default;

void RuleIndex::InBox(const double* query, const double* half_width,
                      std::vector<uint32_t>* out) const {
  out->clear();
  double r_sq = 0.0;
  for (int i = 0; i < dim_; ++i) r_sq += half_width[i] * half_width[i];
  BoxResultSet result(Inflate(r_sq), tree_->pts, query, half_width, out);
  tree_->tree.findNeighbors(result, query, nanoflann::SearchParams(32, 0.0f, false));
  std::sort(out->begin(), out->end());
}

void RuleIndex::InBoxLinear(const double* query, const double* half_width,
                            std::vector<uint32_t>* out) const {
  out->clear();
  const size_t dim = static_cast<size_t>(dim_);
  for (size_t j = 0; j < n_; ++j) {
    if (InsideBox(query, points_ + dim * j, half_width, dim))
      out->push_back(static_cast<uint32_t>(j));
  }
}

uint32_t RuleIndex::NearestMaxNorm(const double* query, double* distance) const {
  const size_t dim = static_cast<size_t>(dim_);
  uint32_t l2_best = 0;
  double l2_sq = 0.0;
  tree_->tree.knnSearch(query, 1, &l2_best, &l2_sq);
  const double bound = MaxNorm(query, points_ + dim * l2_best, dim);
  std::vector<uint32_t> ball;
  BallResultSet result(Inflate(static_cast<double>(dim) * bound * bound), &ball);
  tree_->tree.findNeighbors(result, query, nanoflann::SearchParams(32, 0.0f, false));
  uint32_t best = l2_best;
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

void RuleIndex::NearestL2(const double* query, size_t k, std::vector<uint32_t>* out) const {
  k = std::min(k, n_);
  out->assign(k, 0);
  std::vector<double> d_sq(k);
  const size_t found = tree_->tree.knnSearch(query, k, out->data(), d_sq.data());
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
