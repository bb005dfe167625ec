#include "core/fractal/internal/direction_tree.h"

#include <algorithm>
#include <cassert>
#include <cstring>
#include <limits>
#include <numeric>
#include <type_traits>
#include <utility>

#include "core/fractal/internal/float4.h"

namespace fmpc::internal {
namespace {

// lo, hi (box[0, dim), box[dim, 2 dim)) of `count` rows; the dimension fixed at compile time
// for the common sizes, so that the running box stays in registers.
template <int kDim, typename Real>
void BoxFixed(const Real* p, uint32_t count, Real* box) {
  Real lo[kDim], hi[kDim];
  for (int d = 0; d < kDim; ++d) lo[d] = hi[d] = p[d];
  for (uint32_t s = 1; s < count; ++s) {
    const Real* r = p + static_cast<size_t>(s) * kDim;
    for (int d = 0; d < kDim; ++d) {
      lo[d] = r[d] < lo[d] ? r[d] : lo[d];
      hi[d] = r[d] > hi[d] ? r[d] : hi[d];
    }
  }
  for (int d = 0; d < kDim; ++d) {
    box[d] = lo[d];
    box[kDim + d] = hi[d];
  }
}

template <typename Real>
void BoundingBox(const Real* p, uint32_t count, int dim, Real* box) {
  switch (dim) {
    case 1:
      return BoxFixed<1>(p, count, box);
    case 2:
      return BoxFixed<2>(p, count, box);
    case 3:
      return BoxFixed<3>(p, count, box);
    case 4:
      return BoxFixed<4>(p, count, box);
    case 5:
      return BoxFixed<5>(p, count, box);
    case 6:
      return BoxFixed<6>(p, count, box);
    case 7:
      return BoxFixed<7>(p, count, box);
    case 8:
      return BoxFixed<8>(p, count, box);
    default:
      break;
  }
  const size_t udim = static_cast<size_t>(dim);
  Real* lo = box;
  Real* hi = box + dim;
  for (size_t d = 0; d < udim; ++d) lo[d] = hi[d] = p[d];
  for (uint32_t s = 1; s < count; ++s) {
    const Real* r = p + static_cast<size_t>(s) * udim;
    for (size_t d = 0; d < udim; ++d) {
      lo[d] = std::min(lo[d], r[d]);
      hi[d] = std::max(hi[d], r[d]);
    }
  }
}

// The partition pass of Build for float rows of 4 ≤ dim ≤ 8 coordinates: rows [begin, end)
// with row[axis] < cut move to the front (Hoare; the same moves as the generic loop), and the
// exact boxes of both sides are accumulated on the way, in registers: a row is two overlapping
// four-float loads, [0, 4) and [dim − 4, dim). Returns the first row of the right side; writes
// lo[dim], hi[dim] of each side to left_box / right_box.
uint32_t PartitionFloatRows(float* coords, uint32_t* ids, double* payload, int dim, uint32_t begin,
                            uint32_t end, size_t axis, float cut, float* left_box,
                            float* right_box) {
  const size_t udim = static_cast<size_t>(dim);
  const size_t tail = udim - 4;
  const float inf = std::numeric_limits<float>::infinity();
  const Float4 pos_inf = {inf, inf, inf, inf};
  const Float4 neg_inf = -pos_inf;
  Float4 l_lo_a = pos_inf, l_lo_b = pos_inf, l_hi_a = neg_inf, l_hi_b = neg_inf;
  Float4 r_lo_a = pos_inf, r_lo_b = pos_inf, r_hi_a = neg_inf, r_hi_b = neg_inf;
  auto row = [&](uint32_t s) { return coords + static_cast<size_t>(s) * udim; };
  auto add_left = [&](Float4 a, Float4 b) {
    l_lo_a = Min4(l_lo_a, a);
    l_hi_a = Max4(l_hi_a, a);
    l_lo_b = Min4(l_lo_b, b);
    l_hi_b = Max4(l_hi_b, b);
  };
  auto add_right = [&](Float4 a, Float4 b) {
    r_lo_a = Min4(r_lo_a, a);
    r_hi_a = Max4(r_hi_a, a);
    r_lo_b = Min4(r_lo_b, b);
    r_hi_b = Max4(r_hi_b, b);
  };
  uint32_t i = begin, j = end;
  while (true) {
    while (i < j && row(i)[axis] < cut) {
      add_left(Load4(row(i)), Load4(row(i) + tail));
      ++i;
    }
    while (i < j && !(row(j - 1)[axis] < cut)) {
      add_right(Load4(row(j - 1)), Load4(row(j - 1) + tail));
      --j;
    }
    if (i >= j) break;
    float* pa = row(i);
    float* pb = row(j - 1);
    const Float4 a0 = Load4(pa), a1 = Load4(pa + tail);
    const Float4 b0 = Load4(pb), b1 = Load4(pb + tail);
    // Overlapping stores write equal values to the shared coordinates.
    Store4(pa, b0);
    Store4(pa + tail, b1);
    Store4(pb, a0);
    Store4(pb + tail, a1);
    std::swap(ids[i], ids[j - 1]);
    if (payload != nullptr) std::swap(payload[i], payload[j - 1]);
    add_left(b0, b1);
    add_right(a0, a1);
    ++i;
    --j;
  }
  auto store_box = [&](Float4 lo_a, Float4 lo_b, Float4 hi_a, Float4 hi_b, float* box) {
    float lo[8], hi[8];
    Store4(lo, lo_a);
    Store4(lo + tail, lo_b);
    Store4(hi, hi_a);
    Store4(hi + tail, hi_b);
    std::copy(lo, lo + udim, box);
    std::copy(hi, hi + udim, box + udim);
  };
  store_box(l_lo_a, l_lo_b, l_hi_a, l_hi_b, left_box);
  store_box(r_lo_a, r_lo_b, r_hi_a, r_hi_b, right_box);
  return i;
}

}  // namespace

template <typename Real>
DirectionTree<Real>::DirectionTree(std::vector<Real> points, int dim, int leaf_size,
                                   std::vector<double> payload, bool track_slots)
    : dim_(dim), coords_(std::move(points)), payload_(std::move(payload)) {
  assert(dim >= 1 && leaf_size >= 1);
  const size_t count = coords_.size() / static_cast<size_t>(dim);
  ids_.resize(count);
  std::iota(ids_.begin(), ids_.end(), 0u);
  if (count == 0) return;
  nodes_.reserve(2 * (count / static_cast<size_t>(leaf_size)) + 3);
  box_.reserve(nodes_.capacity() * 2 * static_cast<size_t>(dim));
  nodes_.push_back(Node{0, static_cast<uint32_t>(count), static_cast<uint32_t>(count), -1, -1});
  box_.resize(2 * static_cast<size_t>(dim));
  BoundingBox(coords_.data(), static_cast<uint32_t>(count), dim_, box_.data());
  Build(0, leaf_size, 0);
  if (track_slots) {
    slots_.resize(count);
    for (uint32_t s = 0; s < count; ++s) slots_[ids_[s]] = s;
  }
}

template <typename Real>
void DirectionTree<Real>::Build(int32_t n, int leaf_size, int depth) {
  // The node's exact bounding box is already in box_ (the root's from the constructor, the
  // others from their parent's partition pass); the queries prune on it.
  const size_t dim = static_cast<size_t>(dim_);
  const uint32_t begin = nodes_[static_cast<size_t>(n)].begin;
  const uint32_t end = nodes_[static_cast<size_t>(n)].end;
  if (end - begin <= static_cast<uint32_t>(leaf_size) || depth >= kMaxDepth) return;
  const Real* lo = &box_[static_cast<size_t>(n) * 2 * dim];
  const Real* hi = lo + dim;
  size_t axis = 0;
  for (size_t d = 1; d < dim; ++d) {
    if (hi[d] - lo[d] > hi[axis] - lo[axis]) axis = d;
  }
  const Real cut = lo[axis] + (hi[axis] - lo[axis]) / 2;
  if constexpr (std::is_same_v<Real, float>) {
    if (dim >= 4 && dim <= 8) {
      float lb[16], rb[16];
      const uint32_t mid = PartitionFloatRows(coords_.data(), ids_.data(),
                                              payload_.empty() ? nullptr : payload_.data(), dim_,
                                              begin, end, axis, cut, lb, rb);
      if (mid == begin || mid == end) return;  // all equal up to rounding: keep as a leaf
      Split(n, mid, lb, rb, leaf_size, depth);
      return;
    }
  }
  // In-place partition of the rows (< cut to the left) that also accumulates both children's
  // boxes, so that each level costs one pass over the points.
  constexpr size_t kFused = 16;
  const bool fused = dim <= kFused;
  Real lb[2 * kFused], rb[2 * kFused];
  if (fused) {
    for (size_t d = 0; d < dim; ++d) {
      lb[d] = rb[d] = std::numeric_limits<Real>::infinity();
      lb[dim + d] = rb[dim + d] = -std::numeric_limits<Real>::infinity();
    }
  }
  auto add = [dim](Real* b, const Real* r) {
    for (size_t d = 0; d < dim; ++d) {
      b[d] = r[d] < b[d] ? r[d] : b[d];
      b[dim + d] = r[d] > b[dim + d] ? r[d] : b[dim + d];
    }
  };
  auto row = [&](uint32_t s) { return &coords_[static_cast<size_t>(s) * dim]; };
  uint32_t i = begin, j = end;
  while (true) {
    while (i < j && row(i)[axis] < cut) {
      if (fused) add(lb, row(i));
      ++i;
    }
    while (i < j && !(row(j - 1)[axis] < cut)) {
      if (fused) add(rb, row(j - 1));
      --j;
    }
    if (i >= j) break;
    // Rows and ids only: slots_ is rebuilt once the tree is done.
    Real* pa = row(i);
    Real* pb = row(j - 1);
    for (size_t d = 0; d < dim; ++d) std::swap(pa[d], pb[d]);
    std::swap(ids_[i], ids_[j - 1]);
    if (!payload_.empty()) std::swap(payload_[i], payload_[j - 1]);
    if (fused) {
      add(lb, pa);
      add(rb, pb);
    }
    ++i;
    --j;
  }
  const uint32_t mid = i;
  if (mid == begin || mid == end) return;  // all equal up to rounding: keep as a leaf
  Split(n, mid, fused ? lb : nullptr, fused ? rb : nullptr, leaf_size, depth);
}

template <typename Real>
void DirectionTree<Real>::Split(int32_t n, uint32_t mid, const Real* left_box,
                                const Real* right_box, int leaf_size, int depth) {
  const size_t dim = static_cast<size_t>(dim_);
  const uint32_t begin = nodes_[static_cast<size_t>(n)].begin;
  const uint32_t end = nodes_[static_cast<size_t>(n)].end;
  const int32_t left = static_cast<int32_t>(nodes_.size());
  nodes_[static_cast<size_t>(n)].left = left;
  nodes_.push_back(Node{begin, mid, mid - begin, -1, n});
  nodes_.push_back(Node{mid, end, end - mid, -1, n});
  box_.resize(nodes_.size() * 2 * dim);
  Real* lbox = &box_[static_cast<size_t>(left) * 2 * dim];
  Real* rbox = lbox + 2 * dim;
  if (left_box != nullptr) {
    std::copy(left_box, left_box + 2 * dim, lbox);
    std::copy(right_box, right_box + 2 * dim, rbox);
  } else {
    const Real* rows = coords_.data();
    BoundingBox(rows + static_cast<size_t>(begin) * dim, mid - begin, dim_, lbox);
    BoundingBox(rows + static_cast<size_t>(mid) * dim, end - mid, dim_, rbox);
  }
  Build(left, leaf_size, depth + 1);
  Build(left + 1, leaf_size, depth + 1);
}

template class DirectionTree<float>;
template class DirectionTree<double>;

}  // namespace fmpc::internal
