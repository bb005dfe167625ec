#include "core/autodiff/jet.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fmpc {
namespace {

// f(x, y) = exp(x) * y / sqrt(x + y) - tanh(x * y), differentiated by hand.
template <typename T>
T TestFunction(const T& x, const T& y) {
  using std::exp, std::sqrt, std::tanh;
  return exp(x) * y / sqrt(x + y) - tanh(x * y);
}

TEST(Jet, GradientMatchesHandDerivative) {
  const double x = 0.3, y = 1.7;
  const Jet<> jx = Jet<>::Variable(x, 0, 2);
  const Jet<> jy = Jet<>::Variable(y, 1, 2);
  const Jet<> f = TestFunction(jx, jy);
  const double s = std::sqrt(x + y);
  const double sech2 = 1.0 - std::pow(std::tanh(x * y), 2);
  const double dfdx = std::exp(x) * y / s - 0.5 * std::exp(x) * y / (s * s * s) - sech2 * y;
  const double dfdy = std::exp(x) / s - 0.5 * std::exp(x) * y / (s * s * s) - sech2 * x;
  EXPECT_DOUBLE_EQ(f.a, TestFunction(x, y));
  ASSERT_EQ(f.v.size(), 2);
  EXPECT_NEAR(f.v[0], dfdx, 1e-12);
  EXPECT_NEAR(f.v[1], dfdy, 1e-12);
}

TEST(Jet, ConstantsCarryNoGradient) {
  const Jet<> c = Jet<>(2.0) * Jet<>(3.0) + 1.0;
  EXPECT_TRUE(c.is_constant());
  EXPECT_DOUBLE_EQ(Value(c), 7.0);
  const SmallJet x = SmallJet::Variable(2.0, 1, 3);
  const SmallJet z = 4.0 / x;
  ASSERT_EQ(z.v.size(), 3);
  EXPECT_DOUBLE_EQ(z.v[0], 0.0);
  EXPECT_DOUBLE_EQ(z.v[1], -1.0);
}

TEST(Jet, MinMaxAndAbsFollowTheSelectedPiece) {
  const Jet<> x = Jet<>::Variable(-2.0, 0, 1);
  EXPECT_DOUBLE_EQ(abs(x).v[0], -1.0);
  EXPECT_DOUBLE_EQ(fmin(x, Jet<>(0.0)).v[0], 1.0);
  EXPECT_TRUE(fmax(x, Jet<>(0.0)).is_constant());
  EXPECT_FALSE(isfinite(x / 0.0));
}

}  // namespace
}  // namespace fmpc
