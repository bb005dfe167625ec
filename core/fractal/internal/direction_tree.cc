#include "core/fractal/internal/direction_tree.h"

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

DirectionTree::DirectionTree(std::vector<float> points, int dim)
    : points_(std::move(points)), dim_(dim) {
  tree_ = std::make_unique<Tree>(dim_, *this, nanoflann::KDTreeSingleIndexAdaptorParams(16));
}

void DirectionTree::RadiusQuery(const float* query, float radius_sq,
                                std::vector<uint32_t>* out) const {
  out->clear();
  if (size() == 0) return;
  IndexCollector collector(radius_sq, out);
  tree_->findNeighbors(collector, query, nanoflann::SearchParams(32, 0.0f, false));
}

}  // namespace fmpc::internal
