#include "core/model/validation.h"

#include <limits>
#include <random>

#include "core/nmpc/linear_predictor.h"
#include "gtest/gtest.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

ModelSpec Spec() {
  return testing::SpecOf({{"y", {0.0, 10.0}}}, {{"u", {0.0, 1.0}}}, 1'000'000, 1, 1);
}

LinearPredictor Plant(double a0, double b0) {
  return *LinearPredictor::Create(
      {Eigen::MatrixXd::Constant(1, 1, a0), Eigen::MatrixXd::Zero(1, 1)},
      {Eigen::MatrixXd::Constant(1, 1, b0), Eigen::MatrixXd::Zero(1, 1)});
}

AlignedSegment Simulate(const LinearPredictor& plant, int rows, int64_t start_us, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> level(0.0, 1.0);
  AlignedSegment seg{start_us, 1'000'000, Eigen::MatrixXd::Zero(rows, 2)};
  for (int k = 0; k < rows; ++k) seg.values(k, 1) = level(rng);
  for (int k = 1; k + 1 < rows; ++k) {
    History h;
    h.y = seg.values.block(k - 1, 0, 2, 1).transpose();
    h.u = seg.values.block(k - 1, 1, 1, 1).transpose();
    seg.values(k + 1, 0) = plant.Step(h, seg.values.row(k).tail(1).transpose())(0);
  }
  return seg;
}

TEST(Validation, SplitHoldoutTakesTheNewestRows) {
  std::vector<AlignedSegment> segs;
  segs.push_back({0, 1'000'000, Eigen::MatrixXd::Zero(600, 2)});
  segs.push_back({700'000'000, 1'000'000, Eigen::MatrixXd::Zero(400, 2)});
  HoldoutSplit split = SplitHoldout(segs, 0.2, 5);
  ASSERT_EQ(split.held_out.size(), 1u);
  EXPECT_EQ(split.held_out[0].rows(), 200);
  EXPECT_EQ(split.held_out[0].start_us, 700'000'000 + 200 * 1'000'000);
  ASSERT_EQ(split.fit.size(), 2u);
  EXPECT_EQ(split.fit[1].rows(), 200);
  // More than the last segment: it goes whole, the one before is split.
  split = SplitHoldout(segs, 0.5, 5);
  ASSERT_EQ(split.held_out.size(), 2u);
  EXPECT_EQ(split.held_out[0].rows() + split.held_out[1].rows(), 500);
  EXPECT_EQ(split.fit.size(), 1u);
  EXPECT_EQ(split.fit[0].rows(), 500);
  // Nothing held out.
  split = SplitHoldout(segs, 0.0, 5);
  EXPECT_TRUE(split.held_out.empty());
  EXPECT_EQ(split.fit.size(), 2u);
}

TEST(Validation, TheTruePlantScoresZeroAndAWrongOneDoesNot) {
  const LinearPredictor plant = Plant(0.8, 2.0);
  const AlignedSegment seg = Simulate(plant, 500, 0, 1);
  ValidationOptions options;
  options.horizon = 10;
  options.max_call_horizon = 37;  // the free run is chained in pieces
  const PredictorScore exact = ScorePredictor(plant, {&seg, 1}, Spec(), options);
  ASSERT_EQ(exact.outputs.size(), 1u);
  EXPECT_LT(exact.outputs[0].one_step, 1e-12);
  EXPECT_LT(exact.outputs[0].horizon, 1e-12);
  EXPECT_LT(exact.outputs[0].free_run, 1e-12);
  const PredictorScore wrong = ScorePredictor(Plant(0.7, 2.0), {&seg, 1}, Spec(), options);
  EXPECT_GT(wrong.outputs[0].one_step, 1e-3);
  // Errors accumulate with the horizon and more so in free run.
  EXPECT_GT(wrong.outputs[0].horizon, wrong.outputs[0].one_step);
  EXPECT_GT(wrong.outputs[0].free_run, wrong.outputs[0].one_step);
  EXPECT_DOUBLE_EQ(wrong.worst_pct.free_run, 100.0 * wrong.outputs[0].free_run / 10.0);
}

TEST(Validation, ADivergingPredictorScoresInfinity) {
  const AlignedSegment seg = Simulate(Plant(0.8, 2.0), 3000, 0, 2);
  const PredictorScore score =
      ScorePredictor(Plant(1.5, 2.0), {&seg, 1}, Spec(), ValidationOptions{});
  EXPECT_TRUE(std::isinf(score.outputs[0].free_run));
  EXPECT_TRUE(std::isinf(score.worst_pct.free_run));
}

ValidationReport Report(double model_free, double arx_free) {
  ValidationReport r;
  r.validated = true;
  r.horizon = 10;
  r.model.worst_pct = {1.0, 2.0, model_free};
  r.arx.worst_pct = {1.0, 2.0, arx_free};
  return r;
}

TEST(Validation, GateComparesWithArxAndTheActiveVersion) {
  EXPECT_TRUE(JudgeActivation(Report(3.0, 3.0), 0.0).pass);
  GateVerdict v = JudgeActivation(Report(4.1, 2.3), 0.0);
  EXPECT_FALSE(v.pass);
  EXPECT_EQ(v.reason, "free-run RMSE 4.1 % of span, ARX 2.3 % of span");
  EXPECT_TRUE(JudgeActivation(Report(4.1, 2.3), 1.0).pass);  // within a 100 % margin
  // Rounding between two exact fits is not a worse model.
  EXPECT_TRUE(JudgeActivation(Report(2e-12, 1e-12), 0.0).pass);
  ValidationReport r = Report(2.0, 3.0);
  r.has_active = true;
  r.active.worst_pct = {1.0, 1.5, 1.0};
  v = JudgeActivation(r, 0.0);
  EXPECT_FALSE(v.pass);
  EXPECT_NE(v.reason.find("active version"), std::string::npos);
  EXPECT_NE(v.reason.find("10-step RMSE"), std::string::npos);
  // A diverging model never passes; an unvalidated build is not judged.
  EXPECT_FALSE(JudgeActivation(Report(std::numeric_limits<double>::infinity(), 3.0), 0.0).pass);
  r = ValidationReport{};
  EXPECT_TRUE(JudgeActivation(r, 0.0).pass);
}

// Too short a hold-out for one N0-step window: the gate cannot judge the model as far as the
// controller looks, so it does not activate it.
TEST(Validation, AHoldOutTooShortForTheHorizonIsRefused) {
  ValidationReport r = Report(1.0, 2.0);
  r.holdout_rows = 13;
  r.model.worst_pct.horizon = std::numeric_limits<double>::quiet_NaN();
  r.arx.worst_pct.horizon = std::numeric_limits<double>::quiet_NaN();
  const GateVerdict v = JudgeActivation(r, 0.0);
  EXPECT_FALSE(v.pass);
  EXPECT_EQ(v.reason,
            "the hold-out (13 rows) is too short for a 10-step check; rebuild with more history, "
            "or activate by hand");
}

TEST(Validation, OptionsNameTheField) {
  ValidationOptions o;
  o.holdout_fraction = 0.95;
  EXPECT_NE(o.Validate().message().find("holdout_fraction"), std::string::npos);
  o = ValidationOptions{};
  o.horizon = 0;
  EXPECT_NE(o.Validate().message().find("horizon"), std::string::npos);
}

}  // namespace
}  // namespace fmpc
