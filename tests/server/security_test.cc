// Security properties of the service, each shown on the real thing: tokens never reach the log,
// oversized messages are refused with RESOURCE_EXHAUSTED and a message, and SQL is only ever
// parameterised (a scan of storage/'s sources plus hostile tag names round-tripping).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "tests/server/child_server.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::fmpc::testing::ChildServer;
using ::fmpc::testing::kAdminToken;
using ::fmpc::testing::kHistorianToken;
using ::fmpc::testing::kOperatorToken;
using ::fmpc::testing::TempDir;
using ::testing::HasSubstr;
using ::testing::Not;

constexpr char kUnknownToken[] = "unknown-token-never-configured-42";

std::unique_ptr<Connection> ConnectWith(const std::string& address, const std::string& token) {
  ClientOptions options;
  options.server = address;
  options.token = token;
  absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
  EXPECT_TRUE(c.ok()) << c.status();
  return c.ok() ? *std::move(c) : nullptr;
}

// Every kind of call — accepted, wrong role, unknown token, malformed header — at trace level,
// then SIGTERM: no configured or presented secret appears anywhere in what the server wrote.
TEST(Security, TokensNeverAppearInTheLog) {
  TempDir dir;
  const std::string config = dir.path() + "/fmpc.toml";
  {
    std::FILE* f = std::fopen(config.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f,
                 "db = \"%s/fmpc.db\"\nlisten = \"127.0.0.1:0\"\nlog_level = \"trace\"\n"
                 "[[tokens]]\nname = \"dcs\"\ntoken = \"%s\"\nrole = \"historian\"\n"
                 "[[tokens]]\nname = \"console\"\ntoken = \"%s\"\nrole = \"operator\"\n"
                 "[[tokens]]\nname = \"root\"\ntoken = \"%s\"\nrole = \"admin\"\n",
                 dir.path().c_str(), kHistorianToken, kOperatorToken, kAdminToken);
    std::fclose(f);
  }
  ChildServer server({"--config", config, "--log-level", "trace"}, dir.path() + "/server.log");
  ASSERT_TRUE(server.Start()) << server.log();
  {
    std::unique_ptr<Connection> hist = ConnectWith(server.address(), kHistorianToken);
    std::unique_ptr<Connection> op = ConnectWith(server.address(), kOperatorToken);
    std::unique_ptr<Connection> admin = ConnectWith(server.address(), kAdminToken);
    std::unique_ptr<Connection> unknown = ConnectWith(server.address(), kUnknownToken);
    ASSERT_TRUE(testing::IngestBatches(*hist, testing::FirstOrderPlantData(300)).ok());
    ASSERT_TRUE(testing::CreateModel(*admin, testing::FirstOrderModel("plant")).ok());
    EXPECT_EQ(testing::CreateModel(*op, testing::FirstOrderModel("x")).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_EQ(testing::CreateModel(*unknown, testing::FirstOrderModel("y")).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_FALSE(testing::IngestBatches(*unknown, testing::FirstOrderPlantData(5)).ok());
    ASSERT_TRUE(testing::Rebuild(*admin, "plant").ok());
    // A malformed header carrying a real secret: refused, and still not logged.
    grpc::ClientContext context;
    context.AddMetadata("authorization", std::string("Basic ") + kAdminToken);
    fmpc::v1::ListModelsResponse models;
    EXPECT_EQ(admin->models().ListModels(&context, {}, &models).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  ASSERT_TRUE(server.Signal(SIGTERM));
  ASSERT_TRUE(WIFEXITED(server.Wait(std::chrono::seconds(30))));
  const std::string log = server.full_log();
  ASSERT_THAT(log, HasSubstr("event=auth_refused"));  // the refusals were logged...
  ASSERT_THAT(log, HasSubstr("client=dcs"));          // ...and the callers by token name
  for (const char* secret : {kHistorianToken, kOperatorToken, kAdminToken, kUnknownToken}) {
    EXPECT_THAT(log, Not(HasSubstr(secret))) << "the log contains a token";
  }
}

// A 64 KiB receive limit: an oversized message on each service is refused with
// RESOURCE_EXHAUSTED and a message saying so; the server is healthy afterwards.
TEST(Security, OversizedMessagesAreRefusedWithResourceExhausted) {
  TempDir dir;
  ServerConfig config = testing::TestConfig(dir.path(), /*with_tokens=*/true);
  config.max_receive_message_bytes = 64 * 1024;
  testing::TestServer server(config);
  std::unique_ptr<Connection> admin = server.Connect(kAdminToken);
  ASSERT_NE(admin, nullptr);

  std::vector<grpc::Status> answers;
  {
    auto context = admin->NewContext();
    fmpc::v1::IngestResponse response;
    auto writer = admin->historian().Ingest(context.get(), &response);
    writer->Write(testing::FirstOrderPlantData(5000)[0]);  // 10,000 samples, > 64 KiB
    writer->WritesDone();
    answers.push_back(writer->Finish());
  }
  {
    fmpc::v1::PredictRequest predict;
    predict.set_model("plant");
    predict.set_horizon(5);
    auto* u = predict.add_planned_inputs();
    u->set_tag("u");
    for (int i = 0; i < 20000; ++i) u->add_values(0.5);
    fmpc::v1::PredictResponse response;
    answers.push_back(
        CallUnary(*admin, admin->control(), &fmpc::v1::Control::Stub::Predict, predict, &response));
  }
  {
    fmpc::v1::CreateModelRequest create;
    *create.mutable_spec() = testing::FirstOrderModel("big");
    create.mutable_spec()->set_description(std::string(100 * 1024, 'x'));
    fmpc::v1::Model response;
    answers.push_back(CallUnary(*admin, admin->models(), &fmpc::v1::Models::Stub::CreateModel,
                                create, &response));
  }
  for (const grpc::Status& s : answers) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("larger than max"));
  }
  // Healthy afterwards: a normal call of each kind works.
  EXPECT_TRUE(testing::IngestBatches(*admin, testing::FirstOrderPlantData(100)).ok());
  EXPECT_TRUE(testing::CreateModel(*admin, testing::FirstOrderModel("small")).ok());
  EXPECT_TRUE(testing::IsServing(*admin));
}

// Tag names made of SQL are data: stored and read back exactly, and the schema is untouched.
TEST(Security, SqlMetacharactersInNamesAreStoredAsData) {
  TempDir dir;
  testing::TestServer server(testing::TestConfig(dir.path(), /*with_tokens=*/false));
  std::unique_ptr<Connection> c = server.Connect("");
  const std::vector<std::string> tags = {"y'); DROP TABLE samples; --",
                                         "\" OR 1=1; DELETE FROM tags; --", "a%_\\'\"`;"};
  fmpc::v1::IngestBatch batch;
  for (size_t i = 0; i < tags.size(); ++i) {
    fmpc::v1::Sample* s = batch.add_samples();
    s->set_tag(tags[i]);
    s->set_timestamp_us(1000);
    s->set_value(static_cast<double>(i) + 0.5);
  }
  absl::StatusOr<fmpc::v1::IngestResponse> r = testing::IngestBatches(*c, {batch});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->accepted(), 3);
  ASSERT_TRUE(testing::IngestBatches(*c, testing::FirstOrderPlantData(10)).ok());

  fmpc::v1::QueryRequest query;
  for (const std::string& t : tags) query.add_tags(t);
  query.add_tags("y");
  fmpc::v1::QueryResponse response;
  grpc::Status s =
      CallUnary(*c, c->historian(), &fmpc::v1::Historian::Stub::Query, query, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(response.series_size(), 4);
  for (size_t i = 0; i < tags.size(); ++i) {
    EXPECT_EQ(response.series(static_cast<int>(i)).tag(), tags[i]);
    ASSERT_EQ(response.series(static_cast<int>(i)).points_size(), 1);
    EXPECT_EQ(response.series(static_cast<int>(i)).points(0).value(), static_cast<double>(i) + 0.5);
  }
  EXPECT_EQ(response.series(3).points_size(), 10);  // the samples table is still there
}

// Splits the top-level arguments of a call whose text (after the opening parenthesis) starts at
// `begin`; string literals and nested parentheses are kept whole. Returns the arguments and sets
// `end` past the closing parenthesis.
std::vector<std::string> CallArguments(const std::string& text, size_t begin, size_t* end) {
  std::vector<std::string> args(1);
  int depth = 0;
  for (size_t i = begin; i < text.size(); ++i) {
    const char ch = text[i];
    if (ch == '"') {
      const size_t start = i;
      for (++i; i < text.size() && text[i] != '"'; ++i) {
        if (text[i] == '\\') ++i;
      }
      args.back() += text.substr(start, i - start + 1);
      continue;
    }
    if (ch == '(' || ch == '[' || ch == '{') ++depth;
    if (ch == ')' || ch == ']' || ch == '}') {
      if (depth == 0) {
        *end = i + 1;
        return args;
      }
      --depth;
    }
    if (ch == ',' && depth == 0) {
      args.emplace_back();
      continue;
    }
    args.back() += ch;
  }
  *end = text.size();
  return args;
}

// `text` with // and /* */ comments blanked out (string literals kept intact).
std::string StripComments(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '"') {
      const size_t start = i;
      for (++i; i < text.size() && text[i] != '"'; ++i) {
        if (text[i] == '\\') ++i;
      }
      out += text.substr(start, i - start + 1);
    } else if (text.compare(i, 2, "//") == 0) {
      while (i < text.size() && text[i] != '\n') ++i;
      out += '\n';
    } else if (text.compare(i, 2, "/*") == 0) {
      const size_t close = text.find("*/", i + 2);
      i = close == std::string::npos ? text.size() : close + 1;
      out += ' ';
    } else {
      out += text[i];
    }
  }
  return out;
}

std::string Trim(const std::string& s) {
  const std::string ws = " \t\n\r";
  const size_t a = s.find_first_not_of(ws);
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(ws) - a + 1);
}

// SQL text is built only from constants: in every StrCat/StrAppend of storage/ whose literals
// contain SQL, the other pieces are compile-time constants (k…), validated integers from the
// options, or parameter numbers — never a name, tag, path or other caller data, which go through
// sqlite3_bind_*. No printf-style or `+` building of SQL at all. A new dynamic piece fails this
// test until it is reviewed and added to kAllowed.
TEST(Security, StorageBuildsSqlOnlyFromConstantsAndBindsEveryValue) {
  const std::regex sql_keyword(
      R"(\b(SELECT|INSERT|UPDATE|DELETE|PRAGMA|CREATE|DROP|ALTER|VALUES|WHERE|FROM|BEGIN|COMMIT|ON CONFLICT)\b)");
  // Reviewed non-constant pieces: integers (page counts, schema versions, parameter numbers,
  // PostgreSQL partition numbers and their bounds) and constants.
  const std::regex allowed(
      R"(^(internal::AbslView\(k[A-Z]\w*\)|k[A-Z]\w*|pages|sync|v|options\.wal_autocheckpoint_pages|&text|r == 0 \? "" : ", "|4 \* r \+ [1-4]|partition|lower_us|upper_us)$)");
  const std::regex builder(R"((absl::)?(StrCat|StrAppend|StrFormat|Substitute)\()");
  const std::regex printf_sql(R"((s?n?printf|sqlite3_mprintf|sqlite3_snprintf)\s*\()");
  const std::regex plus_sql(
      "(\"[^\"]*(SELECT|INSERT|UPDATE|DELETE|WHERE|VALUES)[^\"]*\"\\s*\\+)|(\\+\\s*\"[^\"]*(SELECT|"
      "INSERT|UPDATE|DELETE|WHERE|VALUES)[^\"]*\")");
  int files = 0;
  int sql_builders = 0;
  std::vector<std::string> problems;
  for (const auto& entry :
       std::filesystem::recursive_directory_iterator(std::string(FMPC_SOURCE_DIR) + "/storage")) {
    const std::string path = entry.path().string();
    if (entry.path().extension() != ".cc" && entry.path().extension() != ".h") continue;
    ++files;
    const std::string text = StripComments(testing::ReadWholeFile(path));
    if (std::regex_search(text, printf_sql)) problems.push_back(path + ": printf-style SQL");
    if (std::regex_search(text, plus_sql)) problems.push_back(path + ": SQL built with +");
    for (auto it = std::sregex_iterator(text.begin(), text.end(), builder);
         it != std::sregex_iterator(); ++it) {
      size_t end = 0;
      const size_t open = static_cast<size_t>(it->position() + it->length());
      const std::vector<std::string> args = CallArguments(text, open, &end);
      bool has_sql = false;
      for (const std::string& a : args) {
        const std::string t = Trim(a);
        if (!t.empty() && t.front() == '"' && std::regex_search(t, sql_keyword)) has_sql = true;
      }
      if (!has_sql) continue;
      ++sql_builders;
      for (const std::string& a : args) {
        std::string t = Trim(a);
        // Adjacent literals ("a" "b") are one constant.
        if (std::regex_match(t, std::regex(R"(^("([^"\\]|\\.)*"\s*)+$)"))) continue;
        t = std::regex_replace(t, std::regex(R"(\s+)"), " ");
        if (!std::regex_match(t, allowed)) {
          problems.push_back(path + ": SQL built from '" + t + "'");
        }
      }
    }
  }
  EXPECT_GT(files, 10);
  EXPECT_GE(sql_builders, 4);  // the scan sees the known PRAGMA and SELECT builders
  EXPECT_THAT(problems, ::testing::IsEmpty());
}

}  // namespace
}  // namespace fmpc
