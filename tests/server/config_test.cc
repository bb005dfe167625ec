#include "server/config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace fmpc {
namespace {

using ::testing::HasSubstr;

constexpr char kFull[] = R"(
listen = "127.0.0.1:6000"
db = "/tmp/x.db"
max_receive_message_bytes = 1048576
log_level = "debug"

[tls]
cert = "/etc/fmpc/server.crt"
key = "/etc/fmpc/server.key"

[queues]
ingest_samples = 8000
solves = 4
rebuilds = 2

[[tokens]]
name = "dcs"
token = "historian-secret-0123456789"
role = "historian"

[[tokens]]
name = "ops"
token = "operator-secret-0123456789"
role = "operator"
)";

TEST(ServerConfig, ParsesEveryKey) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(kFull);
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->listen, "127.0.0.1:6000");
  EXPECT_EQ(config->db_path, "/tmp/x.db");
  EXPECT_EQ(config->max_receive_message_bytes, 1048576);
  EXPECT_EQ(config->log_level, "debug");
  EXPECT_EQ(config->tls.cert_path, "/etc/fmpc/server.crt");
  EXPECT_EQ(config->tls.key_path, "/etc/fmpc/server.key");
  EXPECT_EQ(config->queues.ingest_samples, 8000);
  EXPECT_EQ(config->queues.solves, 4);
  EXPECT_EQ(config->queues.rebuilds, 2);
  ASSERT_EQ(config->tokens.size(), 2u);
  EXPECT_EQ(config->tokens[0].role, Role::kHistorian);
  EXPECT_EQ(config->tokens[1].name, "ops");
  EXPECT_EQ(config->tokens[1].role, Role::kOperator);
  EXPECT_TRUE(config->Validate().ok()) << config->Validate();
}

TEST(ServerConfig, DefaultsAreLoopbackAndSixteenMiB) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("db = \"a.db\"");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->listen, "127.0.0.1:50051");
  EXPECT_EQ(config->max_receive_message_bytes, 16 * 1024 * 1024);
  EXPECT_TRUE(config->tokens.empty());
  EXPECT_TRUE(config->Validate().ok());
}

TEST(ServerConfig, DescribeNeverContainsTokens) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(kFull);
  ASSERT_TRUE(config.ok());
  const std::string text = config->Describe();
  EXPECT_THAT(text, HasSubstr("dcs:historian"));
  EXPECT_THAT(text, ::testing::Not(HasSubstr("secret")));
}

struct BadCase {
  const char* toml;
  const char* expected_in_message;
};

class ServerConfigBad : public ::testing::TestWithParam<BadCase> {};

TEST_P(ServerConfigBad, ErrorNamesTheKey) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(GetParam().toml);
  absl::Status status = config.ok() ? config->Validate() : config.status();
  ASSERT_FALSE(status.ok()) << GetParam().toml;
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_THAT(std::string(status.message()), HasSubstr(GetParam().expected_in_message));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, ServerConfigBad,
    ::testing::Values(
        BadCase{"db = \"a\"\nlisen = \"x:1\"", "lisen: unknown key"},
        BadCase{"db = 3", "db: must be a string"},
        BadCase{"listen = \"127.0.0.1:1\"", "db: must name"},
        BadCase{"db = \"a\"\nlisten = \"nohostport\"", "listen: expected"},
        BadCase{"db = \"a\"\nlisten = \"127.0.0.1:70000\"", "listen: port"},
        BadCase{"db = \"a\"\nmax_receive_message_bytes = 10", "max_receive_message_bytes"},
        BadCase{"db = \"a\"\nmax_receive_message_bytes = \"big\"",
                "max_receive_message_bytes: must be an integer"},
        BadCase{"db = \"a\"\n[queues]\nsolves = 0", "queues.solves: must be in"},
        BadCase{"db = \"a\"\n[queues]\nsolvers = 1", "queues.solvers: unknown key"},
        BadCase{"db = \"a\"\n[tls]\ncert = \"c\"", "tls.key: required"},
        BadCase{"db = \"a\"\n[tls]\nkey = \"k\"", "tls.cert: required"},
        BadCase{"db = \"a\"\ntls = 1", "tls: must be a table"},
        BadCase{"db = \"a\"\nlog_level = \"loud\"", "log_level"},
        BadCase{"db = \"a\"\n[[tokens]]\nname = \"x\"\ntoken = \"0123456789abcdef\"\nrole = "
                "\"root\"",
                "tokens[0].role: must be one of"},
        BadCase{"db = \"a\"\n[[tokens]]\nname = \"x\"\ntoken = \"short\"\nrole = \"admin\"",
                "tokens[0].token: must be at least 16"},
        BadCase{"db = \"a\"\n[[tokens]]\ntoken = \"0123456789abcdef\"\nrole = \"admin\"",
                "tokens[0].name: must not be empty"},
        BadCase{"db = \"a\"\n[[tokens]]\nname = \"x\"\ntoken = \"0123456789abcdef\"\nrole = "
                "\"admin\"\n[[tokens]]\nname = \"x\"\ntoken = \"0123456789abcdeg\"\nrole = "
                "\"admin\"",
                "tokens[1].name: duplicate"},
        BadCase{"db = \"a\"\n[[tokens]]\nname = \"x\"\ntoken = \"0123456789abcdef\"\nrole = "
                "\"admin\"\n[[tokens]]\nname = \"y\"\ntoken = \"0123456789abcdef\"\nrole = "
                "\"admin\"",
                "tokens[1].token: same secret"},
        BadCase{"db = \"a\"\n[[tokens]]\nname = \"x\"\ncolour = \"red\"", "tokens[0].colour"},
        BadCase{"db = \"a\"\nlisten = ", "config:2"},
        BadCase{"db = \"a\"\n[storage]\nsynchronous = \"off\"",
                "storage.synchronous: must be full or normal"},
        BadCase{"db = \"a\"\n[storage]\nbusy_timeout_ms = -1", "storage.busy_timeout_ms"},
        BadCase{"db = \"a\"\n[storage]\nmax_database_bytes = 10",
                "storage.max_database_bytes: must be in"},
        BadCase{"db = \"a\"\n[storage]\nwal = 1", "storage.wal: unknown key"},
        BadCase{"db = \"a\"\n[storage]\nurl = \"postgresql://h/d\"", "storage.url: give either db"},
        BadCase{"[storage]\nurl = \"mysql://h/d\"", "storage.url: must be a postgresql://"},
        BadCase{"db = \"host=h dbname=d\"", "db: names the SQLite file"},
        BadCase{"[storage]\nurl = 5", "storage.url: must be a string"},
        BadCase{"db = \"postgresql://h/d\"", "db: names the SQLite file"},
        BadCase{"[storage]\nurl = \"postgres://h/d\"\nconnections = 0",
                "storage.connections: must be in [1, 64], got 0"},
        BadCase{"[storage]\nurl = \"postgres://h/d\"\nconnections = 65",
                "storage.connections: must be in [1, 64], got 65"},
        BadCase{"[storage]\nurl = \"postgres://h/d\"\npartition_days = 0",
                "storage.partition_days: must be in [1, 3660]"},
        BadCase{"[storage]\nurl = \"postgres://h/d\"\npartition_days = 3661",
                "storage.partition_days: must be in [1, 3660]"},
        BadCase{"[storage]\nurl = \"postgres://h/d\"\nretention_days = -1",
                "storage.retention_days: must be in [0, 36600]"},
        // Beyond a hundred years the cutoff in µs would overflow and drop every partition.
        BadCase{"[storage]\nurl = \"postgres://h/d\"\nretention_days = 150000",
                "storage.retention_days: must be in [0, 36600]"},
        BadCase{"[storage]\nurl = \"postgres://h/d\"\nrefresh_ms = 49",
                "storage.refresh_ms: must be in [50, 60000], got 49"},
        BadCase{"[storage]\nurl = \"postgres://h/d\"\nrefresh_ms = 60001",
                "storage.refresh_ms: must be in [50, 60000]"},
        BadCase{"db = \"a\"\nreplica_name = \"\"", "replica_name: must be 1..63 bytes"},
        BadCase{"db = \"a\"\nreplica_name = \"fmpc a\"", "replica_name: must be 1..63 bytes"},
        BadCase{"db = \"a\"\nreplica_name = "
                "\"0123456789012345678901234567890123456789012345678901234567890123\"",
                "replica_name: must be 1..63 bytes"},
        BadCase{"db = \"a\"\nreplica_name = 7", "replica_name: must be a string"}));

TEST(ServerConfig, StorageUrlSelectsPostgreSqlWithItsKeys) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "replica_name = \"fmpc-a.site_1:2\"\n[storage]\nurl = \"postgresql://fmpc@db1/fmpc\"\n"
      "connections = 8\npartition_days = 7\nretention_days = 365\nrefresh_ms = 500\n");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_TRUE(config->uses_postgres());
  EXPECT_EQ(config->db_path, "");
  EXPECT_EQ(config->storage.url, "postgresql://fmpc@db1/fmpc");
  EXPECT_EQ(config->storage.connections, 8);
  EXPECT_EQ(config->storage.partition_days, 7);
  EXPECT_EQ(config->storage.retention_days, 365);
  EXPECT_EQ(config->storage.refresh_ms, 500);
  EXPECT_EQ(config->replica_name, "fmpc-a.site_1:2");
  EXPECT_TRUE(config->Validate().ok()) << config->Validate();
}

TEST(ServerConfig, PostgreSqlDefaultsAndReplicaNameIsHostAndPid) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("db = \"a.db\"");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_FALSE(config->uses_postgres());
  EXPECT_EQ(config->storage.connections, 4);
  EXPECT_EQ(config->storage.partition_days, 30);
  EXPECT_EQ(config->storage.retention_days, 0);
  EXPECT_EQ(config->storage.refresh_ms, 200);
  char host[256] = {};
  ASSERT_EQ(gethostname(host, sizeof host - 1), 0);
  const std::string pid = ":" + std::to_string(getpid());
  EXPECT_THAT(config->replica_name, ::testing::EndsWith(pid));
  EXPECT_EQ(config->replica_name.substr(0, config->replica_name.size() - pid.size()),
            std::string(host).substr(0, 63 - pid.size()));
  EXPECT_TRUE(config->Validate().ok()) << config->Validate();
}

TEST(ServerConfig, DbFlagTakesAPathOrAUrlAndOverridesTheFile) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("db = \"a.db\"");
  ASSERT_TRUE(config.ok());
  SetDatabase("postgres://fmpc@db1/fmpc", &*config);
  EXPECT_EQ(config->storage.url, "postgres://fmpc@db1/fmpc");
  EXPECT_EQ(config->db_path, "");
  EXPECT_TRUE(config->Validate().ok()) << config->Validate();
  SetDatabase("user='fmpc' dbname='fmpc' host='db1'", &*config);
  EXPECT_EQ(config->storage.url, "user='fmpc' dbname='fmpc' host='db1'");
  EXPECT_EQ(config->db_path, "");
  EXPECT_TRUE(config->Validate().ok()) << config->Validate();
  SetDatabase("/var/lib/fmpc/b.db", &*config);
  EXPECT_EQ(config->db_path, "/var/lib/fmpc/b.db");
  EXPECT_EQ(config->storage.url, "");
  EXPECT_TRUE(config->Validate().ok()) << config->Validate();
}

TEST(ServerConfig, DescribeMasksTheDatabasePassword) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "[storage]\nurl = \"postgresql://fmpc:s3cret-pw@db1:5432/fmpc?sslmode=require\"\n");
  ASSERT_TRUE(config.ok()) << config.status();
  const std::string text = config->Describe();
  EXPECT_THAT(text, HasSubstr("db=postgresql://fmpc:***@db1:5432/fmpc?sslmode=require"));
  EXPECT_THAT(text, ::testing::Not(HasSubstr("s3cret")));
  EXPECT_THAT(text, HasSubstr("replica_name=" + config->replica_name));
}

TEST(MaskedConnection, HidesThePasswordWhereverTheConnectionCarriesIt) {
  EXPECT_EQ(MaskedConnection("postgresql://user:pw@host/db"), "postgresql://user:***@host/db");
  EXPECT_EQ(MaskedConnection("postgres://user@host:5432/db"), "postgres://user@host:5432/db");
  EXPECT_EQ(MaskedConnection("postgresql://host:5432"), "postgresql://host:5432");
  EXPECT_EQ(MaskedConnection("postgresql://user:pw@host"), "postgresql://user:***@host");
  EXPECT_EQ(MaskedConnection("postgresql://host/db?user=u&password=pw&sslmode=require"),
            "postgresql://host/db?user=u&password=***&sslmode=require");
  EXPECT_EQ(MaskedConnection("postgresql://host/db?password=pw"),
            "postgresql://host/db?password=***");
  EXPECT_EQ(MaskedConnection("host=db1 password=pw dbname=fmpc"),
            "host=db1 password=*** dbname=fmpc");
  EXPECT_EQ(MaskedConnection(" user='fmpc' password = 'p w\\'x' host='db1'"),
            " user='fmpc' password = *** host='db1'");
  EXPECT_EQ(MaskedConnection("host=db1 dbname=fmpc"), "host=db1 dbname=fmpc");
  // An error message must not carry the password of a URL that is refused, either.
  absl::StatusOr<ServerConfig> config = ParseServerConfig("[storage]\nurl = \"pg://u:pw@h/d\"");
  ASSERT_TRUE(config.ok());
  EXPECT_THAT(std::string(config->Validate().message()), ::testing::Not(HasSubstr("pw@")));
}

TEST(ServerConfig, StorageTableSetsDurabilityAndLimits) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "db = \"a.db\"\n[storage]\nsynchronous = \"normal\"\nwal_autocheckpoint_pages = 8\n"
      "busy_timeout_ms = 250\nmax_database_bytes = 1048576\n");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->storage.synchronous, "normal");
  EXPECT_EQ(config->storage.wal_autocheckpoint_pages, 8);
  EXPECT_EQ(config->storage.busy_timeout_ms, 250);
  EXPECT_EQ(config->storage.max_database_bytes, 1048576);
  EXPECT_TRUE(config->Validate().ok()) << config->Validate();
  absl::StatusOr<ServerConfig> defaults = ParseServerConfig("db = \"a.db\"");
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->storage.synchronous, "full");
  EXPECT_EQ(defaults->storage.wal_autocheckpoint_pages, 4000);
}

TEST(ServerConfig, NonLoopbackWithoutTlsIsRefusedUnlessInsecure) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("db = \"a\"\nlisten = \"0.0.0.0:50051\"");
  ASSERT_TRUE(config.ok());
  absl::Status status = config->Validate();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(status.message()), HasSubstr("--insecure"));
  config->insecure = true;
  EXPECT_TRUE(config->Validate().ok());
}

// A token file group or others may read is a secret already shared: the config is refused,
// naming the file and its mode, as ssh refuses such a private key. 0600 and 0400 are accepted.
TEST(Config, TokenFileModeEnforced) {
  std::string dir = (std::filesystem::temp_directory_path() / "fmpc-config-XXXXXX").string();
  ASSERT_NE(mkdtemp(dir.data()), nullptr);
  const std::string path = dir + "/dcs-token";
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("historian-secret-0123456789\n", f);
    std::fclose(f);
  }
  const std::string toml = "db = \"a.db\"\n[[tokens]]\nname = \"dcs\"\ntoken_file = \"" + path +
                           "\"\nrole = \"historian\"\n";
  for (mode_t refused : {0644, 0640, 0604, 0660, 0700 | 0004}) {
    ASSERT_EQ(chmod(path.c_str(), refused), 0);
    absl::StatusOr<ServerConfig> config = ParseServerConfig(toml);
    ASSERT_FALSE(config.ok()) << "mode " << std::oct << refused;
    EXPECT_EQ(config.status().code(), absl::StatusCode::kPermissionDenied);
    EXPECT_THAT(std::string(config.status().message()), HasSubstr("tokens[0].token_file"));
    EXPECT_THAT(std::string(config.status().message()), HasSubstr(path));
    EXPECT_THAT(std::string(config.status().message()), HasSubstr("0600 or 0400"));
  }
  ASSERT_EQ(chmod(path.c_str(), 0644), 0);
  EXPECT_THAT(std::string(ParseServerConfig(toml).status().message()), HasSubstr("mode 0644"));
  for (mode_t accepted : {0600, 0400}) {
    ASSERT_EQ(chmod(path.c_str(), accepted), 0);
    absl::StatusOr<ServerConfig> config = ParseServerConfig(toml);
    ASSERT_TRUE(config.ok()) << "mode " << std::oct << accepted << ": " << config.status();
    ASSERT_EQ(config->tokens.size(), 1u);
    EXPECT_EQ(config->tokens[0].token, "historian-secret-0123456789");
  }
  std::filesystem::remove_all(dir);
}

TEST(ServerConfig, MissingFileIsNotFound) {
  EXPECT_EQ(LoadServerConfig("/nonexistent/fmpc.toml").status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace fmpc
