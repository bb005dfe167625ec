// A model created without orders gets them from the history: never shorter than the dead time.
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "plants/closed_loop.h"
#include "plants/scenario.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

// The heater's identification runs (random steps of the valve, 2 % measurement noise, two
// ambient temperatures), one after the other on the historian's clock.
std::vector<fmpc::v1::IngestBatch> HeaterHistory() {
  absl::StatusOr<Scenario> scenario = FindScenario("ident_heater");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  absl::StatusOr<std::vector<Trajectory>> runs = RunIdentification(*scenario);
  EXPECT_TRUE(runs.ok()) << runs.status();
  std::vector<fmpc::v1::IngestBatch> batches;
  int64_t t0 = 0;
  const auto ts_us = static_cast<int64_t>(scenario->sample_period * 1e6);
  for (const Trajectory& run : *runs) {
    fmpc::v1::IngestBatch batch;
    for (Eigen::Index k = 0; k < run.t.size(); ++k) {
      const int64_t t = t0 + k * ts_us;
      for (const auto& [tag, value] :
           {std::pair<const char*, double>{"TI-201", run.y_measured(0, k)},
            {"HIC-201.OP", run.u(0, k)}}) {
        fmpc::v1::Sample* s = batch.add_samples();
        s->set_tag(tag);
        s->set_timestamp_us(t);
        s->set_value(value);
      }
    }
    batches.push_back(std::move(batch));
    t0 += (run.t.size() + 100) * ts_us;  // a gap between the runs
  }
  return batches;
}

// What a user knows of the heater: tags, ranges and Ts.
fmpc::v1::ModelSpec HeaterSpec() {
  fmpc::v1::ModelSpec spec;
  spec.set_name("heater");
  auto* y = spec.add_outputs();
  y->set_tag("TI-201");
  y->set_range_lo(20.0);
  y->set_range_hi(100.0);
  auto* u = spec.add_inputs();
  u->set_tag("HIC-201.OP");
  u->set_range_lo(0.0);
  u->set_range_hi(100.0);
  spec.set_sample_period_s(10.0);
  return spec;
}

class OrdersServer : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = std::make_unique<testing::TestServer>(testing::TestConfig(dir_.path(), true));
    admin_ = server_->Connect(testing::kAdminToken);
  }
  grpc::Status Create(const fmpc::v1::ModelSpec& spec, fmpc::v1::Model* response) {
    fmpc::v1::CreateModelRequest request;
    *request.mutable_spec() = spec;
    auto context = admin_->NewContext();
    return admin_->models().CreateModel(context.get(), request, response);
  }
  testing::TempDir dir_;
  std::unique_ptr<testing::TestServer> server_;
  std::unique_ptr<Connection> admin_;
};

using Orders = OrdersServer;

TEST_F(Orders, AutoFindsDeadTime) {
  ASSERT_TRUE(
      testing::IngestBatches(*server_->Connect(testing::kHistorianToken), HeaterHistory()).ok());
  fmpc::v1::Model model;
  const grpc::Status s = Create(HeaterSpec(), &model);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_TRUE(model.has_orders_choice());
  const fmpc::v1::OrdersChoice& c = model.orders_choice();
  ASSERT_EQ(c.dead_times_size(), 1);
  EXPECT_EQ(c.dead_times(0).tag(), "HIC-201.OP");
  // 30 s of dead time at Ts 10 s.
  EXPECT_GE(c.dead_times(0).samples(), 2);
  EXPECT_LE(c.dead_times(0).samples(), 4);
  EXPECT_GE(model.spec().input_order(), c.dead_times(0).samples());
  EXPECT_GE(model.spec().output_order(), 1);
  EXPECT_GT(c.candidates_size(), 1);
  EXPECT_GT(c.holdout_rows(), 0);
  EXPECT_EQ(c.samples_read(), 2 * 2 * 2001);

  // The chosen orders are the stored ones; a rebuild with them passes its validation.
  fmpc::v1::GetModelRequest get;
  get.set_name("heater");
  fmpc::v1::Model stored;
  ASSERT_TRUE(
      CallUnary(*admin_, admin_->models(), &fmpc::v1::Models::Stub::GetModel, get, &stored).ok());
  EXPECT_EQ(stored.spec().input_order(), model.spec().input_order());
  EXPECT_EQ(stored.spec().output_order(), model.spec().output_order());
  EXPECT_FALSE(stored.has_orders_choice());
  fmpc::v1::RebuildRuleSetRequest rebuild;
  rebuild.set_model("heater");
  absl::StatusOr<fmpc::v1::BuildStatistics> built = testing::RebuildWith(*admin_, rebuild);
  ASSERT_TRUE(built.ok()) << built.status();
}

TEST_F(Orders, AutoWithoutHistoryNamesTheTagAndCreatesNothing) {
  fmpc::v1::Model model;
  const grpc::Status s = Create(HeaterSpec(), &model);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(), AllOf(HasSubstr("spec.output_order"), HasSubstr("TI-201")));
  fmpc::v1::GetModelRequest get;
  get.set_name("heater");
  EXPECT_EQ(CallUnary(*admin_, admin_->models(), &fmpc::v1::Models::Stub::GetModel, get, &model)
                .error_code(),
            grpc::StatusCode::NOT_FOUND);
}

TEST_F(Orders, GivenOrdersAreKept) {
  fmpc::v1::ModelSpec spec = HeaterSpec();
  spec.set_output_order(2);
  spec.set_input_order(4);
  fmpc::v1::Model model;
  const grpc::Status s = Create(spec, &model);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(model.spec().output_order(), 2);
  EXPECT_EQ(model.spec().input_order(), 4);
  EXPECT_FALSE(model.has_orders_choice());
}

}  // namespace
}  // namespace fmpc
