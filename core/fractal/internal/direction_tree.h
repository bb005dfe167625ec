// A static k-d tree over points stored contiguously (row per point), for the cone queries of τ
// (fractal_reducer.cc). Wraps nanoflann, with the dimension fixed at compile time for the
// common sizes (2 … 16: unrolled distance loops) and dynamic beyond. Float storage keeps the
// tree cache-friendly; callers re-check every hit in double, so the float rounding only needs a
// slightly inflated radius.
#ifndef FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_
#define FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_

#include <cstdint>
#include <memory>
#include <vector>

namespace fmpc::internal {

class DirectionTree {
 public:
  // points: count × dim floats, row-major. The tree takes them over.
  DirectionTree(std::vector<float> points, int dim);
  ~DirectionTree();
  DirectionTree(const DirectionTree&) = delete;
  DirectionTree& operator=(const DirectionTree&) = delete;

  // Sets `out` to the indices of all points within squared Euclidean distance radius_sq of
  // query (dim floats), in no particular order.
  void RadiusQuery(const float* query, float radius_sq, std::vector<uint32_t>* out) const;

  int dim() const { return dim_; }
  size_t size() const { return points_.size() / static_cast<size_t>(dim_); }
  const float* points() const { return points_.data(); }

  // nanoflann dataset interface.
  size_t kdtree_get_point_count() const { return size(); }
  float kdtree_get_pt(size_t idx, size_t d) const {
    return points_[idx * static_cast<size_t>(dim_) + d];
  }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox& /*bb*/) const {
    return false;
  }

  class Index;  // the nanoflann tree behind a dimension-erased interface

 private:
  std::vector<float> points_;
  int dim_;
  std::unique_ptr<Index> index_;
};

}  // namespace fmpc::internal

#endif  // FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_
