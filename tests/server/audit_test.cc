// The audit trail of moves (Control.ListMoves) and the controller reset (ResetController),
// through a real server on loopback with a real SQLite file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

class Audit : public testing::FirstOrderPlantServer {
 protected:
  void Start(int64_t moves_per_model) {
    ServerConfig config = Config();
    config.audit_moves_per_model = moves_per_model;
    StartWithModel(2000, config);
  }

  // `horizon` > 0: an override of N0 (another controller than the defaults').
  fmpc::v1::OptimizeMoveResponse Move(double set_point, int horizon = 0) const {
    fmpc::v1::OptimizeMoveRequest r = testing::MoveRequestOf("plant", "y", set_point);
    if (horizon > 0) r.mutable_overrides()->set_prediction_horizon(horizon);
    fmpc::v1::OptimizeMoveResponse response;
    const grpc::Status s =
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return response;
  }

  grpc::Status List(const Connection& c, int limit, int64_t before_id,
                    fmpc::v1::ListMovesResponse* out, const std::string& model = "plant") const {
    fmpc::v1::ListMovesRequest r;
    r.set_model(model);
    r.set_limit(limit);
    r.set_before_id(before_id);
    out->Clear();
    auto context = c.NewContext();
    return c.control().ListMoves(context.get(), r, out);
  }

  // Records are committed with the next write group after the answer: wait until the newest
  // one is `last` (records are committed in answer order: one solver thread, one writer queue).
  fmpc::v1::ListMovesResponse WaitForNewest(const fmpc::v1::OptimizeMoveResponse& last) const {
    fmpc::v1::ListMovesResponse listed;
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (std::chrono::steady_clock::now() < give_up) {
      EXPECT_TRUE(List(*op_, 0, 0, &listed).ok());
      if (listed.moves_size() > 0 &&
          listed.moves(0).response().SerializeAsString() == last.SerializeAsString()) {
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return listed;
  }

  grpc::Status Reset(const std::string& model, bool* had_state) const {
    fmpc::v1::ResetControllerRequest r;
    r.set_model(model);
    fmpc::v1::ResetControllerResponse response;
    grpc::Status s =
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::ResetController, r, &response);
    *had_state = response.had_state();
    return s;
  }
};

TEST_F(Audit, EveryMoveIsRecorded) {
  ASSERT_NO_FATAL_FAILURE(Start(/*moves_per_model=*/3));
  const int64_t from_us = absl::ToUnixMicros(absl::Now());
  std::vector<fmpc::v1::OptimizeMoveResponse> answers;
  for (double set_point : {4.0, 4.5, 5.0, 5.5, 6.0}) answers.push_back(Move(set_point));
  const int64_t to_us = absl::ToUnixMicros(absl::Now());

  // The newest three (the retention), newest first, each exactly as answered.
  fmpc::v1::ListMovesResponse listed = WaitForNewest(answers.back());
  ASSERT_EQ(listed.moves_size(), 3);
  for (int i = 0; i < 3; ++i) {
    const fmpc::v1::MoveRecord& m = listed.moves(i);
    const fmpc::v1::OptimizeMoveResponse& answered = answers[static_cast<size_t>(4 - i)];
    EXPECT_EQ(m.model(), "plant");
    EXPECT_EQ(m.caller(), "console");  // the operator token's name
    ASSERT_EQ(m.set_points_size(), 1);
    EXPECT_EQ(m.set_points(0).tag(), "y");
    EXPECT_EQ(m.set_points(0).value(), 6.0 - 0.5 * i);
    EXPECT_EQ(m.response().SerializeAsString(), answered.SerializeAsString()) << i;
    EXPECT_EQ(m.response().rule_set_version(), 1);
    EXPECT_GE(m.time_us(), from_us);
    EXPECT_LE(m.time_us(), to_us + 1'000'000);
    if (i > 0) {
      EXPECT_LT(m.id(), listed.moves(i - 1).id());
      EXPECT_LE(m.time_us(), listed.moves(i - 1).time_us());
    }
  }
  // Paging back from an id.
  fmpc::v1::ListMovesResponse page;
  ASSERT_TRUE(List(*op_, 2, listed.moves(0).id(), &page).ok());
  ASSERT_EQ(page.moves_size(), 2);
  EXPECT_EQ(page.moves(0).id(), listed.moves(1).id());
  EXPECT_EQ(page.moves(1).id(), listed.moves(2).id());

  // Errors name the field; the historian role may not read the trail.
  grpc::Status s = List(*op_, 0, 0, &page, "nope");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_THAT(s.error_message(), HasSubstr("model: no model named"));
  s = List(*op_, 10001, 0, &page);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("limit: must be in [0, 10000], got 10001"));
  s = List(*op_, 0, -1, &page);
  EXPECT_THAT(s.error_message(), HasSubstr("before_id: must be >= 0"));
  EXPECT_EQ(List(*hist_, 0, 0, &page).error_code(), grpc::StatusCode::PERMISSION_DENIED);

  // Deleting the model deletes its trail.
  fmpc::v1::DeleteModelRequest del;
  del.set_name("plant");
  ASSERT_TRUE(
      testing::StatusOf(*admin_, admin_->models(), &fmpc::v1::Models::Stub::DeleteModel, del).ok());
  ASSERT_TRUE(testing::CreateModel(*admin_, testing::FirstOrderModel("plant")).ok());
  ASSERT_TRUE(List(*op_, 0, 0, &page).ok());
  EXPECT_EQ(page.moves_size(), 0);
}

// After ResetController the next move is the one a fresh server gives for the same window.
TEST_F(Audit, ResetControllerStartsAsAFreshServer) {
  ASSERT_NO_FATAL_FAILURE(Start(/*moves_per_model=*/100));
  const fmpc::v1::OptimizeMoveResponse first = Move(6.0);
  for (int i = 0; i < 3; ++i) Move(6.0);  // the observer and the warm start move on
  bool had_state = false;
  ASSERT_TRUE(Reset("plant", &had_state).ok());
  EXPECT_TRUE(had_state);
  const fmpc::v1::OptimizeMoveResponse again = Move(6.0);
  ASSERT_EQ(again.move_size(), 1);
  EXPECT_EQ(again.move(0).value(), first.move(0).value());
  EXPECT_EQ(again.summary().iterations(), first.summary().iterations());

  ASSERT_TRUE(Reset("plant", &had_state).ok());
  ASSERT_TRUE(Reset("plant", &had_state).ok());
  EXPECT_FALSE(had_state);  // nothing held since the last reset
  grpc::Status s = Reset("nope", &had_state);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_THAT(s.error_message(), HasSubstr("no model named"));
}

// An ad-hoc call with other overrides (an engineer's `fmpc move --horizon 5`) gets its own
// controller: the loop's next move is the one it would have been without it.
TEST_F(Audit, AnAdHocMoveDoesNotDisturbTheLoop) {
  ASSERT_NO_FATAL_FAILURE(Start(/*moves_per_model=*/100));
  bool had_state = false;
  const fmpc::v1::OptimizeMoveResponse a1 = Move(6.0);
  const fmpc::v1::OptimizeMoveResponse a2 = Move(6.0);
  ASSERT_TRUE(Reset("plant", &had_state).ok());
  const fmpc::v1::OptimizeMoveResponse b1 = Move(6.0);
  const fmpc::v1::OptimizeMoveResponse adhoc = Move(6.0, /*horizon=*/5);
  const fmpc::v1::OptimizeMoveResponse b2 = Move(6.0);
  // Everything but the solve's wall time.
  auto same = [](fmpc::v1::OptimizeMoveResponse x, fmpc::v1::OptimizeMoveResponse y) {
    x.mutable_summary()->clear_solve_time_us();
    y.mutable_summary()->clear_solve_time_us();
    return x.SerializeAsString() == y.SerializeAsString();
  };
  EXPECT_TRUE(same(b1, a1));
  EXPECT_TRUE(same(b2, a2)) << "the ad-hoc call changed the loop's controller";
  EXPECT_FALSE(same(a2, a1));  // the state did move on between the loop's calls
  EXPECT_EQ(adhoc.plan(0).values_size(), 5);
}

}  // namespace
}  // namespace fmpc
