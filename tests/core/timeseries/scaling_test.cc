#include "core/timeseries/scaling.h"

#include <limits>
#include <vector>

#include "core/autodiff/jet.h"
#include "gtest/gtest.h"

namespace fmpc {
namespace {

TEST(Scaling, MapsRangeOntoUnitInterval) {
  const EngineeringRange r{400.0, 440.0};
  EXPECT_DOUBLE_EQ(Scale(400.0, r), 0.0);
  EXPECT_DOUBLE_EQ(Scale(440.0, r), 1.0);
  EXPECT_DOUBLE_EQ(Scale(410.0, r), 0.25);
  EXPECT_DOUBLE_EQ(Scale(450.0, r), 1.25);  // outside the range is allowed, not clamped
  EXPECT_DOUBLE_EQ(Unscale(Scale(417.3, r), r), 417.3);
}

TEST(Scaling, RunsOnJetsWithTheSpanAsDerivative) {
  const EngineeringRange r{-2.0, 6.0};
  const Jet<> x = Jet<>::Variable(2.0, 0, 1);
  const Jet<> s = Scale(x, r);
  EXPECT_DOUBLE_EQ(s.a, 0.5);
  EXPECT_DOUBLE_EQ(s.v[0], 1.0 / 8.0);
  const Jet<> u = Unscale(s, r);
  EXPECT_DOUBLE_EQ(u.a, 2.0);
  EXPECT_DOUBLE_EQ(u.v[0], 1.0);
}

TEST(Scaling, ValidationNamesTheTag) {
  EXPECT_TRUE(ValidateRange("TI-101", {0.0, 1.0}).ok());
  const absl::Status equal = ValidateRange("TI-101", {5.0, 5.0});
  EXPECT_EQ(equal.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(equal.message().find("range[TI-101]"), absl::string_view::npos);
  EXPECT_FALSE(ValidateRange("x", {2.0, 1.0}).ok());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(ValidateRange("x", {nan, 1.0}).ok());
  EXPECT_FALSE(ValidateRange("x", {0.0, inf}).ok());
  EXPECT_FALSE(ValidateRange("x", {-1e308, 1e308}).ok());  // span overflows
}

TEST(Scaling, ColumnAndRowVariantsUseOneRangePerTag) {
  const std::vector<EngineeringRange> ranges = {{0.0, 10.0}, {100.0, 200.0}};
  Eigen::MatrixXd by_col(2, 2);
  by_col << 5.0, 150.0, 10.0, 100.0;
  const Eigen::MatrixXd s = ScaleColumns(by_col, ranges);
  EXPECT_DOUBLE_EQ(s(0, 0), 0.5);
  EXPECT_DOUBLE_EQ(s(0, 1), 0.5);
  EXPECT_DOUBLE_EQ(s(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(s(1, 1), 0.0);
  EXPECT_TRUE(UnscaleColumns(s, ranges).isApprox(by_col));
  const Eigen::MatrixXd by_row = by_col.transpose();
  EXPECT_TRUE(ScaleRows(by_row, ranges).isApprox(s.transpose()));
  EXPECT_TRUE(UnscaleRows(ScaleRows(by_row, ranges), ranges).isApprox(by_row));
}

}  // namespace
}  // namespace fmpc
