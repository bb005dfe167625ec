// The PostgreSQL the tests run against. deploy/test.sh starts a private cluster
// (deploy/pg_cluster.sh) and sets FMPC_TEST_POSTGRES_URL to it, and FMPC_TEST_POSTGRES_RESTART to
// the command that restarts it as after a crash. Without them the PostgreSQL tests skip, each
// with a line saying why:
//
//   std::optional<std::string> url = testing::FreshPostgresDatabase();
//   if (!url) GTEST_SKIP() << testing::kNoPostgres;
#ifndef FMPC_TESTING_POSTGRES_H_
#define FMPC_TESTING_POSTGRES_H_

#include <optional>
#include <string>

#include "absl/status/status.h"

namespace fmpc::testing {

inline constexpr char kNoPostgres[] =
    "PostgreSQL suite skipped: FMPC_TEST_POSTGRES_URL is not set (deploy/test.sh starts a private "
    "cluster when PostgreSQL is installed; deploy/install-deps.sh installs it)";

// The URL of a new, empty database on the test cluster (a unique name per call), or nullopt when
// no cluster is configured. A cluster that is configured but refuses is a test failure (the
// process aborts with the reason), not a skip.
std::optional<std::string> FreshPostgresDatabase();

// Restarts the test cluster in immediate mode (no shutdown checkpoint: recovery replays the WAL,
// as after a power cut) and waits until it accepts connections again.
absl::Status RestartPostgres();

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_POSTGRES_H_
