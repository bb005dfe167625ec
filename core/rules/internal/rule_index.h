// A nanoflann k-d tree over rule antecedents for the two searches fuzzy prediction needs:
// the rules inside a query's support box (every rule that can fire, eq. 8) and the nearest rule
// in the max-norm (the extrapolation fallback). The tree is built in L2; the box search is a
// radius search whose ball circumscribes the box, filtered to the box; the max-norm nearest is
// the L2 nearest's max-norm distance d, then a radius search of radius √D·d (every point within
// max-norm d lies in that ball), minimized in the max-norm. Both are exact.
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
  // Builds the tree over points[0 .. n·dim). n ≥ 1, dim ≥ 1 (asserted).
  RuleIndex(const double* points, size_t n, int dim);
  ~RuleIndex();
  RuleIndex(const RuleIndex&) = delete;
  RuleIndex& operator=(const RuleIndex&) = delete;

  // Indices j (ascending) with |query_i − p_{j,i}| < half_width_i for every i.
  void InBox(const double* query, const double* half_width, std::vector<uint32_t>* out) const;
  void InBoxLinear(const double* query, const double* half_width, std::vector<uint32_t>* out) const;

  // The index of the point nearest to query in the max-norm (ties: the lowest index) and its
  // distance.
  uint32_t NearestMaxNorm(const double* query, double* distance) const;
  uint32_t NearestMaxNormLinear(const double* query, double* distance) const;

  // The (up to) k nearest points in L2, nearest first.
  void NearestL2(const double* query, size_t k, std::vector<uint32_t>* out) const;

  // Approximate heap bytes of the tree (nodes and the permutation), not counting the points.
  size_t MemoryBytes() const { return memory_bytes_; }

 private:
  struct Tree;
  const double* points_;
  size_t n_;
  int dim_;
  std::unique_ptr<Tree> tree_;
  size_t memory_bytes_ = 0;
};

}  // namespace fmpc::internal

#endif  // FMPC_CORE_RULES_INTERNAL_RULE_INDEX_H_
