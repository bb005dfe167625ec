#include "testing/cstr_test_plant.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fmpc::testing {
namespace {

// PLANTS.md §1 reference: T_i = 427 K gives A = 0.4949, R = 0.5051, T = 429.53 K.
TEST(CstrTestPlant, NominalSteadyStateMatchesReference) {
  CstrTestPlant plant(1.0);
  plant.SettleAt(427.0);
  EXPECT_NEAR(plant.state().a, 0.4949, 5e-4);
  EXPECT_NEAR(plant.state().r, 0.5051, 5e-4);
  EXPECT_NEAR(plant.state().t, 429.53, 0.02);
}

// PLANTS.md §1: at A_i = 1.05 the output rises to 0.5304.
TEST(CstrTestPlant, DisturbedSteadyStateMatchesReference) {
  CstrTestPlant plant(1.05);
  plant.SettleAt(427.0);
  EXPECT_NEAR(plant.output(), 0.5304, 5e-4);
}

TEST(CstrTestPlant, SubstepsConverge) {
  CstrTestPlant coarse(1.0, 30), fine(1.0, 240);
  coarse.SettleAt(420.0);
  fine.SettleAt(420.0);
  for (int k = 0; k < 20; ++k) {
    const double u = k % 2 == 0 ? 430.0 : 410.0;
    EXPECT_NEAR(coarse.Step(u), fine.Step(u), 1e-9);
  }
}

TEST(Aprbs, StaysInRangeAndRespectsRate) {
  AprbsOptions o;
  o.seed = 3;
  const std::vector<double> u = Aprbs(2000, o);
  ASSERT_EQ(u.size(), 2000u);
  double prev = 0.5 * (o.lo + o.hi);
  double lo = 1e9, hi = -1e9;
  for (double v : u) {
    EXPECT_GE(v, o.lo);
    EXPECT_LE(v, o.hi);
    EXPECT_LE(std::abs(v - prev), o.max_rate + 1e-12);
    prev = v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  EXPECT_LT(lo, o.lo + 3.0);  // it explores the range
  EXPECT_GT(hi, o.hi - 3.0);
}

}  // namespace
}  // namespace fmpc::testing
