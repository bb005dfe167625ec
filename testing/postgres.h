// The PostgreSQL the tests run against. deploy/test.sh starts a private cluster
// (deploy/pg_cluster.sh) and sets FMPC_TEST_POSTGRES_URL to it. Without it the PostgreSQL tests
// skip, each with a line saying why:
//
//   std::optional<std::string> url = testing::FreshPostgresDatabase();
//   if (!url) GTEST_SKIP() << testing::kNoPostgres;
#ifndef FMPC_TESTING_POSTGRES_H_
#define FMPC_TESTING_POSTGRES_H_

#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "absl/status/status.h"

namespace fmpc::testing {

inline constexpr char kNoPostgres[] =
    "PostgreSQL suite skipped: FMPC_TEST_POSTGRES_URL is not set (deploy/test.sh starts a private "
    "cluster when PostgreSQL is installed; deploy/install-deps.sh installs it)";

// The URL of a new, empty database on the test cluster (a unique name per call), or nullopt when
// no cluster is configured. A cluster that is configured but refuses is a test failure (the
// process aborts with the reason), not a skip.
std::optional<std::string> FreshPostgresDatabase();

// A cluster of one test's own, for a test that restarts PostgreSQL (every other test on the
// shared cluster would feel the restart): initdb'd in a new folder by deploy/pg_cluster.sh,
// stopped and removed when this object goes.
class OwnPostgres {
 public:
  // Null when no test cluster is configured (the same rule as FreshPostgresDatabase); a cluster
  // that fails to start aborts the test program with the script's output.
  static std::unique_ptr<OwnPostgres> Start();
  ~OwnPostgres();
  OwnPostgres(const OwnPostgres&) = delete;
  OwnPostgres& operator=(const OwnPostgres&) = delete;

  const std::string& url() const { return url_; }
  // Immediate mode (no shutdown checkpoint: recovery replays the WAL, as after a crash of the
  // server's processes); returns once it accepts connections again.
  absl::Status Restart();

 private:
  OwnPostgres(std::string dir, std::string url) : dir_(std::move(dir)), url_(std::move(url)) {}
  std::string dir_;
  std::string url_;
};

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_POSTGRES_H_
