// The service's answers to malformed input and to callers without the right token, on a real
// server (loopback port, SQLite file in a temp dir).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A server with tokens, a 1 MiB message limit, a model "plant" with an active rule set built
// from first-order plant data, and a model "empty" without one.
class Api : public testing::FirstOrderPlantServer {
 protected:
  void SetUp() override {
    ServerConfig config = Config();
    config.max_receive_message_bytes = 1 << 20;
    ASSERT_NO_FATAL_FAILURE(StartWithModel(400, config));
    ASSERT_TRUE(testing::CreateModel(*admin_, testing::FirstOrderModel("empty")).ok());
  }

  fmpc::v1::PredictRequest GoodPredict() const {
    return testing::PredictRequestOf("plant", 5, "u", 0.5);
  }
  grpc::Status Predict(const fmpc::v1::PredictRequest& r) const {
    return testing::StatusOf(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, r);
  }
  fmpc::v1::OptimizeMoveRequest GoodMove() const {
    return testing::MoveRequestOf("plant", "y", 5.0);
  }
  grpc::Status Move(const fmpc::v1::OptimizeMoveRequest& r) const {
    return testing::StatusOf(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r);
  }
  grpc::Status Query(const fmpc::v1::QueryRequest& r) const {
    return testing::StatusOf(*hist_, hist_->historian(), &fmpc::v1::Historian::Stub::Query, r);
  }
  grpc::Status Create(const fmpc::v1::ModelSpec& spec) const {
    return testing::CreateModel(*admin_, spec);
  }
  // A call of the good request edited by `edit`, for the tables of refused requests.
  std::function<grpc::Status()> PredictWith(std::function<void(fmpc::v1::PredictRequest*)> edit) {
    return [this, edit] {
      fmpc::v1::PredictRequest r = GoodPredict();
      edit(&r);
      return Predict(r);
    };
  }
  std::function<grpc::Status()> MoveWith(std::function<void(fmpc::v1::OptimizeMoveRequest*)> edit) {
    return [this, edit] {
      fmpc::v1::OptimizeMoveRequest r = GoodMove();
      edit(&r);
      return Move(r);
    };
  }
  std::function<grpc::Status()> SpecWith(std::function<void(fmpc::v1::ModelSpec*)> edit) {
    return [this, edit] {
      fmpc::v1::ModelSpec spec = testing::FirstOrderModel("fresh");
      edit(&spec);
      return Create(spec);
    };
  }
  std::function<grpc::Status()> QueryWith(std::function<void(fmpc::v1::QueryRequest*)> edit) {
    return [this, edit] {
      fmpc::v1::QueryRequest r;
      r.add_tags("y");
      edit(&r);
      return Query(r);
    };
  }
  absl::StatusOr<fmpc::v1::IngestResponse> IngestOne(const fmpc::v1::Sample& s) const {
    fmpc::v1::IngestBatch b;
    *b.add_samples() = s;
    return testing::IngestBatches(*hist_, {b});
  }
};

struct BadCase {
  std::string name;
  std::function<grpc::Status()> call;
  grpc::StatusCode code;
  std::string field;  // expected in the message
};

fmpc::v1::Sample S(const std::string& tag, int64_t t, double v, int quality = 0) {
  fmpc::v1::Sample s;
  s.set_tag(tag);
  s.set_timestamp_us(t);
  s.set_value(v);
  s.set_quality(static_cast<fmpc::v1::Quality>(quality));
  return s;
}

TEST_F(Api, BadInputs) {
  using grpc::StatusCode;
  const std::vector<BadCase> cases = {
      {"predict unknown model", PredictWith([](auto* r) { r->set_model("nope"); }),
       StatusCode::NOT_FOUND, "model"},
      {"predict horizon 0", PredictWith([](auto* r) { r->set_horizon(0); }),
       StatusCode::INVALID_ARGUMENT, "horizon"},
      {"predict horizon 10^6", PredictWith([](auto* r) { r->set_horizon(1000000); }),
       StatusCode::INVALID_ARGUMENT, "horizon"},
      {"predict NaN plan",
       PredictWith([](auto* r) { r->mutable_planned_inputs(0)->set_values(0, kNaN); }),
       StatusCode::INVALID_ARGUMENT, "planned_inputs[0].values[0]"},
      {"predict plan longer than horizon", PredictWith([](auto* r) {
         for (int i = 0; i < 9; ++i) r->mutable_planned_inputs(0)->add_values(0.5);
       }),
       StatusCode::INVALID_ARGUMENT, "planned_inputs[0].values"},
      {"predict missing input", PredictWith([](auto* r) { r->clear_planned_inputs(); }),
       StatusCode::INVALID_ARGUMENT, "planned_inputs"},
      {"predict unknown input tag",
       PredictWith([](auto* r) { r->mutable_planned_inputs(0)->set_tag("v"); }),
       StatusCode::INVALID_ARGUMENT, "planned_inputs[0].tag"},
      {"predict window wrong size", PredictWith([](auto* r) {
         auto* w = r->mutable_window();
         auto* y = w->add_series();
         y->set_tag("y");
         y->add_values(1.0);  // needs n + 1 = 2
         auto* u = w->add_series();
         u->set_tag("u");
         u->add_values(0.5);
       }),
       StatusCode::INVALID_ARGUMENT, "window.series[0]"},
      {"predict window NaN", PredictWith([](auto* r) {
         auto* w = r->mutable_window();
         auto* y = w->add_series();
         y->set_tag("y");
         y->add_values(1.0);
         y->add_values(kNaN);
         auto* u = w->add_series();
         u->set_tag("u");
         u->add_values(0.5);
       }),
       StatusCode::INVALID_ARGUMENT, "window.series[0].values[1]"},
      {"predict negative version", PredictWith([](auto* r) { r->set_rule_set_version(-1); }),
       StatusCode::INVALID_ARGUMENT, "rule_set_version"},
      {"predict absent version", PredictWith([](auto* r) { r->set_rule_set_version(99); }),
       StatusCode::NOT_FOUND, "version"},
      {"predict without rule set", PredictWith([](auto* r) { r->set_model("empty"); }),
       StatusCode::FAILED_PRECONDITION, "no active rule set"},
      {"move NaN set point", MoveWith([](auto* r) { r->mutable_set_points(0)->set_value(kNaN); }),
       StatusCode::INVALID_ARGUMENT, "set_points[0].value"},
      {"move missing set point", MoveWith([](auto* r) { r->clear_set_points(); }),
       StatusCode::INVALID_ARGUMENT, "set_points"},
      {"move horizon 0",
       MoveWith([](auto* r) { r->mutable_overrides()->set_prediction_horizon(0); }),
       StatusCode::INVALID_ARGUMENT, "overrides.prediction_horizon"},
      {"move negative rate limit", MoveWith([](auto* r) {
         auto* l = r->mutable_overrides()->add_input_limits();
         l->set_tag("u");
         l->set_du_max(-1.0);
       }),
       StatusCode::INVALID_ARGUMENT, "overrides.input_limits[0].du_max"},
      {"create without spec",
       [this] {
         return testing::StatusOf(*admin_, admin_->models(), &fmpc::v1::Models::Stub::CreateModel,
                                  fmpc::v1::CreateModelRequest());
       },
       StatusCode::INVALID_ARGUMENT, "spec"},
      {"create range hi <= lo", SpecWith([](auto* s) { s->mutable_outputs(0)->set_range_hi(0.0); }),
       StatusCode::INVALID_ARGUMENT, "spec.outputs[0].range_hi"},
      {"create NaN sample period", SpecWith([](auto* s) { s->set_sample_period_s(kNaN); }),
       StatusCode::INVALID_ARGUMENT, "spec.sample_period_s"},
      {"create order 0", SpecWith([](auto* s) { s->set_output_order(0); }),
       StatusCode::INVALID_ARGUMENT, "spec.output_order"},
      {"create bad name", SpecWith([](auto* s) { s->set_name("a b"); }),
       StatusCode::INVALID_ARGUMENT, "spec.name"},
      {"create duplicate tag", SpecWith([](auto* s) { s->mutable_inputs(0)->set_tag("y"); }),
       StatusCode::INVALID_ARGUMENT, "spec.inputs[0].tag"},
      {"create negative stall_iterations",
       SpecWith([](auto* s) { s->mutable_nmpc()->set_stall_iterations(-1); }),
       StatusCode::INVALID_ARGUMENT, "stall_iterations"},
      {"create stall_iterations above 10000",
       SpecWith([](auto* s) { s->mutable_nmpc()->set_stall_iterations(10001); }),
       StatusCode::INVALID_ARGUMENT, "stall_iterations"},
      {"create observer gain with BIAS", SpecWith([](auto* s) {
         s->mutable_nmpc()->set_disturbance_handling(fmpc::v1::DISTURBANCE_HANDLING_BIAS);
         s->mutable_nmpc()->set_observer_state_gain(0.2);
       }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.observer_state_gain"},
      {"create observer state gain above 1",
       SpecWith([](auto* s) { s->mutable_nmpc()->set_observer_state_gain(1.5); }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.observer_state_gain"},
      {"create observer disturbance gain 0",
       SpecWith([](auto* s) { s->mutable_nmpc()->set_observer_disturbance_gain(0.0); }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.observer_disturbance_gain"},
      {"create observer gains summing above 1", SpecWith([](auto* s) {
         s->mutable_nmpc()->set_observer_state_gain(0.7);
         s->mutable_nmpc()->set_observer_disturbance_gain(0.5);
       }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.observer_state_gain"},
      {"create unknown solver", SpecWith([](auto* s) {
         s->mutable_nmpc()->set_solver(static_cast<fmpc::v1::MoveSolver>(7));
       }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.solver"},
      {"create existing name", SpecWith([](auto* s) { s->set_name("plant"); }),
       StatusCode::ALREADY_EXISTS, "plant"},
      {"get unknown model",
       [this] {
         fmpc::v1::GetModelRequest r;
         r.set_name("nope");
         return testing::StatusOf(*op_, op_->models(), &fmpc::v1::Models::Stub::GetModel, r);
       },
       StatusCode::NOT_FOUND, "nope"},
      {"activate version 0",
       [this] {
         fmpc::v1::ActivateRuleSetRequest r;
         r.set_model("plant");
         return testing::StatusOf(*admin_, admin_->models(),
                                  &fmpc::v1::Models::Stub::ActivateRuleSet, r);
       },
       StatusCode::INVALID_ARGUMENT, "version"},
      {"rollback without history",
       [this] {
         fmpc::v1::RollbackRuleSetRequest r;
         r.set_model("plant");
         return testing::StatusOf(*admin_, admin_->models(),
                                  &fmpc::v1::Models::Stub::RollbackRuleSet, r);
       },
       StatusCode::FAILED_PRECONDITION, "roll back"},
      {"rebuild to <= from",
       [this] {
         fmpc::v1::RebuildRuleSetRequest r;
         r.set_model("plant");
         r.set_from_us(100);
         r.set_to_us(50);
         return testing::RebuildStream(*admin_, r);
       },
       StatusCode::INVALID_ARGUMENT, "to_us"},
      {"rebuild without history",
       [this] {
         fmpc::v1::RebuildRuleSetRequest r;
         r.set_model("plant");
         r.set_from_us(int64_t{1} << 50);
         return testing::RebuildStream(*admin_, r);
       },
       StatusCode::FAILED_PRECONDITION, "history"},
      {"query no tags", QueryWith([](auto* r) { r->clear_tags(); }), StatusCode::INVALID_ARGUMENT,
       "tags"},
      {"query to <= from", QueryWith([](auto* r) {
         r->set_from_us(10);
         r->set_to_us(5);
       }),
       StatusCode::INVALID_ARGUMENT, "to_us"},
      {"query negative limit", QueryWith([](auto* r) { r->set_limit(-1); }),
       StatusCode::INVALID_ARGUMENT, "limit"},
      {"query unknown tag", QueryWith([](auto* r) { r->set_tags(0, "nope"); }),
       StatusCode::NOT_FOUND, "nope"},
      {"ingest oversized message",
       [this] {
         fmpc::v1::IngestBatch b;
         for (int i = 0; i < 60000; ++i) *b.add_samples() = S("oversized-tag-name", i, 1.0);
         auto context = hist_->NewContext();
         fmpc::v1::IngestResponse response;
         auto writer = hist_->historian().Ingest(context.get(), &response);
         writer->Write(b);
         writer->WritesDone();
         return writer->Finish();
       },
       StatusCode::RESOURCE_EXHAUSTED, ""},
      {"bad token",
       [this] {
         auto c = server_->Connect("not-a-valid-token-at-all");
         return testing::StatusOf(*c, c->models(), &fmpc::v1::Models::Stub::ListModels,
                                  fmpc::v1::ListModelsRequest());
       },
       StatusCode::UNAUTHENTICATED, "authorization"},
      {"missing role",
       [this] {
         fmpc::v1::CreateModelRequest r;
         *r.mutable_spec() = testing::FirstOrderModel("x");
         return testing::StatusOf(*hist_, hist_->models(), &fmpc::v1::Models::Stub::CreateModel, r);
       },
       StatusCode::PERMISSION_DENIED, "admin"},
  };
  ASSERT_GE(cases.size(), 20u);
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    const grpc::Status status = c.call();
    EXPECT_EQ(status.error_code(), c.code) << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr(c.field));
  }

  // Per-sample problems are not call errors: the counts say what happened (policy: duplicates
  // replace, out-of-order accepted, invalid samples rejected by index and field).
  {
    fmpc::v1::IngestBatch b;
    *b.add_samples() = S("z", 3000, 1.0);
    *b.add_samples() = S("z", 1000, 2.0);      // out of order: accepted
    *b.add_samples() = S("z", 3000, 3.0);      // duplicate: replaced
    *b.add_samples() = S("z", 4000, kNaN);     // NaN GOOD: rejected
    *b.add_samples() = S("", 5000, 1.0);       // empty tag
    *b.add_samples() = S("z", -1, 1.0);        // negative timestamp
    *b.add_samples() = S("z", 6000, 1.0, 7);   // unknown quality
    *b.add_samples() = S("z", 7000, kNaN, 2);  // NaN BAD: stored
    absl::StatusOr<fmpc::v1::IngestResponse> r = testing::IngestBatches(*hist_, {b});
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->samples(), 8);
    EXPECT_EQ(r->accepted(), 3);
    EXPECT_EQ(r->replaced(), 1);
    EXPECT_EQ(r->rejected(), 4);
    std::vector<std::string> fields;
    for (const auto& e : r->errors()) fields.push_back(e.field());
    EXPECT_THAT(fields, ::testing::ElementsAre("value", "tag", "timestamp_us", "quality"));
  }
  {
    absl::StatusOr<fmpc::v1::IngestResponse> empty = testing::IngestBatches(*hist_, {});
    ASSERT_TRUE(empty.ok()) << empty.status();
    EXPECT_EQ(empty->samples(), 0);
    EXPECT_EQ(empty->batches(), 0);
  }

  // Still healthy, and still answering good calls.
  EXPECT_TRUE(testing::IsServing(*op_));
  EXPECT_TRUE(Predict(GoodPredict()).ok());
}

TEST_F(Api, PredictSeesSamplesAcknowledgedByIngest) {
  fmpc::v1::PredictRequest r = GoodPredict();
  fmpc::v1::PredictResponse before;
  ASSERT_TRUE(CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, r, &before).ok());
  // Two newer samples per tag: the window must end at them on the very next call.
  fmpc::v1::IngestBatch b;
  *b.add_samples() = S("y", 400000000, 3.0);
  *b.add_samples() = S("u", 400000000, 0.5);
  *b.add_samples() = S("y", 401000000, 3.0);
  *b.add_samples() = S("u", 401000000, 0.5);
  ASSERT_TRUE(testing::IngestBatches(*hist_, {b}).ok());
  fmpc::v1::PredictResponse after;
  ASSERT_TRUE(CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, r, &after).ok());
  EXPECT_EQ(after.window_end_timestamp_us(), 401000000);
  EXPECT_LT(before.window_end_timestamp_us(), after.window_end_timestamp_us());
  ASSERT_EQ(after.predicted_outputs_size(), 1);
  EXPECT_EQ(after.predicted_outputs(0).values_size(), 5);
  EXPECT_EQ(after.rule_set_version(), 1);
  // As a loop asks, one sample per period: every answer's window ends at the sample just
  // acknowledged (the server's in-memory tail holds these tags now).
  for (int k = 2; k < 22; ++k) {
    fmpc::v1::IngestBatch next;
    const int64_t t = 400000000 + int64_t{k} * 1000000;
    *next.add_samples() = S("y", t, 3.0);
    *next.add_samples() = S("u", t, 0.5);
    ASSERT_TRUE(testing::IngestBatches(*hist_, {next}).ok());
    fmpc::v1::PredictResponse latest;
    ASSERT_TRUE(
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, r, &latest).ok());
    EXPECT_EQ(latest.window_end_timestamp_us(), t) << k;
  }
}

TEST_F(Api, OptimizeMoveReturnsAMoveWithinTheInputRange) {
  fmpc::v1::OptimizeMoveResponse response;
  grpc::Status status = CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove,
                                  GoodMove(), &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.move_size(), 1);
  EXPECT_EQ(response.move(0).tag(), "u");
  EXPECT_GE(response.move(0).value(), 0.0);
  EXPECT_LE(response.move(0).value(), 1.0);
  EXPECT_NE(response.summary().rung(), fmpc::v1::FALLBACK_RUNG_UNSPECIFIED);
  EXPECT_EQ(response.rule_set_version(), 1);
}

// A model keeps the solver it was created with (none: the server chooses per served predictor);
// the SQP and Ipopt answer the same request with the same move (the same problem, solved to
// tolerance).
TEST_F(Api, ModelsKeepTheirSolverAndBothSolversAgree) {
  for (auto [name, solver] : {std::pair{"plant_sqp", fmpc::v1::MOVE_SOLVER_SQP},
                              std::pair{"plant_ipopt", fmpc::v1::MOVE_SOLVER_IPOPT}}) {
    fmpc::v1::ModelSpec spec = testing::FirstOrderModel(name);
    spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_ARX);
    spec.mutable_nmpc()->set_solver(solver);
    ASSERT_TRUE(Create(spec).ok());
    ASSERT_TRUE(testing::Rebuild(*admin_, name).ok());
    fmpc::v1::GetModelRequest get;
    get.set_name(name);
    fmpc::v1::Model stored;
    ASSERT_TRUE(
        CallUnary(*admin_, admin_->models(), &fmpc::v1::Models::Stub::GetModel, get, &stored).ok());
    EXPECT_EQ(stored.spec().nmpc().solver(), solver);
  }

  std::vector<double> moves;
  for (const char* model : {"plant_sqp", "plant_ipopt"}) {
    fmpc::v1::OptimizeMoveRequest r = GoodMove();
    r.set_model(model);
    auto* sp = r.mutable_set_points(0);
    sp->set_value(0.6);  // reachable: the solve, not a bound, decides the move
    fmpc::v1::OptimizeMoveResponse response;
    grpc::Status status =
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &response);
    ASSERT_TRUE(status.ok()) << model << ": " << status.error_message();
    EXPECT_EQ(response.summary().rung(), fmpc::v1::FALLBACK_RUNG_FULL_SOLVE) << model;
    EXPECT_EQ(response.summary().status(), fmpc::v1::SOLVER_STATUS_CONVERGED)
        << model << ": " << response.summary().message();
    moves.push_back(response.move(0).value());
  }
  EXPECT_NEAR(moves[0], moves[1], 1e-4);  // u's span is 1; its default rate limit 0.1
}

// The observer's gains come from the model spec: after a window that restarts the estimate
// and one that continues it with a measurement 1.0 above the (exact) model's prediction, the
// estimated disturbance is L_d times that innovation.
TEST_F(Api, ObserverGainsComeFromTheSpec) {
  auto window = [](double y_prev, double y, double u) {
    fmpc::v1::Window w;
    fmpc::v1::TagValues* ys = w.add_series();
    ys->set_tag("y");
    ys->add_values(y_prev);
    ys->add_values(y);
    fmpc::v1::TagValues* us = w.add_series();
    us->set_tag("u");
    us->add_values(u);
    return w;
  };
  const double u = 0.5;
  const double y1 = 0.9 * 3.0 + 0.8 * u;       // the plant held u since y = 3
  const double y2 = 0.9 * y1 + 0.8 * u + 1.0;  // and a step disturbance of 1.0
  std::vector<double> estimated;
  for (auto [name, gain] : {std::pair{"obs_default", -1.0}, std::pair{"obs_fast", 0.6}}) {
    fmpc::v1::ModelSpec spec = testing::FirstOrderModel(name);
    spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_ARX);
    spec.mutable_nmpc()->set_disturbance_handling(fmpc::v1::DISTURBANCE_HANDLING_OBSERVER);
    if (gain > 0.0) spec.mutable_nmpc()->set_observer_disturbance_gain(gain);
    ASSERT_TRUE(Create(spec).ok());
    ASSERT_TRUE(testing::Rebuild(*admin_, name).ok());
    fmpc::v1::OptimizeMoveResponse response;
    for (const fmpc::v1::Window& w : {window(3.0, y1, u), window(y1, y2, u)}) {
      fmpc::v1::OptimizeMoveRequest r = GoodMove();
      r.set_model(name);
      *r.mutable_window() = w;
      const grpc::Status status =
          CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &response);
      ASSERT_TRUE(status.ok()) << name << ": " << status.error_message();
    }
    ASSERT_EQ(response.estimated_disturbance_size(), 1) << name;
    estimated.push_back(response.estimated_disturbance(0).value());
  }
  EXPECT_NEAR(estimated[0], 0.1, 1e-6);  // the default L_d
  EXPECT_NEAR(estimated[1], 0.6, 1e-6);
}

// A known set-point schedule and ramp screening reach the solver; malformed schedules are
// refused naming the field.
TEST_F(Api, OptimizeMoveTakesASetPointTrajectoryAndRampScreening) {
  fmpc::v1::OptimizeMoveRequest r;
  r.set_model("plant");
  auto* traj = r.add_set_point_trajectory();
  traj->set_tag("y");
  for (double v : {2.0, 3.0, 4.0}) traj->add_values(v);
  auto* limit = r.mutable_overrides()->add_input_limits();
  limit->set_tag("u");
  limit->set_du_max(0.05);
  r.mutable_overrides()->set_screen_ramps(true);
  fmpc::v1::OptimizeMoveResponse response;
  grpc::Status status =
      CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.move_size(), 1);
  ASSERT_EQ(response.plan_size(), 1);
  EXPECT_EQ(response.plan(0).values(0), response.move(0).value());
  ASSERT_EQ(response.predicted_outputs_size(), 1);
  EXPECT_EQ(response.predicted_outputs(0).values_size(), 10);
  if (response.summary().screened()) {
    EXPECT_THAT(response.summary().message(), HasSubstr("ramp screening"));
  }

  fmpc::v1::OptimizeMoveRequest both = r;
  auto* sp = both.add_set_points();
  sp->set_tag("y");
  sp->set_value(5.0);
  EXPECT_THAT(Move(both).error_message(), HasSubstr("set_point_trajectory"));
  EXPECT_EQ(Move(both).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  fmpc::v1::OptimizeMoveRequest too_long = r;
  for (int i = 0; i < 8; ++i) too_long.mutable_set_point_trajectory(0)->add_values(4.0);
  grpc::Status s = Move(too_long);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("set_point_trajectory[0].values"));

  fmpc::v1::OptimizeMoveRequest nan = r;
  nan.mutable_set_point_trajectory(0)->set_values(1, kNaN);
  s = Move(nan);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("set_point_trajectory[0].values[1]"));

  fmpc::v1::OptimizeMoveRequest unknown = r;
  unknown.mutable_set_point_trajectory(0)->set_tag("u");
  s = Move(unknown);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("set_point_trajectory[0].tag"));
}

// Every predictor variant, HYBRID included, answers from the same stored rule set; the new
// χ options are validated naming the field.
TEST_F(Api, EveryPredictorVariantServesAndChiOptionsAreValidated) {
  const std::vector<fmpc::v1::PredictorVariant> variants = {
      fmpc::v1::PREDICTOR_VARIANT_AVERAGE,
      fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR,
      fmpc::v1::PREDICTOR_VARIANT_CONTEXT,
      fmpc::v1::PREDICTOR_VARIANT_HYBRID,
      fmpc::v1::PREDICTOR_VARIANT_RAW,
      fmpc::v1::PREDICTOR_VARIANT_ARX,
      fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR};
  for (fmpc::v1::PredictorVariant v : variants) {
    const std::string name = "variant-" + std::to_string(static_cast<int>(v));
    fmpc::v1::ModelSpec spec = testing::FirstOrderModel(name);
    spec.set_predictor(v);
    // Each χ option only where it applies (elsewhere it is refused, below).
    if (v == fmpc::v1::PREDICTOR_VARIANT_CONTEXT ||
        v == fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR) {
      spec.mutable_fractal()->set_context_filter(0.5);
      spec.mutable_fractal()->set_increment_noise(0.01);
    }
    if (v == fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR || v == fmpc::v1::PREDICTOR_VARIANT_CONTEXT ||
        v == fmpc::v1::PREDICTOR_VARIANT_HYBRID) {
      spec.mutable_fractal()->set_neighbors(12);
    }
    ASSERT_TRUE(Create(spec).ok()) << name;
    absl::StatusOr<fmpc::v1::BuildStatistics> built = testing::Rebuild(*admin_, name);
    ASSERT_TRUE(built.ok()) << name << ": " << built.status();
    fmpc::v1::PredictRequest p = GoodPredict();
    p.set_model(name);
    fmpc::v1::PredictResponse response;
    grpc::Status status =
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, p, &response);
    ASSERT_TRUE(status.ok()) << name << ": " << status.error_message();
    ASSERT_EQ(response.predicted_outputs_size(), 1);
    for (double y : response.predicted_outputs(0).values()) EXPECT_TRUE(std::isfinite(y)) << name;
  }
  fmpc::v1::ModelSpec bad = testing::FirstOrderModel("bad-filter");
  bad.mutable_fractal()->set_context_filter(1.5);
  grpc::Status s = Create(bad);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("spec.fractal.context_filter"));
  // An option the predictor would ignore is refused, naming it.
  struct Ignored {
    fmpc::v1::PredictorVariant predictor;
    std::function<void(fmpc::v1::FractalOptions*)> set;
    std::string message;
  };
  const std::vector<Ignored> ignored = {
      {fmpc::v1::PREDICTOR_VARIANT_RAW, [](auto* f) { f->set_context_filter(0.5); },
       "spec.fractal.context_filter: applies to CONTEXT"},
      {fmpc::v1::PREDICTOR_VARIANT_UNSPECIFIED, [](auto* f) { f->set_context_band(0.2); },
       "spec.fractal.context_band"},
      {fmpc::v1::PREDICTOR_VARIANT_AVERAGE, [](auto* f) { f->set_neighbors(8); },
       "spec.fractal.neighbors"},
      {fmpc::v1::PREDICTOR_VARIANT_ARX, [](auto* f) { f->set_increment_noise(0.01); },
       "spec.fractal.increment_noise"},
      {fmpc::v1::PREDICTOR_VARIANT_AVERAGE, [](auto* f) { f->set_bandwidth(0.5); },
       "spec.fractal.bandwidth"},
      {fmpc::v1::PREDICTOR_VARIANT_CONTEXT,
       [](auto* f) {
         f->set_bandwidth(0.5);
         f->set_neighbors(8);
       },
       "spec.fractal.neighbors: leave it 0 with a bandwidth"},
  };
  for (size_t i = 0; i < ignored.size(); ++i) {
    bad = testing::FirstOrderModel("ignored-" + std::to_string(i));
    bad.set_predictor(ignored[i].predictor);
    ignored[i].set(bad.mutable_fractal());
    s = Create(bad);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << i;
    EXPECT_THAT(s.error_message(), HasSubstr(ignored[i].message));
  }
  bad = testing::FirstOrderModel("bad-neighbors");
  bad.mutable_fractal()->set_neighbors(-1);
  s = Create(bad);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("spec.fractal.neighbors"));
  bad = testing::FirstOrderModel("bad-bandwidth");
  bad.set_predictor(fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR);
  bad.mutable_fractal()->set_bandwidth(1.0);
  s = Create(bad);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("spec.fractal.bandwidth: must be in [0, 1)"));
}

// The smooth χ (a fixed bandwidth) is served with the SQP when the spec leaves the solver to
// the server, and the SQP's move agrees with Ipopt's on the same model.
TEST_F(Api, SmoothChiIsSolvedByTheSqp) {
  std::vector<double> moves;
  for (auto [name, solver] : {std::pair{"smooth_auto", fmpc::v1::MOVE_SOLVER_UNSPECIFIED},
                              std::pair{"smooth_ipopt", fmpc::v1::MOVE_SOLVER_IPOPT}}) {
    fmpc::v1::ModelSpec spec = testing::FirstOrderModel(name);
    spec.set_predictor(fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR);
    spec.mutable_fractal()->set_bandwidth(0.5);
    spec.mutable_nmpc()->set_solver(solver);
    ASSERT_TRUE(Create(spec).ok()) << name;
    ASSERT_TRUE(testing::Rebuild(*admin_, name).ok()) << name;
    fmpc::v1::OptimizeMoveRequest r = GoodMove();
    r.set_model(name);
    r.mutable_set_points(0)->set_value(0.6);
    fmpc::v1::OptimizeMoveResponse response;
    grpc::Status status =
        CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r, &response);
    ASSERT_TRUE(status.ok()) << name << ": " << status.error_message();
    EXPECT_EQ(response.summary().rung(), fmpc::v1::FALLBACK_RUNG_FULL_SOLVE) << name;
    const bool sqp = absl::StartsWith(response.summary().message(), "sqp");
    EXPECT_EQ(sqp, solver == fmpc::v1::MOVE_SOLVER_UNSPECIFIED)
        << name << ": " << response.summary().message();
    moves.push_back(response.move(0).value());
  }
  EXPECT_NEAR(moves[0], moves[1], 1e-3);  // u's span is 1; its default rate limit 0.1
}

// The grid's last-value hold is not data: a longer max_hold_s must not add rules at the end of
// the history (the held rows would claim the plant sat still there).
TEST_F(Api, RebuildIgnoresTheHoldPastTheNewestSample) {
  fmpc::v1::ModelSpec short_hold = testing::FirstOrderModel("hold3");
  short_hold.mutable_fractal()->set_max_hold_s(3.0);
  fmpc::v1::ModelSpec long_hold = testing::FirstOrderModel("hold10");
  long_hold.mutable_fractal()->set_max_hold_s(10.0);
  ASSERT_TRUE(Create(short_hold).ok());
  ASSERT_TRUE(Create(long_hold).ok());
  absl::StatusOr<fmpc::v1::BuildStatistics> a = testing::Rebuild(*admin_, "hold3");
  absl::StatusOr<fmpc::v1::BuildStatistics> b = testing::Rebuild(*admin_, "hold10");
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_GT(a->raw_rule_count(), 300);
  EXPECT_EQ(a->raw_rule_count(), b->raw_rule_count());
  EXPECT_EQ(a->incremental_rule_count(), b->incremental_rule_count());
  EXPECT_EQ(a->segments(), 1);
}

using RebuildSwap = Api;

// Rebuilds swap the active rule set while Predict calls run: every call answers OK from a
// complete version, versions never go backwards, and a rollback restores the previous one.
// (Rebuild.AtomicActivation, the kill during a rebuild, is in fault_test.cc.)
TEST_F(RebuildSwap, ActiveSetIsSwappedAtomicallyUnderConcurrentPredict) {
  std::atomic<bool> stop{false};
  std::vector<int64_t> versions;
  std::vector<std::string> failures;
  std::thread reader([&] {
    while (!stop.load()) {
      fmpc::v1::PredictResponse response;
      grpc::Status s = CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict,
                                 GoodPredict(), &response);
      if (s.ok()) {
        versions.push_back(response.rule_set_version());
      } else {
        failures.push_back(s.error_message());
      }
    }
  });
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<fmpc::v1::BuildStatistics> built = testing::Rebuild(*admin_, "plant");
    ASSERT_TRUE(built.ok()) << built.status();
    EXPECT_EQ(built->rule_set_version(), i + 2);
    EXPECT_TRUE(built->activated());
  }
  stop.store(true);
  reader.join();
  EXPECT_THAT(failures, ::testing::IsEmpty());
  ASSERT_FALSE(versions.empty());
  EXPECT_TRUE(std::is_sorted(versions.begin(), versions.end()));
  EXPECT_GE(versions.front(), 1);
  EXPECT_LE(versions.back(), 4);

  fmpc::v1::RollbackRuleSetRequest rollback;
  rollback.set_model("plant");
  fmpc::v1::ActivationResponse activation;
  ASSERT_TRUE(CallUnary(*admin_, admin_->models(), &fmpc::v1::Models::Stub::RollbackRuleSet,
                        rollback, &activation)
                  .ok());
  EXPECT_EQ(activation.active_version(), 3);
  EXPECT_EQ(activation.previous_version(), 4);
  fmpc::v1::PredictResponse response;
  ASSERT_TRUE(
      CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, GoodPredict(), &response)
          .ok());
  EXPECT_EQ(response.rule_set_version(), 3);
}

// Every RPC refuses a call without a token (UNAUTHENTICATED) and a call with a token whose
// role does not grant it (PERMISSION_DENIED); the right role gets past authorization.
// Request bytes that do not parse (a stray 0xff, a field cut short, a string that is not UTF-8)
// are INVALID_ARGUMENT naming the request type, on every method whose request gRPC parses
// before the handler runs (gRPC's own answer was UNIMPLEMENTED with an empty message).
TEST_F(Api, UnparseableMessagesAreInvalidArgument) {
  fmpc::v1::QueryRequest query;
  query.add_tags("y");
  fmpc::v1::CreateModelRequest create;
  *create.mutable_spec() = testing::FirstOrderModel("fresh");
  fmpc::v1::RebuildRuleSetRequest rebuild;
  rebuild.set_model("plant");
  fmpc::v1::GetModelRequest get;
  get.set_name("plant");
  struct Method {
    std::string path;
    std::string request_type;
    std::string valid;  // a valid request whose last field is length-delimited
    const Connection* connection;
  };
  const std::vector<Method> methods = {
      {"/fmpc.v1.Control/Predict", "fmpc.v1.PredictRequest", GoodPredict().SerializeAsString(),
       op_.get()},
      {"/fmpc.v1.Control/OptimizeMove", "fmpc.v1.OptimizeMoveRequest",
       GoodMove().SerializeAsString(), op_.get()},
      {"/fmpc.v1.Historian/Query", "fmpc.v1.QueryRequest", query.SerializeAsString(), hist_.get()},
      {"/fmpc.v1.Models/CreateModel", "fmpc.v1.CreateModelRequest", create.SerializeAsString(),
       admin_.get()},
      {"/fmpc.v1.Models/GetModel", "fmpc.v1.GetModelRequest", get.SerializeAsString(),
       admin_.get()},
      {"/fmpc.v1.Models/RebuildRuleSet", "fmpc.v1.RebuildRuleSetRequest",
       rebuild.SerializeAsString(), admin_.get()},
  };
  for (const Method& m : methods) {
    // Field 1 of each of these requests is a string (or, for CreateModel, the spec whose field 1
    // is the name): make its bytes invalid UTF-8.
    std::string utf8 = m.path == "/fmpc.v1.Models/CreateModel"
                           ? std::string("\x0a\x04\x0a\x02\xc3\x28", 6)
                           : std::string("\x0a\x02\xc3\x28", 4);
    const std::vector<std::pair<std::string, std::string>> bad = {
        {"stray 0xff byte", "\xff"},
        {"truncated field", m.valid.substr(0, m.valid.size() - 1)},
        {"invalid UTF-8", utf8},
    };
    for (const auto& [what, bytes] : bad) {
      SCOPED_TRACE(m.path + ", " + what);
      const grpc::Status status = RawUnaryCall(*m.connection, m.path, bytes);
      EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
      EXPECT_EQ(status.error_message(), "request: cannot parse as " + m.request_type);
    }
  }
  // The valid bytes of the same requests still reach the handlers.
  EXPECT_TRUE(RawUnaryCall(*op_, "/fmpc.v1.Control/Predict", methods[0].valid).ok());
}

// A window for the first-order model (n = m = 1): y_{k−1}, y_k and u_{k−1}.
fmpc::v1::Window WindowOf(double y_old, double y_new, double u_old) {
  fmpc::v1::Window w;
  auto* y = w.add_series();
  y->set_tag("y");
  y->add_values(y_old);
  y->add_values(y_new);
  auto* u = w.add_series();
  u->set_tag("u");
  u->add_values(u_old);
  return w;
}

// Checks each case's code and that the message starts with the request field it names.
void ExpectNamed(const std::vector<BadCase>& cases) {
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    const grpc::Status status = c.call();
    EXPECT_EQ(status.error_code(), c.code) << status.error_message();
    EXPECT_THAT(status.error_message(), ::testing::StartsWith(c.field + ":"));
  }
}

// Every message names the field as the request spells it, with the request's own list indices
// (not the core's names, nor indices into the options merged with the model's defaults).
TEST_F(Api, MessagesNameTheRequestField) {
  using grpc::StatusCode;
  // A model whose own NMPC options hold an input limit, so that an override lands second in the
  // merged list.
  fmpc::v1::ModelSpec limited = testing::FirstOrderModel("limited");
  auto* own = limited.mutable_nmpc()->add_input_limits();
  own->set_tag("u");
  own->set_du_max(0.5);
  ASSERT_TRUE(Create(limited).ok());
  ASSERT_TRUE(testing::Rebuild(*admin_, "limited").ok());
  ExpectNamed({
      {"override max_iterations 2^31 - 1",
       MoveWith([](auto* r) { r->mutable_overrides()->set_max_iterations(2147483647); }),
       StatusCode::INVALID_ARGUMENT, "overrides.max_iterations"},
      {"override max_solve_time_ms 1e12",
       MoveWith([](auto* r) { r->mutable_overrides()->set_max_solve_time_ms(1e12); }),
       StatusCode::INVALID_ARGUMENT, "overrides.max_solve_time_ms"},
      {"override u_min above the range", MoveWith([](auto* r) {
         auto* l = r->mutable_overrides()->add_input_limits();
         l->set_tag("u");
         l->set_u_min(460.0);
       }),
       StatusCode::INVALID_ARGUMENT, "overrides.input_limits[0].u_min"},
      {"override with a bad tag on a model with its own limits", MoveWith([](auto* r) {
         r->set_model("limited");
         r->mutable_overrides()->add_input_limits()->set_tag("nope");
       }),
       StatusCode::INVALID_ARGUMENT, "overrides.input_limits[0].tag"},
      {"override control horizon beyond N0", MoveWith([](auto* r) {
         r->mutable_overrides()->set_prediction_horizon(5);
         r->mutable_overrides()->set_control_horizon(6);
       }),
       StatusCode::INVALID_ARGUMENT, "overrides.control_horizon"},
      {"model tag with a control character",
       SpecWith([](auto* s) { s->mutable_outputs(0)->set_tag("y\x01"); }),
       StatusCode::INVALID_ARGUMENT, "spec.outputs[0].tag"},
      {"model u_min alone above the range", SpecWith([](auto* s) {
         auto* l = s->mutable_nmpc()->add_input_limits();
         l->set_tag("u");
         l->set_u_min(460.0);
       }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.input_limits[0].u_min"},
      {"model max_iterations above the cap",
       SpecWith([](auto* s) { s->mutable_nmpc()->set_max_iterations(20000); }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.max_iterations"},
      {"predict rule_set_version 999", PredictWith([](auto* r) { r->set_rule_set_version(999); }),
       StatusCode::NOT_FOUND, "rule_set_version"},
  });
}

// A status message travels in trailing metadata: echoing a client's 1 MB tag whole made the
// client fail with RESOURCE_EXHAUSTED instead of reading the answer. Echoed text is cut.
TEST_F(Api, EchoedValuesAreBounded) {
  using grpc::StatusCode;
  const std::string huge(1000000, 'x');
  const std::vector<BadCase> cases = {
      {"query unknown 1 MB tag",
       [&] {
         fmpc::v1::QueryRequest r;
         r.add_tags(huge);
         return Query(r);
       },
       StatusCode::NOT_FOUND, "tags[0]"},
      {"predict 1 MB input tag",
       PredictWith([&](auto* r) { r->mutable_planned_inputs(0)->set_tag(huge); }),
       StatusCode::INVALID_ARGUMENT, "planned_inputs[0].tag"},
      {"move 1 MB set-point tag",
       MoveWith([&](auto* r) { r->mutable_set_points(0)->set_tag(huge); }),
       StatusCode::INVALID_ARGUMENT, "set_points[0].tag"},
      {"move 1 MB window tag", MoveWith([&](auto* r) {
         *r->mutable_window() = WindowOf(1.0, 1.0, 0.5);
         r->mutable_window()->mutable_series(1)->set_tag(huge);
       }),
       StatusCode::INVALID_ARGUMENT, "window.series[1].tag"},
      {"move 1 MB limit tag",
       MoveWith([&](auto* r) { r->mutable_overrides()->add_input_limits()->set_tag(huge); }),
       StatusCode::INVALID_ARGUMENT, "overrides.input_limits[0].tag"},
  };
  ExpectNamed(cases);
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    const grpc::Status status = c.call();
    EXPECT_LE(status.error_message().size(), 200u);
    EXPECT_THAT(status.error_message(), HasSubstr("(1000000 bytes)"));
  }
}

// Finite but absurd values (1.7e308, 1e200) once answered OK with predictions of inf or 1e196:
// every engineering value must lie within 10^6 spans of its tag's range (y: [0, 10], u: [0, 1]).
TEST_F(Api, ExtremeValuesAreRefused) {
  using grpc::StatusCode;
  auto predict_window = [this](fmpc::v1::Window w) {
    return [this, w] {
      fmpc::v1::PredictRequest r = GoodPredict();
      *r.mutable_window() = w;
      return Predict(r);
    };
  };
  ExpectNamed({
      {"predict window 1.7e308", predict_window(WindowOf(1.0, 1.7e308, 0.5)),
       StatusCode::INVALID_ARGUMENT, "window.series[0].values[1]"},
      {"predict window just past the envelope", predict_window(WindowOf(1.0, 10.0 + 1.01e7, 0.5)),
       StatusCode::INVALID_ARGUMENT, "window.series[0].values[1]"},
      {"predict window input -1e9", predict_window(WindowOf(1.0, 1.0, -1e9)),
       StatusCode::INVALID_ARGUMENT, "window.series[1].values[0]"},
      {"predict planned input 1e200",
       PredictWith([](auto* r) { r->mutable_planned_inputs(0)->set_values(0, 1e200); }),
       StatusCode::INVALID_ARGUMENT, "planned_inputs[0].values[0]"},
      {"move window 1.7e308",
       MoveWith([](auto* r) { *r->mutable_window() = WindowOf(1.7e308, 1.0, 0.5); }),
       StatusCode::INVALID_ARGUMENT, "window.series[0].values[0]"},
      {"move set point 1e200",
       MoveWith([](auto* r) { r->mutable_set_points(0)->set_value(1e200); }),
       StatusCode::INVALID_ARGUMENT, "set_points[0].value"},
      {"move set-point trajectory -1e200", MoveWith([](auto* r) {
         r->clear_set_points();
         auto* t = r->add_set_point_trajectory();
         t->set_tag("y");
         t->add_values(5.0);
         t->add_values(-1e200);
       }),
       StatusCode::INVALID_ARGUMENT, "set_point_trajectory[0].values[1]"},
      {"move u_max 1e300", MoveWith([](auto* r) {
         auto* l = r->mutable_overrides()->add_input_limits();
         l->set_tag("u");
         l->set_u_max(1e300);
       }),
       StatusCode::INVALID_ARGUMENT, "overrides.input_limits[0].u_max"},
      {"move y_max 1e300", MoveWith([](auto* r) {
         auto* l = r->mutable_overrides()->add_output_limits();
         l->set_tag("y");
         l->set_y_max(1e300);
       }),
       StatusCode::INVALID_ARGUMENT, "overrides.output_limits[0].y_max"},
      {"model du_max 1e300", SpecWith([](auto* s) {
         auto* l = s->mutable_nmpc()->add_input_limits();
         l->set_tag("u");
         l->set_du_max(1e300);
       }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.input_limits[0].du_max"},
  });
  // Inside the envelope, far from the data, the answer is still finite.
  fmpc::v1::PredictRequest r = GoodPredict();
  *r.mutable_window() = WindowOf(1.0, 5e6, 0.5);
  fmpc::v1::PredictResponse response;
  const grpc::Status status =
      CallUnary(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, r, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  for (double v : response.predicted_outputs(0).values()) EXPECT_TRUE(std::isfinite(v)) << v;
}

// Enum fields holding a number the API does not define are refused naming the field; once
// duplicate_policy = 9 was taken as REPLACE.
TEST_F(Api, UnknownEnumValuesRefused) {
  using grpc::StatusCode;
  ExpectNamed({
      {"ingest duplicate_policy 9",
       [this] {
         fmpc::v1::IngestBatch b;
         *b.add_samples() = S("enum-tag", 0, 1.0);
         b.set_duplicate_policy(static_cast<fmpc::v1::DuplicatePolicy>(9));
         absl::StatusOr<fmpc::v1::IngestResponse> r = testing::IngestBatches(*hist_, {b});
         return r.ok() ? grpc::Status::OK
                       : grpc::Status(static_cast<grpc::StatusCode>(r.status().code()),
                                      std::string(r.status().message()));
       },
       StatusCode::INVALID_ARGUMENT, "batches[0].duplicate_policy"},
      {"query order 7",
       [this] {
         fmpc::v1::QueryRequest r;
         r.add_tags("y");
         r.set_order(static_cast<fmpc::v1::QueryOrder>(7));
         return Query(r);
       },
       StatusCode::INVALID_ARGUMENT, "order"},
      {"spec.fractal.mode 9", SpecWith([](auto* s) {
         s->mutable_fractal()->set_mode(static_cast<fmpc::v1::SimilarityMode>(9));
       }),
       StatusCode::INVALID_ARGUMENT, "spec.fractal.mode"},
      {"spec.predictor 99",
       SpecWith([](auto* s) { s->set_predictor(static_cast<fmpc::v1::PredictorVariant>(99)); }),
       StatusCode::INVALID_ARGUMENT, "spec.predictor"},
      {"spec.t_norm 9", SpecWith([](auto* s) { s->set_t_norm(static_cast<fmpc::v1::TNorm>(9)); }),
       StatusCode::INVALID_ARGUMENT, "spec.t_norm"},
      {"spec.nmpc.disturbance_handling 9", SpecWith([](auto* s) {
         s->mutable_nmpc()->set_disturbance_handling(static_cast<fmpc::v1::DisturbanceHandling>(9));
       }),
       StatusCode::INVALID_ARGUMENT, "spec.nmpc.disturbance_handling"},
      {"rebuild mode_override 9",
       [this] {
         fmpc::v1::RebuildRuleSetRequest r;
         r.set_model("plant");
         r.set_mode_override(static_cast<fmpc::v1::SimilarityMode>(9));
         return testing::RebuildStream(*admin_, r);
       },
       StatusCode::INVALID_ARGUMENT, "mode_override"},
  });
  // Nothing of the refused batch was stored.
  fmpc::v1::QueryRequest q;
  q.add_tags("enum-tag");
  EXPECT_EQ(Query(q).error_code(), grpc::StatusCode::NOT_FOUND);
  // Sample quality is checked per sample, as every sample field is: rejected and reported.
  absl::StatusOr<fmpc::v1::IngestResponse> r = IngestOne(S("enum-tag", 0, 1.0, 7));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->rejected(), 1);
  ASSERT_EQ(r->errors_size(), 1);
  EXPECT_EQ(r->errors(0).field(), "quality");
}

// Specs the rule core can never build are refused at CreateModel naming the spec's field, not
// stored to fail at RebuildRuleSet with the core's field names (`ts_us: must be > 0, got 0`,
// `input_tags: at most 256 tags`).
TEST_F(Api, SpecsThatCannotBuildAreRefused) {
  using grpc::StatusCode;
  auto add_inputs = [](fmpc::v1::ModelSpec* s, int n) {
    for (int i = 0; i < n; ++i) {
      auto* t = s->add_inputs();
      t->set_tag("in-" + std::to_string(i));
      t->set_range_lo(0.0);
      t->set_range_hi(1.0);
    }
  };
  ExpectNamed({
      {"sample period 1e-7 s (0 µs)", SpecWith([](auto* s) { s->set_sample_period_s(1e-7); }),
       StatusCode::INVALID_ARGUMENT, "spec.sample_period_s"},
      {"sample period 1e300 s", SpecWith([](auto* s) { s->set_sample_period_s(1e300); }),
       StatusCode::INVALID_ARGUMENT, "spec.sample_period_s"},
      {"max hold 1e300 s", SpecWith([](auto* s) { s->mutable_fractal()->set_max_hold_s(1e300); }),
       StatusCode::INVALID_ARGUMENT, "spec.fractal.max_hold_s"},
      {"2001 inputs", SpecWith([&](auto* s) { add_inputs(s, 2000); }), StatusCode::INVALID_ARGUMENT,
       "spec.inputs"},
      {"range span overflows", SpecWith([](auto* s) {
         s->mutable_outputs(0)->set_range_lo(-1.7e308);
         s->mutable_outputs(0)->set_range_hi(1.7e308);
       }),
       StatusCode::INVALID_ARGUMENT, "spec.outputs[0].range_hi"},
  });
  // At the limits the spec is accepted: 1 µs, 256 inputs, the longest hold.
  fmpc::v1::ModelSpec fast = testing::FirstOrderModel("fast");
  fast.set_sample_period_s(1e-6);
  fast.mutable_fractal()->set_max_hold_s(1e9);
  EXPECT_TRUE(Create(fast).ok());
  fmpc::v1::ModelSpec wide = testing::FirstOrderModel("wide");
  add_inputs(&wide, 255);
  const grpc::Status status = Create(wide);
  EXPECT_TRUE(status.ok()) << status.error_message();
}

TEST(Auth, RolesEnforced) {
  testing::TempDir dir;
  testing::TestServer server(testing::TestConfig(dir.path(), /*with_tokens=*/true));
  auto none = server.Connect("");
  auto hist = server.Connect(testing::kHistorianToken);
  auto op = server.Connect(testing::kOperatorToken);
  auto admin = server.Connect(testing::kAdminToken);

  using Call = std::function<grpc::Status(const Connection&)>;
  struct Rpc {
    std::string name;
    Call call;
    const Connection* wrong_role;
    const Connection* right_role;
  };
  auto unary = [](auto stub_of, auto method, auto request) {
    return
        [=](const Connection& c) { return testing::StatusOf(c, (c.*stub_of)(), method, request); };
  };
  std::vector<Rpc> rpcs = {
      {"Ingest",
       [](const Connection& c) {
         auto context = c.NewContext();
         fmpc::v1::IngestResponse r;
         auto w = c.historian().Ingest(context.get(), &r);
         w->WritesDone();
         return w->Finish();
       },
       op.get(), hist.get()},
      {"Query",
       unary(&Connection::historian, &fmpc::v1::Historian::Stub::Query, fmpc::v1::QueryRequest()),
       op.get(), hist.get()},
      {"ListTags",
       unary(&Connection::historian, &fmpc::v1::Historian::Stub::ListTags,
             fmpc::v1::ListTagsRequest()),
       op.get(), hist.get()},
      {"CreateModel",
       unary(&Connection::models, &fmpc::v1::Models::Stub::CreateModel,
             fmpc::v1::CreateModelRequest()),
       op.get(), admin.get()},
      {"GetModel",
       unary(&Connection::models, &fmpc::v1::Models::Stub::GetModel, fmpc::v1::GetModelRequest()),
       hist.get(), op.get()},
      {"ListModels",
       unary(&Connection::models, &fmpc::v1::Models::Stub::ListModels,
             fmpc::v1::ListModelsRequest()),
       hist.get(), op.get()},
      {"DeleteModel",
       unary(&Connection::models, &fmpc::v1::Models::Stub::DeleteModel,
             fmpc::v1::DeleteModelRequest()),
       op.get(), admin.get()},
      {"RebuildRuleSet",
       [](const Connection& c) {
         return testing::RebuildStream(c, fmpc::v1::RebuildRuleSetRequest());
       },
       op.get(), admin.get()},
      {"ListRuleSets",
       unary(&Connection::models, &fmpc::v1::Models::Stub::ListRuleSets,
             fmpc::v1::ListRuleSetsRequest()),
       hist.get(), op.get()},
      {"ActivateRuleSet",
       unary(&Connection::models, &fmpc::v1::Models::Stub::ActivateRuleSet,
             fmpc::v1::ActivateRuleSetRequest()),
       op.get(), admin.get()},
      {"RollbackRuleSet",
       unary(&Connection::models, &fmpc::v1::Models::Stub::RollbackRuleSet,
             fmpc::v1::RollbackRuleSetRequest()),
       op.get(), admin.get()},
      {"Predict",
       unary(&Connection::control, &fmpc::v1::Control::Stub::Predict, fmpc::v1::PredictRequest()),
       hist.get(), op.get()},
      {"OptimizeMove",
       unary(&Connection::control, &fmpc::v1::Control::Stub::OptimizeMove,
             fmpc::v1::OptimizeMoveRequest()),
       hist.get(), op.get()},
  };
  for (Rpc& rpc : rpcs) {
    SCOPED_TRACE(rpc.name);
    const grpc::Status anonymous = rpc.call(*none);
    EXPECT_EQ(anonymous.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_THAT(anonymous.error_message(), HasSubstr("authorization"));
    const grpc::Status wrong = rpc.call(*rpc.wrong_role);
    EXPECT_EQ(wrong.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_THAT(wrong.error_message(), HasSubstr(rpc.name));
    for (const Connection* allowed :
         {rpc.right_role, static_cast<const Connection*>(admin.get())}) {
      const grpc::Status ok = rpc.call(*allowed);
      EXPECT_NE(ok.error_code(), grpc::StatusCode::UNAUTHENTICATED) << ok.error_message();
      EXPECT_NE(ok.error_code(), grpc::StatusCode::PERMISSION_DENIED) << ok.error_message();
    }
  }
}

}  // namespace
}  // namespace fmpc
