// TLS from the config file, with certificates the test makes itself (the openssl binary): a CA,
// a server certificate it signs (SAN localhost and 127.0.0.1), and an unrelated second CA.
// fmpc-server runs as a child process listening on 0.0.0.0 — allowed only because TLS and
// tokens are both on.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "tests/server/child_server.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::fmpc::testing::ChildServer;
using ::fmpc::testing::DescribeWaitStatus;
using ::fmpc::testing::kAdminToken;
using ::fmpc::testing::kHistorianToken;
using ::fmpc::testing::kOperatorToken;
using ::fmpc::testing::TempDir;
using ::testing::HasSubstr;

bool Run(const std::string& command) {
  return std::system((command + " >/dev/null 2>&1").c_str()) == 0;
}

// Writes ca.crt/ca.key, server.crt/server.key (signed by ca) and other-ca.crt into `dir`.
bool MakeCertificates(const std::string& dir) {
  const std::string ec = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
  std::FILE* ext = std::fopen((dir + "/san.cnf").c_str(), "w");
  if (ext == nullptr) return false;
  std::fprintf(ext, "subjectAltName=DNS:localhost,IP:127.0.0.1\n");
  std::fclose(ext);
  return Run("openssl req -x509 " + ec + " -days 2 -subj /CN=fmpc-test-ca -keyout " + dir +
             "/ca.key -out " + dir + "/ca.crt") &&
         Run("openssl req " + ec + " -subj /CN=localhost -keyout " + dir + "/server.key -out " +
             dir + "/server.csr") &&
         Run("openssl x509 -req -days 2 -in " + dir + "/server.csr -CA " + dir + "/ca.crt -CAkey " +
             dir + "/ca.key -CAcreateserial -extfile " + dir + "/san.cnf -out " + dir +
             "/server.crt") &&
         Run("openssl req -x509 " + ec + " -days 2 -subj /CN=fmpc-other-ca -keyout " + dir +
             "/other-ca.key -out " + dir + "/other-ca.crt");
}

std::string WriteConfig(const std::string& dir, bool with_tokens) {
  const std::string path = dir + (with_tokens ? "/tls.toml" : "/tls-no-tokens.toml");
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return path;
  std::fprintf(f,
               "listen = \"0.0.0.0:0\"\ndb = \"%s/fmpc.db\"\n[tls]\ncert = \"%s/server.crt\"\n"
               "key = \"%s/server.key\"\n",
               dir.c_str(), dir.c_str(), dir.c_str());
  if (with_tokens) {
    std::fprintf(f,
                 "[[tokens]]\nname = \"dcs\"\ntoken = \"%s\"\nrole = \"historian\"\n"
                 "[[tokens]]\nname = \"console\"\ntoken = \"%s\"\nrole = \"operator\"\n"
                 "[[tokens]]\nname = \"root\"\ntoken = \"%s\"\nrole = \"admin\"\n",
                 kHistorianToken, kOperatorToken, kAdminToken);
  }
  std::fclose(f);
  return path;
}

class Tls : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(MakeCertificates(dir_.path())) << "openssl failed (deploy/install-deps.sh)";
    server_ = std::make_unique<ChildServer>(
        std::vector<std::string>{"--config", WriteConfig(dir_.path(), true)},
        dir_.path() + "/server.log");
    ASSERT_TRUE(server_->Start()) << server_->log();
  }

  // The status of a health check (auth-free) and of ListModels (admin) over `options`.
  grpc::Status ListModels(ClientOptions options) {
    options.server = server_->address();
    if (!options.ca_cert_path.empty()) options.tls_server_name = "localhost";
    options.default_timeout = std::chrono::milliseconds(5000);
    absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
    if (!c.ok()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, c.status().ToString());
    return testing::StatusOf(*(*c), (*c)->models(), &fmpc::v1::Models::Stub::ListModels,
                             fmpc::v1::ListModelsRequest());
  }

  TempDir dir_;
  std::unique_ptr<ChildServer> server_;
};

TEST_F(Tls, ClientTrustingTheCaWorksWithTokensAndRolesStillApply) {
  ClientOptions options;
  options.ca_cert_path = dir_.path() + "/ca.crt";
  options.token = kAdminToken;
  grpc::Status s = ListModels(options);
  EXPECT_TRUE(s.ok()) << s.error_message();

  options.token = "";
  s = ListModels(options);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();

  options.token = kHistorianToken;
  options.server = server_->address();
  options.tls_server_name = "localhost";
  absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(testing::IngestBatches(**c, testing::FirstOrderPlantData(50)).ok());
  EXPECT_EQ(ListModels(options).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_THAT(server_->log(), HasSubstr("tls=on"));
}

TEST_F(Tls, PlaintextClientIsRefused) {
  ClientOptions options;
  options.token = kAdminToken;  // loopback, so the client allows a plaintext token
  grpc::Status s = ListModels(options);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
}

TEST_F(Tls, ClientTrustingAnotherCaIsRefused) {
  ClientOptions options;
  options.ca_cert_path = dir_.path() + "/other-ca.crt";
  options.token = kAdminToken;
  grpc::Status s = ListModels(options);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
}

TEST_F(Tls, NonLoopbackListenerNeedsTokensAsWellAsTls) {
  // The fixture's server listens on 0.0.0.0 with TLS and tokens; the same TLS config without
  // tokens is refused at start (exit 2, naming --insecure).
  ChildServer refused(
      {"--config", WriteConfig(dir_.path(), false), "--db", dir_.path() + "/other.db"},
      dir_.path() + "/refused.log");
  EXPECT_FALSE(refused.Start());
  const int status = refused.exit_status();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status);
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_THAT(refused.log(), HasSubstr("--insecure"));
}

}  // namespace
}  // namespace fmpc
