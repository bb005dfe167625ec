#include "core/fractal/fractal_dimension.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace fmpc {
namespace {

// N(M) = M^D exactly when the magnifications are k^{1/D}: ln N = D ln M.
TEST(FractalDimension, RecoversKnownSlope) {
  const double d = 0.5;
  std::vector<double> scales;
  for (int k = 1; k <= 200; ++k) {
    const double mag = std::pow(static_cast<double>(k), 1.0 / d);
    scales.push_back(k % 2 == 0 ? 1.0 / mag : -mag);  // orientation and sign must not matter
  }
  const DimensionPlot plot = DimensionFromScales(scales);
  EXPECT_EQ(plot.removed, 200);
  ASSERT_EQ(plot.ln_m.size(), 200u);
  EXPECT_NEAR(plot.dimension, d, 1e-12);
  EXPECT_DOUBLE_EQ(plot.ln_n.back(), std::log(200.0));
}

TEST(FractalDimension, EqualMagnificationsCountTogether) {
  const DimensionPlot plot = DimensionFromScales({0.5, 2.0, -0.5, 4.0, 0.0});
  EXPECT_EQ(plot.removed, 4);  // the zero is ignored
  ASSERT_EQ(plot.ln_m.size(), 2u);
  EXPECT_DOUBLE_EQ(plot.ln_n[0], std::log(3.0));
  EXPECT_TRUE(std::isnan(DimensionFromScales({0.5}).dimension));
  EXPECT_TRUE(std::isnan(DimensionFromScales({}).dimension));
}

TEST(FractalDimension, PerGroupAndOverall) {
  FractalRuleSet s;
  s.layout = IncrementalLayout{1, 1, 1, 1};
  s.x = Eigen::MatrixXd::Ones(3, 2);
  s.u_level = Eigen::MatrixXd::Zero(1, 2);
  s.y_level = Eigen::MatrixXd::Zero(1, 2);
  s.count = {3, 2};
  s.quiescent = {0, 0};
  s.group = {0, 1};
  s.group_key_size = 1;
  s.group_keys = {-1, 4};
  s.scales = {0.5, 0.25, 0.1};
  s.scale_offsets = {0, 2, 3};
  const FractalDimensionReport r = ComputeFractalDimension(s);
  ASSERT_EQ(r.per_group.size(), 2u);
  EXPECT_EQ(r.per_group[0].removed, 2);
  EXPECT_EQ(r.per_group[1].removed, 1);
  EXPECT_EQ(r.overall.removed, 3);
  EXPECT_FALSE(std::isnan(r.overall.dimension));
}

}  // namespace
}  // namespace fmpc
