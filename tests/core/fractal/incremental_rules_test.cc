#include "core/fractal/incremental_rules.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace fmpc {
namespace {

TEST(IncrementalRules, MimoLayoutHoldsIncrementsNewestFirst) {
  IncrementalLayout l{2, 1, 2, 1};
  ScaledSegment seg;
  seg.y.resize(5, 2);
  seg.u.resize(5, 1);
  for (int k = 0; k < 5; ++k) {
    seg.y(k, 0) = k * k;      // Δ: 1 3 5 7
    seg.y(k, 1) = 10.0 * k;   // Δ: 10
    seg.u(k, 0) = k * k * k;  // Δ: 1 7 19 37
  }
  auto rules = ExtractIncrementalRules({seg}, l);
  ASSERT_TRUE(rules.ok()) << rules.status();
  // lag 2: k = 2, 3 → two rules.
  ASSERT_EQ(rules->size(), 2);
  ASSERT_EQ(rules->x.rows(), l.dim());
  const Eigen::VectorXd x = rules->x.col(0);  // k = 2
  EXPECT_DOUBLE_EQ(x[0], 5.0);                // Δy_3[0]
  EXPECT_DOUBLE_EQ(x[1], 10.0);               // Δy_3[1]
  EXPECT_DOUBLE_EQ(x[2], 3.0);                // Δy_2[0]
  EXPECT_DOUBLE_EQ(x[3], 10.0);
  EXPECT_DOUBLE_EQ(x[4], 1.0);  // Δy_1[0]
  EXPECT_DOUBLE_EQ(x[5], 10.0);
  EXPECT_DOUBLE_EQ(x[6], 7.0);  // Δu_2
  EXPECT_DOUBLE_EQ(rules->u_level(0, 0), 8.0);
  EXPECT_DOUBLE_EQ(rules->y_level(1, 0), 20.0);
}

TEST(IncrementalRules, RulesNeverSpanSegments) {
  IncrementalLayout l{1, 1, 1, 1};
  ScaledSegment a, b;
  a.y = Eigen::MatrixXd::Constant(4, 1, 0.0);
  a.u = Eigen::MatrixXd::Constant(4, 1, 0.0);
  b.y = Eigen::MatrixXd::Constant(4, 1, 5.0);
  b.u = Eigen::MatrixXd::Constant(4, 1, 5.0);
  auto rules = ExtractIncrementalRules({a, b}, l);
  ASSERT_TRUE(rules.ok());
  EXPECT_EQ(rules->size(), 4);      // 2 per segment
  EXPECT_EQ(rules->x.norm(), 0.0);  // a jump between segments would show up here
}

TEST(IncrementalRules, BadInputIsInvalidArgument) {
  IncrementalLayout l{1, 1, 3, 3};
  ScaledSegment seg;
  seg.y = Eigen::MatrixXd::Zero(10, 1);
  seg.u = Eigen::MatrixXd::Zero(10, 1);
  EXPECT_TRUE(ExtractIncrementalRules({seg}, l).ok());
  // Orders longer than the data.
  IncrementalLayout long_orders{1, 1, 12, 3};
  EXPECT_EQ(ExtractIncrementalRules({seg}, long_orders).status().code(),
            absl::StatusCode::kInvalidArgument);
  // Empty.
  EXPECT_EQ(ExtractIncrementalRules({}, l).status().code(), absl::StatusCode::kInvalidArgument);
  // Wrong dimensions.
  ScaledSegment wide = seg;
  wide.y = Eigen::MatrixXd::Zero(10, 2);
  auto st = ExtractIncrementalRules({wide}, l).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("segments[0].y"), std::string::npos) << st;
  ScaledSegment short_u = seg;
  short_u.u = Eigen::MatrixXd::Zero(9, 1);
  EXPECT_EQ(ExtractIncrementalRules({short_u}, l).status().code(),
            absl::StatusCode::kInvalidArgument);
  // NaN / Inf.
  ScaledSegment nan = seg;
  nan.y(4, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(ExtractIncrementalRules({nan}, l).status().code(), absl::StatusCode::kInvalidArgument);
  ScaledSegment inf = seg;
  inf.u(2, 0) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(ExtractIncrementalRules({inf}, l).status().code(), absl::StatusCode::kInvalidArgument);
  // Invalid layout.
  IncrementalLayout zero{1, 0, 3, 3};
  EXPECT_EQ(ExtractIncrementalRules({seg}, zero).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace fmpc
