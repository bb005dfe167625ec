#include "server/auth.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace fmpc {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

Authenticator MakeAuth() {
  return Authenticator({{"dcs", "historian-token-0123456789", Role::kHistorian},
                        {"ops", "operator-token-0123456789", Role::kOperator},
                        {"root", "admin-token-0123456789abc", Role::kAdmin}});
}

TEST(ConstantTimeEquals, ComparesContentAndLength) {
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_TRUE(ConstantTimeEquals("", ""));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abcd"));
  EXPECT_FALSE(ConstantTimeEquals("abcd", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("", "a"));
  // A trailing NUL must not make a prefix match.
  EXPECT_FALSE(ConstantTimeEquals(absl::string_view("abc\0", 4), "abc"));
}

TEST(Authenticator, RolesGrantTheirRpcsAndAdminGrantsAll) {
  const Authenticator auth = MakeAuth();
  EXPECT_TRUE(auth.Check("Bearer historian-token-0123456789", Access::kHistorian, "Ingest").ok());
  EXPECT_TRUE(auth.Check("Bearer operator-token-0123456789", Access::kOperator, "Predict").ok());
  EXPECT_TRUE(auth.Check("Bearer operator-token-0123456789", Access::kModelRead, "GetModel").ok());
  for (Access a : {Access::kHistorian, Access::kOperator, Access::kModelRead, Access::kAdmin}) {
    absl::StatusOr<Principal> p = auth.Check("bearer admin-token-0123456789abc", a, "X");
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_EQ(p->name, "root");
  }
}

TEST(Authenticator, WrongRoleIsPermissionDeniedAndNamesRolesNotToken) {
  const Authenticator auth = MakeAuth();
  absl::StatusOr<Principal> p =
      auth.Check("Bearer historian-token-0123456789", Access::kOperator, "Predict");
  ASSERT_EQ(p.status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_THAT(std::string(p.status().message()), HasSubstr("Predict needs role operator"));
  EXPECT_THAT(std::string(p.status().message()), Not(HasSubstr("historian-token")));
  EXPECT_EQ(
      auth.Check("Bearer operator-token-0123456789", Access::kHistorian, "Ingest").status().code(),
      absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(
      auth.Check("Bearer operator-token-0123456789", Access::kAdmin, "CreateModel").status().code(),
      absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(auth.Check("Bearer historian-token-0123456789", Access::kModelRead, "GetModel")
                .status()
                .code(),
            absl::StatusCode::kPermissionDenied);
}

TEST(Authenticator, MissingMalformedOrUnknownTokenIsUnauthenticated) {
  const Authenticator auth = MakeAuth();
  for (const char* header : {"", "Bearer", "Bearer ", "Basic abc", "historian-token-0123456789",
                             "Bearer historian-token-012345678", "Bearer nope"}) {
    absl::StatusOr<Principal> p = auth.Check(header, Access::kHistorian, "Ingest");
    EXPECT_EQ(p.status().code(), absl::StatusCode::kUnauthenticated) << "'" << header << "'";
    EXPECT_THAT(std::string(p.status().message()), HasSubstr("authorization"));
  }
}

TEST(Authenticator, NoTokensMeansAnonymousAdmin) {
  const Authenticator auth({});
  EXPECT_FALSE(auth.enabled());
  absl::StatusOr<Principal> p = auth.Check("", Access::kAdmin, "DeleteModel");
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->name, "anonymous");
}

TEST(Role, ParsesKnownNamesOnly) {
  EXPECT_EQ(*ParseRole("operator"), Role::kOperator);
  EXPECT_EQ(ParseRole("Operator").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RoleName(Role::kHistorian), "historian");
}

}  // namespace
}  // namespace fmpc
