// The direction index of τ and χ (core/fractal/internal/direction_tree.h) against brute force.
#include "core/fractal/internal/direction_tree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace fmpc::internal {
namespace {

// Points clustered on a few directions plus uniform ones, normalized (like τ's rule directions).
std::vector<double> UnitPoints(int count, int dim, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> centres(static_cast<size_t>(5 * dim));
  for (double& c : centres) c = g(rng);
  std::vector<double> pts(static_cast<size_t>(count) * static_cast<size_t>(dim));
  for (int i = 0; i < count; ++i) {
    double* p = &pts[static_cast<size_t>(i) * static_cast<size_t>(dim)];
    const int c = i % 7;
    double n2 = 0.0;
    for (int d = 0; d < dim; ++d) {
      p[d] = c < 5 ? centres[static_cast<size_t>(c * dim + d)] + 0.05 * g(rng) : g(rng);
      n2 += p[d] * p[d];
    }
    for (int d = 0; d < dim; ++d) p[d] /= std::sqrt(n2);
  }
  return pts;
}

std::vector<uint32_t> Brute(const std::vector<double>& pts, int dim, const double* q, double r2,
                            const std::vector<char>& removed) {
  std::vector<uint32_t> out;
  const size_t n = pts.size() / static_cast<size_t>(dim);
  for (size_t i = 0; i < n; ++i) {
    if (removed[i]) continue;
    double d2 = 0.0;
    for (int d = 0; d < dim; ++d) {
      const double e = pts[i * static_cast<size_t>(dim) + d] - q[d];
      d2 += e * e;
    }
    if (d2 <= r2) out.push_back(static_cast<uint32_t>(i));
  }
  return out;
}

TEST(DirectionTree, RadiusQueriesFindExactlyThePointsInTheBall) {
  for (int dim : {1, 3, 7}) {
    const std::vector<double> pts = UnitPoints(3000, dim, 11u + static_cast<unsigned>(dim));
    DirectionTree<double> tree(pts, dim, 8);
    ASSERT_EQ(tree.size(), 3000u);
    const std::vector<char> none(3000, 0);
    for (int k = 0; k < 60; ++k) {
      const double* q = &pts[static_cast<size_t>(k * 41) * static_cast<size_t>(dim)];
      for (double r2 : {0.0, 0.003, 0.05, 0.5, 4.0}) {
        std::vector<uint32_t> got;
        tree.ForEachLeafNear(q, r2, [&](uint32_t b, uint32_t e, uint32_t) {
          for (uint32_t s = b; s < e; ++s) {
            double d2 = 0.0;
            for (int d = 0; d < dim; ++d) {
              const double x = tree.point(s)[d] - q[d];
              d2 += x * x;
            }
            if (d2 <= r2) got.push_back(tree.id(s));
          }
        });
        std::sort(got.begin(), got.end());
        EXPECT_EQ(got, Brute(pts, dim, q, r2, none)) << "dim " << dim << " r2 " << r2;
      }
    }
    // Ids and slots are inverse permutations and the coordinates moved with the ids.
    for (uint32_t s = 0; s < tree.size(); ++s) {
      ASSERT_EQ(tree.slot_of(tree.id(s)), s);
      for (int d = 0; d < dim; ++d) {
        ASSERT_EQ(tree.point(s)[d], pts[static_cast<size_t>(tree.id(s)) * dim + d]);
      }
    }
  }
}

// Both removal flavours: immediate (RemoveInLeaf) and deferred (RemoveInLeafDeferred, then one
// PropagateRemovals per leaf visit, as τ does).
class DirectionTreeRemoval : public ::testing::TestWithParam<bool> {};

TEST_P(DirectionTreeRemoval, RemovedPointsAreNeverVisitedAgain) {
  const bool deferred = GetParam();
  const int dim = 4;
  const std::vector<double> pts = UnitPoints(2000, dim, 5u);
  DirectionTree<double> tree(pts, dim, 16);
  std::vector<char> removed(2000, 0);
  // Remove every point within 0.3 of each of a few queries, during the queries themselves
  // (as τ does), then check later queries against brute force over the remaining points.
  for (int k = 0; k < 30; ++k) {
    const std::vector<double> q(pts.begin() + k * 67 * dim, pts.begin() + (k * 67 + 1) * dim);
    const double r2 = k % 2 == 0 ? 0.09 : 0.02;
    const std::vector<uint32_t> expect = Brute(pts, dim, q.data(), r2, removed);
    std::vector<uint32_t> got;
    tree.ForEachLeafNear(q.data(), r2, [&](uint32_t b, uint32_t e, uint32_t leaf) {
      const uint32_t before = e - b;
      for (uint32_t s = b; s < e;) {
        double d2 = 0.0;
        for (int d = 0; d < dim; ++d) {
          const double x = tree.point(s)[d] - q[static_cast<size_t>(d)];
          d2 += x * x;
        }
        if (d2 <= r2) {
          got.push_back(tree.id(s));
          removed[tree.id(s)] = 1;
          if (deferred) {
            tree.RemoveInLeafDeferred(s, leaf);
          } else {
            tree.RemoveInLeaf(s, leaf);
          }
          --e;
        } else {
          ++s;
        }
      }
      if (deferred) tree.PropagateRemovals(leaf, before - (e - b));
    });
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, expect) << "query " << k;
  }
  const size_t left = static_cast<size_t>(std::count(removed.begin(), removed.end(), 0));
  EXPECT_EQ(tree.live(), left);
  EXPECT_LT(left, 2000u);
  // A query covering everything visits exactly the live points.
  size_t visited = 0;
  tree.ForEachLeafNear(pts.data(), 100.0, [&](uint32_t b, uint32_t e, uint32_t) {
    for (uint32_t s = b; s < e; ++s) {
      EXPECT_FALSE(removed[tree.id(s)]);
      ++visited;
    }
  });
  EXPECT_EQ(visited, left);
}
INSTANTIATE_TEST_SUITE_P(ImmediateAndDeferred, DirectionTreeRemoval, ::testing::Bool());

TEST(DirectionTree, IdenticalPointsAndFloatStorage) {
  std::vector<float> same(500 * 3, 0.5f);
  DirectionTree<float> tree(same, 3, 4);
  size_t visited = 0;
  const float q[3] = {0.5f, 0.5f, 0.5f};
  tree.ForEachLeafNear(q, 0.0f, [&](uint32_t b, uint32_t e, uint32_t) { visited += e - b; });
  EXPECT_EQ(visited, 500u);
  DirectionTree<float> empty(std::vector<float>{}, 3, 4);
  EXPECT_EQ(empty.size(), 0u);
  empty.ForEachLeafNear(q, 1.0f, [&](uint32_t, uint32_t, uint32_t) { ADD_FAILURE(); });
}

}  // namespace
}  // namespace fmpc::internal
