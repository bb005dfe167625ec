// fmpc-server as a separate process: it drains on SIGTERM and exits 0, and every sample it
// acknowledged is in the SQLite file afterwards.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "storage/sqlite_store.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

// Starts fmpc-server on a kernel-chosen port; returns its pid and the port it logged.
struct Child {
  pid_t pid = -1;
  int port = 0;
};

Child StartServer(const std::string& db) {
  int fds[2];
  EXPECT_EQ(pipe(fds), 0);
  Child child;
  child.pid = fork();
  if (child.pid == 0) {
    dup2(fds[1], STDERR_FILENO);
    close(fds[0]);
    const std::string binary = std::string(FMPC_BINARY_DIR) + "/server/fmpc-server";
    execl(binary.c_str(), binary.c_str(), "--db", db.c_str(), "--listen", "127.0.0.1:0",
          "--log-level", "info", static_cast<char*>(nullptr));
    _exit(127);
  }
  close(fds[1]);
  FILE* err = fdopen(fds[0], "r");
  char line[4096];
  while (child.port == 0 && std::fgets(line, sizeof line, err) != nullptr) {
    const char* p = std::strstr(line, "event=serving port=");
    if (p != nullptr) child.port = std::atoi(p + std::strlen("event=serving port="));
  }
  // Keep draining the pipe so the child never blocks on a full stderr.
  std::thread([err] {
    char buf[4096];
    while (std::fgets(buf, sizeof buf, err) != nullptr) {
    }
    std::fclose(err);
  }).detach();
  return child;
}

TEST(Lifecycle, SigtermDrainsExitsZeroAndKeepsAcknowledgedSamples) {
  testing::TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  Child child = StartServer(db);
  ASSERT_GT(child.pid, 0);
  ASSERT_GT(child.port, 0) << "the server did not log its port";

  ClientOptions options;
  options.server = "127.0.0.1:" + std::to_string(child.port);
  auto c = Connection::Connect(options);
  ASSERT_TRUE(c.ok()) << c.status();
  grpc::health::v1::HealthCheckResponse health;
  auto context = (*c)->NewContext();
  ASSERT_TRUE((*c)->health().Check(context.get(), {}, &health).ok());
  EXPECT_EQ(health.status(), grpc::health::v1::HealthCheckResponse::SERVING);

  absl::StatusOr<fmpc::v1::IngestResponse> r =
      testing::IngestBatches(**c, testing::FirstOrderPlantData(500));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->accepted(), 1000);

  ASSERT_EQ(kill(child.pid, SIGTERM), 0);
  int status = 0;
  ASSERT_EQ(waitpid(child.pid, &status, 0), child.pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);

  SqliteStoreOptions store_options;
  store_options.path = db;
  store_options.create_if_missing = false;
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(store_options);
  ASSERT_TRUE(store.ok()) << store.status();
  SampleQuery query;
  query.tags = {"y", "u"};
  absl::StatusOr<std::vector<TagSeries>> series = (*store)->Query(query);
  ASSERT_TRUE(series.ok()) << series.status();
  EXPECT_EQ((*series)[0].points.size(), 500u);
  EXPECT_EQ((*series)[1].points.size(), 500u);
  EXPECT_EQ((*store)->IntegrityCheck().value_or(""), "ok");
}

// kill -9 right after the acknowledgement: every acknowledged sample is in the file.
TEST(Ingest, AcknowledgedSamplesSurviveKill) {
  testing::TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  Child child = StartServer(db);
  ASSERT_GT(child.port, 0);
  ClientOptions options;
  options.server = "127.0.0.1:" + std::to_string(child.port);
  auto c = Connection::Connect(options);
  ASSERT_TRUE(c.ok()) << c.status();
  absl::StatusOr<fmpc::v1::IngestResponse> r =
      testing::IngestBatches(**c, testing::FirstOrderPlantData(2000));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->accepted(), 4000);
  ASSERT_EQ(kill(child.pid, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(waitpid(child.pid, &status, 0), child.pid);
  ASSERT_TRUE(WIFSIGNALED(status));

  SqliteStoreOptions store_options;
  store_options.path = db;
  store_options.create_if_missing = false;
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(store_options);
  ASSERT_TRUE(store.ok()) << store.status();
  SampleQuery query;
  query.tags = {"y", "u"};
  absl::StatusOr<std::vector<TagSeries>> series = (*store)->Query(query);
  ASSERT_TRUE(series.ok()) << series.status();
  EXPECT_EQ((*series)[0].points.size(), 2000u);
  EXPECT_EQ((*series)[1].points.size(), 2000u);
}

TEST(Lifecycle, RefusesANonLoopbackListenerWithoutTls) {
  testing::TempDir dir;
  const std::string binary = std::string(FMPC_BINARY_DIR) + "/server/fmpc-server";
  const std::string command = binary + " --db " + dir.path() + "/x.db --listen 0.0.0.0:0 2>/dev/null";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2);
}

}  // namespace
}  // namespace fmpc
