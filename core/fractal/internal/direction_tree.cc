#include "core/fractal/internal/direction_tree.h"

#include <utility>

#include <nanoflann.hpp>

namespace fmpc::internal {
namespace {

// Collects indices only: the distances are recomputed in double by the caller.
class IndexCollector {
 public:
  IndexCollector(float radius_sq, std::vector<uint32_t>* out) : radius_sq_(radius_sq), out_(out) {}
  void init() {}
  void clear() { out_->clear(); }
  size_t size() const { return out_->size(); }
  bool full() const { return true; }
  bool addPoint(float dist, uint32_t index) {
    if (dist < radius_sq_) out_->push_back(index);
    return true;
  }
  float worstDist() const { return radius_sq_; }

 private:
  float radius_sq_;
  std::vector<uint32_t>* out_;
};

}  // namespace

class DirectionTree::Index {
 public:
  virtual ~Index() = default;
  virtual void Query(const float* q, float radius_sq, std::vector<uint32_t>* out) const = 0;
};

namespace {

template <int kDim>
class TreeIndex final : public DirectionTree::Index {
 public:
  TreeIndex(const DirectionTree& data, int dim)
      : tree_(dim, data, nanoflann::KDTreeSingleIndexAdaptorParams(64)) {}
  void Query(const float* q, float radius_sq, std::vector<uint32_t>* out) const override {
    IndexCollector collector(radius_sq, out);
    tree_.findNeighbors(collector, q, nanoflann::SearchParams(32, 0.0f, false));
  }

 private:
  nanoflann::KDTreeSingleIndexAdaptor<
      nanoflann::L2_Simple_Adaptor<float, DirectionTree, float, uint32_t>, DirectionTree, kDim,
      uint32_t>
      tree_;
};

template <int kDim>
std::unique_ptr<DirectionTree::Index> MakeIndex(const DirectionTree& data, int dim) {
  if constexpr (kDim > 16) {
    return std::make_unique<TreeIndex<-1>>(data, dim);
  } else {
    if (dim == kDim) return std::make_unique<TreeIndex<kDim>>(data, dim);
    return MakeIndex<kDim + 1>(data, dim);
  }
}

}  // namespace

DirectionTree::DirectionTree(std::vector<float> points, int dim)
    : points_(std::move(points)), dim_(dim) {
  index_ = MakeIndex<1>(*this, dim_);
}

DirectionTree::~DirectionTree() = default;

void DirectionTree::RadiusQuery(const float* query, float radius_sq,
                                std::vector<uint32_t>* out) const {
  out->clear();
  if (size() == 0) return;
  index_->Query(query, radius_sq, out);
}

}  // namespace fmpc::internal
