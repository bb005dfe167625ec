#include "core/rules/internal/rule_index.h"

#include <algorithm>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace fmpc::internal {
namespace {

TEST(RuleIndex, BoxIsOpenAndPerElement) {
  // Points on a line in 2-D; half-widths 0.1 (x) and 0.5 (y).
  const std::vector<double> pts = {0.0, 0.0, 0.1, 0.0, 0.05, 0.49, 0.05, 0.5, 0.2, 0.0};
  RuleIndex index(pts.data(), 5, 2, {0.1, 0.5});
  const double q[2] = {0.0, 0.0};
  std::vector<uint32_t> tree, scan;
  index.InBox(q, &tree);
  index.InBoxLinear(q, &scan);
  // |0.1 − 0| = 0.1 is not < 0.1, and |0.5| is not < 0.5: the box is open.
  EXPECT_EQ(tree, (std::vector<uint32_t>{0, 2}));
  EXPECT_EQ(tree, scan);
}

TEST(RuleIndex, NearestInMaxNormIsExactAndBreaksTiesByIndex) {
  // (0.3, 0) is the L2-nearest to the origin; (0.25, 0.25) is nearer in the max-norm.
  const std::vector<double> pts = {0.3, 0.0, 0.25, 0.25, -0.25, 0.25, 1.0, 1.0};
  RuleIndex index(pts.data(), 4, 2, {0.01, 0.01});
  const double q[2] = {0.0, 0.0};
  double d = 0.0;
  EXPECT_EQ(index.NearestMaxNorm(q, &d), 1u);  // ties with point 2: the lower index wins
  EXPECT_DOUBLE_EQ(d, 0.25);
  EXPECT_EQ(index.NearestMaxNormLinear(q, &d), 1u);
}

TEST(RuleIndex, TreeAgreesWithScanOnRandomClusteredData) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 0.05);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = 5000, dim = 6;
  std::vector<double> pts(static_cast<size_t>(n * dim));
  for (int j = 0; j < n; ++j) {
    const double c = u(rng);  // points near the diagonal, like lagged plant data
    for (int i = 0; i < dim; ++i) pts[static_cast<size_t>(j * dim + i)] = c + g(rng);
  }
  std::vector<uint32_t> perm;
  std::vector<double> reordered = pts;
  auto index =
      RuleIndex::BuildReordered(reordered.data(), n, dim, std::vector<double>(dim, 0.04), &perm);
  // The permutation is a permutation, and point k is the old point perm[k].
  std::vector<uint32_t> sorted = perm;
  std::sort(sorted.begin(), sorted.end());
  for (int k = 0; k < n; ++k) ASSERT_EQ(sorted[static_cast<size_t>(k)], static_cast<uint32_t>(k));
  for (int i = 0; i < dim; ++i) {
    EXPECT_EQ(reordered[static_cast<size_t>(7 * dim + i)],
              pts[static_cast<size_t>(perm[7] * dim + i)]);
  }
  for (int q = 0; q < 200; ++q) {
    std::vector<double> z(dim);
    const double c = u(rng);
    for (double& v : z) v = c + (q % 3 == 0 ? 0.3 * (u(rng) - 0.5) : g(rng));
    std::vector<uint32_t> a, b;
    index->InBox(z.data(), &a);
    index->InBoxLinear(z.data(), &b);
    ASSERT_EQ(a, b) << "query " << q;
    double d1 = 0, d2 = 0;
    EXPECT_EQ(index->NearestMaxNorm(z.data(), &d1), index->NearestMaxNormLinear(z.data(), &d2));
    EXPECT_EQ(d1, d2);
  }
}

}  // namespace
}  // namespace fmpc::internal
