#include "core/nmpc/internal/dense_qp.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace fmpc::internal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

DenseQp Unconstrained(const Eigen::MatrixXd& h, const Eigen::VectorXd& g) {
  DenseQp qp;
  qp.hessian = h;
  qp.gradient = g;
  qp.x_lo = Eigen::VectorXd::Constant(g.size(), -kInf);
  qp.x_hi = Eigen::VectorXd::Constant(g.size(), kInf);
  qp.rows.resize(0, g.size());
  return qp;
}

// The KKT conditions at x: feasible, and H x + g = Σ λᵢ nᵢ over the active one-sided
// constraints with λ ≥ 0 (least squares for λ; residual and signs checked).
void ExpectKkt(const DenseQp& qp, const Eigen::VectorXd& x) {
  const Eigen::Index n = x.size();
  const double tol = 1e-7;
  std::vector<Eigen::VectorXd> active;
  auto check = [&](const Eigen::VectorXd& normal, double value, double bound) {
    ASSERT_GE(value - bound, -tol * (1.0 + std::abs(bound)));
    if (value - bound <= tol * (1.0 + std::abs(bound))) active.push_back(normal);
  };
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::VectorXd e = Eigen::VectorXd::Unit(n, j);
    if (std::isfinite(qp.x_lo[j])) check(e, x[j], qp.x_lo[j]);
    if (std::isfinite(qp.x_hi[j])) check(-e, -x[j], -qp.x_hi[j]);
  }
  for (Eigen::Index i = 0; i < qp.rows.rows(); ++i) {
    const Eigen::VectorXd a = qp.rows.row(i).transpose();
    const double ax = a.dot(x);
    if (std::isfinite(qp.row_lo[i])) check(a, ax, qp.row_lo[i]);
    if (std::isfinite(qp.row_hi[i])) check(-a, -ax, -qp.row_hi[i]);
  }
  const Eigen::VectorXd stationarity = qp.hessian * x + qp.gradient;
  if (active.empty()) {
    EXPECT_LT(stationarity.norm(), 1e-8 * (1.0 + qp.gradient.norm()));
    return;
  }
  Eigen::MatrixXd normals(n, static_cast<Eigen::Index>(active.size()));
  for (size_t k = 0; k < active.size(); ++k) normals.col(static_cast<Eigen::Index>(k)) = active[k];
  const Eigen::VectorXd lambda = normals.completeOrthogonalDecomposition().solve(stationarity);
  EXPECT_LT((normals * lambda - stationarity).norm(), 1e-7 * (1.0 + qp.gradient.norm()));
  EXPECT_GE(lambda.minCoeff(), -1e-7 * (1.0 + lambda.cwiseAbs().maxCoeff()));
}

TEST(DenseQp, UnconstrainedIsTheNewtonPoint) {
  Eigen::MatrixXd h(2, 2);
  h << 4, 1, 1, 3;
  const Eigen::VectorXd g = Eigen::Vector2d(1, -2);
  const DenseQpSolution s = SolveDenseQp(Unconstrained(h, g));
  ASSERT_EQ(s.status, DenseQpStatus::kOptimal);
  EXPECT_LT((s.x - (-h.ldlt().solve(g))).norm(), 1e-12);
}

TEST(DenseQp, DiagonalBoxIsTheClippedNewtonPoint) {
  DenseQp qp = Unconstrained(Eigen::Vector3d(2, 1, 5).asDiagonal(), Eigen::Vector3d(-10, 3, 0.5));
  qp.x_lo = Eigen::Vector3d(-1, -1, -1);
  qp.x_hi = Eigen::Vector3d(1, 1, 1);
  const DenseQpSolution s = SolveDenseQp(qp);
  ASSERT_EQ(s.status, DenseQpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 1.0, 1e-12);   // −(−10)/2 = 5 clipped
  EXPECT_NEAR(s.x[1], -1.0, 1e-12);  // −3 clipped
  EXPECT_NEAR(s.x[2], -0.1, 1e-12);  // inside
}

TEST(DenseQp, EqualityRowAndOppositeSidesHold) {
  // min ½|x|² − x₀ − x₁ subject to x₀ + x₁ = 1 (a row with equal sides): x = (½, ½).
  DenseQp qp = Unconstrained(Eigen::Matrix2d::Identity(), Eigen::Vector2d(-1, -1));
  qp.rows = Eigen::RowVector2d(1, 1);
  qp.row_lo = Eigen::VectorXd::Constant(1, 1.0);
  qp.row_hi = Eigen::VectorXd::Constant(1, 1.0);
  const DenseQpSolution s = SolveDenseQp(qp);
  ASSERT_EQ(s.status, DenseQpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 0.5, 1e-12);
  EXPECT_NEAR(s.x[1], 0.5, 1e-12);
}

TEST(DenseQp, InfeasibleAndNotConvexAreReported) {
  DenseQp qp = Unconstrained(Eigen::Matrix2d::Identity(), Eigen::Vector2d(0, 0));
  qp.x_lo = Eigen::Vector2d(1, 1);  // x ≥ 1 …
  qp.rows = Eigen::RowVector2d(1, 1);
  qp.row_lo = Eigen::VectorXd::Constant(1, -kInf);
  qp.row_hi = Eigen::VectorXd::Constant(1, 1.0);  // … and x₀ + x₁ ≤ 1
  EXPECT_EQ(SolveDenseQp(qp).status, DenseQpStatus::kInfeasible);

  Eigen::MatrixXd indefinite(2, 2);
  indefinite << 1, 0, 0, -1;
  EXPECT_EQ(SolveDenseQp(Unconstrained(indefinite, Eigen::Vector2d(1, 1))).status,
            DenseQpStatus::kNotConvex);
}

// Random strictly convex problems shaped like move problems: box bounds, lower-triangular
// cumulative rows (the input bounds of a plan) and dense one-sided rows (linearized soft output
// limits). Every solution satisfies the KKT conditions.
TEST(DenseQp, RandomMoveShapedProblemsMeetKkt) {
  std::mt19937 rng(20261221);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_int_distribution<int> size(1, 12);
  int constrained = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const int n = size(rng);
    Eigen::MatrixXd g_factor(n + 3, n);
    for (int i = 0; i < g_factor.size(); ++i) g_factor.data()[i] = normal(rng);
    DenseQp qp =
        Unconstrained(g_factor.transpose() * g_factor + 1e-3 * Eigen::MatrixXd::Identity(n, n),
                      Eigen::VectorXd::NullaryExpr(n, [&] { return 3.0 * normal(rng); }));
    qp.x_lo = Eigen::VectorXd::Constant(n, -1.0);
    qp.x_hi = Eigen::VectorXd::Constant(n, 1.0);
    const int cumulative = n;
    const int soft = 2 * n;
    qp.rows = Eigen::MatrixXd::Zero(cumulative + soft, n);
    qp.row_lo = Eigen::VectorXd::Constant(cumulative + soft, -kInf);
    qp.row_hi = Eigen::VectorXd::Constant(cumulative + soft, kInf);
    for (int i = 0; i < cumulative; ++i) {
      qp.rows.row(i).head(i + 1).setOnes();
      qp.row_lo[i] = -1.5;
      qp.row_hi[i] = 2.0;
    }
    for (int i = cumulative; i < cumulative + soft; ++i) {
      for (int j = 0; j < n; ++j) qp.rows(i, j) = normal(rng);
      // Every soft row holds at x = 0 so the problem is feasible.
      (i % 2 == 0 ? qp.row_hi[i] : qp.row_lo[i]) =
          (i % 2 == 0 ? 1.0 : -1.0) * std::abs(normal(rng));
    }
    const DenseQpSolution s = SolveDenseQp(qp);
    ASSERT_EQ(s.status, DenseQpStatus::kOptimal) << "trial " << trial;
    ExpectKkt(qp, s.x);
    if (s.active_set_changes > 0) ++constrained;
  }
  EXPECT_GT(constrained, 400);  // the constraints did bind, the test is not trivial
}

}  // namespace
}  // namespace fmpc::internal
