#include "server/listen_policy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "server/status_mapping.h"

namespace fmpc {
namespace {

bool Loopback(const char* address) {
  absl::StatusOr<ListenAddress> parsed = ParseListenAddress(address);
  EXPECT_TRUE(parsed.ok()) << address << ": " << parsed.status();
  return parsed.ok() && IsLoopback(*parsed);
}

TEST(ListenPolicy, RecognisesLoopbackSpellings) {
  EXPECT_TRUE(Loopback("127.0.0.1:50051"));
  EXPECT_TRUE(Loopback("127.1.2.3:1"));
  EXPECT_TRUE(Loopback("localhost:50051"));
  EXPECT_TRUE(Loopback("LOCALHOST:0"));
  EXPECT_TRUE(Loopback("[::1]:50051"));
  EXPECT_TRUE(Loopback("[0:0:0:0:0:0:0:1]:50051"));
  EXPECT_TRUE(Loopback("[::ffff:127.0.0.1]:50051"));
  EXPECT_TRUE(Loopback("unix:/run/fmpc.sock"));
}

TEST(ListenPolicy, WildcardsAndOtherHostsAreNotLoopback) {
  EXPECT_FALSE(Loopback("0.0.0.0:50051"));
  EXPECT_FALSE(Loopback("[::]:50051"));
  EXPECT_FALSE(Loopback("10.1.2.3:50051"));
  EXPECT_FALSE(Loopback("128.0.0.1:50051"));
  EXPECT_FALSE(Loopback("[::2]:50051"));
  EXPECT_FALSE(Loopback("localhost.evil.example:50051"));
  EXPECT_FALSE(Loopback("plant-gw:50051"));
}

TEST(ListenPolicy, MalformedAddressesNameTheField) {
  for (const char* bad : {"", "50051", "host:", ":50051", "::1:50051", "[::1]50051", "[::1]:x",
                          "h:-1", "h:65536", "unix:"}) {
    absl::StatusOr<ListenAddress> parsed = ParseListenAddress(bad);
    EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(std::string(parsed.status().message()), ::testing::StartsWith("listen:")) << bad;
  }
}

TEST(ListenPolicy, BeyondLoopbackNeedsTlsAndTokensOrInsecure) {
  EXPECT_TRUE(CheckListenPolicy("127.0.0.1:1", false, false, false).ok());
  EXPECT_TRUE(CheckListenPolicy("0.0.0.0:1", true, true, false).ok());
  EXPECT_TRUE(CheckListenPolicy("0.0.0.0:1", false, false, true).ok());
  absl::Status no_tls = CheckListenPolicy("0.0.0.0:1", false, true, false);
  EXPECT_EQ(no_tls.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(no_tls.message()), ::testing::HasSubstr("TLS"));
  absl::Status no_tokens = CheckListenPolicy("[::]:1", true, false, false);
  EXPECT_EQ(no_tokens.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(no_tokens.message()), ::testing::HasSubstr("tokens"));
}

TEST(StatusMapping, CodesAndMessagesCarryOver) {
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
  const grpc::Status s = ToGrpcStatus(absl::InvalidArgumentError("horizon: must be in [1, 200]"));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "horizon: must be in [1, 200]");
  EXPECT_EQ(ToGrpcStatus(absl::ResourceExhaustedError("q")).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(ToGrpcStatus(absl::UnauthenticatedError("a")).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(ToGrpcStatus(absl::Status(static_cast<absl::StatusCode>(42), "x")).error_code(),
            grpc::StatusCode::UNKNOWN);
}

}  // namespace
}  // namespace fmpc
