#include "core/pid/tuner.h"

#include <cmath>

#include "gtest/gtest.h"

namespace fmpc {
namespace {

TEST(Tuner, FindsTheMinimumOfASmoothCost) {
  const LoopCost cost = [](const std::vector<PidTuning>& t) -> absl::StatusOr<double> {
    return std::pow(std::log(-t[0].kc / 3.0), 2) + std::pow(std::log(t[0].tau_i / 5.0), 2) +
           std::pow(std::log(t[0].tau_d / 0.5), 2) + 1.0;
  };
  TunerOptions o;
  o.max_evaluations = 600;
  absl::StatusOr<TunerSummary> s = TuneLoops({{-1.0, 1.0, 1.0, 10.0}}, cost, o);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->termination, TunerSummary::Termination::kConverged) << s->message;
  EXPECT_NEAR(s->best[0].kc, -3.0, 0.02);  // the sign of Kc is kept
  EXPECT_NEAR(s->best[0].tau_i, 5.0, 0.03);
  EXPECT_NEAR(s->best[0].tau_d, 0.5, 0.01);
  EXPECT_EQ(s->best[0].derivative_filter, 10.0);
  EXPECT_LE(s->best_cost, s->initial_cost);
}

TEST(Tuner, PiLoopsStayPiAndFailingTrialsAreRejected) {
  const LoopCost cost = [](const std::vector<PidTuning>& t) -> absl::StatusOr<double> {
    if (t[0].kc > 4.0) return absl::InternalError("unstable");  // as a diverging simulation
    return std::pow(t[0].kc - 4.5, 2) + std::pow(std::log(t[1].tau_i), 2);
  };
  absl::StatusOr<TunerSummary> s =
      TuneLoops({{1.0, 3.0, 0.0, 10.0}, {2.0, 3.0, 0.0, 10.0}}, cost, {});
  ASSERT_TRUE(s.ok());
  EXPECT_TRUE(s->best[0].is_pi());
  EXPECT_TRUE(s->best[1].is_pi());
  EXPECT_LE(s->best[0].kc, 4.0);
  EXPECT_GT(s->best[0].kc, 3.5);
  EXPECT_NEAR(s->best[1].tau_i, 1.0, 0.05);
}

TEST(Tuner, InfiniteInitialCostIsReportedAsFailed) {
  const LoopCost cost = [](const std::vector<PidTuning>&) -> absl::StatusOr<double> {
    return HUGE_VAL;
  };
  absl::StatusOr<TunerSummary> s = TuneLoops({{1.0, 1.0, 0.0, 10.0}}, cost, {});
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->termination, TunerSummary::Termination::kFailed);
  EXPECT_EQ(s->best[0].kc, 1.0);
}

TEST(Tuner, RejectsBadArguments) {
  const LoopCost cost = [](const std::vector<PidTuning>&) -> absl::StatusOr<double> { return 1; };
  EXPECT_EQ(TuneLoops({}, cost, {}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TuneLoops({{0.0, 1.0, 0.0, 10.0}}, cost, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TuneLoops({{1.0, 1.0, 0.0, 10.0}}, LoopCost(), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  TunerOptions o;
  o.max_evaluations = 0;
  EXPECT_EQ(TuneLoops({{1.0, 1.0, 0.0, 10.0}}, cost, o).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace fmpc
