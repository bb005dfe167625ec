// A prediction outside the range the model was built for is flagged, and never acted on.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

// The ARX model of the linear first-order test plant, y_{k+1} = 0.9 y_k + 0.8 u_k (y ranged
// [0, 10], so the trusted band is [−1, 11]): its predictions are exact, so the steps that leave
// the band are known in advance.
class RangeGuard : public testing::FirstOrderPlantServer {
 protected:
  void SetUp() override {
    StartWithHistory(600);
    fmpc::v1::ModelSpec spec = testing::FirstOrderModel("arx");
    spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_ARX);
    ASSERT_TRUE(testing::CreateModel(*admin_, spec).ok());
    absl::StatusOr<fmpc::v1::BuildStatistics> built = testing::Rebuild(*admin_, "arx");
    ASSERT_TRUE(built.ok()) << built.status();
  }
  // y_k = y and u_{k−1} = u, with y_{k−1} the value the plant passed through to reach y_k: a
  // window the plant could have produced (the data admit more than one exact ARX, which agree on
  // such windows only).
  static fmpc::v1::Window WindowAt(double y, double u) {
    fmpc::v1::Window w;
    fmpc::v1::TagValues* ys = w.add_series();
    ys->set_tag("y");
    ys->add_values((y - 0.8 * u) / 0.9);
    ys->add_values(y);
    fmpc::v1::TagValues* us = w.add_series();
    us->set_tag("u");
    us->add_values(u);
    return w;
  }
  fmpc::v1::OptimizeMoveResponse Move(double y, double u, double set_point) {
    fmpc::v1::OptimizeMoveRequest r = testing::MoveRequestOf("arx", "y", set_point);
    *r.mutable_window() = WindowAt(y, u);
    fmpc::v1::OptimizeMoveResponse response;
    const grpc::Status s =
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return response;
  }
};

using Coverage = RangeGuard;
using Safety = RangeGuard;

TEST_F(Coverage, OutOfRangePredictionIsFlagged) {
  fmpc::v1::PredictRequest r;
  r.set_model("arx");
  r.set_horizon(3);
  *r.mutable_window() = WindowAt(12.0, 0.5);
  fmpc::v1::TagValues* u = r.add_planned_inputs();
  u->set_tag("u");
  u->add_values(1.0);
  fmpc::v1::PredictResponse response;
  auto context = op_->NewContext();
  ASSERT_TRUE(op_->control().Predict(context.get(), r, &response).ok());
  // 11.6, 11.24, 10.916: the first two leave [−1, 11].
  ASSERT_EQ(response.predicted_outputs(0).values_size(), 3);
  EXPECT_NEAR(response.predicted_outputs(0).values(0), 11.6, 1e-6);
  EXPECT_EQ(response.out_of_range_steps(), 2);
  EXPECT_TRUE(response.extrapolated());
  EXPECT_EQ(response.extrapolated_steps(), 3);  // y and u beyond anything in the data

  *r.mutable_window() = WindowAt(5.0, 0.5);
  r.mutable_planned_inputs(0)->set_values(0, 0.5);
  context = op_->NewContext();
  ASSERT_TRUE(op_->control().Predict(context.get(), r, &response).ok());
  EXPECT_EQ(response.out_of_range_steps(), 0);
  EXPECT_FALSE(response.extrapolated());
}

// The served ARX's coverage is the data density of the network fitted on the same rows: windows
// the identification data hold (the fitted 80 %, the plan the input the data applied next) are
// covered; operating points 20 % of span beyond anything the data showed are not.
TEST_F(Coverage, ServedArxKnowsWhereItsDataAre) {
  const fmpc::v1::IngestBatch data = testing::FirstOrderPlantData(600)[0];
  auto value = [&](int k, int tag) { return data.samples(2 * k + tag).value(); };  // 0 y, 1 u
  // Coverage of the first step from the window (y_{k-1}, y_k; u_{k-1}) with u_k planned.
  auto coverage = [&](double y_prev, double y, double u_prev, double u) {
    fmpc::v1::PredictRequest r;
    r.set_model("arx");
    r.set_horizon(1);
    fmpc::v1::TagValues* ys = r.mutable_window()->add_series();
    ys->set_tag("y");
    ys->add_values(y_prev);
    ys->add_values(y);
    fmpc::v1::TagValues* us = r.mutable_window()->add_series();
    us->set_tag("u");
    us->add_values(u_prev);
    fmpc::v1::TagValues* plan = r.add_planned_inputs();
    plan->set_tag("u");
    plan->add_values(u);
    fmpc::v1::PredictResponse response;
    const grpc::Status status =
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, r, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response.coverage_size() == 1 ? response.coverage(0) : -1.0;
  };
  std::vector<double> inside;
  double y_top = -1e300, y_bottom = 1e300, u_top = -1e300, u_bottom = 1e300;
  for (int k = 1; k < 480; ++k) {
    y_top = std::max(y_top, value(k, 0));
    y_bottom = std::min(y_bottom, value(k, 0));
    u_top = std::max(u_top, value(k, 1));
    u_bottom = std::min(u_bottom, value(k, 1));
    if (k % 23 == 10) {
      inside.push_back(coverage(value(k - 1, 0), value(k, 0), value(k - 1, 1), value(k, 1)));
    }
  }
  ASSERT_EQ(inside.size(), 21u);
  std::sort(inside.begin(), inside.end());
  EXPECT_GE(inside[inside.size() / 2], 0.8);
  // y spans 10, u spans 1: above the data in the input, below it in the output, both at once.
  for (const auto& [y, u] : {std::pair{y_top, u_top + 0.2}, std::pair{y_bottom - 2.0, u_bottom},
                             std::pair{y_top + 2.0, u_top + 0.2}}) {
    EXPECT_LE(coverage(y, y, u, u), 0.2) << "y " << y << " u " << u;
  }
}

TEST_F(Safety, NoMoveFromFlaggedPrediction) {
  // The set point is above the range: the optimal plan drives y out of the band, so the
  // server holds u_{k−1} = 0.5 and says why.
  fmpc::v1::OptimizeMoveResponse held = Move(12.0, 0.5, 11.8);
  EXPECT_TRUE(held.range_guard_held());
  ASSERT_EQ(held.move_size(), 1);
  EXPECT_EQ(held.move(0).value(), 0.5);
  for (double v : held.plan(0).values()) EXPECT_EQ(v, 0.5);
  EXPECT_EQ(held.summary().rung(), fmpc::v1::FALLBACK_RUNG_HOLD_LAST_INPUT);
  EXPECT_THAT(held.summary().message(), HasSubstr("outside [-1, 11]"));
  // The held input's own prediction, 0.9·12 + 0.8·0.5 = 11.2 at the first step, still leaves it.
  EXPECT_NEAR(held.predicted_outputs(0).values(0), 11.2, 1e-6);
  EXPECT_GE(held.out_of_range_steps(), 1);

  // Inside the range nothing is held.
  fmpc::v1::OptimizeMoveResponse free = Move(5.0, 0.5, 6.0);
  EXPECT_FALSE(free.range_guard_held());
  EXPECT_EQ(free.out_of_range_steps(), 0);
  EXPECT_NE(free.summary().rung(), fmpc::v1::FALLBACK_RUNG_HOLD_LAST_INPUT);
}

// A rule model whose plan leaves the band hands the move to the version's ARX when the ARX's plan
// stays inside. On a window rising by 2.5 per sample, the increments of χ{S} (exact for this
// linear plant: Δy_{k+1} = 0.9 Δy_k + 0.8 Δu_k) carry y past 11 at the first step whatever the
// rate-limited move does, while the ARX, in levels, brings it down towards the set point.
TEST_F(Safety, ArxRungTakesOverFromAFlaggedRuleModel) {
  fmpc::v1::ModelSpec spec = testing::FirstOrderModel("chi");
  spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR);
  ASSERT_TRUE(testing::CreateModel(*admin_, spec).ok());
  absl::StatusOr<fmpc::v1::BuildStatistics> built = testing::Rebuild(*admin_, "chi");
  ASSERT_TRUE(built.ok()) << built.status();
  ASSERT_TRUE(built->activated()) << built->activation_note();

  fmpc::v1::OptimizeMoveRequest r = testing::MoveRequestOf("chi", "y", 6.0);
  fmpc::v1::Window* w = r.mutable_window();
  fmpc::v1::TagValues* ys = w->add_series();
  ys->set_tag("y");
  ys->add_values(8.0);
  ys->add_values(10.5);
  fmpc::v1::TagValues* us = w->add_series();
  us->set_tag("u");
  us->add_values(0.5);
  fmpc::v1::OptimizeMoveResponse response;
  const grpc::Status s =
      CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(response.summary().rung(), fmpc::v1::FALLBACK_RUNG_ARX) << response.summary().message();
  EXPECT_THAT(response.summary().message(), HasSubstr("ARX rung: the model's plan predicts y = "));
  EXPECT_THAT(response.summary().message(), HasSubstr("outside [-1, 11]"));
  EXPECT_FALSE(response.range_guard_held());
  EXPECT_EQ(response.out_of_range_steps(), 0);
  ASSERT_EQ(response.move_size(), 1);
  EXPECT_LT(response.move(0).value(), 0.5);         // down, towards the set point
  EXPECT_GE(response.move(0).value(), 0.4 - 1e-9);  // the default rate limit
  for (double y : response.predicted_outputs(0).values()) {
    EXPECT_GE(y, -1.0);
    EXPECT_LE(y, 11.0);
  }

  // The same window on the model served by the ARX: there is no second model to hand over to.
  *r.mutable_model() = "arx";
  fmpc::v1::OptimizeMoveResponse own;
  ASSERT_TRUE(
      CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &own).ok());
  EXPECT_NE(own.summary().rung(), fmpc::v1::FALLBACK_RUNG_ARX);
}

// Already outside the band with the input at its top: holding would keep the output out (12.5,
// 12.05, …) while the plan, lowering the input at the default rate, brings it back sooner — so the
// plan stands, and the answer says why.
TEST_F(Safety, APlantAlreadyOutsideTheBandIsBroughtBack) {
  const fmpc::v1::OptimizeMoveResponse r = Move(13.0, 1.0, 5.0);
  EXPECT_FALSE(r.range_guard_held());
  ASSERT_EQ(r.move_size(), 1);
  EXPECT_LT(r.move(0).value(), 1.0);
  EXPECT_GE(r.move(0).value(), 0.9 - 1e-9);  // the default rate limit
  EXPECT_NE(r.summary().rung(), fmpc::v1::FALLBACK_RUNG_HOLD_LAST_INPUT);
  EXPECT_THAT(r.summary().message(), HasSubstr("the plan strays less"));
  EXPECT_GE(r.out_of_range_steps(), 1);  // still flagged: the model is outside its data
}

// A spec without du_max still gets a rate limit: 10 % of the input's span per sample.
TEST_F(Safety, DefaultRateLimitBoundsTheMove) {
  // Far below the set point: the optimum wants u at its top (1.0) at once.
  const fmpc::v1::OptimizeMoveResponse r = Move(2.0, 0.2, 9.5);
  EXPECT_FALSE(r.range_guard_held());
  ASSERT_EQ(r.move_size(), 1);
  EXPECT_GT(r.move(0).value(), 0.25);
  EXPECT_LE(r.move(0).value(), 0.2 + 0.1 + 1e-9);
  double previous = 0.2;
  for (double v : r.plan(0).values()) {
    EXPECT_LE(std::abs(v - previous), 0.1 + 1e-9);
    previous = v;
  }
}

// One horizon limit, the server's: every predictor accepts it and a longer request is refused
// naming `horizon`, whatever the model's variant.
TEST(Horizon, TheServersLimitIsTheOneLimit) {
  testing::TempDir dir;
  ServerConfig config = testing::TestConfig(dir.path(), /*with_tokens=*/true);
  config.max_horizon = 500;
  testing::TestServer server(config);
  auto admin = server.Connect(testing::kAdminToken);
  auto op = server.Connect(testing::kOperatorToken);
  ASSERT_TRUE(testing::IngestBatches(*server.Connect(testing::kHistorianToken),
                                     testing::FirstOrderPlantData(600))
                  .ok());
  for (fmpc::v1::PredictorVariant v :
       {fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR, fmpc::v1::PREDICTOR_VARIANT_RAW}) {
    const std::string name = "h" + std::to_string(static_cast<int>(v));
    fmpc::v1::ModelSpec spec = testing::FirstOrderModel(name);
    spec.set_predictor(v);
    ASSERT_TRUE(testing::CreateModel(*admin, spec).ok());
    ASSERT_TRUE(testing::Rebuild(*admin, name).ok());
    for (int horizon : {300, 500, 501}) {
      fmpc::v1::PredictRequest r = testing::PredictRequestOf(name, horizon, "u", 0.5);
      fmpc::v1::PredictResponse response;
      const grpc::Status s =
          CallUnary(*op, op->control(), &fmpc::v1::Control::Stub::Predict, r, &response);
      if (horizon <= 500) {
        EXPECT_TRUE(s.ok()) << name << " " << horizon << ": " << s.error_message();
        EXPECT_EQ(response.predicted_outputs(0).values_size(), horizon);
      } else {
        EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
        EXPECT_THAT(s.error_message(), HasSubstr("horizon: must be in [1, 500]"));
      }
    }
  }
}

}  // namespace
}  // namespace fmpc
