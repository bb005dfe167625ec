#include "core/fractal/internal/direction_tree.h"

#include <algorithm>
#include <cassert>
#include <numeric>
#include <utility>

namespace fmpc::internal {

template <typename Real>
DirectionTree<Real>::DirectionTree(std::vector<Real> points, int dim, int leaf_size)
    : dim_(dim), coords_(std::move(points)) {
  assert(dim >= 1 && leaf_size >= 1);
  const size_t count = coords_.size() / static_cast<size_t>(dim);
  ids_.resize(count);
  slots_.resize(count);
  std::iota(ids_.begin(), ids_.end(), 0u);
  if (count == 0) return;
  nodes_.reserve(2 * (count / static_cast<size_t>(leaf_size)) + 3);
  box_.reserve(nodes_.capacity() * 2 * static_cast<size_t>(dim));
  nodes_.push_back(Node{0, static_cast<uint32_t>(count), static_cast<uint32_t>(count), -1, -1});
  box_.resize(2 * static_cast<size_t>(dim));
  Build(0, leaf_size, 0);
  for (uint32_t s = 0; s < count; ++s) slots_[ids_[s]] = s;
}

template <typename Real>
void DirectionTree<Real>::Build(int32_t n, int leaf_size, int depth) {
  const size_t dim = static_cast<size_t>(dim_);
  const uint32_t begin = nodes_[static_cast<size_t>(n)].begin;
  const uint32_t end = nodes_[static_cast<size_t>(n)].end;
  // Exact bounding box (also what the queries prune on).
  {
    Real* lo = &box_[static_cast<size_t>(n) * 2 * dim];
    Real* hi = lo + dim;
    const Real* p = &coords_[static_cast<size_t>(begin) * dim];
    for (size_t d = 0; d < dim; ++d) lo[d] = hi[d] = p[d];
    for (uint32_t s = begin + 1; s < end; ++s) {
      p = &coords_[static_cast<size_t>(s) * dim];
      for (size_t d = 0; d < dim; ++d) {
        lo[d] = std::min(lo[d], p[d]);
        hi[d] = std::max(hi[d], p[d]);
      }
    }
  }
  if (end - begin <= static_cast<uint32_t>(leaf_size) || depth >= kMaxDepth) return;
  const Real* lo = &box_[static_cast<size_t>(n) * 2 * dim];
  const Real* hi = lo + dim;
  size_t axis = 0;
  for (size_t d = 1; d < dim; ++d) {
    if (hi[d] - lo[d] > hi[axis] - lo[axis]) axis = d;
  }
  const Real cut = lo[axis] + (hi[axis] - lo[axis]) / 2;
  // In-place partition of the rows: < cut to the left.
  uint32_t i = begin, j = end;
  while (true) {
    while (i < j && coords_[static_cast<size_t>(i) * dim + axis] < cut) ++i;
    while (i < j && !(coords_[static_cast<size_t>(j - 1) * dim + axis] < cut)) --j;
    if (i >= j) break;
    // Rows and ids only: slots_ is rebuilt once the tree is done.
    {
      Real* pa = &coords_[static_cast<size_t>(i) * dim];
      Real* pb = &coords_[static_cast<size_t>(j - 1) * dim];
      for (size_t d = 0; d < dim; ++d) std::swap(pa[d], pb[d]);
      std::swap(ids_[i], ids_[j - 1]);
    }
    ++i;
    --j;
  }
  const uint32_t mid = i;
  if (mid == begin || mid == end) return;  // all equal up to rounding: keep as a leaf
  const int32_t left = static_cast<int32_t>(nodes_.size());
  nodes_[static_cast<size_t>(n)].left = left;
  nodes_.push_back(Node{begin, mid, mid - begin, -1, n});
  nodes_.push_back(Node{mid, end, end - mid, -1, n});
  box_.resize(nodes_.size() * 2 * dim);
  Build(left, leaf_size, depth + 1);
  Build(left + 1, leaf_size, depth + 1);
}

template class DirectionTree<float>;
template class DirectionTree<double>;

}  // namespace fmpc::internal
