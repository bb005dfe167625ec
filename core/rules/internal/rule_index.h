// A nanoflann k-d tree over rule antecedents for the two searches fuzzy prediction needs:
// the rules inside a query's support box (every rule that can fire, eq. 8) and the nearest rule
// in the max-norm (the extrapolation fallback).
//
// The tree's metric is the "box excess" e(q, p) = Σ_i max(0, |q_i − p_i| − r_i)², the squared L2
// distance from p to the box of half-widths r around q (r = the support α + β, fixed at
// construction). Per-dimension terms are exact lower bounds over a cell, so nanoflann prunes
// with the box itself rather than with a ball around it (a ball circumscribing the box in 8
// dimensions holds orders of magnitude more rules along a plant trajectory). The rules in the
// box are the points with e = 0, confirmed by an exact |q_i − p_i| < r_i filter. The max-norm
// nearest: take the e-nearest point, its max-norm distance D; every point within max-norm D has
// e ≤ Σ_i max(0, D − r_i)², so one radius search and a max-norm minimum over it are exact. With
// r = 0 the metric is plain squared L2.
//
// The points are a row-major [n × dim] array the caller owns; it must outlive the index and not
// move. Linear-scan versions give the baseline the benchmark compares against.
//
// Thread-safety: const methods may run concurrently.
#ifndef FMPC_CORE_RULES_INTERNAL_RULE_INDEX_H_
#define FMPC_CORE_RULES_INTERNAL_RULE_INDEX_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace fmpc::internal {

class RuleIndex {
 public:
  // Builds the tree over points[0 .. n·dim) with support half-widths r (dim values ≥ 0).
  // n ≥ 1, dim ≥ 1 (asserted).
  RuleIndex(const double* points, size_t n, int dim, std::vector<double> support);
  ~RuleIndex();

  // Builds as above, then permutes points[] in place into the tree's leaf order, so that the
  // points of one leaf are adjacent in memory (a search then reads a few contiguous runs instead
  // of scattered cache lines). New position k holds the old point (*perm)[k]; the caller applies
  // the same permutation to whatever it stores per point. Rebuilding an index over points in
  // this order reproduces the same tree with the identity permutation.
  static std::unique_ptr<RuleIndex> BuildReordered(double* points, size_t n, int dim,
                                                   std::vector<double> support,
                                                   std::vector<uint32_t>* perm);
  RuleIndex(const RuleIndex&) = delete;
  RuleIndex& operator=(const RuleIndex&) = delete;

  // Indices j (ascending) with |query_i − p_{j,i}| < r_i for every i.
  void InBox(const double* query, std::vector<uint32_t>* out) const;
  void InBoxLinear(const double* query, std::vector<uint32_t>* out) const;

  // The index of the point nearest to query in the max-norm (ties: the lowest index) and its
  // distance.
  uint32_t NearestMaxNorm(const double* query, double* distance) const;
  uint32_t NearestMaxNormLinear(const double* query, double* distance) const;

  // The (up to) k nearest points in the box-excess metric, nearest first: L2 when r = 0.
  void NearestInMetric(const double* query, size_t k, std::vector<uint32_t>* out) const;

  // Approximate heap bytes of the tree (nodes and the permutation), not counting the points.
  size_t MemoryBytes() const { return memory_bytes_; }

 private:
  struct Tree;
  const double* points_;
  size_t n_;
  int dim_;
  std::vector<double> support_;
  std::unique_ptr<Tree> tree_;
  size_t memory_bytes_ = 0;
};

}  // namespace fmpc::internal

#endif  // FMPC_CORE_RULES_INTERNAL_RULE_INDEX_H_
