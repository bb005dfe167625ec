// A static k-d tree over points stored contiguously (row per point), for radius queries in
// τ (fractal_reducer.cc) and χ (fractal_predictor.cc). Wraps nanoflann; float storage keeps the
// tree cache-friendly, and callers re-check every hit in double, so the float rounding only
// needs a slightly inflated radius.
#ifndef FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_
#define FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <nanoflann.hpp>

namespace fmpc::internal {

class DirectionTree {
 public:
  // points: count × dim floats, row-major. The tree keeps its own copy.
  DirectionTree(std::vector<float> points, int dim);
  DirectionTree(const DirectionTree&) = delete;
  DirectionTree& operator=(const DirectionTree&) = delete;

  // Appends to `out` the indices of all points within squared Euclidean distance radius_sq of
  // query (dim floats). `out` is cleared first.
  void RadiusQuery(const float* query, float radius_sq, std::vector<uint32_t>* out) const;

  int dim() const { return dim_; }
  size_t size() const { return points_.size() / static_cast<size_t>(dim_); }

  // nanoflann dataset interface.
  size_t kdtree_get_point_count() const { return size(); }
  float kdtree_get_pt(size_t idx, size_t d) const {
    return points_[idx * static_cast<size_t>(dim_) + d];
  }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox& /*bb*/) const {
    return false;
  }

 private:
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<
      nanoflann::L2_Simple_Adaptor<float, DirectionTree, float, uint32_t>, DirectionTree, -1,
      uint32_t>;
  std::vector<float> points_;
  int dim_;
  std::unique_ptr<Tree> tree_;
};

}  // namespace fmpc::internal

#endif  // FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_
