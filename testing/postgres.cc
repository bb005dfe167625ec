#include "testing/postgres.h"

#include <libpq-fe.h>
#include <stdlib.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "absl/strings/str_cat.h"

namespace fmpc::testing {
namespace {

// `url` with its database name replaced by `dbname`, as a postgresql:// URI (what fmpc-server's
// --db recognizes as PostgreSQL).
std::string WithDatabase(const std::string& url, const std::string& dbname) {
  char* error = nullptr;
  PQconninfoOption* options = PQconninfoParse(url.c_str(), &error);
  if (options == nullptr) {
    std::fprintf(stderr, "FMPC_TEST_POSTGRES_URL does not parse: %s\n", error ? error : "");
    std::abort();
  }
  std::string user, password, host = "127.0.0.1", port = "5432";
  for (PQconninfoOption* o = options; o->keyword != nullptr; ++o) {
    if (o->val == nullptr || o->val[0] == '\0') continue;
    const std::string key = o->keyword;
    if (key == "user") user = o->val;
    if (key == "password") password = o->val;
    if (key == "host" || key == "hostaddr") host = o->val;
    if (key == "port") port = o->val;
  }
  PQconninfoFree(options);
  return absl::StrCat("postgresql://", user, password.empty() ? "" : ":", password,
                      user.empty() ? "" : "@", host, ":", port, "/", dbname);
}

}  // namespace

std::optional<std::string> FreshPostgresDatabase() {
  const char* base = std::getenv("FMPC_TEST_POSTGRES_URL");
  if (base == nullptr || base[0] == '\0') return std::nullopt;
  static std::atomic<int> counter{0};
  const std::string name = absl::StrCat("fmpc_t", getpid(), "_", counter.fetch_add(1));
  std::unique_ptr<PGconn, decltype(&PQfinish)> conn(PQconnectdb(base), &PQfinish);
  if (PQstatus(conn.get()) != CONNECTION_OK) {
    std::fprintf(stderr, "test PostgreSQL unreachable at FMPC_TEST_POSTGRES_URL: %s\n",
                 PQerrorMessage(conn.get()));
    std::abort();
  }
  std::unique_ptr<PGresult, decltype(&PQclear)> made(
      PQexec(conn.get(), "SET client_min_messages TO warning"), &PQclear);
  made.reset(PQexec(conn.get(), absl::StrCat("DROP DATABASE IF EXISTS ", name).c_str()));
  made.reset(PQexec(conn.get(), absl::StrCat("CREATE DATABASE ", name).c_str()));
  if (PQresultStatus(made.get()) != PGRES_COMMAND_OK) {
    std::fprintf(stderr, "CREATE DATABASE %s failed: %s\n", name.c_str(),
                 PQerrorMessage(conn.get()));
    std::abort();
  }
  return WithDatabase(base, name);
}

namespace {

std::string ClusterScript() { return std::string(FMPC_SOURCE_DIR) + "/deploy/pg_cluster.sh"; }

// Runs `command`, returning its status and standard output.
int RunCapturing(const std::string& command, std::string* output) {
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buffer[512];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) output->append(buffer);
  return pclose(pipe);
}

}  // namespace

std::unique_ptr<OwnPostgres> OwnPostgres::Start() {
  const char* shared = std::getenv("FMPC_TEST_POSTGRES_URL");
  if (shared == nullptr || shared[0] == '\0') return nullptr;
  char dir[] = "/tmp/fmpc-own-pg.XXXXXX";
  if (mkdtemp(dir) == nullptr) std::abort();
  std::string url;
  for (int attempt = 0; attempt < 3; ++attempt) {  // a random port may be taken
    url.clear();
    if (RunCapturing(ClusterScript() + " start " + dir + " 2>&1", &url) == 0) {
      while (!url.empty() && (url.back() == '\n' || url.back() == ' ')) url.pop_back();
      return std::unique_ptr<OwnPostgres>(new OwnPostgres(dir, url));
    }
  }
  std::fprintf(stderr, "deploy/pg_cluster.sh start %s failed: %s\n", dir, url.c_str());
  std::abort();
}

OwnPostgres::~OwnPostgres() {
  std::string ignored;
  (void)RunCapturing(ClusterScript() + " stop " + dir_ + " 2>&1", &ignored);
  (void)RunCapturing("rm -rf " + dir_, &ignored);
}

absl::Status OwnPostgres::Restart() {
  std::string output;
  if (RunCapturing(ClusterScript() + " restart " + dir_ + " 2>&1", &output) != 0) {
    return absl::InternalError("deploy/pg_cluster.sh restart failed: " + output);
  }
  return absl::OkStatus();
}

}  // namespace fmpc::testing
