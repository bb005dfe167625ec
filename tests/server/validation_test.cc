// Every rebuild validates itself on the newest part of its range and is activated only when it
// predicts no worse than the least-squares ARX baseline and the active version.
#include <cmath>
#include <memory>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// The first-order test plant is linear: the ARX baseline fits it exactly, and so does the
// local-linear χ{S} in joint mode (increments of an LTI plant are homogeneous), while the raw
// rules R1 only interpolate it: a RAW model validates worse than the ARX, the others do not.
class Validation : public testing::FirstOrderPlantServer {
 protected:
  void SetUp() override { StartWithHistory(1000); }
  absl::StatusOr<fmpc::v1::BuildStatistics> Rebuild(const std::string& model, bool force) {
    fmpc::v1::RebuildRuleSetRequest request;
    request.set_model(model);
    request.set_force_activation(force);
    return testing::RebuildWith(*admin_, request);
  }
  fmpc::v1::ListRuleSetsResponse List(const std::string& model) {
    fmpc::v1::ListRuleSetsRequest request;
    request.set_model(model);
    fmpc::v1::ListRuleSetsResponse response;
    EXPECT_TRUE(CallUnary(*admin_, admin_->models(), &fmpc::v1::Models::Stub::ListRuleSets, request,
                          &response)
                    .ok());
    return response;
  }
  grpc::Status Predict(const std::string& model, fmpc::v1::PredictResponse* response) {
    fmpc::v1::PredictRequest r = testing::PredictRequestOf(model, 3, "u", 0.5);
    auto context = op_->NewContext();
    return op_->control().Predict(context.get(), r, response);
  }
};

TEST_F(Validation, RebuildReportsHoldoutAgainstArx) {
  ASSERT_TRUE(testing::CreateModel(*admin_, testing::FirstOrderModel("plant")).ok());
  absl::StatusOr<fmpc::v1::BuildStatistics> built = Rebuild("plant", /*force=*/false);
  ASSERT_TRUE(built.ok()) << built.status();
  const fmpc::v1::ValidationReport& v = built->validation();
  ASSERT_TRUE(v.validated()) << v.note();
  EXPECT_NEAR(static_cast<double>(v.holdout_rows()), 200.0, 2.0);
  EXPECT_NEAR(static_cast<double>(v.fit_rows() + v.holdout_rows()), 1000.0, 2.0);
  EXPECT_EQ(v.holdout_from_us(), v.fit_rows() * 1'000'000);
  EXPECT_EQ(v.horizon(), 10);
  for (const fmpc::v1::PredictorScore* score : {&v.model(), &v.arx()}) {
    ASSERT_EQ(score->outputs_size(), 1);
    EXPECT_EQ(score->outputs(0).tag(), "y");
    EXPECT_EQ(score->outputs(0).span(), 10.0);
    for (double e : {score->outputs(0).one_step(), score->outputs(0).horizon(),
                     score->outputs(0).free_run()}) {
      EXPECT_TRUE(std::isfinite(e) && e >= 0.0) << e;
    }
    EXPECT_DOUBLE_EQ(score->worst_percent_of_span().free_run(),
                     10.0 * score->outputs(0).free_run());
  }
  // The plant is the ARX's own structure: its errors are rounding, and so are χ{S}'s.
  EXPECT_LT(v.arx().outputs(0).free_run(), 1e-6);
  EXPECT_LT(v.model().outputs(0).one_step(), 1e-6);
  EXPECT_TRUE(v.gate_passed()) << v.gate_reason();
  EXPECT_TRUE(built->activated());
  EXPECT_FALSE(v.has_active());
  // Stored with the version and listed with it.
  const fmpc::v1::ListRuleSetsResponse list = List("plant");
  ASSERT_EQ(list.rule_sets_size(), 1);
  EXPECT_EQ(list.rule_sets(0).statistics().validation().SerializeAsString(), v.SerializeAsString());
}

fmpc::v1::ModelSpec RawModel(const std::string& name) {
  fmpc::v1::ModelSpec spec = testing::FirstOrderModel(name);
  spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_RAW);
  return spec;
}

TEST_F(Validation, GateRefusesWorseRuleSet) {
  ASSERT_TRUE(testing::CreateModel(*admin_, RawModel("rules")).ok());
  absl::StatusOr<fmpc::v1::BuildStatistics> built = Rebuild("rules", /*force=*/false);
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_FALSE(built->activated());
  EXPECT_FALSE(built->validation().gate_passed());
  EXPECT_THAT(built->activation_note(), StartsWith("not activated: free-run RMSE "));
  EXPECT_THAT(built->activation_note(), HasSubstr("% of span, ARX "));
  const fmpc::v1::ListRuleSetsResponse list = List("rules");
  ASSERT_EQ(list.rule_sets_size(), 1);  // stored ...
  EXPECT_EQ(list.active_version(), 0);  // ... inactive
  fmpc::v1::PredictResponse response;
  EXPECT_EQ(Predict("rules", &response).error_code(), grpc::StatusCode::FAILED_PRECONDITION);

  // The ARX model itself passes, serves, and becomes the reference a later rebuild must meet.
  fmpc::v1::ModelSpec arx = testing::FirstOrderModel("arx");
  arx.set_predictor(fmpc::v1::PREDICTOR_VARIANT_ARX);
  ASSERT_TRUE(testing::CreateModel(*admin_, arx).ok());
  built = Rebuild("arx", /*force=*/false);
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_TRUE(built->activated()) << built->activation_note();
  ASSERT_TRUE(Predict("arx", &response).ok());
  ASSERT_EQ(response.predicted_outputs_size(), 1);
  EXPECT_EQ(response.extrapolated_steps(), 0);
  built = Rebuild("arx", /*force=*/false);
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_TRUE(built->validation().has_active());
  EXPECT_EQ(built->validation().active_version(), 1);
}

TEST_F(Validation, ForceActivatesAnyway) {
  ASSERT_TRUE(testing::CreateModel(*admin_, RawModel("forced")).ok());
  absl::StatusOr<fmpc::v1::BuildStatistics> refused = Rebuild("forced", /*force=*/false);
  ASSERT_TRUE(refused.ok()) << refused.status();
  ASSERT_FALSE(refused->activated());
  absl::StatusOr<fmpc::v1::BuildStatistics> forced = Rebuild("forced", /*force=*/true);
  ASSERT_TRUE(forced.ok()) << forced.status();
  EXPECT_TRUE(forced->activated());
  EXPECT_FALSE(forced->validation().gate_passed());
  EXPECT_THAT(forced->activation_note(), StartsWith("activated by force_activation although "));
  fmpc::v1::PredictResponse response;
  EXPECT_TRUE(Predict("forced", &response).ok());
  // Activating the refused version by hand shows the numbers it was refused with.
  fmpc::v1::ActivateRuleSetRequest request;
  request.set_model("forced");
  request.set_version(refused->rule_set_version());
  fmpc::v1::ActivationResponse activation;
  ASSERT_TRUE(CallUnary(*admin_, admin_->models(), &fmpc::v1::Models::Stub::ActivateRuleSet,
                        request, &activation)
                  .ok());
  EXPECT_EQ(activation.active_version(), refused->rule_set_version());
  EXPECT_EQ(activation.validation().SerializeAsString(), refused->validation().SerializeAsString());
}

// The local model network through the service: built and stored with the version, served, and,
// on the linear plant where the ARX is exact, as good as the ARX, so the gate lets it through
// unforced.
TEST_F(Validation, LocalModelNetworkIsBuiltServedAndGated) {
  fmpc::v1::ModelSpec spec = testing::FirstOrderModel("lmn");
  spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_LOCAL_MODEL_NETWORK);
  ASSERT_TRUE(testing::CreateModel(*admin_, spec).ok());
  absl::StatusOr<fmpc::v1::BuildStatistics> built = Rebuild("lmn", /*force=*/false);
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_TRUE(built->activated()) << built->activation_note();
  ASSERT_TRUE(built->validation().validated());
  fmpc::v1::PredictResponse response;
  ASSERT_TRUE(Predict("lmn", &response).ok());
  ASSERT_EQ(response.predicted_outputs_size(), 1);
  EXPECT_EQ(response.out_of_range_steps(), 0);
}

}  // namespace
}  // namespace fmpc
