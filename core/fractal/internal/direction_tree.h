// A static k-d tree over points stored contiguously in leaf order, for the cone queries of τ
// (fractal_reducer.cc) and the candidate search of χ (fractal_predictor.cc).
//
// Build: recursive split at the midpoint of the widest side of each node's bounding box (one
// in-place partition pass per level, the points themselves are moved, so a leaf is a contiguous
// block of coordinates); leaves hold at most `leaf_size` points. Queries prune on the exact
// bounding box of each node. Points may be removed (τ's absorbed rules): a removed point is
// swapped to the end of its leaf and never visited again, and a node whose points are all
// removed is pruned.
//
// Real is float (τ: cache-friendly, callers re-check hits in double) or double (χ).
// Thread-safety: const methods may run concurrently; Remove* must not.
#ifndef FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_
#define FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_

#include <cstddef>
#include <cstdint>
#include <vector>

namespace fmpc::internal {

template <typename Real>
class DirectionTree {
 public:
  DirectionTree() = default;
  // points: count × dim, row-major (taken over); point i gets id i. leaf_size >= 1.
  // payload (empty or one value per point, taken over) travels with its point: payload(slot).
  // track_slots = false saves 4 bytes a point (τ's 10⁶-point trees): slot_of is then unusable.
  DirectionTree(std::vector<Real> points, int dim, int leaf_size, std::vector<double> payload = {},
                bool track_slots = true);

  int dim() const { return dim_; }
  size_t size() const { return ids_.size(); }
  // Slot s (tree order) holds point id(s) with coordinates point(s); slot_of(id) inverts it
  // (only if built with track_slots).
  const Real* point(uint32_t slot) const { return &coords_[static_cast<size_t>(slot) * dim_]; }
  uint32_t id(uint32_t slot) const { return ids_[slot]; }
  uint32_t slot_of(uint32_t id) const { return slots_[id]; }
  double payload(uint32_t slot) const { return payload_[slot]; }

  // Calls leaf(begin, end, leaf_index) for every leaf with a live point that may lie within
  // squared distance radius_sq of q: the live slots of that leaf are [begin, end). The caller
  // tests the points itself. The callback may call RemoveInLeaf on that leaf's slots, which
  // reorders only the slots from the removed one on (see RemoveInLeaf).
  template <typename LeafFn>
  void ForEachLeafNear(const Real* q, Real radius_sq, LeafFn&& leaf) const {
    ForEachLeafInSlab(q, radius_sq, dim_, nullptr, nullptr, leaf);
  }
  // The same with the distance taken over the first `near_dims` coordinates only, and the
  // remaining coordinates d restricted to the slab [slab_lo, slab_hi] (indexed d − near_dims;
  // both null: no restriction): leaves whose box misses the slab are skipped.
  template <typename LeafFn>
  void ForEachLeafInSlab(const Real* q, Real radius_sq, int near_dims, const Real* slab_lo,
                         const Real* slab_hi, LeafFn&& leaf) const;
  // Removes live slot `slot` of leaf `leaf_index`: the leaf's last live point moves into `slot`
  // (so a caller scanning the leaf must re-examine `slot`), and ancestors' live counts drop.
  void RemoveInLeaf(uint32_t slot, uint32_t leaf_index);
  // The same, but only the leaf's own live count drops: the caller then calls
  // PropagateRemovals(leaf_index, removed) once for the `removed` points it took from that leaf
  // (before the next query, e.g. at the end of its leaf callback) — one walk up the tree per
  // leaf instead of one per point.
  void RemoveInLeafDeferred(uint32_t slot, uint32_t leaf_index);
  void PropagateRemovals(uint32_t leaf_index, uint32_t removed);
  // Number of live points.
  size_t live() const { return nodes_.empty() ? 0 : nodes_[0].live; }
  // Calls leaf(begin, end) for every leaf's slots (live or not), in slot order.
  template <typename LeafFn>
  void ForEachLeaf(LeafFn&& leaf) const {
    for (const Node& node : nodes_) {
      if (node.left < 0) leaf(node.begin, node.end);
    }
  }

 private:
  static constexpr int kMaxDepth = 120;
  struct Node {
    uint32_t begin, end;  // slots
    uint32_t live;        // live points below
    int32_t left;         // -1 for a leaf; right = left + 1
    int32_t parent;
  };
  void Build(int32_t node, int leaf_size, int depth);
  // Makes the children [begin, mid) and [mid, end) of `node` with the given boxes (lo, hi each;
  // null: computed here) and builds them.
  void Split(int32_t node, uint32_t mid, const Real* left_box, const Real* right_box, int leaf_size,
             int depth);
  void SwapSlots(uint32_t a, uint32_t b);
  Real BoxDistance(int32_t node, const Real* q, int dims) const;
  bool BoxMissesSlab(int32_t node, int near_dims, const Real* slab_lo, const Real* slab_hi) const;

  int dim_ = 0;
  std::vector<Real> coords_;  // size × dim, tree order
  std::vector<uint32_t> ids_;
  std::vector<uint32_t> slots_;  // empty unless track_slots
  std::vector<double> payload_;
  std::vector<Node> nodes_;
  std::vector<Real> box_;  // per node: lo[dim], hi[dim]
};

template <typename Real>
inline Real DirectionTree<Real>::BoxDistance(int32_t node, const Real* q, int dims) const {
  const Real* lo = &box_[static_cast<size_t>(node) * 2 * static_cast<size_t>(dim_)];
  const Real* hi = lo + dim_;
  Real d2 = 0;
  for (int d = 0; d < dims; ++d) {
    // At most one of the two is positive; branch-free.
    const Real below = lo[d] - q[d] > 0 ? lo[d] - q[d] : 0;
    const Real above = q[d] - hi[d] > 0 ? q[d] - hi[d] : 0;
    const Real e = below + above;
    d2 += e * e;
  }
  return d2;
}

template <typename Real>
inline bool DirectionTree<Real>::BoxMissesSlab(int32_t node, int near_dims, const Real* slab_lo,
                                               const Real* slab_hi) const {
  const Real* lo = &box_[static_cast<size_t>(node) * 2 * static_cast<size_t>(dim_)];
  const Real* hi = lo + dim_;
  bool miss = false;
  for (int d = near_dims; d < dim_; ++d) {
    miss = miss || hi[d] < slab_lo[d - near_dims] || lo[d] > slab_hi[d - near_dims];
  }
  return miss;
}

template <typename Real>
template <typename LeafFn>
void DirectionTree<Real>::ForEachLeafInSlab(const Real* q, Real radius_sq, int near_dims,
                                            const Real* slab_lo, const Real* slab_hi,
                                            LeafFn&& leaf) const {
  if (nodes_.empty()) return;
  // Explicit stack: the build caps the depth at kMaxDepth.
  int32_t stack[kMaxDepth + 2];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const int32_t n = stack[--top];
    const Node& node = nodes_[static_cast<size_t>(n)];
    if (node.live == 0 || BoxDistance(n, q, near_dims) > radius_sq) continue;
    if (slab_lo != nullptr && BoxMissesSlab(n, near_dims, slab_lo, slab_hi)) continue;
    if (node.left < 0) {
      leaf(node.begin, node.begin + node.live, static_cast<uint32_t>(n));
      continue;
    }
    stack[top++] = node.left + 1;
    stack[top++] = node.left;
  }
}

template <typename Real>
inline void DirectionTree<Real>::RemoveInLeaf(uint32_t slot, uint32_t leaf_index) {
  Node& leaf = nodes_[leaf_index];
  const uint32_t last = leaf.begin + leaf.live - 1;
  if (slot != last) SwapSlots(slot, last);
  for (int32_t n = static_cast<int32_t>(leaf_index); n >= 0;
       n = nodes_[static_cast<size_t>(n)].parent) {
    --nodes_[static_cast<size_t>(n)].live;
  }
}

template <typename Real>
inline void DirectionTree<Real>::RemoveInLeafDeferred(uint32_t slot, uint32_t leaf_index) {
  Node& leaf = nodes_[leaf_index];
  const uint32_t last = leaf.begin + leaf.live - 1;
  if (slot != last) SwapSlots(slot, last);
  --leaf.live;
}

template <typename Real>
inline void DirectionTree<Real>::PropagateRemovals(uint32_t leaf_index, uint32_t removed) {
  if (removed == 0) return;
  for (int32_t n = nodes_[leaf_index].parent; n >= 0; n = nodes_[static_cast<size_t>(n)].parent) {
    nodes_[static_cast<size_t>(n)].live -= removed;
  }
}

template <typename Real>
inline void DirectionTree<Real>::SwapSlots(uint32_t a, uint32_t b) {
  Real* pa = &coords_[static_cast<size_t>(a) * dim_];
  Real* pb = &coords_[static_cast<size_t>(b) * dim_];
  for (int d = 0; d < dim_; ++d) {
    const Real t = pa[d];
    pa[d] = pb[d];
    pb[d] = t;
  }
  const uint32_t ia = ids_[a], ib = ids_[b];
  ids_[a] = ib;
  ids_[b] = ia;
  if (!payload_.empty()) {
    const double t = payload_[a];
    payload_[a] = payload_[b];
    payload_[b] = t;
  }
  if (!slots_.empty()) {
    slots_[ib] = a;
    slots_[ia] = b;
  }
}

extern template class DirectionTree<float>;
extern template class DirectionTree<double>;

}  // namespace fmpc::internal

#endif  // FMPC_CORE_FRACTAL_INTERNAL_DIRECTION_TREE_H_
