#include "core/model/orders.h"

#include <random>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

ModelSpec Spec(int inputs) {
  ModelSpec s;
  s.output_tags = {"y"};
  s.output_ranges = {{0.0, 100.0}};
  for (int j = 0; j < inputs; ++j) {
    s.input_tags.push_back("u" + std::to_string(j));
    s.input_ranges.push_back({0.0, 100.0});
  }
  s.ts_us = 1'000'000;
  return s;
}

// y_{k+1} = 0.85 y_k + Σ_j g_j u_{j, k−d_j} + 2 + noise, each input a random level held for
// 5–30 samples (steps correlate an input's lags, as in a plant test).
AlignedSegment Simulate(const std::vector<int>& delays, const std::vector<double>& gains,
                        double noise, int rows, unsigned seed) {
  const int nu = static_cast<int>(delays.size());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> level(0.0, 100.0);
  std::uniform_int_distribution<int> hold(5, 30);
  std::normal_distribution<double> e(0.0, noise);
  Eigen::MatrixXd v = Eigen::MatrixXd::Constant(rows, 1 + nu, 50.0);  // y_0 = 50
  for (int j = 0; j < nu; ++j) {
    for (int k = 0; k < rows;) {
      const double level_j = level(rng);
      for (int h = hold(rng); h > 0 && k < rows; --h, ++k) v(k, 1 + j) = level_j;
    }
  }
  for (int k = 0; k + 1 < rows; ++k) {
    double y = 0.85 * v(k, 0) + 2.0;
    for (int j = 0; j < nu; ++j) {
      const int at = std::max(0, k - delays[static_cast<size_t>(j)]);
      y += gains[static_cast<size_t>(j)] * v(at, 1 + j);
    }
    v(k + 1, 0) = y + e(rng);
  }
  return AlignedSegment{0, 1'000'000, std::move(v)};
}

TEST(Orders, FindsTheDeadTimeOfEachInput) {
  const AlignedSegment seg = Simulate({2, 6}, {0.08, -0.05}, 0.3, 4000, 1);
  absl::StatusOr<OrdersChoice> choice = ChooseOrders(Spec(2), {&seg, 1});
  ASSERT_TRUE(choice.ok()) << choice.status();
  EXPECT_THAT(choice->input_delay, ::testing::ElementsAre(2, 6));
  EXPECT_GE(choice->input_order, 6);
  EXPECT_GE(choice->output_order, 1);
  EXPECT_EQ(choice->candidates.size(), 9u);  // n 1–3 × m 6–8
  EXPECT_EQ(choice->fit_rows + choice->holdout_rows, 4000);
}

TEST(Orders, NoDeadTimeWhereTheInputActsAtOnce) {
  const AlignedSegment seg = Simulate({0}, {0.1}, 0.3, 3000, 2);
  absl::StatusOr<OrdersChoice> choice = ChooseOrders(Spec(1), {&seg, 1});
  ASSERT_TRUE(choice.ok()) << choice.status();
  EXPECT_THAT(choice->input_delay, ::testing::ElementsAre(0));
  EXPECT_EQ(choice->input_order, 1);
}

TEST(Orders, AnInputThatNeverMovedHasNoDeadTime) {
  AlignedSegment seg = Simulate({3, 0}, {0.08, 0.0}, 0.3, 3000, 3);
  seg.values.col(2).setConstant(40.0);
  absl::StatusOr<OrdersChoice> choice = ChooseOrders(Spec(2), {&seg, 1});
  ASSERT_TRUE(choice.ok()) << choice.status();
  EXPECT_THAT(choice->input_delay, ::testing::ElementsAre(3, 0));
}

TEST(Orders, TooLittleDataIsAnErrorThatSaysSo) {
  const AlignedSegment seg = Simulate({1}, {0.1}, 0.3, 60, 4);
  absl::StatusOr<OrdersChoice> choice = ChooseOrders(Spec(1), {&seg, 1});
  ASSERT_FALSE(choice.ok());
  EXPECT_EQ(choice.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(choice.status().message(), HasSubstr("too few to choose the orders"));
}

TEST(Orders, OptionsNameTheField) {
  const AlignedSegment seg = Simulate({1}, {0.1}, 0.3, 1000, 5);
  OrdersOptions o;
  o.max_delay = 21;
  EXPECT_THAT(ChooseOrders(Spec(1), {&seg, 1}, o).status().message(), HasSubstr("max_delay"));
  o = {};
  o.holdout_fraction = 0.0;
  EXPECT_THAT(ChooseOrders(Spec(1), {&seg, 1}, o).status().message(),
              HasSubstr("holdout_fraction"));
}

}  // namespace
}  // namespace fmpc
