#include "core/nmpc/solver_thread.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>
#include <vector>

#include "absl/synchronization/notification.h"
#include "testing/nmpc_test_models.h"

namespace fmpc {
namespace {

using Clock = std::chrono::steady_clock;

NmpcRequest SisoRequest() {
  NmpcRequest r;
  r.history.y = Eigen::RowVector2d(0.0, 0.0);
  r.history.u = Eigen::MatrixXd::Zero(1, 1);
  r.setpoint = Eigen::MatrixXd::Ones(1, 1);
  return r;
}

// Posts a task that holds the solver thread until `release` is notified, and returns once it
// runs: what is posted next waits in the queue.
void OccupyUntil(SolverThread& thread, absl::Notification& release) {
  absl::Notification started;
  ASSERT_TRUE(thread
                  .Post(
                      [&](absl::Status) {
                        started.Notify();
                        release.WaitForNotification();
                      },
                      Clock::time_point::max())
                  .ok());
  started.WaitForNotification();
}

TEST(SolverThread, FutureDeliversTheSameMoveAsADirectCall) {
  const LinearPredictor p = testing::SisoArx();
  NmpcOptions o;
  o.move_weight = Eigen::VectorXd::Constant(1, 0.1);
  auto direct = Nmpc::Create(&p, o);
  auto queued = Nmpc::Create(&p, o);
  ASSERT_TRUE(direct.ok() && queued.ok());
  SolverThread thread;
  auto future = thread.Submit(queued->get(), SisoRequest());
  ASSERT_TRUE(future.ok()) << future.status();
  absl::StatusOr<NmpcResult> from_thread = future->get();
  ASSERT_TRUE(from_thread.ok()) << from_thread.status();
  absl::StatusOr<NmpcResult> here = (*direct)->OptimizeMove(SisoRequest());
  ASSERT_TRUE(here.ok());
  EXPECT_NEAR(from_thread->move[0], here->move[0], 1e-9);
  EXPECT_EQ(from_thread->rung, Rung::kFullSolve);
}

TEST(SolverThread, ManyCallersAreSerializedAndAllAnswered) {
  const testing::ToyNonlinearPredictor p;
  SolverThread thread;
  std::vector<std::unique_ptr<Nmpc>> controllers;
  for (int i = 0; i < 4; ++i) controllers.push_back(std::move(Nmpc::Create(&p, {}).value()));
  std::atomic<int> answered{0};
  std::vector<std::thread> callers;
  for (int i = 0; i < 4; ++i) {
    callers.emplace_back([&, i] {
      for (int k = 0; k < 3; ++k) {
        auto f = thread.Submit(controllers[i].get(), SisoRequest());
        ASSERT_TRUE(f.ok());
        absl::StatusOr<NmpcResult> r = f->get();
        ASSERT_TRUE(r.ok());
        EXPECT_EQ(r->rung, Rung::kFullSolve);
        ++answered;
      }
    });
  }
  for (auto& t : callers) t.join();
  EXPECT_EQ(answered.load(), 12);
}

TEST(SolverThread, FullQueueIsResourceExhausted) {
  SolverThread thread(SolverThread::Options{2});
  absl::Notification release;
  // The running task does not count against the queue.
  ASSERT_NO_FATAL_FAILURE(OccupyUntil(thread, release));
  std::atomic<int> ran{0};
  auto count = [&](absl::Status s) {
    if (s.ok()) ++ran;
  };
  EXPECT_TRUE(thread.Post(count, Clock::time_point::max()).ok());
  EXPECT_TRUE(thread.Post(count, Clock::time_point::max()).ok());
  EXPECT_EQ(thread.queue_depth(), 2);
  const absl::Status full = thread.Post(count, Clock::time_point::max());
  EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(std::string(full.message()), ::testing::HasSubstr("solver queue"));
  release.Notify();
  absl::Notification last;
  while (!thread.Post([&](absl::Status) { last.Notify(); }, Clock::time_point::max()).ok()) {
    std::this_thread::yield();
  }
  last.WaitForNotification();
  EXPECT_EQ(ran.load(), 2);
}

TEST(SolverThread, RequestExpiredWhileQueuedIsDeadlineExceeded) {
  const LinearPredictor p = testing::SisoArx();
  auto nmpc = Nmpc::Create(&p, NmpcOptions());
  ASSERT_TRUE(nmpc.ok());
  SolverThread thread;
  absl::Notification release;
  ASSERT_NO_FATAL_FAILURE(OccupyUntil(thread, release));
  NmpcRequest request = SisoRequest();
  request.deadline = Clock::now() + std::chrono::milliseconds(1);
  auto future = thread.Submit(nmpc->get(), request);
  ASSERT_TRUE(future.ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(5));  // let the deadline pass, queued
  release.Notify();
  EXPECT_EQ(future->get().status().code(), absl::StatusCode::kDeadlineExceeded);
}

TEST(SolverThread, ShutdownCancelsQueuedAndRefusesNew) {
  auto thread = std::make_unique<SolverThread>();
  absl::Notification release;
  ASSERT_NO_FATAL_FAILURE(OccupyUntil(*thread, release));
  absl::StatusCode queued_code = absl::StatusCode::kOk;
  ASSERT_TRUE(
      thread->Post([&](absl::Status s) { queued_code = s.code(); }, Clock::time_point::max()).ok());
  thread->Shutdown();
  EXPECT_EQ(thread->Post([](absl::Status) {}, Clock::time_point::max()).code(),
            absl::StatusCode::kFailedPrecondition);
  release.Notify();
  thread.reset();  // joins
  EXPECT_EQ(queued_code, absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace fmpc
